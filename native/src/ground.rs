//! The grounder's semi-naive evaluation (`reasoner/grounding.py`'s `Grounder.ground_model`)
//! compiled: the same join plans, fixed when the theory is loaded, run over relations of
//! constant numbers instead of Python tuples.
//!
//! A plan for (template, delta position) is the Python one, step by step: the delta literal
//! first, then the order `Grounder._order` chose (most bound arguments greedily), each step a
//! membership test (every argument bound), a scan (none bound) or a hash index on exactly its
//! bound positions. The evaluation is the Python loop in the same order (the deltas of a round
//! per predicate in the order their first atom came, a plan's bindings collected before their
//! heads are added, ground rules counted down as their body atoms arrive, the magic predicates'
//! loaders pulling facts from the store when a new demand comes), so the instances come out in
//! the same order and every later stage (interning, rule numbers, proofs) is unchanged.

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

/// No value: an unbound variable, a predicate with no delta this round.
pub const NONE: u32 = u32::MAX;
/// The longest literal a plan handles (keys are built on the stack).
pub const MAX_ARITY: usize = 16;

/// FxHash over the bytes of a key (the constant numbers of a tuple).
#[derive(Default, Clone, Copy)]
pub struct KeyHasher(u64);

const SEED: u64 = crate::intern::FX_K;

impl Hasher for KeyHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        self.0 = crate::intern::mix_words(self.0, bytes);
    }

    #[inline]
    fn write_u32(&mut self, v: u32) {
        self.0 = (self.0.rotate_left(5) ^ v as u64).wrapping_mul(SEED);
    }

    #[inline]
    fn write_usize(&mut self, v: usize) {
        self.0 = (self.0.rotate_left(5) ^ v as u64).wrapping_mul(SEED);
    }

    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}

pub type H = BuildHasherDefault<KeyHasher>;

/// An argument of a template literal: a variable (its slot) or a constant (its number).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Term {
    Var(u32),
    Const(u32),
}

/// A literal of a template: predicate number and arguments.
#[derive(Clone, Debug)]
pub struct TLit {
    pub pid: u32,
    pub args: Vec<Term>,
}

/// A literal as an instance reports it: its signed predicate name and arguments.
#[derive(Clone, Debug)]
pub struct Shown {
    pub name: Vec<u8>,
    pub args: Vec<Term>,
}

/// One template of the (possibly rewritten) program.
#[derive(Clone, Debug)]
pub struct Template {
    pub head: TLit,
    pub body: Vec<TLit>,
    /// variables of the body, numbered in order of first occurrence
    pub nv: usize,
    /// what an instance reports: the template's own literals or the rule it stands for
    pub shown_head: Shown,
    pub shown_body: Vec<Shown>,
    /// per body position (the delta literal): the join order, delta first
    pub orders: Vec<Vec<usize>>,
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    Delta,
    Member,
    Scan,
    /// the number of the index among its predicate's
    Index(usize),
}

#[derive(Clone, Debug)]
struct Step {
    pid: u32,
    kind: Kind,
    /// Member: every argument; Index: the bound positions' terms, in position order
    key: Vec<Term>,
    /// positions compared with a constant or a variable bound before (or earlier in the step)
    checks: Vec<(usize, Term)>,
    /// positions that bind a new variable
    binds: Vec<(usize, u32)>,
}

#[derive(Clone, Debug)]
struct Plan {
    ti: u32,
    nv: usize,
    steps: Vec<Step>,
}

/// A step as the plans run it: its key, checks and binds ranges of the program's pools, so
/// that every plan of a program lies in four arrays (a plan's memory is cold each cycle, and
/// a step's own vectors were a cache miss each).
#[derive(Clone, Copy, Debug)]
struct CStep {
    pid: u32,
    kind: Kind,
    key: (u32, u32),
    checks: (u32, u32),
    binds: (u32, u32),
}

/// A plan as it runs: its template, variables, and its steps' range of `Pools::steps`.
#[derive(Clone, Copy, Debug)]
struct CPlan {
    ti: u32,
    nv: u32,
    steps: (u32, u32),
}

#[derive(Default)]
struct Pools {
    steps: Vec<CStep>,
    keys: Vec<Term>,
    checks: Vec<(u32, Term)>,
    binds: Vec<(u32, u32)>,
}

impl Pools {
    fn add(&mut self, plan: &Plan) -> CPlan {
        let s0 = self.steps.len() as u32;
        for st in &plan.steps {
            let k0 = self.keys.len() as u32;
            self.keys.extend_from_slice(&st.key);
            let c0 = self.checks.len() as u32;
            self.checks
                .extend(st.checks.iter().map(|&(k, t)| (k as u32, t)));
            let b0 = self.binds.len() as u32;
            self.binds
                .extend(st.binds.iter().map(|&(k, v)| (k as u32, v)));
            self.steps.push(CStep {
                pid: st.pid,
                kind: st.kind,
                key: (k0, self.keys.len() as u32),
                checks: (c0, self.checks.len() as u32),
                binds: (b0, self.binds.len() as u32),
            });
        }
        CPlan {
            ti: plan.ti,
            nv: plan.nv as u32,
            steps: (s0, self.steps.len() as u32),
        }
    }
}

/// Constants: text -> number (in the order first met, never forgotten) and back.
#[derive(Default)]
pub struct Consts {
    ids: HashMap<Box<[u8]>, u32, H>,
    pub text: Vec<Box<[u8]>>,
}

impl Consts {
    /// The number of a constant, numbered when first met.
    pub fn intern(&mut self, text: &[u8]) -> u32 {
        if let Some(&c) = self.ids.get(text) {
            return c;
        }
        let c = self.text.len() as u32;
        self.ids.insert(Box::from(text), c);
        self.text.push(Box::from(text));
        c
    }

    /// The number of a constant if it was ever met.
    pub fn known(&self, text: &[u8]) -> Option<u32> {
        self.ids.get(text).copied()
    }
}

/// A tuple of constant numbers as a table key: up to 5 inline (no allocation), else boxed.
/// Hashes and compares as the slice, so tables of it are looked up by `&[u32]`.
#[derive(Clone, Debug)]
pub enum Key {
    Small(u8, [u32; 5]),
    Big(Box<[u32]>),
}

impl Key {
    #[inline]
    pub fn new(s: &[u32]) -> Key {
        if s.len() <= 5 {
            let mut a = [0u32; 5];
            a[..s.len()].copy_from_slice(s);
            Key::Small(s.len() as u8, a)
        } else {
            Key::Big(Box::from(s))
        }
    }

    #[inline]
    pub fn as_slice(&self) -> &[u32] {
        match self {
            Key::Small(n, a) => &a[..*n as usize],
            Key::Big(b) => b,
        }
    }
}

impl std::borrow::Borrow<[u32]> for Key {
    #[inline]
    fn borrow(&self) -> &[u32] {
        self.as_slice()
    }
}

impl std::hash::Hash for Key {
    #[inline]
    fn hash<S: Hasher>(&self, h: &mut S) {
        self.as_slice().hash(h)
    }
}

impl PartialEq for Key {
    #[inline]
    fn eq(&self, o: &Key) -> bool {
        self.as_slice() == o.as_slice()
    }
}

impl Eq for Key {}

pub type KeyMap<V> = HashMap<Key, V, H>;
pub type KeySet = HashSet<Key, H>;

/// One index of a relation: key -> (first row, last row), the rows of a key chained in order.
#[derive(Default)]
struct Index {
    keys: KeyMap<(u32, u32)>,
    /// per row: the next row of its key, NONE at the end
    next: Vec<u32>,
}

/// The atoms of one predicate this cycle: rows of constant numbers, a set, the indexes.
#[derive(Default)]
struct Rel {
    arity: usize,
    n: u32,
    data: Vec<u32>,
    set: KeySet,
    /// per index of the predicate (positions in `Program::specs`)
    idx: Vec<Index>,
    /// the first row not yet handed out as a delta
    mark: u32,
    in_delta: bool,
    touched: bool,
}

impl Rel {
    #[inline]
    fn row(&self, r: u32) -> &[u32] {
        let a = self.arity;
        &self.data[r as usize * a..(r as usize + 1) * a]
    }

    fn clear(&mut self) {
        self.n = 0;
        self.mark = 0;
        self.in_delta = false;
        self.touched = false;
        self.data.clear();
        self.set.clear();
        for ix in &mut self.idx {
            ix.keys.clear();
            ix.next.clear();
        }
    }
}

/// Where the magic predicates' loaders take facts from (the fact store).
pub trait Facts {
    /// The facts of `pid` whose constants (the grounder's numbers) at `pos` are `key`: pushed
    /// on `out` as (a number identifying the fact, its arguments), in the store's order.
    fn lookup(&mut self, pid: u32, pos: &[usize], key: &[u32], out: &mut Vec<(u32, Key)>);
}

/// What is fixed when the program is loaded: templates, plans, ground rules, loaders.
#[derive(Default)]
struct Program {
    templates: Vec<Template>,
    plans: Vec<CPlan>,
    pools: Pools,
    /// per predicate: the plans its delta triggers, in the Python order
    triggers: Vec<Vec<u32>>,
    /// per plan: the range of `need` holding the predicates of its other steps (a plan with
    /// one of them empty finds nothing, and is not run: a check of a dense array instead of
    /// the plan's own memory, cold between cycles)
    need_at: Vec<(u32, u32)>,
    need: Vec<u32>,
    /// per predicate: the argument positions of each index kept
    specs: Vec<Vec<Box<[usize]>>>,
    arity: Vec<usize>,
    static_heads: Vec<(u32, Key)>,
    /// [pid, args...] of a ground rule's body atom -> the ground rules waiting for it
    waiting: KeyMap<Vec<u32>>,
    g_heads: Vec<(u32, Key)>,
    g_count: Vec<u32>,
    /// per predicate (a magic one): (fact predicate, positions) of the facts it loads
    loaders: Vec<Vec<(u32, Box<[usize]>)>>,
}

/// One cycle's relations and bookkeeping, kept from cycle to cycle for their capacity (only
/// what a cycle touched is cleared for the next).
#[derive(Default)]
struct State {
    rels: Vec<Rel>,
    touched: Vec<u32>,
    /// per predicate: its atoms this cycle (dense, for the plans' empty check)
    count: Vec<u32>,
    seen: Vec<KeySet>,
    seen_touched: Vec<u32>,
    /// the predicates with atoms not yet handed out as a delta, in the order of the first
    delta: Vec<u32>,
    /// the facts taken by the loaders this cycle: their numbers
    taken_ids: HashSet<u32, H>,
    /// (pid, args) of the facts taken, in order
    taken: Vec<(u32, Key)>,
    /// every instance found this cycle: (template, binding), in order
    out: Vec<(u32, Key)>,
    work: u64,
    runs: u64,
    /// scratch kept for its capacity: bindings found by a plan, a round's deltas, the loaders'
    /// lookups
    found: Vec<u32>,
    cur: Vec<(u32, u32, u32)>,
    buf: Vec<(u32, Key)>,
}

/// The compiled grounder of one program.
#[derive(Default)]
pub struct Grounder {
    prog: Program,
    st: State,
}

impl Grounder {
    /// A grounder over `arity.len()` predicates (`usize::MAX`: arity not known yet).
    pub fn new(arity: Vec<usize>) -> Grounder {
        let n = arity.len();
        Grounder {
            prog: Program {
                triggers: vec![Vec::new(); n],
                specs: vec![Vec::new(); n],
                loaders: vec![Vec::new(); n],
                arity,
                ..Program::default()
            },
            st: State::default(),
        }
    }

    pub fn templates(&self) -> &[Template] {
        &self.prog.templates
    }

    /// The instances of the last grounding: (template, binding), in order.
    pub fn out(&self) -> &[(u32, Key)] {
        &self.st.out
    }

    /// The facts the last grounding took: (pid, args), in order.
    pub fn taken(&self) -> &[(u32, Key)] {
        &self.st.taken
    }

    /// Tuples the plans touched, and plans run, since made.
    pub fn counters(&self) -> (u64, u64) {
        (self.st.work, self.st.runs)
    }

    fn set_arity(&mut self, pid: u32, a: usize) -> Result<(), String> {
        let k = pid as usize;
        let arity = &mut self.prog.arity;
        if k >= arity.len() {
            return Err(format!("predicate number {pid} out of range"));
        }
        if a > MAX_ARITY {
            return Err(format!("a literal of {a} arguments (at most {MAX_ARITY})"));
        }
        if arity[k] == usize::MAX {
            arity[k] = a;
        } else if arity[k] != a {
            return Err(format!("predicate {pid} with two arities"));
        }
        Ok(())
    }

    /// Add a template and compile its plans (the orders given are `Grounder.join_order`'s).
    pub fn add_template(&mut self, t: Template) -> Result<(), String> {
        let ti = self.prog.templates.len() as u32;
        self.set_arity(t.head.pid, t.head.args.len())?;
        for b in &t.body {
            self.set_arity(b.pid, b.args.len())?;
        }
        if t.nv > 64 {
            return Err("a template with more than 64 variables".into());
        }
        if t.orders.len() != t.body.len() {
            return Err("one join order per body literal".into());
        }
        for (i, order) in t.orders.iter().enumerate() {
            let mut sorted = order.clone();
            sorted.sort_unstable();
            if order.first() != Some(&i) || sorted != (0..t.body.len()).collect::<Vec<_>>() {
                return Err(format!("join order {order:?} for delta position {i}"));
            }
            let plan = self.plan(ti, &t, order)?;
            let prog = &mut self.prog;
            let pid = t.body[i].pid as usize;
            let p = prog.plans.len() as u32;
            let start = prog.need.len() as u32;
            for st in &plan.steps[1..] {
                if !prog.need[start as usize..].contains(&st.pid) {
                    prog.need.push(st.pid);
                }
            }
            prog.need_at.push((start, prog.need.len() as u32));
            let cp = prog.pools.add(&plan);
            prog.plans.push(cp);
            prog.triggers[pid].push(p);
        }
        self.prog.templates.push(t);
        Ok(())
    }

    fn plan(&mut self, ti: u32, t: &Template, order: &[usize]) -> Result<Plan, String> {
        let mut bound = vec![false; t.nv];
        let mut steps = Vec::with_capacity(order.len());
        for (s, &j) in order.iter().enumerate() {
            let lit = &t.body[j];
            let is_bound = |a: &Term, bound: &[bool]| match a {
                Term::Const(_) => true,
                Term::Var(v) => bound[*v as usize],
            };
            let keyed: Vec<usize> = (0..lit.args.len())
                .filter(|&k| is_bound(&lit.args[k], &bound))
                .collect();
            let (kind, key, from): (Kind, Vec<Term>, Vec<usize>) = if s == 0 {
                (Kind::Delta, Vec::new(), (0..lit.args.len()).collect())
            } else if keyed.len() == lit.args.len() {
                (Kind::Member, lit.args.clone(), Vec::new())
            } else if keyed.is_empty() {
                (Kind::Scan, Vec::new(), (0..lit.args.len()).collect())
            } else {
                let pos: Box<[usize]> = keyed.clone().into_boxed_slice();
                let sp = &mut self.prog.specs[lit.pid as usize];
                let i = match sp.iter().position(|p| *p == pos) {
                    Some(i) => i,
                    None => {
                        sp.push(pos);
                        sp.len() - 1
                    }
                };
                let key = keyed.iter().map(|&k| lit.args[k]).collect();
                let from = (0..lit.args.len()).filter(|k| !keyed.contains(k)).collect();
                (Kind::Index(i), key, from)
            };
            let mut checks = Vec::new();
            let mut binds = Vec::new();
            for k in from {
                match lit.args[k] {
                    Term::Const(c) => checks.push((k, Term::Const(c))),
                    Term::Var(v) if bound[v as usize] => checks.push((k, Term::Var(v))),
                    Term::Var(v) => {
                        binds.push((k, v));
                        bound[v as usize] = true;
                    }
                }
            }
            steps.push(Step {
                pid: lit.pid,
                kind,
                key,
                checks,
                binds,
            });
        }
        if let Some(v) = bound.iter().position(|&b| !b) {
            return Err(format!("variable slot {v} of template {ti} never bound"));
        }
        Ok(Plan {
            ti,
            nv: t.nv,
            steps,
        })
    }

    /// A ground rule (read as a Horn clause): its head and its distinct body atoms.
    pub fn add_ground_rule(
        &mut self,
        head: (u32, Key),
        body: Vec<(u32, Key)>,
    ) -> Result<(), String> {
        self.set_arity(head.0, head.1.as_slice().len())?;
        if body.is_empty() {
            self.prog.static_heads.push(head);
            return Ok(());
        }
        let g = self.prog.g_heads.len() as u32;
        self.prog.g_heads.push(head);
        self.prog.g_count.push(body.len() as u32);
        for (p, a) in body {
            self.set_arity(p, a.as_slice().len())?;
            let mut k = Vec::with_capacity(a.as_slice().len() + 1);
            k.push(p);
            k.extend_from_slice(a.as_slice());
            self.prog.waiting.entry(Key::new(&k)).or_default().push(g);
        }
        Ok(())
    }

    pub fn add_loader(&mut self, magic: u32, fact_pid: u32, pos: Vec<usize>) -> Result<(), String> {
        let n = self.prog.loaders.len();
        if magic as usize >= n || fact_pid as usize >= n {
            return Err("loader predicate out of range".into());
        }
        if pos.len() > MAX_ARITY {
            return Err("a loader of too many positions".into());
        }
        self.prog.loaders[magic as usize].push((fact_pid, pos.into_boxed_slice()));
        Ok(())
    }

    /// One grounding: `atoms` taken up front (without `facts`), or none and every fact loaded
    /// on demand from `facts`. The instances are left in `out()`, the facts loaded in `taken()`.
    pub fn ground(&mut self, atoms: &[(u32, Key)], facts: Option<&mut dyn Facts>) {
        self.st.ground(&self.prog, atoms, facts);
    }

    /// The atoms of every predicate met this cycle: (pid, rows in order).
    pub fn model(&self) -> Vec<(u32, Vec<&[u32]>)> {
        self.st
            .touched
            .iter()
            .map(|&p| {
                let rel = &self.st.rels[p as usize];
                (p, (0..rel.n).map(|r| rel.row(r)).collect())
            })
            .collect()
    }

    pub fn n_pids(&self) -> usize {
        self.prog.arity.len()
    }
}

impl State {
    /// A new cycle (only what the last one touched is cleared).
    fn reset(&mut self, prog: &Program) {
        let n = prog.arity.len();
        if self.rels.len() < n {
            self.rels.resize_with(n, Rel::default);
            self.count.resize(n, 0);
        }
        for &p in &self.touched {
            self.rels[p as usize].clear();
            self.count[p as usize] = 0;
        }
        self.touched.clear();
        if self.seen.len() < prog.templates.len() {
            self.seen.resize_with(prog.templates.len(), KeySet::default);
        }
        for &t in &self.seen_touched {
            self.seen[t as usize].clear();
        }
        self.seen_touched.clear();
        self.delta.clear();
        self.taken_ids.clear();
        self.taken.clear();
        self.out.clear();
    }

    /// Add an atom: true when it is new (then it is in the next delta).
    fn add(&mut self, prog: &Program, pid: u32, args: &[u32]) -> bool {
        let k = pid as usize;
        let rel = &mut self.rels[k];
        if !rel.touched {
            rel.touched = true;
            self.touched.push(pid);
            rel.arity = args.len();
            if rel.idx.len() < prog.specs[k].len() {
                rel.idx.resize_with(prog.specs[k].len(), Index::default);
            }
        } else if rel.set.contains(args) {
            return false;
        }
        debug_assert_eq!(rel.arity, args.len());
        rel.set.insert(Key::new(args));
        let r = rel.n;
        rel.n += 1;
        self.count[k] += 1;
        rel.data.extend_from_slice(args);
        let mut key = [0u32; MAX_ARITY];
        for (ix, pos) in rel.idx.iter_mut().zip(prog.specs[k].iter()) {
            for (j, &p) in pos.iter().enumerate() {
                key[j] = args[p];
            }
            let kk = &key[..pos.len()];
            ix.next.push(NONE);
            match ix.keys.get_mut(kk) {
                Some(ends) => {
                    ix.next[ends.1 as usize] = r;
                    ends.1 = r;
                }
                None => {
                    ix.keys.insert(Key::new(kk), (r, r));
                }
            }
        }
        if !rel.in_delta {
            rel.in_delta = true;
            self.delta.push(pid);
        }
        true
    }

    #[inline]
    fn contains(&self, pid: u32, args: &[u32]) -> bool {
        let rel = &self.rels[pid as usize];
        rel.touched && rel.set.contains(args)
    }

    /// Take the facts a new magic atom asks for.
    fn load(
        &mut self,
        prog: &Program,
        pid: u32,
        args: &[u32],
        facts: &mut dyn Facts,
        buf: &mut Vec<(u32, Key)>,
    ) {
        for (tp, pos) in &prog.loaders[pid as usize] {
            buf.clear();
            facts.lookup(*tp, pos, args, buf);
            for (id, a) in buf.drain(..) {
                if self.taken_ids.insert(id) {
                    self.add(prog, *tp, a.as_slice());
                    self.taken.push((*tp, a));
                }
            }
        }
    }

    /// `add`, and with loaders, a new magic atom's facts loaded.
    fn add_loading(
        &mut self,
        prog: &Program,
        pid: u32,
        args: &[u32],
        facts: &mut Option<&mut dyn Facts>,
        buf: &mut Vec<(u32, Key)>,
    ) {
        match facts {
            Some(f) if !prog.loaders[pid as usize].is_empty() => {
                if !self.contains(pid, args) {
                    self.add(prog, pid, args);
                    self.load(prog, pid, args, &mut **f, buf);
                }
            }
            _ => {
                self.add(prog, pid, args);
            }
        }
    }

    fn ground(&mut self, prog: &Program, atoms: &[(u32, Key)], mut facts: Option<&mut dyn Facts>) {
        self.reset(prog);
        let mut buf = std::mem::take(&mut self.buf);
        for (p, a) in &prog.static_heads {
            self.add(prog, *p, a.as_slice());
        }
        match facts.as_deref_mut() {
            None => {
                for (p, a) in atoms {
                    self.add(prog, *p, a.as_slice());
                }
            }
            Some(f) => {
                for (p, a) in &prog.static_heads {
                    if !prog.loaders[*p as usize].is_empty() {
                        self.load(prog, *p, a.as_slice(), f, &mut buf);
                    }
                }
            }
        }
        let mut g_count = prog.g_count.clone();
        let mut found = std::mem::take(&mut self.found);
        let mut key: Vec<u32> = Vec::with_capacity(MAX_ARITY + 1);
        let mut cur = std::mem::take(&mut self.cur);
        while !self.delta.is_empty() {
            // the delta of each predicate: its rows since it was last handed out
            cur.clear();
            for &p in &self.delta {
                let rel = &mut self.rels[p as usize];
                cur.push((p, rel.mark, rel.n));
                rel.mark = rel.n;
                rel.in_delta = false;
            }
            self.delta.clear();
            for &(pid, r0, r1) in &cur {
                if !prog.waiting.is_empty() {
                    for r in r0..r1 {
                        key.clear();
                        key.push(pid);
                        key.extend_from_slice(self.rels[pid as usize].row(r));
                        let Some(gs) = prog.waiting.get(&key[..]) else {
                            continue;
                        };
                        for &g in gs {
                            g_count[g as usize] -= 1;
                            if g_count[g as usize] == 0 {
                                let (hp, ha) = &prog.g_heads[g as usize];
                                self.add_loading(prog, *hp, ha.as_slice(), &mut facts, &mut buf);
                            }
                        }
                    }
                }
                for &p in &prog.triggers[pid as usize] {
                    let p = p as usize;
                    let (a, z) = prog.need_at[p];
                    if prog.need[a as usize..z as usize]
                        .iter()
                        .any(|&q| self.count[q as usize] == 0)
                    {
                        continue;
                    }
                    found.clear();
                    let plan = &prog.plans[p];
                    let chunks = self.run(&prog.pools, plan, r0, r1, &mut found);
                    if chunks == 0 {
                        continue;
                    }
                    let nv = plan.nv as usize;
                    let ti = plan.ti as usize;
                    let t = &prog.templates[ti];
                    for c in 0..chunks {
                        let b = &found[c * nv..(c + 1) * nv];
                        let seen = &mut self.seen[ti];
                        if seen.is_empty() {
                            self.seen_touched.push(plan.ti);
                        }
                        if seen.contains(b) {
                            continue;
                        }
                        let bk = Key::new(b);
                        seen.insert(bk.clone());
                        self.out.push((plan.ti, bk));
                        let mut head = [0u32; MAX_ARITY];
                        let ha = t.head.args.len();
                        for (j, a) in t.head.args.iter().enumerate() {
                            head[j] = value(*a, b);
                        }
                        self.add_loading(prog, t.head.pid, &head[..ha], &mut facts, &mut buf);
                    }
                }
            }
        }
        self.found = found;
        self.cur = cur;
        self.buf = buf;
    }

    /// Run a plan over the delta rows `r0..r1`: every binding found appended to `found` (`nv`
    /// numbers each); how many.
    fn run(
        &mut self,
        pools: &Pools,
        plan: &CPlan,
        r0: u32,
        r1: u32,
        found: &mut Vec<u32>,
    ) -> usize {
        let mut b = [0u32; 64];
        let steps = &pools.steps[plan.steps.0 as usize..plan.steps.1 as usize];
        let cx = Ctx {
            rels: &self.rels,
            pools,
            steps,
            nv: plan.nv as usize,
        };
        let step0 = &steps[0];
        let rel = &self.rels[step0.pid as usize];
        let mut work = 0u64;
        let mut n = 0usize;
        for r in r0..r1 {
            work += 1;
            if cx.bind(step0, rel.row(r), &mut b) {
                cx.step(1, &mut b, found, &mut n, &mut work);
            }
        }
        self.work += work;
        self.runs += 1;
        n
    }
}

#[inline]
fn value(t: Term, b: &[u32]) -> u32 {
    match t {
        Term::Const(c) => c,
        Term::Var(v) => b[v as usize],
    }
}

/// What a plan's steps read while it runs.
struct Ctx<'a> {
    rels: &'a [Rel],
    pools: &'a Pools,
    steps: &'a [CStep],
    nv: usize,
}

impl Ctx<'_> {
    /// Bind a step's new variables from a row, then check the rest.
    #[inline]
    fn bind(&self, s: &CStep, row: &[u32], b: &mut [u32]) -> bool {
        for &(k, v) in &self.pools.binds[s.binds.0 as usize..s.binds.1 as usize] {
            b[v as usize] = row[k as usize];
        }
        self.pools.checks[s.checks.0 as usize..s.checks.1 as usize]
            .iter()
            .all(|&(k, t)| row[k as usize] == value(t, b))
    }

    #[inline]
    fn key<'k>(&self, s: &CStep, b: &[u32], key: &'k mut [u32; MAX_ARITY]) -> &'k [u32] {
        let terms = &self.pools.keys[s.key.0 as usize..s.key.1 as usize];
        for (j, &t) in terms.iter().enumerate() {
            key[j] = value(t, b);
        }
        &key[..terms.len()]
    }

    fn step(&self, s: usize, b: &mut [u32], found: &mut Vec<u32>, n: &mut usize, work: &mut u64) {
        if s == self.steps.len() {
            found.extend_from_slice(&b[..self.nv]);
            *n += 1;
            return;
        }
        let st = &self.steps[s];
        let rel = &self.rels[st.pid as usize];
        if rel.n == 0 {
            return;
        }
        let mut key = [0u32; MAX_ARITY];
        match st.kind {
            Kind::Delta => unreachable!("the delta is the first step"),
            Kind::Member => {
                if rel.set.contains(self.key(st, b, &mut key)) {
                    self.step(s + 1, b, found, n, work);
                }
            }
            Kind::Scan => {
                for r in 0..rel.n {
                    *work += 1;
                    if self.bind(st, rel.row(r), b) {
                        self.step(s + 1, b, found, n, work);
                    }
                }
            }
            Kind::Index(i) => {
                let ix = &rel.idx[i];
                if let Some(&(first, _)) = ix.keys.get(self.key(st, b, &mut key)) {
                    let mut r = first;
                    while r != NONE {
                        *work += 1;
                        if self.bind(st, rel.row(r), b) {
                            self.step(s + 1, b, found, n, work);
                        }
                        r = ix.next[r as usize];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lit(pid: u32, args: &[Term]) -> TLit {
        TLit {
            pid,
            args: args.to_vec(),
        }
    }

    fn shown(args: &[Term]) -> Shown {
        Shown {
            name: b"x".to_vec(),
            args: args.to_vec(),
        }
    }

    #[test]
    fn transitive_closure_of_a_chain() {
        // e/2 = 0, t/2 = 1: e(x,y) -> t(x,y); t(x,y), e(y,z) -> t(x,z)
        use Term::Var as V;
        let mut g = Grounder::new(vec![usize::MAX; 2]);
        g.add_template(Template {
            head: lit(1, &[V(0), V(1)]),
            body: vec![lit(0, &[V(0), V(1)])],
            nv: 2,
            shown_head: shown(&[V(0), V(1)]),
            shown_body: vec![shown(&[V(0), V(1)])],
            orders: vec![vec![0]],
        })
        .unwrap();
        g.add_template(Template {
            head: lit(1, &[V(0), V(2)]),
            body: vec![lit(1, &[V(0), V(1)]), lit(0, &[V(1), V(2)])],
            nv: 3,
            shown_head: shown(&[V(0), V(2)]),
            shown_body: vec![shown(&[V(0), V(1)]), shown(&[V(1), V(2)])],
            orders: vec![vec![0, 1], vec![1, 0]],
        })
        .unwrap();
        let n = 6u32;
        let atoms: Vec<(u32, Key)> = (0..n - 1).map(|i| (0, Key::new(&[i, i + 1]))).collect();
        g.ground(&atoms, None);
        // every pair i < j is a t atom, each found once per template that can make it
        let model = g.model();
        let t: Vec<_> = model.iter().find(|(p, _)| *p == 1).unwrap().1.clone();
        assert_eq!(t.len(), (n * (n - 1) / 2) as usize);
        assert_eq!(
            g.out().len(),
            (n - 1) as usize + ((n - 1) * (n - 2) / 2) as usize
        );
        // a second cycle on the same grounder gives the same
        let before: Vec<_> = g
            .out()
            .iter()
            .map(|(t, k)| (*t, k.as_slice().to_vec()))
            .collect();
        g.ground(&atoms, None);
        let after: Vec<_> = g
            .out()
            .iter()
            .map(|(t, k)| (*t, k.as_slice().to_vec()))
            .collect();
        assert_eq!(after, before);
    }
}

#[cfg(test)]
mod tests_zero {
    use super::*;

    #[test]
    fn a_body_of_no_arguments() {
        let mut g = Grounder::new(vec![usize::MAX; 2]);
        g.add_template(Template {
            head: TLit {
                pid: 1,
                args: vec![],
            },
            body: vec![TLit {
                pid: 0,
                args: vec![],
            }],
            nv: 0,
            shown_head: Shown {
                name: b"b".to_vec(),
                args: vec![],
            },
            shown_body: vec![Shown {
                name: b"a".to_vec(),
                args: vec![],
            }],
            orders: vec![vec![0]],
        })
        .unwrap();
        g.add_ground_rule((0, Key::new(&[])), vec![]).unwrap();
        g.ground(&[], None);
        assert_eq!(g.out().len(), 1);
    }
}
