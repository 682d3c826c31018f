//! The fast-path line grammar of `reasoner/syntax.py`, on bytes: exactly the lines its
//! `_RULE_RE`, `_SUP_RE` and `_FACT_RE` accept (without a `?`), nothing else.
//!
//! Only for text the caller has checked is printable ASCII plus tabs (`bulk.rs` refuses any
//! other byte): there Python's `\s` inside a line is a space or a tab, `\w` is `[A-Za-z0-9_]`
//! and `[^\W\d]\w*|\d\w*` (a name) is `\w+`. The regular expressions are matched by descent
//! without backtracking: at every choice the alternative the expression tries first is the only
//! one that can still match (the comments say why), so a line is accepted here exactly when
//! Python's fast path accepts it, with the same groups. Anything else is `Reject`, and the
//! Python scanner reads the files instead (templates, `@include`, several heads, chained
//! superiority, errors with their `file:line:col`).

pub const STRICT: u8 = 0;
pub const DEFEASIBLE: u8 = 1;
pub const DEFEATER: u8 = 2;

/// A byte span `[start, end)` of the line.
pub type Span = (usize, usize);

/// What one line is.
pub enum Line {
    /// Blank or only a comment.
    Blank,
    /// A ground rule or fact: label, kind, head; the body literals are in the caller's vector.
    Rule {
        label: Option<Span>,
        kind: u8,
        head: Span,
    },
    /// `a > b`.
    Sup(Span, Span),
    /// Not the fast grammar: the Python scanner decides.
    Reject,
}

#[inline]
fn is_w(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

#[inline]
fn is_wd(b: u8) -> bool {
    is_w(b) || b == b'.'
}

#[inline]
fn ws(l: &[u8], mut i: usize) -> usize {
    while i < l.len() && (l[i] == b' ' || l[i] == b'\t') {
        i += 1;
    }
    i
}

#[inline]
fn at(l: &[u8], i: usize) -> u8 {
    if i < l.len() {
        l[i]
    } else {
        0
    }
}

/// The end of `_LIT` matched at `i`: `-?\s*NAME(\s*\(\s*(TERM(\s*,\s*TERM)*)?\s*\))?`.
///
/// Greedy is exact here: a shorter name would leave a word character, which nothing after a
/// literal starts with; once `(` follows the name the parentheses must match (skipping them
/// leaves a `(`, which nothing after a literal starts with); a term's `[\w.]+` and its
/// `[:-][\w.]+` parts end only where no word character, dot, or `:`/`-` before one, follows.
#[inline]
pub fn lit(l: &[u8], i: usize) -> Option<usize> {
    let mut j = i;
    if at(l, j) == b'-' {
        j += 1;
    }
    j = ws(l, j);
    if !is_w(at(l, j)) {
        return None;
    }
    while is_w(at(l, j)) {
        j += 1;
    }
    let mut k = ws(l, j);
    if at(l, k) != b'(' {
        return Some(j);
    }
    k = ws(l, k + 1);
    if at(l, k) == b')' {
        return Some(k + 1);
    }
    loop {
        if !is_wd(at(l, k)) {
            return None;
        }
        while is_wd(at(l, k)) {
            k += 1;
        }
        while matches!(at(l, k), b':' | b'-') && is_wd(at(l, k + 1)) {
            k += 1;
            while is_wd(at(l, k)) {
                k += 1;
            }
        }
        k = ws(l, k);
        match at(l, k) {
            b',' => k = ws(l, k + 1),
            b')' => return Some(k + 1),
            _ => return None,
        }
    }
}

/// Scan one line (its `#` comment already cut, no line break in it); `body` receives the spans
/// of the body literals of a rule.
pub fn scan_line(l: &[u8], body: &mut Vec<Span>) -> Line {
    body.clear();
    let n = l.len();
    let mut i = ws(l, 0);
    if i == n {
        return Line::Blank;
    }
    if l.contains(&b'?') {
        return Line::Reject; // a template or a slow-path line (Python: `"?" not in line`)
    }
    if l[i] == b'>' {
        // `_FACT_RE`: \s*>>\s*(LIT)\s*\Z (no rule or superiority starts with '>')
        if at(l, i + 1) != b'>' {
            return Line::Reject;
        }
        let s = ws(l, i + 2);
        return match lit(l, s) {
            Some(e) if ws(l, e) == n => Line::Rule {
                label: None,
                kind: STRICT,
                head: (s, e),
            },
            _ => Line::Reject,
        };
    }
    // `_RULE_RE`. The label: `[\w.]+\s*:` at the start is the label whenever present, since
    // without it the ':' could only sit inside parentheses, and none opens before it.
    let mut label = None;
    let mut j = i;
    while is_wd(at(l, j)) {
        j += 1;
    }
    if j > i {
        let k = ws(l, j);
        if at(l, k) == b':' {
            label = Some((i, j));
            i = k + 1;
        } else if at(l, k) == b'>' && at(l, k + 1) != b'>' {
            // `_SUP_RE`: \s*([\w.]+)\s*>\s*([\w.]+)\s*\Z (no rule has a lone '>' there)
            let s = ws(l, k + 1);
            let mut e = s;
            while is_wd(at(l, e)) {
                e += 1;
            }
            if e > s && ws(l, e) == n {
                return Line::Sup((i, j), (s, e));
            }
            return Line::Reject;
        }
    }
    i = ws(l, i);
    // The body, if a literal starts here (an arrow never does: '-' must be followed by a name).
    if let Some(e) = lit(l, i) {
        body.push((i, e));
        i = e;
        loop {
            let k = ws(l, i);
            if at(l, k) != b',' {
                break;
            }
            let s = ws(l, k + 1);
            match lit(l, s) {
                Some(e) => {
                    body.push((s, e));
                    i = e;
                }
                None => return Line::Reject, // `, x` then no literal: no arrow can follow either
            }
        }
    }
    i = ws(l, i);
    let kind = match (at(l, i), at(l, i + 1)) {
        (b'-', b'>') => STRICT,
        (b'=', b'>') => DEFEASIBLE,
        (b'~', b'>') => DEFEATER,
        _ => return Line::Reject,
    };
    let s = ws(l, i + 2);
    match lit(l, s) {
        Some(e) if ws(l, e) == n => Line::Rule {
            label,
            kind,
            head: (s, e),
        },
        _ => Line::Reject,
    }
}

/// The canonical text of a literal token as `_canon` makes it: spaces and tabs dropped, a
/// trailing `()` dropped. Borrowed when already canonical, else built in `scratch`.
#[inline]
pub fn canon<'a>(tok: &'a [u8], scratch: &'a mut Vec<u8>) -> &'a [u8] {
    let spaced = tok.iter().any(|&b| b == b' ' || b == b'\t');
    if !spaced {
        return if tok.ends_with(b"()") {
            &tok[..tok.len() - 2]
        } else {
            tok
        };
    }
    scratch.clear();
    scratch.extend(tok.iter().copied().filter(|&b| b != b' ' && b != b'\t'));
    if scratch.ends_with(b"()") {
        let n = scratch.len() - 2;
        scratch.truncate(n);
    }
    scratch
}
