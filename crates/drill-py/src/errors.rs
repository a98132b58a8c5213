//! the engine's errors as the exceptions of `drillopt.errors` (pure Python), one class per
//! kind of [`DrillError`].

use drill_core::DrillError;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

pyo3::import_exception!(drillopt.errors, InvalidParameterError);
pyo3::import_exception!(drillopt.errors, ConvergenceError);
pyo3::import_exception!(drillopt.errors, NumericalError);

/// the Python exception of an engine error (every kind, no default arm).
pub fn to_py(e: DrillError) -> PyErr {
    let message = e.to_string();
    match e {
        DrillError::InvalidParameter { .. } => InvalidParameterError::new_err(message),
        DrillError::NonConvergence { .. } | DrillError::NonFinite { .. } => {
            ConvergenceError::new_err(message)
        }
        DrillError::Numerical(_) => NumericalError::new_err(message),
        DrillError::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
    }
}

/// the classes of `drillopt.errors`, re-exported as `_core.DrillError` etc.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let errors = m.py().import("drillopt.errors")?;
    for name in [
        "DrillError",
        "InvalidParameterError",
        "ConvergenceError",
        "NumericalError",
    ] {
        m.add(name, errors.getattr(name)?)?;
    }
    Ok(())
}
