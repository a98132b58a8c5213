//! parameters from a JSON object of sections (what the bindings receive): the keys given
//! replace those of the `paper` preset, the rule of the parameter files. every error names
//! the field (`section.key`), what it must be and the value, never a parser position.

use serde_json::{Map, Value};

use super::{Basis, CycleCount, ModelKind, Params};
use crate::error::{DrillError, Result};

impl Params {
    /// the parameters of a JSON object of sections over the `paper` preset, not yet
    /// validated (see [`Params::validate`]).
    pub fn from_json(text: &str) -> Result<Params> {
        let value: Value = serde_json::from_str(text).map_err(|e| {
            DrillError::invalid(
                "params",
                format!(
                    "must be a JSON object of sections ({:?} error)",
                    e.classify()
                ),
            )
        })?;
        let Value::Object(given) = value else {
            return Err(DrillError::invalid(
                "params",
                format!("must be a JSON object of sections, got {}", kind(&value)),
            ));
        };
        let mut base = typed(Params::paper());
        merge(&mut base, given)?;
        params_of_value(Value::Object(base))
    }
}

/// `params` as a JSON object whose numbers have the kind of their field (integer or float),
/// whatever the preset file wrote.
pub(crate) fn typed(params: &Params) -> Map<String, Value> {
    match serde_json::to_value(params).expect("serialisable") {
        Value::Object(m) => m,
        _ => unreachable!("Params serialises to an object"),
    }
}

/// the allowed names of the fields that take one of a few names.
fn choices(field: &str) -> Option<&'static [&'static str]> {
    match field {
        "model.kind" => Some(&ModelKind::NAMES),
        "model.basis" => Some(&Basis::NAMES),
        "fatigue.cycles" => Some(&CycleCount::NAMES),
        _ => None,
    }
}

/// a short description of a JSON value for an error message.
fn kind(v: &Value) -> String {
    match v {
        Value::Object(_) => "a table".into(),
        Value::Array(_) => "a list".into(),
        other => other.to_string(),
    }
}

fn quoted(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("\"{n}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

/// puts the keys of `overlay` in `base`, each checked against the kind of the value it
/// replaces: an unknown section or key, or a value of the wrong kind, is an error.
pub(crate) fn merge(base: &mut Map<String, Value>, overlay: Map<String, Value>) -> Result<()> {
    merge_at(base, overlay, "")
}

fn merge_at(base: &mut Map<String, Value>, overlay: Map<String, Value>, path: &str) -> Result<()> {
    for (key, value) in overlay {
        let field = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        let known = base.keys().cloned().collect::<Vec<_>>().join(", ");
        let Some(old) = base.get_mut(&key) else {
            let what = if path.is_empty() { "section" } else { "key" };
            return Err(DrillError::invalid(
                &field,
                format!("unknown {what}; expected one of {known}"),
            ));
        };
        let wrong = |expected: &str| {
            DrillError::invalid(&field, format!("must be {expected}, got {}", kind(&value)))
        };
        match old {
            Value::Object(section) => {
                let Value::Object(inner) = value else {
                    return Err(wrong("a table of keys"));
                };
                merge_at(section, inner, &field)?;
                continue;
            }
            Value::Number(n) if n.is_u64() && value.as_u64().is_none() => {
                return Err(wrong("an integer >= 0"));
            }
            Value::Number(_) if !value.is_number() => return Err(wrong("a number")),
            Value::String(_) => {
                let names = choices(&field).unwrap_or(&[]);
                match value.as_str() {
                    Some(s) if names.is_empty() || names.contains(&s) => {}
                    _ if names.is_empty() => return Err(wrong("a string")),
                    _ => return Err(wrong(&format!("one of {}", quoted(names)))),
                }
            }
            _ => {}
        }
        *old = value;
    }
    Ok(())
}

/// the parameters of a complete JSON object of sections (strict: every key present).
pub(crate) fn params_of_value(value: Value) -> Result<Params> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        // a `serde_json::Value` carries no positions: the message is serde's own.
        DrillError::invalid(&e.path().to_string(), e.inner().to_string())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error(json: &str) -> (String, String) {
        match Params::from_json(json) {
            Err(DrillError::InvalidParameter { field, message }) => (field, message),
            other => panic!("expected an invalid parameter, got {other:?}"),
        }
    }

    #[test]
    fn missing_keys_take_the_paper_values() {
        assert_eq!(&Params::from_json("{}").unwrap(), Params::paper());
        let p =
            Params::from_json(r#"{"model": {"axial_modes": 6}, "integration": {"duration": 20}}"#)
                .unwrap();
        assert_eq!(p.model.axial_modes, 6);
        assert_eq!(
            p.model.torsional_modes,
            Params::paper().model.torsional_modes
        );
        assert_eq!(p.integration.duration, 20.0);
    }

    #[test]
    fn the_full_serialised_parameters_round_trip() {
        let p = Params::preset("default").unwrap();
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(Params::from_json(&text).unwrap(), p);
    }

    #[test]
    fn errors_name_the_field_the_expected_kind_and_the_value() {
        assert_eq!(
            error(r#"{"model": {"axial_modes": -3}}"#),
            (
                "model.axial_modes".into(),
                "must be an integer >= 0, got -3".into()
            )
        );
        assert_eq!(
            error(r#"{"string": {"elements": 120.5}}"#),
            (
                "string.elements".into(),
                "must be an integer >= 0, got 120.5".into()
            )
        );
        assert_eq!(
            error(r#"{"string": {"density": "heavy"}}"#),
            (
                "string.density".into(),
                "must be a number, got \"heavy\"".into()
            )
        );
        assert_eq!(
            error(r#"{"model": {"kind": "fast"}}"#),
            (
                "model.kind".into(),
                "must be one of \"reduced\", \"full\", got \"fast\"".into()
            )
        );
        let (field, message) = error(r#"{"model": {"modes": 3}}"#);
        assert_eq!(field, "model.modes");
        assert_eq!(
            message,
            "unknown key; expected one of axial_modes, basis, kind, torsional_modes"
        );
        let (field, message) = error(r#"{"modle": {}}"#);
        assert_eq!(field, "modle");
        assert!(message.starts_with("unknown section"), "{message}");
        let (field, message) = error("{\"model\": ");
        assert_eq!(field, "params");
        assert!(!message.contains("line"), "{message}");
    }

    #[test]
    fn the_names_of_the_choices_are_the_serde_names() {
        for name in ModelKind::NAMES {
            let _: ModelKind = serde_json::from_value(Value::String(name.into())).unwrap();
        }
        for name in Basis::NAMES {
            let _: Basis = serde_json::from_value(Value::String(name.into())).unwrap();
        }
        for name in CycleCount::NAMES {
            let _: CycleCount = serde_json::from_value(Value::String(name.into())).unwrap();
        }
    }
}
