//! one deterministic run (core: `drill_core::run::simulate`).

use drill_core::{Metrics, Record, Simulation};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::to_py;
use crate::params::parse;

/// `{name: value}` of the metrics.
pub fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in m.pairs() {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// simulate(params_json: str, rpm: float, wob: float) -> tuple[dict[str, float], dict[str, npt.NDArray[np.float64]]]
///
/// One deterministic run at ``rpm`` (rev/min) and ``wob`` (N).
///
/// Returns ``(metrics, history)``. Metrics are SI (stresses in Pa). History keys:
/// ``time`` (s), ``bit_displacement`` (m, total), ``rate_of_penetration`` (m/s),
/// ``bit_speed`` (rad/s), ``weight_on_bit`` (N, the bit force f_bit, negative in compression),
/// ``torque_on_bit`` (N m), ``von_mises_stress`` (Pa).
#[pyfunction]
pub fn simulate<'py>(
    py: Python<'py>,
    params_json: &str,
    rpm: f64,
    wob: f64,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let params = parse(params_json)?;
    let sim = py
        .detach(|| drill_core::simulate(&params, rpm, wob, Record::All))
        .map_err(to_py)?;
    result(py, sim)
}

/// `(metrics, history)` of a run as Python dicts (the history's arrays moved, not copied).
fn result(py: Python<'_>, sim: Simulation) -> PyResult<(Bound<'_, PyDict>, Bound<'_, PyDict>)> {
    let h = sim.history;
    let hist = PyDict::new(py);
    for (name, series) in [
        ("time", h.time),
        ("bit_displacement", h.bit_displacement),
        ("rate_of_penetration", h.rate_of_penetration),
        ("bit_speed", h.bit_speed),
        ("weight_on_bit", h.weight_on_bit),
        ("torque_on_bit", h.torque_on_bit),
        ("von_mises_stress", h.von_mises_stress),
    ] {
        hist.set_item(name, series.into_pyarray(py))?;
    }
    Ok((metrics_dict(py, &sim.metrics)?, hist))
}

/// simulate_speeds(params_json: str, rpms: list[float], wob: float) -> list[tuple[dict[str, float], dict[str, npt.NDArray[np.float64]]] | DrillError]
///
/// The deterministic runs at each of ``rpms`` (rev/min) with ``wob`` (N), as by ``simulate``
/// (the same bits); the full-order model runs up to eight speeds side by side. Each item is
/// ``(metrics, history)`` or, for a speed whose run failed, its exception (not raised).
#[pyfunction]
pub fn simulate_speeds<'py>(
    py: Python<'py>,
    params_json: &str,
    rpms: Vec<f64>,
    wob: f64,
) -> PyResult<Bound<'py, PyList>> {
    let params = parse(params_json)?;
    let runs = py.detach(|| drill_core::simulate_speeds(&params, &rpms, wob, Record::All));
    let out = PyList::empty(py);
    for run in runs {
        match run {
            Ok(sim) => out.append(result(py, sim)?)?,
            Err(e) => out.append(to_py(e).into_value(py))?,
        }
    }
    Ok(out)
}
