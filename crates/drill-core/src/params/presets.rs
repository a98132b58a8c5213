//! the presets, defined once: `python/drillopt/presets/paper.toml` (complete: every value of
//! the paper, Appendix D and Section 5) and `python/drillopt/presets/default.toml`
//! (`preset = "paper"` and what differs), embedded here at compile time. the Python package
//! reads the same files.
//!
//! a preset file follows the rule of a user file: `preset = "name"` starts from that preset
//! and the file's keys replace its values. the engine ignores the Python-only sections
//! `[limits]`, `[study]` and `[envelope]`.

use std::sync::OnceLock;

use serde_json::{Map, Value};

use super::json::{merge, params_of_value, typed};
use super::Params;
use crate::error::{DrillError, Result};

/// the embedded preset files, by name.
const FILES: [(&str, &str); 2] = [
    (
        "paper",
        include_str!("../../../../python/drillopt/presets/paper.toml"),
    ),
    (
        "default",
        include_str!("../../../../python/drillopt/presets/default.toml"),
    ),
];

/// the names of the presets.
pub const NAMES: [&str; 2] = ["paper", "default"];

/// the sections of a parameter file that only the Python package reads.
pub const PYTHON_SECTIONS: [&str; 3] = ["limits", "study", "envelope"];

/// the engine sections of preset `name` as a JSON object, its `preset = ...` chain resolved.
pub(crate) fn preset_value(name: &str) -> Result<Map<String, Value>> {
    let text = FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            DrillError::invalid(
                "preset",
                format!("must be one of \"paper\", \"default\", got {name:?}"),
            )
        })?;
    let table: toml::Table = toml::from_str(text).map_err(|e| {
        DrillError::invalid(
            "preset",
            format!("the {name} preset is not valid TOML: {e}"),
        )
    })?;
    let Value::Object(mut own) = serde_json::to_value(table).expect("TOML is JSON-serialisable")
    else {
        unreachable!("a TOML document is a table")
    };
    for section in PYTHON_SECTIONS {
        own.remove(section);
    }
    match own.remove("preset") {
        None => Ok(own),
        Some(Value::String(parent)) if parent != name => {
            let mut base = typed(&Params::preset(&parent)?);
            merge(&mut base, own)?;
            Ok(base)
        }
        Some(other) => Err(DrillError::invalid(
            "preset",
            format!("the {name} preset starts from an invalid preset {other}"),
        )),
    }
}

impl Params {
    /// the parameters of preset `name` (`"paper"` or `"default"`); any other name is an
    /// [`DrillError::InvalidParameter`].
    pub fn preset(name: &str) -> Result<Params> {
        params_of_value(Value::Object(preset_value(name)?))
    }

    /// the `paper` preset, parsed once: the source of every `Default`.
    pub fn paper() -> &'static Params {
        static PAPER: OnceLock<Params> = OnceLock::new();
        PAPER.get_or_init(|| Params::preset("paper").expect("the embedded paper preset is valid"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Basis, ModelKind};

    #[test]
    fn both_presets_parse_and_validate() {
        for name in NAMES {
            Params::preset(name).unwrap().validate().unwrap();
        }
    }

    #[test]
    fn the_paper_preset_holds_appendix_d_and_section_5() {
        // values typed from the paper, independently of the TOML file.
        let p = Params::preset("paper").unwrap();
        assert_eq!(p.length(), 1600.0);
        assert_eq!(p.string.inner_diameter, 0.095);
        assert_eq!(p.string.young_modulus, 210e9);
        assert_eq!(p.bit_rock.a2, 5.672e-8);
        assert_eq!(p.bit_rock.a4, 9.537e6);
        assert_eq!(p.damping.beta, 0.00008);
        assert_eq!(p.string.elements, 120);
        assert_eq!((p.model.axial_modes, p.model.torsional_modes), (4, 7));
        assert_eq!(p.model.basis, Basis::FreeFree);
        assert_eq!(p.fatigue.wohler_coefficient, 4.16e11);
        assert_eq!(p.uncertainty.bit_rock, 0.005);
        assert_eq!(p.uncertainty.mass, 0.001);
        assert_eq!(&p, Params::paper());
        assert_eq!(p, Params::default());
    }

    #[test]
    fn the_default_preset_overrides_the_model_only() {
        let paper = Params::preset("paper").unwrap();
        let default = Params::preset("default").unwrap();
        assert_eq!(default.model.basis, Basis::ClampedTop);
        assert_eq!(default.model.kind, ModelKind::Reduced);
        assert_eq!(
            (default.model.axial_modes, default.model.torsional_modes),
            (6, 12)
        );
        let mut same = default.clone();
        same.model = paper.model.clone();
        assert_eq!(same, paper);
    }

    #[test]
    fn unknown_presets_are_invalid_parameters() {
        match Params::preset("fast") {
            Err(DrillError::InvalidParameter { field, message }) => {
                assert_eq!(field, "preset");
                assert!(message.contains("\"fast\""), "{message}");
            }
            other => panic!("{other:?}"),
        }
    }
}
