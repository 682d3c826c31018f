//! kbs_native: the compiled core of the kbs reasoner, loaded by `reasoner/native.py`.
//!
//! The linear inference (`reasoner/engine.py`'s `infer`), the bulk path of `kbs reason
//! FILES --json` (`bulk.rs`: scan, intern, infer and write the JSON with no Python object per
//! rule, `reasoner/bulk.py` calls it) and the fact store of goal-directed cycles (`intake.rs`
//! finds what changed, `store.rs` keeps the tables the grounder looks facts up in, for
//! `reasoner/factstore.py`). The pure-Python engine, scanner and store stay the reference every
//! test compares them with.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::mem::ManuallyDrop;
use std::os::unix::io::FromRawFd;

use pyo3::ffi;
use pyo3::prelude::*;

use pyo3::types::{PyBytes, PyDict, PyList, PyString, PyTuple};

pub mod bulk;
pub mod engine;
pub mod ground;
pub mod intake;
pub mod intern;
mod pyground;
pub mod scan;
pub mod store;

/// The tags of every literal id: (D, d, S, unfounded) as bytes, (stamp, dstamp) as lists, and
/// the number of well-founded rounds, exactly as `reasoner.engine.infer` computes them.
#[pyfunction]
#[pyo3(signature = (n_lits, heads, kinds, bodies, sup_pairs, ambiguity_propagating, team_defeat, well_founded, strict, defeater))]
#[allow(clippy::too_many_arguments)]
fn infer<'py>(
    py: Python<'py>,
    n_lits: usize,
    heads: Vec<u32>,
    kinds: Vec<u8>,
    bodies: Vec<Vec<u32>>,
    sup_pairs: Vec<(u32, u32)>,
    ambiguity_propagating: bool,
    team_defeat: bool,
    well_founded: bool,
    strict: u8,
    defeater: u8,
) -> PyResult<PyObject> {
    if kinds.len() != heads.len() || bodies.len() != heads.len() {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "heads, kinds and bodies must have one entry per rule",
        ));
    }
    if !n_lits.is_multiple_of(2) {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "literal ids come in pairs",
        ));
    }
    if !ids_in_range(n_lits, &heads, &bodies, &sup_pairs) {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "an id out of range",
        ));
    }
    let g = engine::Ground {
        n_lits,
        heads: &heads,
        kinds: &kinds,
        bodies: &bodies,
        sup_pairs: &sup_pairs,
        strict,
        defeater,
    };
    let v = engine::Variant {
        ap: ambiguity_propagating,
        td: team_defeat,
        wf: well_founded,
    };
    let c = py.allow_threads(|| engine::infer(&g, v));
    Ok(conclusions_py(py, c)?.unbind())
}

/// Every literal id of the rules below ``n_lits`` and every superiority pair's rules present.
pub(crate) fn ids_in_range(
    n_lits: usize,
    heads: &[u32],
    bodies: &[Vec<u32>],
    sup_pairs: &[(u32, u32)],
) -> bool {
    let n_rules = heads.len() as u32;
    heads.iter().all(|&h| (h as usize) < n_lits)
        && bodies.iter().flatten().all(|&a| (a as usize) < n_lits)
        && sup_pairs.iter().all(|&(w, lo)| w < n_rules && lo < n_rules)
}

/// The engine's answer as Python's ``(D, d, S, unfounded, stamp, dstamp, rounds)``.
pub(crate) fn conclusions_py<'py>(
    py: Python<'py>,
    c: engine::Conclusions,
) -> PyResult<Bound<'py, PyAny>> {
    let out = (
        PyBytes::new(py, &c.big_d),
        PyBytes::new(py, &c.d),
        PyBytes::new(py, &c.s),
        PyBytes::new(py, &c.unfounded),
        c.stamp,
        c.dstamp,
        c.rounds,
    );
    Ok(out.into_pyobject(py)?.into_any())
}

/// A theory read by the bulk path (`bulk_load`), then reasoned on once and written as JSON.
#[pyclass(module = "kbs_native", name = "BulkTheory")]
struct PyBulk {
    inner: bulk::Bulk,
}

#[pymethods]
impl PyBulk {
    /// Rules as written (`Theory.rule_count`).
    #[getter]
    fn rule_count(&self) -> usize {
        self.inner.rule_count
    }

    /// Rules that can conclude a motion primitive (`Theory.primitive_rules()`).
    #[getter]
    fn primitive_rules(&self) -> usize {
        self.inner.primitive_rules
    }

    /// Milliseconds to read, scan, intern and check the files.
    #[getter]
    fn parse_ms(&self) -> f64 {
        self.inner.parse_ms
    }

    /// Milliseconds to add the facts and build the engine's arrays.
    #[getter]
    fn ground_ms(&self) -> f64 {
        self.inner.ground_ms
    }

    /// Milliseconds of `engine::infer`.
    #[getter]
    fn infer_ms(&self) -> f64 {
        self.inner.infer_ms
    }

    /// (ground rules, literal ids, +d literals, -d literals) after `reason`.
    fn counts(&self) -> (usize, usize, usize, usize) {
        let (p, m) = self.inner.counts();
        (self.inner.ground_rules, self.inner.literals(), p, m)
    }

    /// Add the facts (canonical, distinct) as rules of kind `fact_kind` and tag every literal;
    /// ValueError when this path cannot (then the Python path runs).
    #[pyo3(signature = (facts, ambiguity_propagating, team_defeat, well_founded, fact_kind))]
    fn reason(
        &mut self,
        py: Python<'_>,
        facts: Vec<String>,
        ambiguity_propagating: bool,
        team_defeat: bool,
        well_founded: bool,
        fact_kind: u8,
    ) -> PyResult<()> {
        let v = engine::Variant {
            ap: ambiguity_propagating,
            td: team_defeat,
            wf: well_founded,
        };
        let inner = &mut self.inner;
        py.allow_threads(|| inner.reason(&facts, v, fact_kind))
            .map_err(pyo3::exceptions::PyValueError::new_err)
    }

    /// Write the `--json` object to file descriptor `fd` (not closed), or return it as bytes
    /// when `fd` is None.
    #[pyo3(signature = (fd=None))]
    fn write_json(&self, py: Python<'_>, fd: Option<i32>) -> PyResult<Option<PyObject>> {
        let inner = &self.inner;
        match fd {
            Some(fd) => {
                py.allow_threads(|| {
                    // SAFETY: the caller's open descriptor, borrowed: ManuallyDrop never closes it
                    let file = ManuallyDrop::new(unsafe { File::from_raw_fd(fd) });
                    let mut w = BufWriter::with_capacity(1 << 20, &*file);
                    inner.write_json(&mut w)
                })?;
                Ok(None)
            }
            None => {
                let mut buf: Vec<u8> = Vec::new();
                py.allow_threads(|| inner.write_json(&mut buf))?;
                Ok(Some(PyBytes::new(py, &buf).into_any().unbind()))
            }
        }
    }
}

/// Read theory files by the bulk path: (the theory, "") or (None, why the Python path must
/// read them instead). `chunk`: bytes read at a time (0: the default; tests pass tiny ones).
#[pyfunction]
#[pyo3(signature = (paths, chunk=0))]
fn bulk_load(
    py: Python<'_>,
    paths: Vec<String>,
    chunk: usize,
) -> PyResult<(Option<Py<PyBulk>>, String)> {
    let chunk = if chunk == 0 { bulk::CHUNK } else { chunk };
    match py.allow_threads(|| bulk::load_chunked(&paths, chunk)) {
        Ok(inner) => Ok((Some(Py::new(py, PyBulk { inner })?), String::new())),
        Err(why) => Ok((None, why)),
    }
}

/// The fact intake of goal-directed reasoning (`intake.rs`): `reasoner/factstore.py` hands it
/// each cycle's list and applies only the changes it returns.
#[pyclass(module = "kbs_native", name = "FactIntake")]
struct PyIntake {
    inner: intake::Intake,
}

/// UTF-8 the table holds (it only ever holds the bytes of a Python str).
fn utf8(b: &[u8]) -> &str {
    std::str::from_utf8(b).expect("the intake holds only UTF-8")
}

#[pymethods]
impl PyIntake {
    #[new]
    fn new() -> Self {
        PyIntake {
            inner: intake::Intake::new(),
        }
    }

    /// Hold exactly `facts` (a list of str, duplicates allowed): (the texts no longer given, the
    /// new ones), both in text order; a new one is `(text, (canonical, signed predicate,
    /// arguments))`, or `(text, None)` when the fast grammar does not read it (Python parses it).
    /// None, and nothing changed, when `facts` is not a list of exact str.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        facts: &Bound<'py, PyAny>,
    ) -> PyResult<Option<(Bound<'py, PyList>, Bound<'py, PyList>)>> {
        let Ok(list) = facts.downcast::<PyList>() else {
            return Ok(None);
        };
        let lp = list.as_ptr();
        let at = |i: usize| borrowed_utf8(lp, i); // a lone surrogate: None, Python's set takes it
        let Some(changes) = self.inner.update_with(list.len(), at) else {
            return Ok(None);
        };
        let dropped = PyList::new(
            py,
            changes.dropped.iter().map(|k| PyString::new(py, utf8(k))),
        )?;
        let added = PyList::empty(py);
        let mut scratch = Vec::new();
        let mut name = Vec::new();
        for &i in &changes.added {
            let given = list.get_item(i)?.downcast_into_exact::<PyString>()?;
            let l = given.to_str()?.as_bytes();
            let Some(f) = intake::parse_fact(l) else {
                added.append((given, py.None()))?;
                continue;
            };
            intake::canonical(l, &f, &mut scratch);
            let canon = if scratch[..] == *l {
                given.clone()
            } else {
                PyString::new(py, utf8(&scratch))
            };
            name.clear();
            if f.neg {
                name.push(b'-');
            }
            name.extend_from_slice(&l[f.name.0..f.name.1]);
            let args = PyTuple::new(
                py,
                f.args
                    .iter()
                    .map(|&(a, b)| PyString::new(py, utf8(&l[a..b]))),
            )?;
            added.append((given, (canon, PyString::new(py, utf8(&name)), args)))?;
        }
        Ok(Some((dropped, added)))
    }

    /// The texts held (the last update's, distinct), in no particular order.
    fn given<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.inner.texts().map(|t| PyString::new(py, utf8(t))))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

/// The fact store of goal-directed reasoning kept in Rust (`store.rs`): `reasoner/factstore.py`
/// hands it each cycle's list on the native engine, and the grounder's lookups come here.
#[pyclass(module = "kbs_native", name = "FactStore")]
struct PyStore {
    inner: store::Store,
    /// the `parse` of the Python store: a text the fast grammar does not read -> its entry
    parse: PyObject,
    /// a Python str per constant number, made once
    consts: Vec<Py<PyString>>,
    /// per slot: its arguments as a Python tuple, made when first looked up
    tuples: Vec<Option<Py<PyTuple>>>,
    /// the last `loose_goals` answer: (prefixes, `loose_changes` then, the slots); a cycle of a
    /// cluttered scene holds ~20,000 loose facts, scanned each cycle otherwise
    loose_cache: Option<(Vec<String>, u64, Vec<u32>)>,
}

/// A Python entry `(canonical, (predicate number or None, arguments))` as the store reads it.
fn parsed_entry(entry: &Bound<'_, PyAny>) -> PyResult<store::Parsed> {
    let (canon, (pid, args)): (String, (Option<u32>, Vec<String>)) = entry.extract()?;
    Ok(store::Parsed {
        canon: canon.into_bytes(),
        pid: pid.unwrap_or(store::LOOSE),
        args: args.into_iter().map(String::into_bytes).collect(),
    })
}

impl PyStore {
    fn const_str<'py>(&mut self, py: Python<'py>, c: u32) -> Bound<'py, PyString> {
        let c = c as usize;
        while self.consts.len() <= c {
            let t = &self.inner.const_text[self.consts.len()];
            self.consts.push(PyString::new(py, utf8(t)).unbind());
        }
        self.consts[c].bind(py).clone()
    }

    /// The arguments of slot `s` as a tuple of str (cached).
    fn args_of<'py>(&mut self, py: Python<'py>, s: u32) -> PyResult<Bound<'py, PyTuple>> {
        let k = s as usize;
        if self.tuples.len() <= k {
            self.tuples.resize_with(k + 1, || None);
        }
        if let Some(t) = &self.tuples[k] {
            return Ok(t.bind(py).clone());
        }
        let args = self.inner.slots[k].args.clone();
        let items: Vec<Bound<'py, PyString>> =
            args.iter().map(|&c| self.const_str(py, c)).collect();
        let t = PyTuple::new(py, items)?;
        self.tuples[k] = Some(t.clone().unbind());
        Ok(t)
    }

    fn forget(&mut self, freed: &[u32]) {
        for &s in freed {
            if let Some(t) = self.tuples.get_mut(s as usize) {
                *t = None;
            }
        }
    }

    fn slot_text<'py>(&self, py: Python<'py>, s: u32) -> Bound<'py, PyString> {
        PyString::new(py, utf8(&self.inner.slots[s as usize].text))
    }
}

#[pymethods]
impl PyStore {
    /// `pids`: the grounder's predicate numbers by (signed name, arity); `parse`: a text ->
    /// `(canonical, (number or None, arguments))`, for the texts the fast grammar does not
    /// read (it raises on a bad one, with its diagnostics).
    #[new]
    fn new(pids: &Bound<'_, PyDict>, parse: PyObject) -> PyResult<Self> {
        let mut inner = store::Store::new();
        for (k, v) in pids.iter() {
            let (name, arity): (String, usize) = k.extract()?;
            inner.set_pid(name.as_bytes(), arity, v.extract()?);
        }
        Ok(PyStore {
            inner,
            parse,
            consts: Vec::new(),
            tuples: Vec::new(),
            loose_cache: None,
        })
    }

    /// Hold exactly `facts` (a list of str, duplicates allowed), applying only what changed:
    /// True; False, and nothing changed, when `facts` is not a list of exact str. A text
    /// `parse` refuses raises its error, and the store is as it was.
    fn update(&mut self, py: Python<'_>, facts: &Bound<'_, PyAny>) -> PyResult<bool> {
        let Ok(list) = facts.downcast::<PyList>() else {
            return Ok(false);
        };
        let lp = list.as_ptr();
        let at = |i: usize| -> Option<&[u8]> { borrowed_utf8(lp, i) };
        let Some(changes) = self.inner.diff(list.len(), at) else {
            return Ok(false);
        };
        // copied before any Python code runs (a `parse` could change the list)
        let texts: Vec<Box<[u8]>> = changes
            .added
            .iter()
            .map(|&i| Box::from(borrowed_utf8(lp, i).expect("read by diff")))
            .collect();
        // every new fact read before anything changes
        let mut added = Vec::with_capacity(texts.len());
        for l in texts {
            let p = match self.inner.read_fast(&l) {
                Some(p) => p,
                None => {
                    let got = self
                        .parse
                        .bind(py)
                        .call1((PyString::new(py, utf8(&l)),))
                        .and_then(|e| parsed_entry(&e));
                    match got {
                        Ok(p) => p,
                        Err(e) => {
                            self.inner.revert();
                            return Err(e);
                        }
                    }
                }
            };
            added.push((l, p));
        }
        let freed = self.inner.apply(&changes.dropped, added);
        self.forget(&freed);
        Ok(true)
    }

    /// Take these `(given text, entry)` pairs in this order into an empty store, the tables of
    /// the predicates `pids` made first (the Python store's tables carried over, their order
    /// kept); the intake is set to the texts.
    fn load(&mut self, py: Python<'_>, given: &Bound<'_, PyList>, pids: Vec<u32>) -> PyResult<()> {
        self.inner.clear();
        self.tuples.clear();
        for p in pids {
            self.inner.touch_pid(p);
        }
        let mut texts: Vec<String> = Vec::with_capacity(given.len());
        let mut items = Vec::with_capacity(given.len());
        for item in given.iter() {
            let (text, entry): (String, Bound<'_, PyAny>) = item.extract()?;
            items.push((Box::from(text.as_bytes()), parsed_entry(&entry)?));
            texts.push(text);
        }
        let _ = py;
        self.inner
            .diff(texts.len(), |i| Some(texts[i].as_bytes()))
            .expect("texts");
        self.inner.take_in_order(items);
        Ok(())
    }

    /// The arguments of the facts of `pid` whose values at `pos` are `key`, in the order taken.
    fn lookup<'py>(
        &mut self,
        py: Python<'py>,
        pid: u32,
        pos: Vec<usize>,
        key: &Bound<'py, PyTuple>,
    ) -> PyResult<Bound<'py, PyList>> {
        let mut k = Vec::with_capacity(key.len());
        let mut known = true;
        for a in key.iter() {
            let a = a.downcast_into::<PyString>()?;
            match self.inner.constant(a.to_str()?.as_bytes()) {
                Some(c) => k.push(c),
                None => known = false,
            }
        }
        let slots = self
            .inner
            .lookup(pid, &pos, if known { Some(&k[..]) } else { None });
        let out = PyList::empty(py);
        for s in slots {
            out.append(self.args_of(py, s)?)?;
        }
        Ok(out)
    }

    /// Facts per predicate number (numbers in the order first taken; 0 once all dropped).
    fn counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for &p in &self.inner.pid_order {
            let n = self.inner.by_pid[p as usize]
                .as_ref()
                .map_or(0, |b| b.len());
            d.set_item(p, n)?;
        }
        Ok(d)
    }

    /// How many distinct canonical facts are held.
    fn distinct(&self) -> usize {
        self.inner.distinct()
    }

    /// The loose facts (no predicate number) whose predicate starts with one of `prefixes`
    /// (a leading `-` aside), in order.
    fn loose_goals<'py>(
        &mut self,
        py: Python<'py>,
        prefixes: Vec<String>,
    ) -> PyResult<Bound<'py, PyList>> {
        let version = self.inner.loose_changes;
        let fresh = matches!(&self.loose_cache, Some((p, v, _)) if *p == prefixes && *v == version);
        if !fresh {
            let mut slots = Vec::new();
            for s in self.inner.loose.iter() {
                let t = &self.inner.slots[s as usize].text;
                let bare = t.strip_prefix(b"-").unwrap_or(t);
                if prefixes.iter().any(|p| bare.starts_with(p.as_bytes())) {
                    slots.push(s);
                }
            }
            self.loose_cache = Some((prefixes, version, slots));
        }
        let slots = &self.loose_cache.as_ref().expect("made").2;
        PyList::new(py, slots.iter().map(|&s| self.slot_text(py, s)))
    }

    /// The given texts (distinct), in no particular order.
    fn given<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.inner.given_texts().map(|t| PyString::new(py, utf8(t))),
        )
    }

    /// `(given text, canonical text)` of every given fact, in the canonical facts' order (each
    /// canonical's spellings together, in no particular order among them).
    fn entries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let mut by_slot: HashMap<u32, Vec<&[u8]>> = HashMap::new();
        for (t, s) in self.inner.given_slots() {
            by_slot.entry(s).or_default().push(t);
        }
        let out = PyList::empty(py);
        for s in self.inner.order().into_iter() {
            for t in by_slot.get(&s).map(|v| &v[..]).unwrap_or(&[]) {
                out.append((PyString::new(py, utf8(t)), self.slot_text(py, s)))?;
            }
        }
        Ok(out)
    }

    /// Every table, for tests: (per predicate in order: (number, [arguments]), the loose texts,
    /// [(canonical, count)] in order, {(number, positions): {key: [arguments]}}).
    #[allow(clippy::type_complexity)]
    fn tables<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let by_pid = PyList::empty(py);
        let pid_order = self.inner.pid_order.clone();
        for p in pid_order {
            let slots: Vec<u32> = self.inner.by_pid[p as usize]
                .as_ref()
                .map(|b| b.iter().collect())
                .unwrap_or_default();
            let l = PyList::empty(py);
            for s in slots {
                l.append(self.args_of(py, s)?)?;
            }
            by_pid.append((p, l))?;
        }
        let loose = PyList::empty(py);
        for s in self.inner.loose.iter() {
            loose.append(self.slot_text(py, s))?;
        }
        let texts = PyList::empty(py);
        for s in self.inner.order().into_iter() {
            texts.append((self.slot_text(py, s), self.inner.slots[s as usize].count))?;
        }
        let index = PyDict::new(py);
        for i in 0..self.inner.indexes.len() {
            let (pid, pos) = (
                self.inner.indexes[i].pid,
                self.inner.indexes[i].pos.to_vec(),
            );
            let keys: Vec<(Box<[u32]>, Vec<u32>)> = self.inner.indexes[i]
                .keys
                .iter()
                .map(|(k, b)| (k.clone(), b.iter().collect()))
                .collect();
            let d = PyDict::new(py);
            for (k, slots) in keys {
                let key: Vec<Bound<'py, PyString>> =
                    k.iter().map(|&c| self.const_str(py, c)).collect();
                let l = PyList::empty(py);
                for s in slots {
                    l.append(self.args_of(py, s)?)?;
                }
                d.set_item(PyTuple::new(py, key)?, l)?;
            }
            index.set_item((pid, PyTuple::new(py, pos)?), d)?;
        }
        PyTuple::new(
            py,
            [
                by_pid.into_any(),
                loose.into_any(),
                texts.into_any(),
                index.into_any(),
            ],
        )
    }

    /// `(number, positions)` of every index kept, in the order made.
    fn index_specs(&self) -> Vec<(u32, Vec<usize>)> {
        self.inner
            .indexes
            .iter()
            .map(|ix| (ix.pid, ix.pos.to_vec()))
            .collect()
    }

    fn __len__(&self) -> usize {
        self.inner.distinct()
    }
}

/// The UTF-8 of item `i` of a list, borrowed (no reference count touched: the list is not
/// changed while the GIL is held and no Python code runs between this and the use); None when
/// it is not an exact str or not encodable.
fn borrowed_utf8<'a>(lp: *mut ffi::PyObject, i: usize) -> Option<&'a [u8]> {
    // SAFETY: i < len; PyList_GetItem returns a borrowed reference the list keeps alive
    unsafe {
        let o = ffi::PyList_GetItem(lp, i as ffi::Py_ssize_t);
        if o.is_null() || ffi::PyUnicode_CheckExact(o) == 0 {
            ffi::PyErr_Clear();
            return None;
        }
        let mut size: ffi::Py_ssize_t = 0;
        let data = ffi::PyUnicode_AsUTF8AndSize(o, &mut size);
        if data.is_null() {
            ffi::PyErr_Clear();
            return None;
        }
        Some(std::slice::from_raw_parts(data.cast::<u8>(), size as usize))
    }
}

/// The module: `kbs_native.infer`, the bulk path, the fact intake and the version of the core.
#[pymodule]
fn kbs_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(infer, m)?)?;
    m.add_function(wrap_pyfunction!(bulk_load, m)?)?;
    m.add_class::<PyBulk>()?;
    m.add_class::<PyIntake>()?;
    m.add_class::<PyStore>()?;
    m.add_class::<pyground::PyGrounder>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
