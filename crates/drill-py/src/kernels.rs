//! the kernel choice (core: `drill_core::kernels`).

use drill_core::kernels::{self, Choice};
use pyo3::prelude::*;

use crate::errors::to_py;

/// kernel() -> str
///
/// The kernel that a run started now uses: "avx2" or "portable".
///
/// Follows ``set_kernel`` once called, else the environment variable ``DRILLOPT_KERNEL``
/// ("auto" or "portable"; an invalid value raises InvalidParameterError).
#[pyfunction]
pub fn kernel() -> PyResult<&'static str> {
    kernels::active().map(|k| k.name()).map_err(to_py)
}

/// set_kernel(name: str) -> None
///
/// Choose the kernel of the runs started from now on, for the whole process.
///
/// ``"auto"``: the best one of this CPU; ``"portable"``: the scalar reference (slower; results
/// agree with the other kernel to round-off). Raises InvalidParameterError for another name.
#[pyfunction]
pub fn set_kernel(name: &str) -> PyResult<()> {
    let choice: Choice = name.parse().map_err(to_py)?;
    kernels::force(choice);
    Ok(())
}
