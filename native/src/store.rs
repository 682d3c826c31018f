//! The fact store of goal-directed reasoning kept in Rust (`reasoner/factstore.py`'s tables):
//! the facts of the last cycle by predicate number, with indexes on argument positions, updated
//! by what `intake.rs` finds changed, and answering the grounder's lookups.
//!
//! At 100 objects a cycle changes ~1,300 of ~58,000 facts; applying each change to Python dicts
//! (~8 dict operations and a tuple a fact) and the young objects that leaves for the cyclic
//! collector were most of the cycle once the intake was compiled. Here a change is a few
//! probes of Rust tables and no Python object; Python sees only what the grounder looks up.
//!
//! The order is the Python store's, so that the two can be compared table by table: canonical
//! facts are numbered in the order they are taken (the changes in text order, the dropped
//! before the new), a fact taken again after it was dropped goes to the end, and every table
//! (per predicate, per index key, the loose facts) lists its facts in that order.

use std::collections::HashMap;
use std::hash::BuildHasherDefault;

use crate::intake::{canonical, parse_fact, roomy, Changes, Intake, TextHasher};

type TextMap<K, V> = HashMap<K, V, BuildHasherDefault<TextHasher>>;
/// index key (constant numbers) -> facts
pub type KeyMap = HashMap<Box<[u32]>, Bucket, BuildHasherDefault<TextHasher>>;

/// No predicate number: a fact no rule mentions (a *loose* fact).
pub const LOOSE: u32 = u32::MAX;
const DEAD: u32 = u32::MAX;

/// A new fact as read (by the fast grammar or by Python): canonical text, predicate number,
/// arguments.
pub struct Parsed {
    pub canon: Vec<u8>,
    pub pid: u32,
    pub args: Vec<Vec<u8>>,
}

/// A list of facts in the order they were taken: (sequence number, slot), dropped ones left as
/// tombstones until they are half the list (so a drop is a binary search, not a shift).
#[derive(Default, Clone)]
pub struct Bucket {
    items: Vec<(u64, u32)>,
    dead: usize,
}

impl Bucket {
    fn push(&mut self, seq: u64, slot: u32) {
        self.items.push((seq, slot));
    }

    fn remove(&mut self, seq: u64) {
        let k = self
            .items
            .binary_search_by_key(&seq, |&(s, _)| s)
            .expect("the fact is in its bucket");
        self.items[k].1 = DEAD;
        self.dead += 1;
        if self.dead * 2 > self.items.len() {
            self.items.retain(|&(_, s)| s != DEAD);
            self.dead = 0;
        }
    }

    pub fn len(&self) -> usize {
        self.items.len() - self.dead
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The slots, in order.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        self.items
            .iter()
            .filter(|&&(_, s)| s != DEAD)
            .map(|&(_, s)| s)
    }
}

/// One distinct canonical fact.
pub struct Slot {
    pub text: Box<[u8]>,
    /// how many of the given facts read as it (0: the slot is free)
    pub count: u32,
    pub pid: u32,
    /// constant numbers of the arguments
    pub args: Box<[u32]>,
    seq: u64,
}

/// An index of one predicate on some argument positions: key (constants there) -> facts.
pub struct Index {
    pub pid: u32,
    pub pos: Box<[usize]>,
    pub keys: KeyMap,
}

#[derive(Default)]
pub struct Store {
    /// a number no other store of the process has (a grounder's translation of its constants
    /// is valid for one store)
    pub uid: u64,
    intake: Intake,
    /// signed predicate name -> (arity, number), as the grounder numbers them
    pids: TextMap<Box<[u8]>, Vec<(usize, u32)>>,
    /// constants, numbered in the order first met (never forgotten: a scene's names)
    consts: TextMap<Box<[u8]>, u32>,
    pub const_text: Vec<Box<[u8]>>,
    /// given text -> the slot of its canonical fact
    given: TextMap<Box<[u8]>, u32>,
    canon: TextMap<Box<[u8]>, u32>,
    pub slots: Vec<Slot>,
    free: Vec<u32>,
    seq: u64,
    /// the loose facts, in order
    pub loose: Bucket,
    /// how often the loose facts changed (what a cache of the loose goals is valid for)
    pub loose_changes: u64,
    /// per predicate number (a vector by number), and the numbers in the order first taken
    pub by_pid: Vec<Option<Bucket>>,
    pub pid_order: Vec<u32>,
    pub indexes: Vec<Index>,
    /// per predicate number: its indexes (numbers into `indexes`)
    index_of: Vec<Vec<usize>>,
    index_at: HashMap<(u32, Box<[usize]>), usize>,
}

impl Store {
    pub fn new() -> Store {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Store {
            uid: NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            ..Store::default()
        }
    }

    /// Number a predicate (signed name, arity) as the grounder does.
    pub fn set_pid(&mut self, name: &[u8], arity: usize, pid: u32) {
        self.pids
            .entry(Box::from(name))
            .or_default()
            .push((arity, pid));
    }

    pub fn pid(&self, name: &[u8], arity: usize) -> u32 {
        self.pids
            .get(name)
            .and_then(|v| v.iter().find(|&&(a, _)| a == arity))
            .map_or(LOOSE, |&(_, p)| p)
    }

    /// The number of a constant, if it was ever met.
    pub fn constant(&self, text: &[u8]) -> Option<u32> {
        self.consts.get(text).copied()
    }

    fn intern(&mut self, text: &[u8]) -> u32 {
        if let Some(&c) = self.consts.get(text) {
            return c;
        }
        let c = self.const_text.len() as u32;
        self.consts.insert(Box::from(text), c);
        self.const_text.push(Box::from(text));
        c
    }

    /// The changes of the cycle's list against the last (see `Intake::update_with`); the
    /// tables are not touched until `apply`, and `revert` undoes this.
    pub fn diff<'a>(
        &mut self,
        n: usize,
        text: impl FnMut(usize) -> Option<&'a [u8]>,
    ) -> Option<Changes> {
        self.intake.update_with(n, text)
    }

    /// Back to the list before the last `diff` (a new fact was refused).
    pub fn revert(&mut self) {
        self.intake.revert();
    }

    /// A new text read by the fast grammar, or None (then Python reads it).
    pub fn read_fast(&self, l: &[u8]) -> Option<Parsed> {
        let f = parse_fact(l)?;
        let mut canon = Vec::with_capacity(l.len());
        canonical(l, &f, &mut canon);
        let (a, b) = f.name;
        let mut name = Vec::with_capacity(b - a + 1);
        if f.neg {
            name.push(b'-');
        }
        name.extend_from_slice(&l[a..b]);
        let pid = self.pid(&name, f.args.len());
        let args = f.args.iter().map(|&(a, b)| l[a..b].to_vec()).collect();
        Some(Parsed { canon, pid, args })
    }

    /// Apply a diff: drop the texts no longer given, then take the new ones (each list in
    /// text order), as `FactStore._change` does. Returns the slots freed (their cached Python
    /// objects go).
    pub fn apply(&mut self, dropped: &[Box<[u8]>], added: Vec<(Box<[u8]>, Parsed)>) -> Vec<u32> {
        let mut freed = Vec::new();
        roomy(&mut self.given);
        roomy(&mut self.canon);
        for t in dropped {
            let s = self.given.remove(&t[..]).expect("a dropped text was given");
            if self.drop_one(s) {
                freed.push(s);
            }
        }
        for (given, p) in added {
            let s = self.take(p);
            self.given.insert(given, s);
        }
        freed
    }

    /// Take the facts in this order, as given texts (`keep_order`: a store made from another's
    /// tables, which must keep their order).
    pub fn take_in_order(&mut self, given: Vec<(Box<[u8]>, Parsed)>) {
        for (g, p) in given {
            let s = self.take(p);
            self.given.insert(g, s);
        }
    }

    /// Make the (empty) table of `pid` if it has none: tables are listed in the order made.
    pub fn touch_pid(&mut self, pid: u32) {
        let k = pid as usize;
        if self.by_pid.len() <= k {
            self.by_pid.resize(k + 1, None);
        }
        if self.by_pid[k].is_none() {
            self.by_pid[k] = Some(Bucket::default());
            self.pid_order.push(pid);
        }
    }

    fn take(&mut self, p: Parsed) -> u32 {
        if let Some(&s) = self.canon.get(&p.canon[..]) {
            self.slots[s as usize].count += 1;
            return s;
        }
        let args: Box<[u32]> = p.args.iter().map(|a| self.intern(a)).collect();
        let seq = self.seq;
        self.seq += 1;
        let text: Box<[u8]> = p.canon.into_boxed_slice();
        let slot = Slot {
            text: text.clone(),
            count: 1,
            pid: p.pid,
            args,
            seq,
        };
        let s = match self.free.pop() {
            Some(s) => {
                self.slots[s as usize] = slot;
                s
            }
            None => {
                self.slots.push(slot);
                (self.slots.len() - 1) as u32
            }
        };
        self.canon.insert(text, s);
        let pid = p.pid;
        if pid == LOOSE {
            self.loose.push(seq, s);
            self.loose_changes += 1;
            return s;
        }
        let k = pid as usize;
        self.touch_pid(pid);
        self.by_pid[k].as_mut().expect("made").push(seq, s);
        if let Some(ixs) = self.index_of.get(k) {
            let args = &self.slots[s as usize].args;
            for &i in ixs {
                let ix = &mut self.indexes[i];
                let key: Box<[u32]> = ix.pos.iter().map(|&k| args[k]).collect();
                ix.keys.entry(key).or_default().push(seq, s);
            }
        }
        s
    }

    /// One given fact less for slot `s`; true when that was its last (the slot is freed).
    fn drop_one(&mut self, s: u32) -> bool {
        let slot = &mut self.slots[s as usize];
        slot.count -= 1;
        if slot.count > 0 {
            return false;
        }
        let (seq, pid) = (slot.seq, slot.pid);
        let text = std::mem::take(&mut slot.text);
        self.canon.remove(&text[..]);
        if pid == LOOSE {
            self.loose.remove(seq);
            self.loose_changes += 1;
        } else {
            self.by_pid[pid as usize]
                .as_mut()
                .expect("taken")
                .remove(seq);
            if let Some(ixs) = self.index_of.get(pid as usize) {
                let args = &self.slots[s as usize].args;
                for &i in ixs {
                    let ix = &mut self.indexes[i];
                    let key: Box<[u32]> = ix.pos.iter().map(|&k| args[k]).collect();
                    let b = ix.keys.get_mut(&key).expect("indexed");
                    b.remove(seq);
                    if b.is_empty() {
                        ix.keys.remove(&key);
                    }
                }
            }
        }
        self.free.push(s);
        true
    }

    /// The index of `pid` on `pos`, made from the predicate's facts when first asked for.
    pub fn index(&mut self, pid: u32, pos: &[usize]) -> usize {
        if let Some(&i) = self.index_at.get(&(pid, Box::from(pos))) {
            return i;
        }
        let mut keys: KeyMap = KeyMap::default();
        if let Some(Some(b)) = self.by_pid.get(pid as usize) {
            for (seq, s) in b.items.iter().copied().filter(|&(_, s)| s != DEAD) {
                let args = &self.slots[s as usize].args;
                if pos.iter().any(|&k| k >= args.len()) {
                    continue; // not of this arity (cannot happen with the grounder's numbers)
                }
                let key: Box<[u32]> = pos.iter().map(|&k| args[k]).collect();
                keys.entry(key).or_default().push(seq, s);
            }
        }
        let i = self.indexes.len();
        self.indexes.push(Index {
            pid,
            pos: Box::from(pos),
            keys,
        });
        if self.index_of.len() <= pid as usize {
            self.index_of.resize(pid as usize + 1, Vec::new());
        }
        self.index_of[pid as usize].push(i);
        self.index_at.insert((pid, Box::from(pos)), i);
        i
    }

    /// The facts of `pid` whose constants at `pos` are `key` (all its facts when `pos` is
    /// empty), in order.
    pub fn lookup(&mut self, pid: u32, pos: &[usize], key: Option<&[u32]>) -> Vec<u32> {
        if pos.is_empty() {
            return match self.by_pid.get(pid as usize) {
                Some(Some(b)) => b.iter().collect(),
                _ => Vec::new(),
            };
        }
        let i = self.index(pid, pos);
        match key.and_then(|k| self.indexes[i].keys.get(k)) {
            Some(b) => b.iter().collect(),
            None => Vec::new(),
        }
    }

    /// Every canonical fact held, in order.
    pub fn order(&self) -> Vec<u32> {
        let mut live: Vec<(u64, u32)> = self
            .canon
            .values()
            .map(|&s| (self.slots[s as usize].seq, s))
            .collect();
        live.sort_unstable();
        live.into_iter().map(|(_, s)| s).collect()
    }

    /// Distinct canonical facts held.
    pub fn distinct(&self) -> usize {
        self.canon.len()
    }

    /// The given texts (distinct), in no particular order.
    pub fn given_texts(&self) -> impl ExactSizeIterator<Item = &[u8]> {
        self.given.keys().map(|k| &k[..])
    }

    /// Every given text with the slot it reads as.
    pub fn given_slots(&self) -> impl Iterator<Item = (&[u8], u32)> {
        self.given.iter().map(|(k, &s)| (&k[..], s))
    }

    /// Forget every fact (the constants stay numbered).
    pub fn clear(&mut self) {
        let consts = std::mem::take(&mut self.consts);
        let const_text = std::mem::take(&mut self.const_text);
        let pids = std::mem::take(&mut self.pids);
        *self = Store {
            uid: self.uid,
            loose_changes: self.loose_changes + 1,
            consts,
            const_text,
            pids,
            ..Store::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn update(s: &mut Store, facts: &[&str]) {
        let c = s.diff(facts.len(), |i| Some(facts[i].as_bytes())).unwrap();
        let added = c
            .added
            .iter()
            .map(|&i| {
                let t = facts[i].as_bytes();
                (Box::from(t), s.read_fast(t).unwrap())
            })
            .collect();
        s.apply(&c.dropped, added);
    }

    fn texts(s: &Store, slots: Vec<u32>) -> Vec<String> {
        slots
            .into_iter()
            .map(|k| String::from_utf8(s.slots[k as usize].text.to_vec()).unwrap())
            .collect()
    }

    #[test]
    fn tables_follow_the_changes_in_order() {
        let mut s = Store::new();
        s.set_pid(b"p", 2, 0);
        s.set_pid(b"-p", 2, 1);
        update(&mut s, &["p(b,a)", "p(a,b)", "p(a, b)", "-p(a,c)", "z"]);
        assert_eq!(s.distinct(), 4);
        let a = s.constant(b"a").unwrap();
        let got = s.lookup(0, &[], None);
        assert_eq!(texts(&s, got), ["p(a,b)", "p(b,a)"]);
        let got = s.lookup(0, &[0], Some(&[a]));
        assert_eq!(texts(&s, got), ["p(a,b)"]);
        update(&mut s, &["p(b,a)", "p(a, b)", "p(a,c)", "z"]);
        let got = s.lookup(0, &[0], Some(&[a]));
        assert_eq!(texts(&s, got), ["p(a,b)", "p(a,c)"]);
        update(&mut s, &["p(b,a)", "p(a,c)", "z"]);
        update(&mut s, &["p(b,a)", "p(a,c)", "z", "p(a,b)"]);
        let got = s.lookup(0, &[0], Some(&[a]));
        assert_eq!(texts(&s, got), ["p(a,c)", "p(a,b)"]);
        assert_eq!(texts(&s, s.loose.iter().collect()), ["z"]);
        assert!(s.lookup(1, &[], None).is_empty());
    }
}
