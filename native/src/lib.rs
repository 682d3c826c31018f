//! kbs_native: the compiled core of the kbs reasoner, loaded by `reasoner/native.py`.
//!
//! The linear inference (`reasoner/engine.py`'s `infer`), and the bulk path of `kbs reason
//! FILES --json` (`bulk.rs`: scan, intern, infer and write the JSON with no Python object per
//! rule, `reasoner/bulk.py` calls it). The pure-Python engine and scanner stay the reference
//! every test compares them with.

use std::fs::File;
use std::io::BufWriter;
use std::mem::ManuallyDrop;
use std::os::unix::io::FromRawFd;

use pyo3::prelude::*;
use pyo3::types::PyBytes;

pub mod bulk;
pub mod engine;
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

/// The module: `kbs_native.infer`, the bulk path and the version of the core.
#[pymodule]
fn kbs_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(infer, m)?)?;
    m.add_function(wrap_pyfunction!(bulk_load, m)?)?;
    m.add_class::<PyBulk>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
