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

const SEED: u64 = 0x51_7c_c1_b7_27_22_0a_95;

impl Hasher for KeyHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        let mut h = self.0;
        let mut c = bytes.chunks_exact(8);
        for w in &mut c {
            let v = u64::from_le_bytes(w.try_into().expect("8 bytes"));
            h = (h.rotate_left(5) ^ v).wrapping_mul(SEED);
        }
        let r = c.remainder();
        if !r.is_empty() {
            let mut buf = [0u8; 8];
            buf[..r.len()].copy_from_slice(r);
            h = (h.rotate_left(5) ^ u64::from_le_bytes(buf)).wrapping_mul(SEED);
        }
        self.0 = h;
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
pub type KeyMap<V> = HashMap<Box<[u32]>, V, H>;
pub type KeySet = HashSet<Box<[u32]>, H>;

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

/// The atoms of one predicate this cycle: rows of constant numbers, a set, the indexes.
#[derive(Default)]
struct Rel {
    arity: usize,
    n: u32,
    data: Vec<u32>,
    set: KeySet,
    /// per index of the predicate (positions in `Grounder::specs`): key -> rows in order
    idx: Vec<KeyMap<Vec<u32>>>,
}

impl Rel {
    #[inline]
    fn row(&self, r: u32) -> &[u32] {
        let a = self.arity;
        &self.data[r as usize * a..(r as usize + 1) * a]
    }

    fn clear(&mut self) {
        self.n = 0;
        self.data.clear();
        self.set.clear();
        for ix in &mut self.idx {
            ix.clear();
        }
    }
}

/// Where the magic predicates' loaders take facts from (the fact store).
pub trait Facts {
    /// The facts of `pid` whose constants (the grounder's numbers) at `pos` are `key`: pushed
    /// on `out` as (a number identifying the fact, its arguments), in the store's order.
    fn lookup(&mut self, pid: u32, pos: &[usize], key: &[u32], out: &mut Vec<(u32, Box<[u32]>)>);
}

/// The compiled grounder of one program.
pub struct Grounder {
    pub templates: Vec<Template>,
    plans: Vec<Plan>,
    /// per predicate: the plans its delta triggers, in the Python order
    triggers: Vec<Vec<u32>>,
    /// per plan: the range of `need` holding the predicates of its other steps (a plan with
    /// one of them empty finds nothing, and is not run: a check of a dense array instead of
    /// the plan's own memory, cold between cycles)
    need_at: Vec<(u32, u32)>,
    need: Vec<u32>,
    /// per predicate: its atoms this cycle
    count: Vec<u32>,
    /// per predicate: the argument positions of each index kept
    specs: Vec<Vec<Box<[usize]>>>,
    arity: Vec<usize>,
    static_heads: Vec<(u32, Box<[u32]>)>,
    /// [pid, args...] of a ground rule's body atom -> the ground rules waiting for it
    waiting: KeyMap<Vec<u32>>,
    g_heads: Vec<(u32, Box<[u32]>)>,
    g_count: Vec<u32>,
    /// per predicate (a magic one): (fact predicate, positions) of the facts it loads
    pub loaders: Vec<Vec<(u32, Box<[usize]>)>>,
    // -- one cycle's state, kept for its capacity --
    rels: Vec<Rel>,
    touched: Vec<u32>,
    is_touched: Vec<bool>,
    seen: Vec<KeySet>,
    seen_touched: Vec<u32>,
    delta: Vec<(u32, Vec<u32>)>,
    delta_at: Vec<u32>,
    /// the facts taken by the loaders this cycle: their numbers, and (pid, args) in order
    taken_ids: HashSet<u32, H>,
    pub taken: Vec<(u32, Box<[u32]>)>,
    /// every instance found this cycle: (template, binding), in order
    pub out: Vec<(u32, Box<[u32]>)>,
    /// tuples of plans' rows, touched per tuple (for tests: the cost is linear)
    pub work: u64,
    /// plans run (a plan per delta predicate and round)
    pub runs: u64,
}

/// Constants: text -> number (in the order first met, never forgotten) and back.
#[derive(Default)]
pub struct Consts {
    ids: HashMap<Box<[u8]>, u32>,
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

impl Grounder {
    /// A grounder over `n_pids` predicates (`arity[p]` each, `usize::MAX` when unknown).
    pub fn new(arity: Vec<usize>) -> Grounder {
        let n = arity.len();
        Grounder {
            templates: Vec::new(),
            plans: Vec::new(),
            triggers: vec![Vec::new(); n],
            need_at: Vec::new(),
            need: Vec::new(),
            count: vec![0; n],
            specs: vec![Vec::new(); n],
            arity,
            static_heads: Vec::new(),
            waiting: KeyMap::default(),
            g_heads: Vec::new(),
            g_count: Vec::new(),
            loaders: vec![Vec::new(); n],
            rels: Vec::new(),
            touched: Vec::new(),
            is_touched: Vec::new(),
            seen: Vec::new(),
            seen_touched: Vec::new(),
            delta: Vec::new(),
            delta_at: Vec::new(),
            taken_ids: HashSet::default(),
            taken: Vec::new(),
            out: Vec::new(),
            work: 0,
            runs: 0,
        }
    }

    fn set_arity(&mut self, pid: u32, a: usize) -> Result<(), String> {
        let k = pid as usize;
        if k >= self.arity.len() {
            return Err(format!("predicate number {pid} out of range"));
        }
        if a > MAX_ARITY {
            return Err(format!("a literal of {a} arguments (at most {MAX_ARITY})"));
        }
        if self.arity[k] == usize::MAX {
            self.arity[k] = a;
        } else if self.arity[k] != a {
            return Err(format!("predicate {pid} with two arities"));
        }
        Ok(())
    }

    /// Add a template and compile its plans (the orders given are `Grounder._order`'s).
    pub fn add_template(&mut self, t: Template) -> Result<(), String> {
        let ti = self.templates.len() as u32;
        self.set_arity(t.head.pid, t.head.args.len())?;
        for b in &t.body {
            self.set_arity(b.pid, b.args.len())?;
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
            let pid = t.body[i].pid as usize;
            let p = self.plans.len() as u32;
            let start = self.need.len() as u32;
            for st in &plan.steps[1..] {
                if !self.need[start as usize..].contains(&st.pid) {
                    self.need.push(st.pid);
                }
            }
            self.need_at.push((start, self.need.len() as u32));
            self.plans.push(plan);
            self.triggers[pid].push(p);
        }
        self.templates.push(t);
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
                let sp = &mut self.specs[lit.pid as usize];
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
            if let Kind::Member = kind {
                // every variable was bound already
            }
            steps.push(Step {
                pid: lit.pid,
                kind,
                key,
                checks,
                binds,
            });
        }
        for v in 0..t.nv {
            if !bound[v] {
                return Err(format!("variable slot {v} of template {ti} never bound"));
            }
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
        head: (u32, Box<[u32]>),
        body: Vec<(u32, Box<[u32]>)>,
    ) -> Result<(), String> {
        self.set_arity(head.0, head.1.len())?;
        if body.is_empty() {
            self.static_heads.push(head);
            return Ok(());
        }
        let g = self.g_heads.len() as u32;
        self.g_heads.push(head);
        self.g_count.push(body.len() as u32);
        for (p, a) in body {
            self.set_arity(p, a.len())?;
            let mut k = Vec::with_capacity(a.len() + 1);
            k.push(p);
            k.extend_from_slice(&a);
            self.waiting
                .entry(k.into_boxed_slice())
                .or_default()
                .push(g);
        }
        Ok(())
    }

    pub fn add_loader(&mut self, magic: u32, fact_pid: u32, pos: Vec<usize>) -> Result<(), String> {
        if magic as usize >= self.loaders.len() || fact_pid as usize >= self.loaders.len() {
            return Err("loader predicate out of range".into());
        }
        self.loaders[magic as usize].push((fact_pid, pos.into_boxed_slice()));
        Ok(())
    }

    /// The state of a new cycle (only what the last one touched is cleared).
    fn reset(&mut self) {
        let n = self.arity.len();
        if self.rels.len() < n {
            self.rels.resize_with(n, Rel::default);
            self.is_touched.resize(n, false);
            self.delta_at.resize(n, NONE);
        }
        for &p in &self.touched {
            self.rels[p as usize].clear();
            self.is_touched[p as usize] = false;
            self.count[p as usize] = 0;
        }
        self.touched.clear();
        if self.seen.len() < self.templates.len() {
            self.seen.resize_with(self.templates.len(), KeySet::default);
        }
        for &t in &self.seen_touched {
            self.seen[t as usize].clear();
        }
        self.seen_touched.clear();
        for (p, _) in self.delta.drain(..) {
            self.delta_at[p as usize] = NONE;
        }
        self.taken_ids.clear();
        self.taken.clear();
        self.out.clear();
    }

    /// Add an atom: true when it is new (then it is in the next delta).
    fn add(&mut self, pid: u32, args: &[u32]) -> bool {
        let k = pid as usize;
        let rel = &mut self.rels[k];
        if !self.is_touched[k] {
            self.is_touched[k] = true;
            self.touched.push(pid);
            rel.arity = args.len();
            if rel.idx.len() < self.specs[k].len() {
                rel.idx.resize_with(self.specs[k].len(), KeyMap::default);
            }
        } else if rel.set.contains(args) {
            return false;
        }
        debug_assert_eq!(rel.arity, args.len());
        rel.set.insert(Box::from(args));
        let r = rel.n;
        rel.n += 1;
        self.count[k] += 1;
        rel.data.extend_from_slice(args);
        let mut key = [0u32; MAX_ARITY];
        for (i, pos) in self.specs[k].iter().enumerate() {
            for (j, &p) in pos.iter().enumerate() {
                key[j] = args[p];
            }
            let kk = &key[..pos.len()];
            match rel.idx[i].get_mut(kk) {
                Some(v) => v.push(r),
                None => {
                    rel.idx[i].insert(Box::from(kk), vec![r]);
                }
            }
        }
        let at = self.delta_at[k];
        if at == NONE {
            self.delta_at[k] = self.delta.len() as u32;
            self.delta.push((pid, vec![r]));
        } else {
            self.delta[at as usize].1.push(r);
        }
        true
    }

    fn contains(&self, pid: u32, args: &[u32]) -> bool {
        let k = pid as usize;
        self.is_touched[k] && self.rels[k].set.contains(args)
    }

    /// Take the facts a new magic atom asks for.
    fn load(
        &mut self,
        pid: u32,
        args: &[u32],
        facts: &mut dyn Facts,
        buf: &mut Vec<(u32, Box<[u32]>)>,
    ) {
        let n = self.loaders[pid as usize].len();
        for i in 0..n {
            let (tp, pos) = {
                let (tp, pos) = &self.loaders[pid as usize][i];
                (*tp, pos.clone())
            };
            buf.clear();
            facts.lookup(tp, &pos, args, buf);
            for (id, a) in buf.drain(..) {
                if self.taken_ids.insert(id) {
                    self.add(tp, &a);
                    self.taken.push((tp, a));
                }
            }
        }
    }

    /// `add`, and with loaders, a new magic atom's facts loaded.
    fn add_loading(
        &mut self,
        pid: u32,
        args: &[u32],
        facts: &mut Option<&mut dyn Facts>,
        buf: &mut Vec<(u32, Box<[u32]>)>,
    ) {
        match facts {
            Some(f) if !self.loaders[pid as usize].is_empty() => {
                if !self.contains(pid, args) {
                    self.add(pid, args);
                    self.load(pid, args, &mut **f, buf);
                }
            }
            _ => {
                self.add(pid, args);
            }
        }
    }

    /// One grounding: `atoms` taken up front (without `facts`), or none and every fact loaded
    /// on demand from `facts`. The instances are left in `out`, the facts loaded in `taken`.
    pub fn ground(&mut self, atoms: &[(u32, Box<[u32]>)], mut facts: Option<&mut dyn Facts>) {
        self.reset();
        let mut buf = Vec::new();
        for i in 0..self.static_heads.len() {
            let (p, a) = self.static_heads[i].clone();
            self.add(p, &a);
        }
        match facts.as_deref_mut() {
            None => {
                for (p, a) in atoms {
                    self.add(*p, a);
                }
            }
            Some(f) => {
                for i in 0..self.static_heads.len() {
                    let (p, a) = self.static_heads[i].clone();
                    if !self.loaders[p as usize].is_empty() {
                        self.load(p, &a, f, &mut buf);
                    }
                }
            }
        }
        let mut g_count = self.g_count.clone();
        let mut found: Vec<u32> = Vec::new();
        let mut key: Vec<u32> = Vec::with_capacity(MAX_ARITY + 1);
        while !self.delta.is_empty() {
            let cur = std::mem::take(&mut self.delta);
            for (p, _) in &cur {
                self.delta_at[*p as usize] = NONE;
            }
            for (pid, rows) in &cur {
                let pid = *pid;
                if !self.waiting.is_empty() {
                    for &r in rows {
                        key.clear();
                        key.push(pid);
                        key.extend_from_slice(self.rels[pid as usize].row(r));
                        let Some(gs) = self.waiting.get(&key[..]) else {
                            continue;
                        };
                        let gs = gs.clone();
                        for g in gs {
                            g_count[g as usize] -= 1;
                            if g_count[g as usize] == 0 {
                                let (hp, ha) = self.g_heads[g as usize].clone();
                                self.add_loading(hp, &ha, &mut facts, &mut buf);
                            }
                        }
                    }
                }
                let n_trig = self.triggers[pid as usize].len();
                for k in 0..n_trig {
                    let p = self.triggers[pid as usize][k] as usize;
                    let (a, z) = self.need_at[p];
                    if self.need[a as usize..z as usize]
                        .iter()
                        .any(|&q| self.count[q as usize] == 0)
                    {
                        continue;
                    }
                    found.clear();
                    let chunks = self.run(p, rows, &mut found);
                    if chunks == 0 {
                        continue;
                    }
                    let plan_ti = self.plans[p].ti;
                    let nv = self.plans[p].nv;
                    let ti = plan_ti as usize;
                    for c in 0..chunks {
                        let b = &found[c * nv..(c + 1) * nv];
                        let seen = &mut self.seen[ti];
                        if seen.is_empty() {
                            self.seen_touched.push(plan_ti);
                        }
                        if seen.contains(b) {
                            continue;
                        }
                        seen.insert(Box::from(b));
                        self.out.push((plan_ti, Box::from(b)));
                        let mut head = [0u32; MAX_ARITY];
                        let t = &self.templates[ti];
                        let hp = t.head.pid;
                        let ha = t.head.args.len();
                        for (j, a) in t.head.args.iter().enumerate() {
                            head[j] = match *a {
                                Term::Const(c) => c,
                                Term::Var(v) => b[v as usize],
                            };
                        }
                        self.add_loading(hp, &head[..ha], &mut facts, &mut buf);
                    }
                }
            }
        }
    }

    /// Run plan `p` over the delta rows: every binding found appended to `found` (`nv`
    /// numbers each); how many.
    fn run(&mut self, p: usize, rows: &[u32], found: &mut Vec<u32>) -> usize {
        let plan = &self.plans[p];
        let mut b = [NONE; 64];
        let nv = plan.nv;
        if nv > 64 {
            return 0; // refused at load (see `Grounder::check`)
        }
        let step0 = &plan.steps[0];
        let rel = &self.rels[step0.pid as usize];
        let mut work = 0u64;
        let mut n = 0usize;
        for &r in rows {
            work += 1;
            if bind(step0, rel.row(r), &mut b) {
                step(
                    &self.rels,
                    &plan.steps,
                    1,
                    &mut b,
                    found,
                    &mut n,
                    nv,
                    &mut work,
                );
            }
        }
        self.work += work;
        self.runs += 1;
        n
    }

    /// Whether every plan can run (variables per template at most 64).
    pub fn check(&self) -> Result<(), String> {
        if self.plans.iter().any(|p| p.nv > 64) {
            return Err("a template with more than 64 variables".into());
        }
        Ok(())
    }

    /// The atoms of every predicate met this cycle: (pid, rows in order).
    pub fn model(&self) -> Vec<(u32, Vec<&[u32]>)> {
        self.touched
            .iter()
            .map(|&p| {
                let rel = &self.rels[p as usize];
                (p, (0..rel.n).map(|r| rel.row(r)).collect())
            })
            .collect()
    }

    pub fn n_pids(&self) -> usize {
        self.arity.len()
    }
}

#[inline]
fn value(t: Term, b: &[u32]) -> u32 {
    match t {
        Term::Const(c) => c,
        Term::Var(v) => b[v as usize],
    }
}

/// Bind a step's new variables from a row, then check the rest.
#[inline]
fn bind(s: &Step, row: &[u32], b: &mut [u32]) -> bool {
    for &(k, v) in &s.binds {
        b[v as usize] = row[k];
    }
    s.checks.iter().all(|&(k, t)| row[k] == value(t, b))
}

#[allow(clippy::too_many_arguments)]
fn step(
    rels: &[Rel],
    steps: &[Step],
    s: usize,
    b: &mut [u32],
    found: &mut Vec<u32>,
    n: &mut usize,
    nv: usize,
    work: &mut u64,
) {
    if s == steps.len() {
        found.extend_from_slice(&b[..nv]);
        *n += 1;
        return;
    }
    let st = &steps[s];
    let rel = &rels[st.pid as usize];
    match st.kind {
        Kind::Delta => unreachable!("the delta is the first step"),
        Kind::Member => {
            let mut key = [0u32; MAX_ARITY];
            for (j, &t) in st.key.iter().enumerate() {
                key[j] = value(t, b);
            }
            if rel.n > 0 && rel.set.contains(&key[..st.key.len()]) {
                step(rels, steps, s + 1, b, found, n, nv, work);
            }
        }
        Kind::Scan => {
            for r in 0..rel.n {
                *work += 1;
                if bind(st, rel.row(r), b) {
                    step(rels, steps, s + 1, b, found, n, nv, work);
                }
            }
        }
        Kind::Index(i) => {
            if rel.n == 0 {
                return;
            }
            let mut key = [0u32; MAX_ARITY];
            for (j, &t) in st.key.iter().enumerate() {
                key[j] = value(t, b);
            }
            if let Some(rows) = rel.idx[i].get(&key[..st.key.len()]) {
                for &r in rows {
                    *work += 1;
                    if bind(st, rel.row(r), b) {
                        step(rels, steps, s + 1, b, found, n, nv, work);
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
        let atoms: Vec<(u32, Box<[u32]>)> = (0..n - 1)
            .map(|i| (0, Box::from(&[i, i + 1][..])))
            .collect();
        g.ground(&atoms, None);
        // every pair i < j is a t atom, each found once per template that can make it
        let model = g.model();
        let t: Vec<_> = model.iter().find(|(p, _)| *p == 1).unwrap().1.clone();
        assert_eq!(t.len(), (n * (n - 1) / 2) as usize);
        assert_eq!(
            g.out.len(),
            (n - 1) as usize + ((n - 1) * (n - 2) / 2) as usize
        );
        // a second cycle on the same grounder gives the same
        let before = g.out.clone();
        g.ground(&atoms, None);
        assert_eq!(g.out, before);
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
        g.add_ground_rule((0, Box::from(&[][..])), vec![]).unwrap();
        g.ground(&[], None);
        assert_eq!(g.out.len(), 1);
    }
}
