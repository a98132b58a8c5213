//! the kernel choice (core: `drill_core::kernels`).

use drill_core::kernels::{self, Choice};
use pyo3::prelude::*;

use crate::errors::to_py;

/// kernel() -> str
///
/// The kernel that a run started now uses: "avx512", "avx2" or "portable".
///
/// Follows ``set_kernel`` once called, else the environment variable ``DRILLOPT_KERNEL``
/// ("auto", "avx2" or "portable"; an invalid value raises InvalidParameterError).
#[pyfunction]
pub fn kernel() -> PyResult<&'static str> {
    kernels::active().map(|k| k.name()).map_err(to_py)
}

/// set_kernel(name: str) -> None
///
/// Choose the kernel of the runs started from now on, for the whole process.
///
/// ``"auto"``: the best one of this CPU (``"avx512"`` or ``"avx2"``: the same bits);
/// ``"avx2"``: the AVX2 kernel on a CPU that also has AVX-512; ``"portable"``: the scalar
/// reference (slower; results agree with the vector kernels to round-off). Raises
/// InvalidParameterError for another name, or for ``"avx2"`` on a CPU without it.
#[pyfunction]
pub fn set_kernel(name: &str) -> PyResult<()> {
    let choice: Choice = name.parse().map_err(to_py)?;
    kernels::force(choice).map_err(to_py)
}
