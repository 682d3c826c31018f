//! kbs_native: the compiled core of the kbs reasoner, loaded by `reasoner/native.py`.
//!
//! The linear inference (`reasoner/engine.py`'s `infer`), the bulk path of `kbs reason
//! FILES --json` (`bulk.rs`: scan, intern, infer and write the JSON with no Python object per
//! rule, `reasoner/bulk.py` calls it) and the fact intake of goal-directed cycles (`intake.rs`,
//! for `reasoner/factstore.py`). The pure-Python engine, scanner and store stay the reference
//! every test compares them with.

use std::fs::File;
use std::io::BufWriter;
use std::mem::ManuallyDrop;
use std::os::unix::io::FromRawFd;

use pyo3::ffi;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyList, PyString, PyTuple};

pub mod bulk;
pub mod engine;
pub mod intake;
pub mod intern;
pub mod scan;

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
    let n_rules = heads.len() as u32;
    let too_big = heads.iter().any(|&h| h as usize >= n_lits)
        || bodies.iter().flatten().any(|&a| a as usize >= n_lits)
        || sup_pairs
            .iter()
            .any(|&(w, lo)| w >= n_rules || lo >= n_rules);
    if too_big {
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
    let out = (
        PyBytes::new(py, &c.big_d),
        PyBytes::new(py, &c.d),
        PyBytes::new(py, &c.s),
        PyBytes::new(py, &c.unfounded),
        c.stamp,
        c.dstamp,
        c.rounds,
    );
    Ok(out.into_pyobject(py)?.into_any().unbind())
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
        // borrowed items, no reference counts touched: the list is not changed while the GIL is
        // held and no Python code runs here
        let at = |i: usize| -> Option<&[u8]> {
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
                    ffi::PyErr_Clear(); // a lone surrogate: Python's set takes it
                    return None;
                }
                Some(std::slice::from_raw_parts(data.cast::<u8>(), size as usize))
            }
        };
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

/// The module: `kbs_native.infer`, the bulk path, the fact intake and the version of the core.
#[pymodule]
fn kbs_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(infer, m)?)?;
    m.add_function(wrap_pyfunction!(bulk_load, m)?)?;
    m.add_class::<PyBulk>()?;
    m.add_class::<PyIntake>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
