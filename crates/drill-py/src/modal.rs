//! the prestressed string and its modes (core: `drill_core::fem`, `drill_core::modal`).

use numpy::{IntoPyArray, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;
use crate::params::parse;

/// modes(params_json: str, wob: float) -> dict[str, npt.NDArray[np.float64]]
///
/// Natural frequencies (Hz) of the prestressed string at ``wob`` (N).
///
/// Keys: ``free_free_axial``, ``free_free_torsional``, ``clamped_top_torsional`` (rigid modes
/// included, first), each for all the DOFs of that field.
#[pyfunction]
pub fn modes<'py>(py: Python<'py>, params_json: &str, wob: f64) -> PyResult<Bound<'py, PyDict>> {
    let params = parse(params_json)?;
    let f = py
        .detach(|| drill_core::modal::frequencies(&params, wob))
        .map_err(to_py)?;
    let hz = |v: Vec<f64>| -> Vec<f64> {
        v.into_iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    };
    let d = PyDict::new(py);
    d.set_item("free_free_axial", hz(f.free_free_axial).into_pyarray(py))?;
    d.set_item(
        "free_free_torsional",
        hz(f.free_free_torsional).into_pyarray(py),
    )?;
    d.set_item(
        "clamped_top_torsional",
        hz(f.clamped_top_torsional).into_pyarray(py),
    )?;
    Ok(d)
}

/// static_displacement(params_json: str, wob: float) -> npt.NDArray[np.float64]
///
/// The prestressed state u_S (Eq. 22) as an array (nodes, 2) of (u in m, theta in rad).
#[pyfunction]
pub fn static_displacement<'py>(
    py: Python<'py>,
    params_json: &str,
    wob: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let params = parse(params_json)?;
    let fe = py
        .detach(|| drill_core::fem::FeModel::new(&params, wob))
        .map_err(to_py)?;
    let nodes = fe.static_displacement.len();
    let flat: Vec<f64> = fe
        .static_displacement
        .iter()
        .flat_map(|&u| [u, 0.0])
        .collect();
    flat.into_pyarray(py).reshape([nodes, 2])
}
