//! rainflow counting (core: `drill_core::response::fatigue`).

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// rainflow_cycles(series: npt.ArrayLike) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]
///
/// Rainflow cycles (ASTM E1049-85) of ``series``: ``(ranges, means, counts)``.
///
/// Counts are 1 (full cycle) or 0.5 (half cycle of the residue).
#[pyfunction]
pub fn rainflow_cycles<'py>(py: Python<'py>, series: Vec<f64>) -> PyResult<Bound<'py, PyTuple>> {
    let cycles = py.detach(|| drill_core::response::fatigue::rainflow(&series));
    let ranges: Vec<f64> = cycles.iter().map(|c| c.range).collect();
    let means: Vec<f64> = cycles.iter().map(|c| c.mean).collect();
    let counts: Vec<f64> = cycles.iter().map(|c| c.count).collect();
    PyTuple::new(
        py,
        [
            ranges.into_pyarray(py).into_any(),
            means.into_pyarray(py).into_any(),
            counts.into_pyarray(py).into_any(),
        ],
    )
}
