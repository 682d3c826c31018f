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
pub(crate) fn is_w(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

#[inline]
pub(crate) fn is_wd(b: u8) -> bool {
    is_w(b) || b == b'.'
}

#[inline]
pub(crate) fn ws(l: &[u8], mut i: usize) -> usize {
    while i < l.len() && (l[i] == b' ' || l[i] == b'\t') {
        i += 1;
    }
    i
}

#[inline]
pub(crate) fn at(l: &[u8], i: usize) -> u8 {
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
        k = term_end(l, k);
        k = ws(l, k);
        match at(l, k) {
            b',' => k = ws(l, k + 1),
            b')' => return Some(k + 1),
            _ => return None,
        }
    }
}

/// The end of the constant starting at `i`: `[\w.]+` runs joined by single `:` or `-`
/// (`dfl:plastic_cup.n.wn.artifact`, `a-b`), as `syntax.py`'s term grammar reads them.
#[inline]
pub(crate) fn term_end(l: &[u8], mut k: usize) -> usize {
    while is_wd(at(l, k)) {
        k += 1;
    }
    while matches!(at(l, k), b':' | b'-') && is_wd(at(l, k + 1)) {
        k += 1;
        while is_wd(at(l, k)) {
            k += 1;
        }
    }
    k
}

/// Scan one line (its `#` comment already cut, no line break in it; `has_q`: a `?` in it);
/// `body` receives the spans of the body literals of a rule.
pub fn scan_line(l: &[u8], has_q: bool, body: &mut Vec<Span>) -> Line {
    body.clear();
    let n = l.len();
    let mut i = ws(l, 0);
    if i == n {
        return Line::Blank;
    }
    if has_q {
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

const OK: u8 = 0;
const NL: u8 = 1;
const HASH: u8 = 2;
const QM: u8 = 3;
const CR: u8 = 4;
const BAD: u8 = 5;

/// What each byte means to the line splitter: printable ASCII and tabs are plain text; any
/// other byte is one Python reads otherwise (`\w` and `\s` are Unicode there, and
/// `str.splitlines` breaks lines at `\v`, `\f`, `\x1c`-`\x1e`, `\x85`, U+2028 ...).
const fn classes() -> [u8; 256] {
    let mut t = [BAD; 256];
    let mut b = 0x20;
    while b < 0x80 {
        t[b] = OK;
        b += 1;
    }
    t[b'\t' as usize] = OK;
    t[b'\n' as usize] = NL;
    t[b'#' as usize] = HASH;
    t[b'?' as usize] = QM;
    t[b'\r' as usize] = CR;
    t
}

static CLASS: [u8; 256] = classes();

/// Why a file's bytes cannot be split here as Python splits them.
pub enum SplitError {
    /// A byte that is not printable ASCII, a tab or a line end, at this line.
    Byte(usize, u8),
    /// A `\r` not before a `\n` (Python's `splitlines` ends a line there too), at this line.
    LoneCr(usize),
}

/// Call `f(lineno, line, has_q)` for every line of `bytes` as `str.splitlines` splits it, with
/// the `#` comment cut off and whether a `?` is left in it: one pass over the bytes, which also
/// checks that each is one this module reads as Python does. `f`'s error stops it. `bytes` is a
/// whole file or a piece of one ending just after a `\n` (numbered from `lineno`); the number of
/// the next line is returned.
pub fn for_each_line<E>(
    bytes: &[u8],
    mut lineno: usize,
    mut f: impl FnMut(usize, &[u8], bool) -> Result<(), E>,
    split_error: impl Fn(SplitError) -> E,
) -> Result<usize, E> {
    let n = bytes.len();
    let (mut start, mut cut, mut q) = (0usize, usize::MAX, false);
    let mut i = 0;
    while i < n {
        let c = CLASS[bytes[i] as usize];
        if c != OK {
            match c {
                NL | CR => {
                    if c == CR && bytes.get(i + 1) != Some(&b'\n') {
                        return Err(split_error(SplitError::LoneCr(lineno)));
                    }
                    f(lineno, &bytes[start..cut.min(i)], q)?;
                    i += if c == CR { 2 } else { 1 };
                    start = i;
                    cut = usize::MAX;
                    q = false;
                    lineno += 1;
                    continue;
                }
                HASH => cut = cut.min(i),
                QM => q |= cut == usize::MAX,
                _ => return Err(split_error(SplitError::Byte(lineno, bytes[i]))),
            }
        }
        i += 1;
    }
    if start < n {
        f(lineno, &bytes[start..cut.min(n)], q)?;
        lineno += 1;
    }
    Ok(lineno)
}
