//! The proof conditions of defeasible logic by one linear worklist over integer ids: a line for
//! line port of `reasoner/engine.py` (its docstring has the conditions and the algorithm).
//!
//! Every event is processed in the same order as there (one LIFO stack of events, the same
//! loops in the same order), so the tags *and* the proof order (`stamp`, `dstamp`) are equal to
//! the Python engine's; `tests/reasoner/test_native.py` checks it on random theories in all eight
//! variants.

use std::collections::HashMap;

pub const UNDEC: u8 = 0;
pub const PLUS: u8 = 1;
pub const MINUS: u8 = 2;

/// The ground theory, as `reasoner/theory.py` hands it to the engine.
pub struct Ground<'a> {
    pub n_lits: usize,
    pub heads: &'a [u32],
    pub kinds: &'a [u8],
    pub bodies: &'a [Vec<u32>],
    pub sup_pairs: &'a [(u32, u32)],
    pub strict: u8,
    pub defeater: u8,
}

/// The variant: ambiguity propagation, team defeat, well-founded refutation of loops.
#[derive(Clone, Copy)]
pub struct Variant {
    pub ap: bool,
    pub td: bool,
    pub wf: bool,
}

/// The tags per literal id and the proof order, as `engine.Conclusions` holds them.
pub struct Conclusions {
    pub big_d: Vec<u8>,
    pub d: Vec<u8>,
    pub s: Vec<u8>,
    pub stamp: Vec<u32>,
    pub dstamp: Vec<u32>,
    pub unfounded: Vec<u8>,
    pub rounds: u32,
}

/// Rule lists per literal (heads, body occurrences) and per rule (superiority), as CSR arrays.
struct Csr {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Csr {
    fn build(n: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Csr {
        let mut start = vec![0u32; n + 1];
        for (k, _) in pairs.clone() {
            start[k as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[n] as usize];
        for (k, v) in pairs {
            let at = &mut fill[k as usize];
            items[*at as usize] = v;
            *at += 1;
        }
        Csr { start, items }
    }

    #[inline]
    fn get(&self, k: usize) -> &[u32] {
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

struct Engine<'a> {
    g: &'a Ground<'a>,
    v: Variant,
    occ: Csr,
    rules_for: Csr,
    sup_over: Csr,
    sup_under: Csr,
    big_d: Vec<u8>,
    d: Vec<u8>,
    s: Vec<u8>,
    stamp: Vec<u32>,
    order_len: u32,
    unfounded: Vec<u8>,
    acnt: Vec<i64>,
    disc: Vec<u8>,
    scnt: Vec<i64>,
    unsup: Vec<u8>,
    n_rsd: Vec<i64>,
    // team defeat
    has_app: Vec<u8>,
    unbeaten: Vec<i64>,
    beaten: Vec<u8>,
    rsd_alive: Vec<i64>,
    dom_alive: Vec<i64>,
    unanswered: Vec<u8>,
    // no team defeat
    alive_att: Vec<i64>,
    domo: Vec<i64>,
    buckets: HashMap<u32, HashMap<i64, i64>>,
    refuted: Vec<u8>,
    unref: Vec<i64>,
    unref_list: HashMap<u32, Vec<u32>>,
    // support
    sdom: Vec<i64>,
    sref: Vec<u8>,
    salive: Vec<i64>,
    pending: Vec<u64>,
    rounds_done: u32,
}

/// Tag every literal id in `0..n_lits` (the complement of id is id ^ 1).
pub fn infer(g: &Ground, v: Variant) -> Conclusions {
    let n_rules = g.heads.len();
    let n_lits = g.n_lits;
    let occ = Csr::build(
        n_lits,
        (0..n_rules).flat_map(move |r| g.bodies[r].iter().map(move |&a| (a, r as u32))),
    );
    let rules_for = Csr::build(n_lits, (0..n_rules).map(|r| (g.heads[r], r as u32)));
    // only pairs with complementary heads matter (engine.py skips the others)
    let pairs: Vec<(u32, u32)> = g
        .sup_pairs
        .iter()
        .copied()
        .filter(|&(w, lo)| g.heads[w as usize] == g.heads[lo as usize] ^ 1)
        .collect();
    let sup_over = Csr::build(n_rules, pairs.iter().copied());
    let sup_under = Csr::build(n_rules, pairs.iter().map(|&(w, lo)| (lo, w)));
    let n_body: Vec<i64> = g.bodies.iter().map(|b| b.len() as i64).collect();

    let (big_d, dstamp) = definite(g, v, &occ, &n_body);

    let mut n_rsd = vec![0i64; n_lits];
    let mut n_all = vec![0i64; n_lits];
    for r in 0..n_rules {
        n_all[g.heads[r] as usize] += 1;
        if g.kinds[r] != g.defeater {
            n_rsd[g.heads[r] as usize] += 1;
        }
    }
    let attackers: Vec<i64> = (0..n_lits).map(|q| n_all[q ^ 1]).collect();
    let mut dom_alive = Vec::new();
    if v.td {
        dom_alive = vec![0i64; n_rules];
        if !g.sup_pairs.is_empty() {
            for (s, x) in dom_alive.iter_mut().enumerate() {
                *x = sup_under
                    .get(s)
                    .iter()
                    .filter(|&&t| g.kinds[t as usize] != g.defeater)
                    .count() as i64;
            }
        }
    }
    let mut e = Engine {
        g,
        v,
        big_d,
        d: vec![UNDEC; n_lits],
        s: vec![UNDEC; n_lits],
        stamp: vec![0; n_lits],
        order_len: 1,
        unfounded: vec![0; n_lits],
        acnt: n_body.clone(),
        disc: vec![0; n_rules],
        scnt: if v.ap { n_body.clone() } else { Vec::new() },
        unsup: if v.ap { vec![0; n_rules] } else { Vec::new() },
        has_app: vec![0; n_lits],
        unbeaten: if v.td { attackers.clone() } else { Vec::new() },
        beaten: if v.td { vec![0; n_rules] } else { Vec::new() },
        rsd_alive: if v.td { n_rsd.clone() } else { Vec::new() },
        dom_alive,
        unanswered: vec![0; n_lits],
        alive_att: if v.td { Vec::new() } else { attackers },
        domo: if v.td {
            Vec::new()
        } else {
            (0..n_rules).map(|r| sup_over.get(r).len() as i64).collect()
        },
        buckets: HashMap::new(),
        refuted: if v.td { Vec::new() } else { vec![0; n_rules] },
        unref: if v.td { Vec::new() } else { n_rsd.clone() },
        unref_list: HashMap::new(),
        sdom: if v.ap {
            (0..n_rules)
                .map(|r| sup_under.get(r).len() as i64)
                .collect()
        } else {
            Vec::new()
        },
        sref: if v.ap { vec![0; n_rules] } else { Vec::new() },
        salive: if v.ap { n_rsd.clone() } else { Vec::new() },
        n_rsd,
        pending: Vec::new(),
        rounds_done: 0,
        occ,
        rules_for,
        sup_over,
        sup_under,
    };
    e.run(&n_body);
    let s = if v.ap { e.s } else { e.d.clone() };
    Conclusions {
        big_d: e.big_d,
        d: e.d,
        s,
        stamp: e.stamp,
        dstamp,
        unfounded: e.unfounded,
        rounds: e.rounds_done,
    }
}

/// The definite part: +D by forward chaining over strict rules, -D by well-founded or finite
/// refutation. Returns the D tags and the order of the +D proofs.
fn definite(g: &Ground, v: Variant, occ: &Csr, n_body: &[i64]) -> (Vec<u8>, Vec<u32>) {
    let n_lits = g.n_lits;
    let n_rules = g.heads.len();
    let mut big_d = vec![UNDEC; n_lits];
    let mut dstamp = vec![0u32; n_lits];
    let mut stack: Vec<u32> = Vec::new();
    let mut cnt: Vec<i64> = n_body.to_vec();
    for r in 0..n_rules {
        let h = g.heads[r] as usize;
        if g.kinds[r] == g.strict && n_body[r] == 0 && big_d[h] == UNDEC {
            big_d[h] = PLUS;
            dstamp[h] = stack.len() as u32 + 1;
            stack.push(h as u32);
        }
    }
    let mut tick = stack.len() as u32;
    while let Some(a) = stack.pop() {
        for &r in occ.get(a as usize) {
            let r = r as usize;
            if g.kinds[r] == g.strict {
                cnt[r] -= 1;
                if cnt[r] == 0 {
                    let h = g.heads[r] as usize;
                    if big_d[h] == UNDEC {
                        big_d[h] = PLUS;
                        tick += 1;
                        dstamp[h] = tick;
                        stack.push(h as u32);
                    }
                }
            }
        }
    }
    if v.wf {
        for x in big_d.iter_mut() {
            if *x == UNDEC {
                *x = MINUS;
            }
        }
    } else {
        let mut alive = vec![0i64; n_lits];
        for r in 0..n_rules {
            if g.kinds[r] == g.strict {
                alive[g.heads[r] as usize] += 1;
            }
        }
        let mut dead = vec![0u8; n_rules];
        for q in 0..n_lits {
            if big_d[q] == UNDEC && alive[q] == 0 {
                big_d[q] = MINUS;
                stack.push(q as u32);
            }
        }
        while let Some(a) = stack.pop() {
            for &r in occ.get(a as usize) {
                let r = r as usize;
                if g.kinds[r] == g.strict && dead[r] == 0 {
                    dead[r] = 1;
                    let h = g.heads[r] as usize;
                    alive[h] -= 1;
                    if alive[h] == 0 && big_d[h] == UNDEC {
                        big_d[h] = MINUS;
                        stack.push(h as u32);
                    }
                }
            }
        }
    }
    (big_d, dstamp)
}

impl<'a> Engine<'a> {
    #[inline]
    fn is_defeater(&self, r: usize) -> bool {
        self.g.kinds[r] == self.g.defeater
    }

    #[inline]
    fn head(&self, r: usize) -> usize {
        self.g.heads[r] as usize
    }

    fn set_d(&mut self, q: usize, val: u8) {
        self.d[q] = val;
        self.stamp[q] = self.order_len;
        self.order_len += 1;
        self.pending
            .push(q as u64 * 4 + if val == PLUS { 0 } else { 1 });
    }

    fn set_s(&mut self, q: usize, val: u8) {
        self.s[q] = val;
        self.pending
            .push(q as u64 * 4 + if val == PLUS { 2 } else { 3 });
    }

    /// Whether some applicable rule for q wins against every attacker that is not out.
    fn wins(&self, q: usize) -> bool {
        if self.v.td {
            self.has_app[q] != 0 && self.unbeaten[q] == 0
        } else {
            match self.buckets.get(&(q as u32)) {
                Some(b) => b.get(&self.alive_att[q]).copied().unwrap_or(0) > 0,
                None => false,
            }
        }
    }

    /// Whether q has lost: no rule for it left, or a live attacker no rule of q answers.
    fn lost(&self, q: usize) -> bool {
        if self.v.td {
            self.rsd_alive[q] == 0 || self.unanswered[q] != 0
        } else {
            self.unref[q] == 0
        }
    }

    /// Tag q +d or -d if its condition now holds.
    fn check(&mut self, q: usize) {
        if self.d[q] != UNDEC {
            return;
        }
        let nq = q ^ 1;
        let val = if self.big_d[q] == PLUS || (self.big_d[nq] == MINUS && self.wins(q)) {
            PLUS
        } else if self.big_d[q] == MINUS && (self.big_d[nq] == PLUS || self.lost(q)) {
            MINUS
        } else {
            return;
        };
        self.set_d(q, val);
    }

    fn check_s(&mut self, q: usize) {
        if self.s[q] == UNDEC && self.big_d[q] == MINUS && self.salive[q] == 0 {
            self.set_s(q, MINUS);
        }
    }

    fn beat(&mut self, s: usize) {
        if self.beaten[s] == 0 {
            self.beaten[s] = 1;
            let q = self.head(s) ^ 1;
            self.unbeaten[q] -= 1;
            if self.unbeaten[q] == 0 {
                self.check(q);
            }
        }
    }

    fn refute(&mut self, r: usize) {
        if self.refuted[r] == 0 {
            self.refuted[r] = 1;
            let q = self.head(r);
            self.unref[q] -= 1;
            if self.unref[q] == 0 {
                self.check(q);
            }
        }
    }

    fn sigma_refute(&mut self, r: usize) {
        if !self.is_defeater(r) && self.sref[r] == 0 {
            self.sref[r] = 1;
            let q = self.head(r);
            self.salive[q] -= 1;
            if self.salive[q] == 0 {
                self.check_s(q);
            }
        }
    }

    fn rule_live(&mut self, s: usize) {
        let q = self.head(s) ^ 1;
        if self.d[q] != UNDEC {
            return;
        }
        if self.v.td {
            if self.dom_alive[s] == 0 && self.unanswered[q] == 0 {
                self.unanswered[q] = 1;
                self.check(q);
            }
        } else {
            let lst = match self.unref_list.remove(&(q as u32)) {
                Some(l) => l,
                None => {
                    let rf = self.rules_for.get(q);
                    rf.iter()
                        .copied()
                        .filter(|&r| !self.is_defeater(r as usize))
                        .collect()
                }
            };
            let mut keep = Vec::new();
            for r in lst {
                let ru = r as usize;
                if self.refuted[ru] != 0 {
                    continue;
                }
                if self.sup_over.get(ru).contains(&(s as u32)) {
                    keep.push(r);
                } else {
                    self.refute(ru);
                }
            }
            self.unref_list.insert(q as u32, keep);
        }
    }

    fn rule_out(&mut self, s: usize) {
        let q = self.head(s) ^ 1;
        if self.d[q] != UNDEC {
            return;
        }
        if self.v.td {
            self.beat(s);
        } else {
            self.alive_att[q] -= 1;
            let n = self.sup_under.get(s).len();
            for k in 0..n {
                let r = self.sup_under.get(s)[k] as usize;
                self.domo[r] -= 1;
                if self.acnt[r] == 0 && !self.is_defeater(r) {
                    let dr = self.domo[r];
                    // the rule became applicable earlier, so the bucket of q exists (engine.py)
                    let b = self
                        .buckets
                        .get_mut(&(q as u32))
                        .expect("bucket of an applicable rule");
                    *b.entry(dr + 1).or_insert(0) -= 1;
                    *b.entry(dr).or_insert(0) += 1;
                }
            }
            self.check(q);
        }
    }

    fn rule_applicable(&mut self, r: usize) {
        let q = self.head(r);
        if !self.is_defeater(r) && self.d[q] == UNDEC {
            if self.v.td {
                let n = self.sup_over.get(r).len();
                for k in 0..n {
                    let s = self.sup_over.get(r)[k] as usize;
                    self.beat(s);
                }
                if self.has_app[q] == 0 {
                    self.has_app[q] = 1;
                    self.check(q);
                }
            } else {
                let dr = self.domo[r];
                *self
                    .buckets
                    .entry(q as u32)
                    .or_default()
                    .entry(dr)
                    .or_insert(0) += 1;
                self.check(q);
            }
        }
        if self.v.ap {
            let n = self.sup_over.get(r).len();
            for k in 0..n {
                let t = self.sup_over.get(r)[k] as usize;
                self.sigma_refute(t);
            }
        } else {
            self.rule_live(r);
        }
    }

    fn rule_discarded(&mut self, r: usize) {
        let q = self.head(r);
        if !self.is_defeater(r) && self.d[q] == UNDEC {
            if self.v.td {
                self.rsd_alive[q] -= 1;
                if self.rsd_alive[q] == 0 {
                    self.check(q);
                }
                let n = self.sup_over.get(r).len();
                for k in 0..n {
                    let s = self.sup_over.get(r)[k] as usize;
                    self.dom_alive[s] -= 1;
                    let live = if self.v.ap {
                        self.scnt[s] == 0
                    } else {
                        self.acnt[s] == 0
                    };
                    if self.dom_alive[s] == 0 && live && self.unanswered[q] == 0 {
                        self.unanswered[q] = 1;
                        self.check(q);
                    }
                }
            } else {
                self.refute(r);
            }
        }
        if self.v.ap {
            let n = self.sup_over.get(r).len();
            for k in 0..n {
                let t = self.sup_over.get(r)[k] as usize;
                self.sdom[t] -= 1;
                if self.sdom[t] == 0 && self.scnt[t] == 0 && !self.is_defeater(t) {
                    let h = self.head(t);
                    if self.s[h] == UNDEC {
                        self.set_s(h, PLUS);
                    }
                }
            }
        } else {
            self.rule_out(r);
        }
    }

    fn rule_supported(&mut self, r: usize) {
        if !self.is_defeater(r) && self.sdom[r] == 0 {
            let h = self.head(r);
            if self.s[h] == UNDEC {
                self.set_s(h, PLUS);
            }
        }
        self.rule_live(r);
    }

    fn rule_unsupported(&mut self, r: usize) {
        self.sigma_refute(r);
        self.rule_out(r);
    }

    fn drain(&mut self) {
        while let Some(ev) = self.pending.pop() {
            let a = (ev >> 2) as usize;
            let code = ev & 3;
            let (lo, hi) = (self.occ.start[a] as usize, self.occ.start[a + 1] as usize);
            for k in lo..hi {
                let r = self.occ.items[k] as usize;
                match code {
                    0 => {
                        self.acnt[r] -= 1;
                        if self.acnt[r] == 0 {
                            self.rule_applicable(r);
                        }
                    }
                    1 => {
                        if self.disc[r] == 0 {
                            self.disc[r] = 1;
                            self.rule_discarded(r);
                        }
                    }
                    2 => {
                        self.scnt[r] -= 1;
                        if self.scnt[r] == 0 {
                            self.rule_supported(r);
                        }
                    }
                    _ => {
                        if self.unsup[r] == 0 {
                            self.unsup[r] = 1;
                            self.rule_unsupported(r);
                        }
                    }
                }
            }
        }
    }

    fn run(&mut self, n_body: &[i64]) {
        let n_lits = self.g.n_lits;
        let n_rules = self.g.heads.len();
        for q in 0..n_lits {
            if self.big_d[q] == PLUS {
                self.set_d(q, PLUS);
                if self.v.ap {
                    self.set_s(q, PLUS);
                }
            }
        }
        for (r, &nb) in n_body.iter().enumerate().take(n_rules) {
            if nb == 0 {
                self.rule_applicable(r);
                if self.v.ap {
                    self.rule_supported(r);
                }
            }
        }
        for q in 0..n_lits {
            if self.n_rsd[q] == 0 || self.big_d[q] == PLUS || self.big_d[q ^ 1] == PLUS {
                self.check(q);
                if self.v.ap {
                    self.check_s(q);
                }
            }
        }
        self.drain();
        self.rounds_done = 0;
        if self.v.wf {
            loop {
                let new = self.unfounded_d();
                let new_s = if self.v.ap {
                    self.unfounded_s()
                } else {
                    Vec::new()
                };
                if new.is_empty() && new_s.is_empty() {
                    break;
                }
                self.rounds_done += 1;
                for q in new {
                    if self.d[q] == UNDEC {
                        self.unfounded[q] = 1;
                        self.set_d(q, MINUS);
                    }
                }
                for q in new_s {
                    if self.s[q] == UNDEC {
                        self.set_s(q, MINUS);
                    }
                }
                self.drain();
            }
        }
    }

    /// Undecided literals outside the least fixpoint of "founded" (engine.py's docstring).
    fn unfounded_d(&self) -> Vec<usize> {
        let n_lits = self.g.n_lits;
        let undecided: Vec<usize> = (0..n_lits)
            .filter(|&q| self.d[q] == UNDEC && self.big_d[q] == MINUS)
            .collect();
        if undecided.is_empty() {
            return undecided;
        }
        let live_cnt = if self.v.ap { &self.scnt } else { &self.acnt };
        let n_rules = self.g.heads.len();
        let mut founded = vec![0u8; n_lits];
        let mut fcnt: Vec<i64> = vec![i64::MIN; n_rules]; // MIN: not counted (None in engine.py)
        let mut has_frule = vec![0u8; n_lits];
        let mut uncovered = vec![0i64; n_lits];
        let mut covered = vec![0u8; n_rules];
        let mut stack: Vec<usize> = Vec::new();
        for &q in &undecided {
            uncovered[q] = self
                .rules_for
                .get(q ^ 1)
                .iter()
                .filter(|&&s| live_cnt[s as usize] == 0)
                .count() as i64;
        }
        let body_founded = |r: usize,
                            founded: &mut Vec<u8>,
                            has_frule: &mut Vec<u8>,
                            uncovered: &mut Vec<i64>,
                            covered: &mut Vec<u8>,
                            stack: &mut Vec<usize>| {
            if self.is_defeater(r) {
                return;
            }
            let q = self.head(r);
            if self.d[q] != UNDEC || self.big_d[q ^ 1] == PLUS {
                return;
            }
            let ok = if self.v.td {
                has_frule[q] = 1;
                for &s in self.sup_over.get(r) {
                    let s = s as usize;
                    if live_cnt[s] == 0 && covered[s] == 0 {
                        covered[s] = 1;
                        uncovered[q] -= 1;
                    }
                }
                uncovered[q] == 0
            } else {
                let dom_live = self
                    .sup_over
                    .get(r)
                    .iter()
                    .filter(|&&s| live_cnt[s as usize] == 0)
                    .count() as i64;
                dom_live == uncovered[q]
            };
            if ok && founded[q] == 0 {
                founded[q] = 1;
                stack.push(q);
            }
        };
        for &q in &undecided {
            for &r in self.rules_for.get(q) {
                let r = r as usize;
                let mut c = 0i64;
                let mut bad = false;
                for &a in &self.g.bodies[r] {
                    let a = a as usize;
                    if self.d[a] == MINUS {
                        bad = true;
                        break;
                    }
                    if self.d[a] == UNDEC {
                        c += 1;
                    }
                }
                if bad {
                    continue;
                }
                if c == 0 {
                    body_founded(
                        r,
                        &mut founded,
                        &mut has_frule,
                        &mut uncovered,
                        &mut covered,
                        &mut stack,
                    );
                } else {
                    fcnt[r] = c;
                }
            }
        }
        while let Some(a) = stack.pop() {
            for &r in self.occ.get(a) {
                let r = r as usize;
                if fcnt[r] == i64::MIN {
                    continue;
                }
                fcnt[r] -= 1;
                if fcnt[r] == 0 {
                    body_founded(
                        r,
                        &mut founded,
                        &mut has_frule,
                        &mut uncovered,
                        &mut covered,
                        &mut stack,
                    );
                }
            }
        }
        undecided.into_iter().filter(|&q| founded[q] == 0).collect()
    }

    /// Literals with undecided support that no founded chain of rules can support.
    fn unfounded_s(&self) -> Vec<usize> {
        let n_lits = self.g.n_lits;
        let undecided: Vec<usize> = (0..n_lits)
            .filter(|&q| self.s[q] == UNDEC && self.big_d[q] == MINUS)
            .collect();
        if undecided.is_empty() {
            return undecided;
        }
        let n_rules = self.g.heads.len();
        let mut founded = vec![0u8; n_lits];
        let mut fcnt: Vec<i64> = vec![i64::MIN; n_rules];
        let mut stack: Vec<usize> = Vec::new();
        let ok_rule = |r: usize, founded: &mut Vec<u8>, stack: &mut Vec<usize>| {
            if self.is_defeater(r) {
                return;
            }
            if self
                .sup_under
                .get(r)
                .iter()
                .any(|&s| self.acnt[s as usize] == 0)
            {
                return;
            }
            let q = self.head(r);
            if self.s[q] == UNDEC && founded[q] == 0 {
                founded[q] = 1;
                stack.push(q);
            }
        };
        for &q in &undecided {
            for &r in self.rules_for.get(q) {
                let r = r as usize;
                let mut c = 0i64;
                let mut bad = false;
                for &a in &self.g.bodies[r] {
                    let a = a as usize;
                    if self.s[a] == MINUS {
                        bad = true;
                        break;
                    }
                    if self.s[a] == UNDEC {
                        c += 1;
                    }
                }
                if bad {
                    continue;
                }
                if c == 0 {
                    ok_rule(r, &mut founded, &mut stack);
                } else {
                    fcnt[r] = c;
                }
            }
        }
        while let Some(a) = stack.pop() {
            for &r in self.occ.get(a) {
                let r = r as usize;
                if fcnt[r] == i64::MIN {
                    continue;
                }
                fcnt[r] -= 1;
                if fcnt[r] == 0 {
                    ok_rule(r, &mut founded, &mut stack);
                }
            }
        }
        undecided.into_iter().filter(|&q| founded[q] == 0).collect()
    }
}
