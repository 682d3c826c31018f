//! kbs_native: the compiled core of the kbs reasoner, loaded by `reasoner/native.py`.
//!
//! Today the linear inference (`reasoner/engine.py`'s `infer`); the pure-Python engine stays the
//! reference every test compares it with.

use pyo3::prelude::*;
use pyo3::types::PyBytes;

pub mod engine;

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

/// The module: `kbs_native.infer` and the version of the core.
#[pymodule]
fn kbs_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(infer, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
