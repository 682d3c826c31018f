//! The per-cycle fact intake of goal-directed reasoning (`reasoner/factstore.py`): which texts
//! of this cycle's list are new and which of the last one's are gone, and the new ones parsed.
//!
//! A cluttered scene sends ~40,000 facts a cycle of which ~1 % change. Python's set difference
//! hashes every text and leaves a young 40,000-entry set for the cyclic collector to traverse
//! (touching every string); here the texts of the last cycle live in one Rust table, each marked
//! with the cycle it was last given in, and Python gets only the changes, in text order.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use crate::intern::hash;
use crate::scan::{at, is_w, lit, term_end, ws};

/// Hashes a byte string with `intern::hash` (the table's keys are `[u8]`, whose `Hash` writes
/// the length and then the bytes in one `write`).
#[derive(Default)]
pub struct TextHasher(u64);

impl Hasher for TextHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        self.0 = (self.0.rotate_left(5) ^ hash(bytes)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }

    #[inline]
    fn write_usize(&mut self, _len: usize) {
        // the length is in `hash` already
    }

    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}

type TextMap<K, V> = HashMap<K, V, BuildHasherDefault<TextHasher>>;

/// How far past a mismatch the last cycle's list is searched for the text (facts dropped
/// between two that stay).
const LOOKAHEAD: usize = 8;

/// The last cycle's facts: the list in its order (all of it, one arena) and its distinct texts
/// with how often each occurs in it.
///
/// A producer sends its facts in much the same order every cycle, so most texts are found by
/// comparing with the last list at a cursor, bytes against bytes in order, and only the few
/// that differ there are hashed: the cost is a pass over memory, not a table probe per fact.
/// The order only decides the speed; the changes are those of two set differences.
#[derive(Default)]
pub struct Intake {
    counts: TextMap<Box<[u8]>, u32>,
    arena: Vec<u8>,
    ends: Vec<u32>,
    /// the buffers of the cycle before, reused (a fresh megabyte a cycle costs page faults)
    spare: (Vec<u8>, Vec<u32>),
}

/// What changed between two cycles: the new texts (indexes into the cycle's list, first
/// occurrence, in byte order) and the texts no longer given (in byte order).
pub struct Changes {
    pub added: Vec<usize>,
    pub dropped: Vec<Box<[u8]>>,
}

/// Keep a table under half full. Under churn (a cluttered scene drops and adds ~1,300 texts a
/// cycle) a fuller hashbrown table collects tombstones until it rehashes in place, hashing
/// every key again: with 58,000 boxed texts that is one cache miss a key, 20-60 ms inside some
/// cycle. Under half full a removal nearly always frees its slot outright.
pub fn roomy<K: std::hash::Hash + Eq, V, S: std::hash::BuildHasher>(m: &mut HashMap<K, V, S>) {
    let n = m.len();
    if m.capacity() < 2 * n + 1024 {
        m.reserve(2 * n + 1024 - n);
    }
}

#[inline]
fn item<'a>(arena: &'a [u8], ends: &[u32], k: usize) -> &'a [u8] {
    &arena[if k == 0 { 0 } else { ends[k - 1] as usize }..ends[k] as usize]
}

impl Intake {
    pub fn new() -> Intake {
        Intake::default()
    }

    /// Distinct texts held (those of the last cycle).
    pub fn len(&self) -> usize {
        self.counts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.counts.is_empty()
    }

    /// The texts held, in the table's order.
    pub fn texts(&self) -> impl ExactSizeIterator<Item = &[u8]> {
        self.counts.keys().map(|k| &k[..])
    }

    /// Hold the list of the call before the last `update_with` again (the store it feeds
    /// refused one of the new facts, so the cycle did not happen).
    pub fn revert(&mut self) {
        let (arena, ends) = self.spare.clone();
        self.update_with(ends.len(), |k| Some(item(&arena, &ends, k)))
            .expect("the last list was taken once");
    }

    /// `update_with` on byte strings.
    pub fn update(&mut self, facts: &[&[u8]]) -> Changes {
        self.update_with(facts.len(), |i| Some(facts[i]))
            .expect("every text given")
    }

    /// Hold exactly the `n` texts `text(0..n)` (duplicates allowed) and say what changed since
    /// the last call; None, and nothing changed, as soon as `text` gives None or the list's
    /// texts pass 4 GB.
    ///
    /// Byte order of UTF-8 is code point order, so the changes come in the order Python's
    /// `sorted` gives the same texts.
    pub fn update_with<'a>(
        &mut self,
        n: usize,
        mut text: impl FnMut(usize) -> Option<&'a [u8]>,
    ) -> Option<Changes> {
        let (old, old_ends) = (&self.arena, &self.ends);
        let np = old_ends.len();
        let (mut arena, mut ends) = std::mem::take(&mut self.spare);
        arena.clear();
        ends.clear();
        let mut cur = 0usize; // the next place of the last list to compare with
        let mut new_at: Vec<usize> = Vec::new(); // items not found at the cursor
        let mut old_at: Vec<usize> = Vec::new(); // places of the last list passed over
        for i in 0..n {
            let Some(t) = text(i).filter(|t| arena.len() + t.len() <= u32::MAX as usize) else {
                self.spare = (arena, ends);
                return None;
            };
            arena.extend_from_slice(t);
            ends.push(arena.len() as u32);
            if cur < np && item(old, old_ends, cur) == t {
                cur += 1;
                continue;
            }
            let hit = (1..=LOOKAHEAD)
                .take_while(|j| cur + j < np)
                .find(|&j| item(old, old_ends, cur + j) == t);
            match hit {
                Some(j) => {
                    old_at.extend(cur..cur + j);
                    cur += j + 1;
                }
                None => {
                    new_at.push(i);
                    if cur >= np {
                        continue;
                    }
                    // inserted before the cursor's text (which comes a little later), or in its
                    // place: a text replaced (a fact whose sign flipped) moves the cursor on,
                    // else a run of more than LOOKAHEAD replaced texts would leave it behind
                    // for the rest of the list, every text after it then hashed (~80 ms at
                    // 58,000 facts, once in ~30 cycles of the clutter bench)
                    let want = item(old, old_ends, cur);
                    let mut inserted = false;
                    for j in 1..=LOOKAHEAD.min(n - 1 - i) {
                        let Some(u) = text(i + j) else {
                            self.spare = (arena, ends);
                            return None;
                        };
                        if u == want {
                            inserted = true;
                            break;
                        }
                    }
                    if !inserted {
                        old_at.push(cur);
                        cur += 1;
                    }
                }
            }
        }
        old_at.extend(cur..np);

        // per text off the cursor: (places of the last list passed over, items of this one)
        let mut off: TextMap<&[u8], (u32, u32, usize)> = TextMap::default();
        for &k in &old_at {
            off.entry(item(old, old_ends, k)).or_insert((0, 0, 0)).0 += 1;
        }
        for &i in &new_at {
            let e = off.entry(item(&arena, &ends, i)).or_insert((0, 0, i));
            if e.1 == 0 {
                e.2 = i;
            }
            e.1 += 1;
        }
        let mut added = Vec::new();
        roomy(&mut self.counts);
        let mut dropped = Vec::new();
        for (t, (passed, given, first)) in off {
            let had = self.counts.get(t).copied().unwrap_or(0);
            let now = had - passed + given; // the places found at the cursor stay
            if now == 0 {
                dropped.push(self.counts.remove_entry(t).expect("held").0);
            } else if had == 0 {
                self.counts.insert(Box::from(t), now);
                added.push(first);
            } else if now != had {
                *self.counts.get_mut(t).expect("held") = now;
            }
        }
        dropped.sort_unstable();
        added.sort_unstable_by(|&a, &b| item(&arena, &ends, a).cmp(item(&arena, &ends, b)));
        let old = std::mem::replace(&mut self.arena, arena);
        let old_ends = std::mem::replace(&mut self.ends, ends);
        self.spare = (old, old_ends);
        Some(Changes { added, dropped })
    }
}

/// A fact read by the fast-path literal grammar: negated?, the predicate's span, the spans of
/// the arguments.
pub struct Fact {
    pub neg: bool,
    pub name: (usize, usize),
    pub args: Vec<(usize, usize)>,
}

/// The fact `syntax.parse_literal` reads from `l`, when `l` is one `_LIT` of the fast grammar
/// between spaces or tabs (no variable); None for anything else, which Python then parses
/// (with its diagnostics). On those texts the two agree: `tests/reasoner/test_intake.py`.
pub fn parse_fact(l: &[u8]) -> Option<Fact> {
    let i = ws(l, 0);
    let end = lit(l, i)?;
    if ws(l, end) != l.len() {
        return None;
    }
    // `lit` matched `-?\s*NAME(\s*\(\s*(TERM(\s*,\s*TERM)*)?\s*\))?` on [i, end): split it
    let mut j = i;
    let neg = l[j] == b'-';
    if neg {
        j = ws(l, j + 1);
    }
    let n0 = j;
    while is_w(at(l, j)) {
        j += 1;
    }
    let name = (n0, j);
    let mut args = Vec::new();
    let mut k = ws(l, j);
    if k < end && l[k] == b'(' {
        k = ws(l, k + 1);
        if l[k] != b')' {
            loop {
                let a0 = k;
                k = term_end(l, k);
                args.push((a0, k));
                k = ws(l, k);
                if l[k] == b',' {
                    k = ws(l, k + 1);
                } else {
                    break; // `)`: `lit` checked it
                }
            }
        }
    }
    Some(Fact { neg, name, args })
}

/// The canonical text of a parsed fact: `-`, the name, `(a,b)` unless it has no argument.
pub fn canonical(l: &[u8], f: &Fact, out: &mut Vec<u8>) {
    out.clear();
    if f.neg {
        out.push(b'-');
    }
    out.extend_from_slice(&l[f.name.0..f.name.1]);
    if !f.args.is_empty() {
        out.push(b'(');
        for (n, &(a, b)) in f.args.iter().enumerate() {
            if n > 0 {
                out.push(b',');
            }
            out.extend_from_slice(&l[a..b]);
        }
        out.push(b')');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canon(s: &str) -> Option<String> {
        let f = parse_fact(s.as_bytes())?;
        let mut out = Vec::new();
        canonical(s.as_bytes(), &f, &mut out);
        Some(String::from_utf8(out).unwrap())
    }

    #[test]
    fn facts_read_as_python_reads_them() {
        assert_eq!(canon("p(a,b)").as_deref(), Some("p(a,b)"));
        assert_eq!(canon(" - p ( a , b:c-d ) ").as_deref(), Some("-p(a,b:c-d)"));
        assert_eq!(canon("p()").as_deref(), Some("p"));
        assert_eq!(canon("-q").as_deref(), Some("-q"));
        for bad in [
            "", "p(?x)", "p(a,)", "--p", "p(a)b", "p.q", "p(a)\n", "p(é)", "p(-a)",
        ] {
            assert!(canon(bad).is_none(), "{bad}");
        }
    }

    #[test]
    fn a_long_run_of_replaced_texts_leaves_the_cursor_in_step() {
        let old: Vec<Vec<u8>> = (0..40).map(|k| format!("t{k:02}").into_bytes()).collect();
        let mut new = old.clone();
        for t in &mut new[2..20] {
            t.insert(0, b'-'); // 18 replaced in a row
        }
        new.insert(30, b"x".to_vec()); // one inserted
        new.remove(35); // one dropped
        let mut t = Intake::new();
        let r: Vec<&[u8]> = old.iter().map(|v| &v[..]).collect();
        t.update(&r);
        let r: Vec<&[u8]> = new.iter().map(|v| &v[..]).collect();
        let c = t.update(&r);
        assert_eq!(c.added.len(), 19);
        assert_eq!(c.dropped.len(), 19);
        assert_eq!(t.len(), 40);
    }

    #[test]
    fn changes_in_byte_order() {
        let mut t = Intake::new();
        let c = t.update(&[b"b", b"a", b"b"]);
        assert_eq!(c.added, vec![1, 0]);
        assert!(c.dropped.is_empty());
        let c = t.update(&[b"c", b"a"]);
        assert_eq!(c.added, vec![0]);
        assert_eq!(c.dropped, vec![Box::from(&b"b"[..])]);
        let c = t.update(&[b"a", b"c"]);
        assert!(c.added.is_empty() && c.dropped.is_empty());
        assert_eq!(t.len(), 2);
        let c = t.update(&[b"a", b"a", b"d", b"c"]);
        assert_eq!(c.added, vec![2]);
        assert!(c.dropped.is_empty());
        let c = t.update(&[b"c", b"a"]);
        assert!(c.added.is_empty());
        assert_eq!(c.dropped, vec![Box::from(&b"d"[..])]);
        assert_eq!(
            t.update_with(2, |i| (i == 0).then_some(&b"x"[..]))
                .map(|_| ()),
            None
        );
        let c = t.update(&[b"a"]); // the declined call changed nothing
        assert!(c.added.is_empty());
        assert_eq!(c.dropped, vec![Box::from(&b"c"[..])]);
    }
}
