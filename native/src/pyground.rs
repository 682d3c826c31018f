//! The Python face of the compiled grounder (`ground.rs`): `kbs_native.Grounder`, built by
//! `reasoner/native.py` from a Python `Grounder`'s templates and join orders, grounding either
//! the facts given (the whole theory) or, goal-directed, the facts its loaders pull from a
//! `kbs_native.FactStore`, and handing back the ground rules in the form the engine takes:
//! literal ids (the theory's table, then the cycle's new literals numbered as
//! `LiteralTable.add` numbers them), so no Python string is made per instance.

use std::collections::HashMap;

use std::hash::Hasher;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::ground::{self, Consts, Facts, Key, Shown, TLit, Template, Term, H, NONE};
use crate::store::Store;
use crate::{utf8, PyStore};

/// An instance as the goal-directed cycle reports it: (origin, body texts, head text, kind).
type Reported = (i64, Vec<Box<[u8]>>, Box<[u8]>, u8);

#[pyclass(module = "kbs_native", name = "Grounder")]
pub struct PyGrounder {
    core: ground::Grounder,
    consts: Consts,
    /// per template: the theory rule its instances report (n_ground + template), or -1
    origin: Vec<i64>,
    /// per template: the kind of the rule it reports
    kinds: Vec<u8>,
    /// per predicate number: its signed name (a fact's text from its atom)
    names: Vec<Box<[u8]>>,
    lits: Lits,
    /// the theory's ground rules' heads, and its superiority pairs naming a template (by
    /// origin: ground rule index, or n_ground + template), for the pairs between instances
    g_heads: Vec<u32>,
    t_sup: Vec<(i64, i64)>,
    /// the rest of the theory's ground rules and their superiority (the engine's input
    /// before the cycle's rules), for `variant`: the inference run here
    g_kinds: Vec<u8>,
    g_bodies: Vec<Vec<u32>>,
    g_sup: Vec<(u32, u32)>,
    /// the canonical texts of a cycle's facts met so far (`reason_facts`)
    fact_seen: TextTable,
    // -- the constants of the store last read: its numbers -> ours, ours -> its --
    store_uid: u64,
    s2g: Vec<u32>,
    g2s: Vec<u32>,
}

fn bad<E: std::fmt::Display>(e: E) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn terms(consts: &mut Consts, x: &Bound<'_, PyAny>) -> PyResult<Vec<Term>> {
    let mut out = Vec::new();
    for a in x.try_iter()? {
        let a = a?;
        if let Ok(s) = a.downcast::<PyString>() {
            out.push(Term::Const(consts.intern(s.to_str()?.as_bytes())));
        } else {
            out.push(Term::Var(a.extract()?));
        }
    }
    Ok(out)
}

fn tlit(consts: &mut Consts, x: &Bound<'_, PyAny>) -> PyResult<TLit> {
    let (pid, args): (u32, Bound<'_, PyAny>) = x.extract()?;
    Ok(TLit {
        pid,
        args: terms(consts, &args)?,
    })
}

fn shown(consts: &mut Consts, x: &Bound<'_, PyAny>) -> PyResult<Shown> {
    let (name, args): (String, Bound<'_, PyAny>) = x.extract()?;
    Ok(Shown {
        name: name.into_bytes(),
        args: terms(consts, &args)?,
    })
}

fn atom(consts: &mut Consts, x: &Bound<'_, PyAny>) -> PyResult<(u32, Key)> {
    let x = x.downcast::<PyTuple>()?;
    let pid: u32 = x.get_item(0)?.extract()?;
    let args = x.get_item(1)?;
    let args = args.downcast::<PyTuple>()?;
    let mut a = [0u32; ground::MAX_ARITY];
    let n = args.len();
    if n > ground::MAX_ARITY {
        return Err(bad("an atom of too many arguments"));
    }
    for (k, s) in args.iter().enumerate() {
        a[k] = consts.intern(s.downcast::<PyString>()?.to_str()?.as_bytes());
    }
    Ok((pid, Key::new(&a[..n])))
}

/// The text of a literal: `name(a,b)` or `name`.
fn text_of(out: &mut Vec<u8>, name: &[u8], args: impl Iterator<Item = u32>, consts: &Consts) {
    out.clear();
    out.extend_from_slice(name);
    let mut first = true;
    for c in args {
        out.push(if first { b'(' } else { b',' });
        first = false;
        out.extend_from_slice(&consts.text[c as usize]);
    }
    if !first {
        out.push(b')');
    }
}

fn shown_text(out: &mut Vec<u8>, s: &Shown, b: &[u32], consts: &Consts) {
    let args = s.args.iter().map(|t| match *t {
        Term::Const(c) => c,
        Term::Var(v) => b[v as usize],
    });
    text_of(out, &s.name, args, consts);
}

/// The store as the grounder's loaders read it: constants translated both ways.
struct StoreFacts<'a> {
    store: &'a mut Store,
    consts: &'a mut Consts,
    s2g: &'a mut Vec<u32>,
    g2s: &'a mut Vec<u32>,
}

impl Facts for StoreFacts<'_> {
    fn lookup(&mut self, pid: u32, pos: &[usize], key: &[u32], out: &mut Vec<(u32, Key)>) {
        let mut k = Vec::with_capacity(key.len());
        let mut known = true;
        for &c in key {
            let ci = c as usize;
            if self.g2s.len() <= ci {
                self.g2s.resize(ci + 1, NONE);
            }
            let mut s = self.g2s[ci];
            if s == NONE {
                if let Some(x) = self.store.constant(&self.consts.text[ci]) {
                    s = x;
                    self.g2s[ci] = x;
                }
            }
            if s == NONE {
                known = false;
            }
            k.push(s);
        }
        let slots = self
            .store
            .lookup(pid, pos, if known { Some(&k[..]) } else { None });
        for s in slots {
            let args = &self.store.slots[s as usize].args;
            let mut a = Vec::with_capacity(args.len());
            for &c in args.iter() {
                let ci = c as usize;
                if self.s2g.len() <= ci {
                    self.s2g.resize(ci + 1, NONE);
                }
                let mut g = self.s2g[ci];
                if g == NONE {
                    g = self.consts.intern(&self.store.const_text[ci]);
                    self.s2g[ci] = g;
                    if self.g2s.len() <= g as usize {
                        self.g2s.resize(g as usize + 1, NONE);
                    }
                    self.g2s[g as usize] = c;
                }
                a.push(g);
            }
            out.push((s, Key::new(&a)));
        }
    }
}

impl PyGrounder {
    /// Ground one cycle: the atoms of `entries` (the whole theory) or the store's facts on demand.
    fn run(
        &mut self,
        entries: Option<&Bound<'_, PyList>>,
        store: Option<&Bound<'_, PyStore>>,
    ) -> PyResult<Vec<(u32, Key)>> {
        let mut atoms = Vec::new();
        if let Some(entries) = entries {
            for e in entries.iter() {
                let at = e.downcast::<PyTuple>()?;
                let a = at.get_item(1)?;
                let pid = a.downcast::<PyTuple>()?.get_item(0)?;
                if pid.is_none() {
                    continue;
                }
                atoms.push(atom(&mut self.consts, &a)?);
            }
        }
        match store {
            None => self.core.ground(&atoms, None),
            Some(st) => {
                let mut st = st.borrow_mut();
                let inner = &mut st.inner;
                if inner.uid != self.store_uid {
                    self.store_uid = inner.uid;
                    self.s2g.clear();
                    self.g2s.clear();
                }
                let mut f = StoreFacts {
                    store: inner,
                    consts: &mut self.consts,
                    s2g: &mut self.s2g,
                    g2s: &mut self.g2s,
                };
                self.core.ground(&[], Some(&mut f));
            }
        }
        Ok(atoms)
    }

    /// `Theory._template_sup`: the superiority pairs between this cycle's rules (instances,
    /// and ground rules) that the template pairs name, complementary heads only. `heads`:
    /// the cycle's rules after the `n_g` ground ones (`n_facts` facts, then the instances).
    fn template_sup(
        &self,
        n_g: usize,
        n_facts: usize,
        heads: &[u32],
        origins: &[i64],
    ) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        if self.t_sup.is_empty() || origins.is_empty() {
            return out;
        }
        let first = (n_g + n_facts) as u32;
        let mut by_origin: HashMap<i64, Vec<u32>, H> = HashMap::default();
        for (k, &o) in origins.iter().enumerate() {
            by_origin.entry(o).or_default().push(first + k as u32);
        }
        let head_of = |r: u32| {
            let r = r as usize;
            if r < n_g {
                self.g_heads[r]
            } else {
                heads[r - n_g]
            }
        };
        let rules = |o: i64| -> Vec<u32> {
            if o >= n_g as i64 {
                by_origin.get(&o).cloned().unwrap_or_default()
            } else if o >= 0 {
                vec![o as u32]
            } else {
                Vec::new()
            }
        };
        let mut by_head: HashMap<u32, Vec<u32>, H> = HashMap::default();
        for &(w, lo) in &self.t_sup {
            let ws = rules(w);
            let ls = rules(lo);
            if ws.is_empty() || ls.is_empty() {
                continue;
            }
            by_head.clear();
            for &r in &ls {
                by_head.entry(head_of(r)).or_default().push(r);
            }
            for &r in &ws {
                if let Some(v) = by_head.get(&(head_of(r) ^ 1)) {
                    out.extend(v.iter().map(|&s| (r, s)));
                }
            }
        }
        out
    }

    /// `kbs_native.infer` on the theory's ground rules then the cycle's: its answer as a
    /// tuple, then the seconds the engine took.
    fn infer<'py>(
        &self,
        py: Python<'py>,
        heads: &[u32],
        kinds: &[u8],
        bodies: &[Vec<u32>],
        sup: &[(u32, u32)],
        v: (bool, bool, bool, u8, u8),
    ) -> PyResult<[Bound<'py, PyAny>; 2]> {
        let t0 = std::time::Instant::now();
        let n_lits = self.lits.first_id as usize + self.lits.extra.len();
        let mut all_heads = Vec::with_capacity(self.g_heads.len() + heads.len());
        all_heads.extend_from_slice(&self.g_heads);
        all_heads.extend_from_slice(heads);
        let mut all_kinds = Vec::with_capacity(all_heads.len());
        all_kinds.extend_from_slice(&self.g_kinds);
        all_kinds.extend_from_slice(kinds);
        let mut all_bodies = Vec::with_capacity(all_heads.len());
        all_bodies.extend(self.g_bodies.iter().cloned());
        all_bodies.extend(bodies.iter().cloned());
        let mut all_sup = Vec::with_capacity(self.g_sup.len() + sup.len());
        all_sup.extend_from_slice(&self.g_sup);
        all_sup.extend_from_slice(sup);
        if !crate::ids_in_range(n_lits, &all_heads, &all_bodies, &all_sup)
            || !n_lits.is_multiple_of(2)
        {
            return Err(bad("an id out of range"));
        }
        let g = crate::engine::Ground {
            n_lits,
            heads: &all_heads,
            kinds: &all_kinds,
            bodies: &all_bodies,
            sup_pairs: &all_sup,
            strict: v.3,
            defeater: v.4,
        };
        let variant = crate::engine::Variant {
            ap: v.0,
            td: v.1,
            wf: v.2,
        };
        let c = crate::engine::infer(&g, variant);
        let out = crate::conclusions_py(py, c)?;
        let secs = t0.elapsed().as_secs_f64().into_pyobject(py)?.into_any();
        Ok([out, secs])
    }

    fn taken_text(&self, out: &mut Vec<u8>, pid: u32, args: &[u32]) {
        text_of(
            out,
            &self.names[pid as usize],
            args.iter().copied(),
            &self.consts,
        );
    }
}

/// Texts -> ids in one arena, open addressing on a hash computed once per lookup (no
/// allocation per text; a cycle's table is emptied by a fill, keeping its capacity).
#[derive(Default)]
struct TextTable {
    arena: Vec<u8>,
    /// per entry: (start, end) in the arena, its id, its hash
    spans: Vec<(u32, u32)>,
    ids: Vec<u32>,
    hashes: Vec<u64>,
    /// entry number or NONE; a power of two long
    slots: Vec<u32>,
}

fn text_hash(t: &[u8]) -> u64 {
    let mut h = ground::KeyHasher::default();
    h.write(t);
    h.write_usize(t.len());
    // the high bits into the low ones the slots are taken from
    let x = h.finish();
    x ^ (x >> 29)
}

impl TextTable {
    fn text(&self, e: usize) -> &[u8] {
        let (a, b) = self.spans[e];
        &self.arena[a as usize..b as usize]
    }

    fn find(&self, h: u64, t: &[u8]) -> Option<u32> {
        if self.slots.is_empty() {
            return None;
        }
        let mask = self.slots.len() - 1;
        let mut i = h as usize & mask;
        loop {
            let e = self.slots[i];
            if e == NONE {
                return None;
            }
            let e = e as usize;
            if self.hashes[e] == h && self.text(e) == t {
                return Some(self.ids[e]);
            }
            i = (i + 1) & mask;
        }
    }

    fn place(&mut self, e: usize) {
        let mask = self.slots.len() - 1;
        let mut i = self.hashes[e] as usize & mask;
        while self.slots[i] != NONE {
            i = (i + 1) & mask;
        }
        self.slots[i] = e as u32;
    }

    /// Add a text not in the table.
    fn insert(&mut self, h: u64, t: &[u8], id: u32) {
        if (self.spans.len() + 1) * 2 > self.slots.len() {
            let n = (self.slots.len() * 2).max(256);
            self.slots.clear();
            self.slots.resize(n, NONE);
            for e in 0..self.spans.len() {
                self.place(e);
            }
        }
        let a = self.arena.len() as u32;
        self.arena.extend_from_slice(t);
        self.spans.push((a, self.arena.len() as u32));
        self.ids.push(id);
        self.hashes.push(h);
        self.place(self.spans.len() - 1);
    }

    fn clear(&mut self) {
        self.arena.clear();
        self.spans.clear();
        self.ids.clear();
        self.hashes.clear();
        self.slots.fill(NONE);
    }

    fn len(&self) -> usize {
        self.spans.len()
    }
}

/// The theory's literal table and the cycle's (`LiteralTable(first_id)`), as `_reason` interns.
#[derive(Default)]
struct Lits {
    /// the theory's: text -> id
    statics: TextTable,
    /// the cycle's new literals, in id order (both signs: entry k has id first_id + k)
    extra: TextTable,
    first_id: u32,
    scratch: Vec<u8>,
}

impl Lits {
    fn intern(&mut self, text: &[u8]) -> u32 {
        let h = text_hash(text);
        if let Some(i) = self.statics.find(h, text) {
            return i;
        }
        if let Some(i) = self.extra.find(h, text) {
            return i;
        }
        let base = self.first_id + self.extra.len() as u32;
        let mut other = std::mem::take(&mut self.scratch);
        other.clear();
        let id = if let Some(rest) = text.strip_prefix(b"-") {
            other.extend_from_slice(rest);
            self.extra.insert(text_hash(&other), &other, base);
            self.extra.insert(h, text, base + 1);
            base + 1
        } else {
            other.push(b'-');
            other.extend_from_slice(text);
            self.extra.insert(h, text, base);
            self.extra.insert(text_hash(&other), &other, base + 1);
            base
        };
        self.scratch = other;
        id
    }

    fn new_cycle(&mut self, first_id: u32) {
        self.extra.clear();
        self.first_id = first_id;
    }

    /// The new literals' texts, in id order.
    fn new_texts(&self) -> impl ExactSizeIterator<Item = &[u8]> {
        (0..self.extra.len()).map(|e| self.extra.text(e))
    }
}

#[pymethods]
impl PyGrounder {
    /// `n_pids` predicate numbers; `templates`: per template `(head, body, nv, shown_head,
    /// shown_body, orders)`, a literal `(pid, terms)` (a term an int variable slot or a str
    /// constant), a shown literal `(signed name, terms)`, `orders` the join order per body
    /// position; `ground_rules`: `(head atom, [distinct body atoms])`, an atom `(pid, args)`;
    /// `loaders`: `(magic pid, fact pid, positions)`; `origin`/`kinds` per template: the rule
    /// number its instances report (-1: none) and its kind; `names`: per pid its signed name;
    /// `statics`: the theory's literal table. ValueError when a template is beyond the plans
    /// compiled here (then the Python grounder runs).
    #[new]
    #[pyo3(signature = (n_pids, templates, ground_rules, loaders, origin, kinds, names, statics, g_heads, t_sup, g_kinds, g_bodies, g_sup))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_pids: usize,
        templates: &Bound<'_, PyList>,
        ground_rules: &Bound<'_, PyList>,
        loaders: Vec<(u32, u32, Vec<usize>)>,
        origin: Vec<i64>,
        kinds: Vec<u8>,
        names: Vec<String>,
        statics: &Bound<'_, PyDict>,
        g_heads: Vec<u32>,
        t_sup: Vec<(i64, i64)>,
        g_kinds: Vec<u8>,
        g_bodies: Vec<Vec<u32>>,
        g_sup: Vec<(u32, u32)>,
    ) -> PyResult<Self> {
        if g_kinds.len() != g_heads.len() || g_bodies.len() != g_heads.len() {
            return Err(bad("one kind and one body per ground rule"));
        }
        let mut consts = Consts::default();
        let mut core = ground::Grounder::new(vec![usize::MAX; n_pids]);
        if origin.len() != templates.len() || kinds.len() != templates.len() {
            return Err(bad("one origin and one kind per template"));
        }
        for t in templates.iter() {
            let t = t.downcast::<PyTuple>()?;
            let head = tlit(&mut consts, &t.get_item(0)?)?;
            let mut body = Vec::new();
            for b in t.get_item(1)?.try_iter()? {
                body.push(tlit(&mut consts, &b?)?);
            }
            let nv: usize = t.get_item(2)?.extract()?;
            let shown_head = shown(&mut consts, &t.get_item(3)?)?;
            let mut shown_body = Vec::new();
            for b in t.get_item(4)?.try_iter()? {
                shown_body.push(shown(&mut consts, &b?)?);
            }
            let orders: Vec<Vec<usize>> = t.get_item(5)?.extract()?;
            for s in std::iter::once(&shown_head).chain(shown_body.iter()) {
                if s.args
                    .iter()
                    .any(|a| matches!(a, Term::Var(v) if *v as usize >= nv))
                {
                    return Err(bad("a shown literal's variable is not the template's"));
                }
            }
            core.add_template(Template {
                head,
                body,
                nv,
                shown_head,
                shown_body,
                orders,
            })
            .map_err(bad)?;
        }
        for g in ground_rules.iter() {
            let (h, body): (Bound<'_, PyAny>, Bound<'_, PyList>) = g.extract()?;
            let head = atom(&mut consts, &h)?;
            let mut atoms = Vec::new();
            for b in body.iter() {
                atoms.push(atom(&mut consts, &b)?);
            }
            core.add_ground_rule(head, atoms).map_err(bad)?;
        }
        for (m, f, pos) in loaders {
            core.add_loader(m, f, pos).map_err(bad)?;
        }
        if names.len() != n_pids {
            return Err(bad("one name per predicate number"));
        }
        let mut st = TextTable::default();
        for (k, v) in statics.iter() {
            let k = k.downcast_into::<PyString>()?;
            let t = k.to_str()?.as_bytes();
            st.insert(text_hash(t), t, v.extract()?);
        }
        Ok(PyGrounder {
            core,
            consts,
            origin,
            kinds,
            names: names
                .into_iter()
                .map(|n| n.into_bytes().into_boxed_slice())
                .collect(),
            lits: Lits {
                statics: st,
                ..Lits::default()
            },
            g_heads,
            t_sup,
            g_kinds,
            g_bodies,
            g_sup,
            fact_seen: TextTable::default(),
            store_uid: 0,
            s2g: Vec::new(),
            g2s: Vec::new(),
        })
    }

    /// `Grounder.ground_model`'s answer, as the Python one gives it (for tests): the instances
    /// `(template, head text, body texts)` in order, `{pid: [args]}` of every predicate met (in
    /// order) and the facts taken `[(pid, args)]` in order. `atoms`: the facts' atoms (a None
    /// predicate skipped), or `store` to load from.
    #[pyo3(signature = (atoms=None, store=None))]
    fn ground_model<'py>(
        &mut self,
        py: Python<'py>,
        atoms: Option<&Bound<'py, PyList>>,
        store: Option<&Bound<'py, PyStore>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let entries = match atoms {
            Some(a) => {
                let l = PyList::empty(py);
                for x in a.iter() {
                    l.append((py.None(), x))?;
                }
                Some(l)
            }
            None => None,
        };
        self.run(entries.as_ref(), store)?;
        let s = |b: &[u8]| PyString::new(py, utf8(b));
        let out = PyList::empty(py);
        let mut buf = Vec::new();
        for (ti, b) in self.core.out() {
            let b = b.as_slice();
            let t = &self.core.templates()[*ti as usize];
            shown_text(&mut buf, &t.shown_head, b, &self.consts);
            let head = s(&buf);
            let mut body = Vec::new();
            for sb in &t.shown_body {
                shown_text(&mut buf, sb, b, &self.consts);
                body.push(s(&buf));
            }
            out.append((*ti, head, PyTuple::new(py, body)?))?;
        }
        let args =
            |a: &[u32]| PyTuple::new(py, a.iter().map(|&c| s(&self.consts.text[c as usize])));
        let model = PyDict::new(py);
        for (p, rows) in self.core.model() {
            let l = PyList::empty(py);
            for r in rows {
                l.append(args(r)?)?;
            }
            model.set_item(p, l)?;
        }
        let taken = PyList::empty(py);
        for (p, a) in self.core.taken() {
            taken.append((*p, args(a.as_slice())?))?;
        }
        PyTuple::new(py, [out.into_any(), model.into_any(), taken.into_any()])
    }

    /// One cycle's ground rules as the engine takes them: `(kept, heads, kinds, bodies,
    /// origins, extra_texts, sup)` (`sup`: the superiority pairs between the cycle's rules the
    /// template pairs name, as `Theory._template_sup` finds them), the facts first (one rule of `fact_kind` each), then the
    /// instances; literal ids from the theory's table, then new ones from `first_id` (their
    /// texts, both signs, in `extra_texts`). `entries`: the facts `(text, (pid or None,
    /// args))` of the whole theory (`kept` is None); or `store`, to load them from on demand
    /// (goal-directed: `kept` the sorted texts of the facts taken and of `loose`, the
    /// instances merged across adornments and sorted by rule and body). With `variant`
    /// `(ambiguity propagating, team defeat, well-founded, strict, defeater)`, the engine runs
    /// here too, on the theory's ground rules then these (what `kbs_native.infer` would be
    /// handed), and its answer `(D, d, S, unfounded, stamp, dstamp, rounds)` and the seconds
    /// it took follow as an eighth and ninth item.
    #[pyo3(signature = (entries, store, loose, first_id, fact_kind, n_ground, variant=None))]
    #[allow(clippy::too_many_arguments)]
    fn reason<'py>(
        &mut self,
        py: Python<'py>,
        entries: Option<&Bound<'py, PyList>>,
        store: Option<&Bound<'py, PyStore>>,
        loose: Vec<String>,
        first_id: u32,
        fact_kind: u8,
        n_ground: i64,
        variant: Option<(bool, bool, bool, u8, u8)>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        self.run(entries, store)?;
        self.lits.new_cycle(first_id);
        let cap = self.core.out().len() + entries.map_or(self.core.taken().len(), |e| e.len());
        let mut heads: Vec<u32> = Vec::with_capacity(cap);
        let mut kinds: Vec<u8> = Vec::with_capacity(cap);
        let mut bodies: Vec<Vec<u32>> = Vec::with_capacity(cap);
        let mut origins: Vec<i64> = Vec::with_capacity(cap);
        let mut buf = Vec::new();
        let mut kept_py = None;
        match entries {
            Some(entries) => {
                for e in entries.iter() {
                    let t = e.downcast::<PyTuple>()?.get_item(0)?;
                    let t = t.downcast::<PyString>()?;
                    let id = self.lits.intern(t.to_str()?.as_bytes());
                    heads.push(id);
                    kinds.push(fact_kind);
                    bodies.push(Vec::new());
                }
                let (core, lits, consts) = (&self.core, &mut self.lits, &self.consts);
                for (ti, b) in core.out() {
                    let b = b.as_slice();
                    let o = self.origin[*ti as usize];
                    if o < 0 {
                        continue;
                    }
                    let t = &core.templates()[*ti as usize];
                    shown_text(&mut buf, &t.shown_head, b, consts);
                    let h = lits.intern(&buf);
                    let mut body = Vec::with_capacity(t.shown_body.len());
                    for s in &t.shown_body {
                        shown_text(&mut buf, s, b, consts);
                        body.push(lits.intern(&buf));
                    }
                    heads.push(h);
                    kinds.push(self.kinds[*ti as usize]);
                    bodies.push(body);
                    origins.push(n_ground + o);
                }
            }
            None => {
                let mut kept: Vec<Box<[u8]>> = loose
                    .into_iter()
                    .map(|t| t.into_bytes().into_boxed_slice())
                    .collect();
                for (p, a) in self.core.taken() {
                    self.taken_text(&mut buf, *p, a.as_slice());
                    kept.push(Box::from(&buf[..]));
                }
                kept.sort_unstable();
                let l = PyList::empty(py);
                for t in &kept {
                    l.append(PyString::new(py, utf8(t)))?;
                    let id = self.lits.intern(t);
                    heads.push(id);
                    kinds.push(fact_kind);
                    bodies.push(Vec::new());
                }
                kept_py = Some(l);
                // (origin, body texts, head text, kind) of every reported instance
                let mut found: Vec<Reported> = Vec::new();
                for (ti, b) in self.core.out() {
                    let b = b.as_slice();
                    let o = self.origin[*ti as usize];
                    if o < 0 {
                        continue;
                    }
                    let t = &self.core.templates()[*ti as usize];
                    shown_text(&mut buf, &t.shown_head, b, &self.consts);
                    let h: Box<[u8]> = Box::from(&buf[..]);
                    let mut body = Vec::with_capacity(t.shown_body.len());
                    for s in &t.shown_body {
                        shown_text(&mut buf, s, b, &self.consts);
                        body.push(Box::from(&buf[..]));
                    }
                    found.push((o, body, h, self.kinds[*ti as usize]));
                }
                // stable: of the same instance under two adornments the first found stays
                found.sort_by(|x, y| (x.0, &x.1).cmp(&(y.0, &y.1)));
                found.dedup_by(|y, x| x.0 == y.0 && x.1 == y.1);
                for (o, body, h, k) in found {
                    let hid = self.lits.intern(&h);
                    let bid = body.iter().map(|t| self.lits.intern(t)).collect();
                    heads.push(hid);
                    kinds.push(k);
                    bodies.push(bid);
                    origins.push(n_ground + o);
                }
            }
        }
        let n_facts = heads.len() - origins.len();
        let sup = self.template_sup(n_ground as usize, n_facts, &heads, &origins);
        let concl = match variant {
            None => None,
            Some(v) => Some(self.infer(py, &heads, &kinds, &bodies, &sup, v)?),
        };
        let sup = PyList::new(py, sup)?;
        let bl = PyList::empty(py);
        for b in &bodies {
            bl.append(PyTuple::new(py, b)?)?;
        }
        let texts = PyList::new(
            py,
            self.lits.new_texts().map(|t| PyString::new(py, utf8(t))),
        )?;
        let kept_any = match kept_py {
            Some(l) => l.into_any(),
            None => py.None().into_bound(py),
        };
        let mut items = vec![
            kept_any,
            PyList::new(py, heads)?.into_any(),
            PyList::new(py, kinds)?.into_any(),
            bl.into_any(),
            PyList::new(py, origins)?.into_any(),
            texts.into_any(),
            sup.into_any(),
        ];
        items.extend(concl.into_iter().flatten());
        PyTuple::new(py, items)
    }

    /// `reason` for the whole theory on the cycle's facts as given: `(number of distinct
    /// facts, reason's tuple)`. A fact's entry `(canonical, (pid or None, args))` is `cache`'s
    /// (a str fact) or `parse(fact)`'s; the facts are those of distinct canonical texts, in
    /// the order first given (`Theory._reason`'s `entries`).
    #[pyo3(signature = (facts, cache, parse, first_id, fact_kind, n_ground, variant=None))]
    #[allow(clippy::too_many_arguments)]
    fn reason_facts<'py>(
        &mut self,
        py: Python<'py>,
        facts: &Bound<'py, PyList>,
        cache: &Bound<'py, PyDict>,
        parse: &Bound<'py, PyAny>,
        first_id: u32,
        fact_kind: u8,
        n_ground: i64,
        variant: Option<(bool, bool, bool, u8, u8)>,
    ) -> PyResult<(usize, Bound<'py, PyTuple>)> {
        let entries = PyList::empty(py);
        let mut seen = std::mem::take(&mut self.fact_seen);
        seen.clear();
        for f in facts.iter() {
            let cached = if f.is_exact_instance_of::<PyString>() {
                cache.get_item(&f)?
            } else {
                None
            };
            let e = match cached {
                Some(e) => e,
                None => match parse.call1((&f,)) {
                    Ok(e) => e,
                    Err(err) => {
                        self.fact_seen = seen;
                        return Err(err);
                    }
                },
            };
            let canon = e.downcast::<PyTuple>()?.get_item(0)?;
            let t = canon.downcast::<PyString>()?.to_str()?.as_bytes();
            let h = text_hash(t);
            if seen.find(h, t).is_none() {
                seen.insert(h, t, 0);
                entries.append(e)?;
            }
        }
        self.fact_seen = seen;
        let n = entries.len();
        let got = self.reason(
            py,
            Some(&entries),
            None,
            Vec::new(),
            first_id,
            fact_kind,
            n_ground,
            variant,
        )?;
        Ok((n, got))
    }

    /// Tuples the plans touched since made (for tests that count the work instead of timing).
    #[getter]
    fn work(&self) -> u64 {
        self.core.counters().0
    }

    /// Plans run since made (one per triggering delta predicate and round).
    #[getter]
    fn runs(&self) -> u64 {
        self.core.counters().1
    }
}
