//! the SE+ germ (core: `drill_core::uncertainty::germ`).

use numpy::{IntoPyArray, PyArray3, PyArrayMethods};
use pyo3::prelude::*;

use crate::errors::to_py;

/// se_plus(dim: int, dispersion: float, size: int, seed: int) -> npt.NDArray[np.float64]
///
/// ``size`` samples (size, dim, dim) of the SE+ germ of Soize (Appendix A).
#[pyfunction]
pub fn se_plus<'py>(
    py: Python<'py>,
    dim: usize,
    dispersion: f64,
    size: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let flat = py
        .detach(|| drill_core::uncertainty::se_plus(dim, dispersion, size, seed))
        .map_err(to_py)?;
    flat.into_pyarray(py).reshape([size, dim, dim])
}
