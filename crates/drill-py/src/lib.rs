//! python bindings of drill-core, one file per core area: parameters come in as JSON (the
//! engine's serde schema), results go out as dicts of owned numpy arrays; every long call
//! copies its inputs, then releases the GIL. errors are the classes of `drillopt.errors`.
//!
//! the stub `python/drillopt/_core.pyi` is generated from this module by
//! `scripts/gen_stub.py` (the first docstring line of each function is its typed signature)
//! and checked by `make stubtest`.

use pyo3::prelude::*;

mod errors;
mod kernels;
mod modal;
mod monte_carlo;
mod params;
mod response;
mod simulate;
mod uncertainty;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_function(wrap_pyfunction!(params::default_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(params::preset_json, m)?)?;
    m.add_function(wrap_pyfunction!(params::validate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate_speeds, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo::monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(uncertainty::se_plus, m)?)?;
    m.add_function(wrap_pyfunction!(modal::modes, m)?)?;
    m.add_function(wrap_pyfunction!(modal::static_displacement, m)?)?;
    m.add_function(wrap_pyfunction!(response::rainflow_cycles, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::kernel, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::set_kernel, m)?)?;
    Ok(())
}
