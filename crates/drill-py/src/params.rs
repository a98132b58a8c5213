//! parameters (core: `drill_core::params`): JSON in, validated [`Params`] out.

use drill_core::Params;
use pyo3::prelude::*;

use crate::errors::to_py;

/// parses and validates the engine parameters; errors name the field (`section.key`).
pub fn parse(params_json: &str) -> PyResult<Params> {
    let params = Params::from_json(params_json).map_err(to_py)?;
    params.validate().map_err(to_py)?;
    Ok(params)
}

/// default_parameters() -> str
///
/// The engine parameters of the paper preset (Appendix D, 4 + 7 + 2 modes), a JSON object.
#[pyfunction]
pub fn default_parameters() -> String {
    serde_json::to_string(Params::paper()).expect("serialisable")
}

/// preset_json(name: str) -> str
///
/// The engine sections of preset ``name`` ("paper" or "default") as a JSON object.
#[pyfunction]
pub fn preset_json(name: &str) -> PyResult<String> {
    let params = Params::preset(name).map_err(to_py)?;
    Ok(serde_json::to_string(&params).expect("serialisable"))
}

/// validate(params_json: str) -> None
///
/// Parse and validate engine parameters; raise InvalidParameterError naming the field.
#[pyfunction]
pub fn validate(params_json: &str) -> PyResult<()> {
    parse(params_json).map(|_| ())
}
