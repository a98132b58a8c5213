"""Config and its sections: presets, TOML round trip, partial files, errors that name the
field, replace. No engine needed except where a test takes the ``core`` fixture."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

import drillopt
from drillopt.config import (
    DEFAULT_AXIAL_MODES,
    DEFAULT_BASIS,
    DEFAULT_TORSIONAL_MODES,
    ENGINE_SECTIONS,
    SECTIONS,
    Config,
    preset_path,
)

# The values of docs/architecture.md, written out independently of config.py.
ARCHITECTURE_VALUES = {
    "string": {
        "drill_pipe_length": 1400.0,
        "drill_collar_length": 200.0,
        "inner_diameter": 0.095,
        "pipe_outer_diameter": 0.12,
        "collar_outer_diameter": 0.15,
        "young_modulus": 2.1e11,
        "density": 7850.0,
        "poisson_ratio": 0.29,
        "gravity": 9.81,
        "elements": 120,
    },
    "bit_rock": {
        "a1": 3.429e-3,
        "a2": 5.672e-8,
        "a3": 1.374e-4,
        "a4": 9.537e6,
        "a5": 1.475e3,
        "regularization": 2.0,
    },
    "damping": {"alpha": 0.1, "beta": 8e-5},
    "model": {"kind": "reduced", "basis": "free-free", "axial_modes": 4, "torsional_modes": 7},
    "integration": {
        "time_step": 1e-3,
        "duration": 100.0,
        "window_start": 60.0,
        "window_end": 100.0,
        "history_interval": 0.01,
        "newton_tolerance": 1e-10,
        "newton_max_iterations": 50,
    },
    "fatigue": {
        "stress_concentration": 3.0,
        "ultimate_strength": 6.5e8,
        "wohler_exponent": 3.0,
        "wohler_coefficient": 4.16e11,
        "reference_penetration": 2000.0,
        "cycles": "crossings",
        "hysteresis": 0.1,
    },
    "uncertainty": {"mass": 0.001, "damping": 0.001, "stiffness": 0.001, "bit_rock": 0.005},
    "limits": {
        "stress_max": 650.0,
        "damage_max": 1.0,
        "stick_slip_max": 1.2,
        "risk": 0.10,
        "confidence": 0.95,
    },
    "study": {
        "rpm": [80.0, 90.0, 100.0, 110.0, 120.0],
        "wob": [90.0, 95.0, 100.0, 105.0, 110.0],
        "samples": 100,
        "seed": 2010,
        "refine": 0,
        "common_random_numbers": True,
        "deterministic_model": "reduced",
        "escalate": "none",
        "max_samples": 0,
    },
    "envelope": {
        "rpm": [80.0 + 2.0 * i for i in range(21)],
        "wob": [90.0 + 1.0 * i for i in range(21)],
        "samples": 40,
        "max_samples": 200,
        "refine": 2,
        "refine_robust": 1,
        "refine_robust_speeds": "best",
        "futility": True,
    },
}
#: What the default preset changes (docs/verification.md, SPEC section 6).
DEFAULT_OVERRIDES = {
    "model": {"basis": "clamped-top", "axial_modes": 6, "torsional_modes": 12},
    "study": {"deterministic_model": "full", "escalate": "all", "max_samples": 800},
}


# -- presets ---------------------------------------------------------------------------------


def test_paper_preset_is_architecture_values():
    assert Config.paper().to_dict() == ARCHITECTURE_VALUES
    assert Config.preset("paper") == Config.paper()


def test_default_preset_differs_only_in_numerics():
    d = Config.default()
    assert Config.preset("default") == d
    expected = json.loads(json.dumps(ARCHITECTURE_VALUES))
    for section, values in DEFAULT_OVERRIDES.items():
        expected[section].update(values)
    assert d.to_dict() == expected
    model = DEFAULT_OVERRIDES["model"]
    assert (DEFAULT_BASIS, DEFAULT_AXIAL_MODES, DEFAULT_TORSIONAL_MODES) == (
        model["basis"],
        model["axial_modes"],
        model["torsional_modes"],
    )


def test_presets_are_package_files():
    """The presets are the TOML files shipped in the package; a user file with the same
    content is the same configuration."""
    for name in ("paper", "default"):
        path = preset_path(name)
        assert path.is_file() and path.name == f"{name}.toml"
    assert Config.from_toml(preset_path("default")) == Config.default()
    assert Config.from_toml(preset_path("paper")) == Config.paper()
    assert Config() == Config.paper()


def test_unknown_preset_lists_allowed():
    with pytest.raises(ValueError) as err:
        Config.preset("papper")
    msg = str(err.value)
    assert "papper" in msg and "paper" in msg and "default" in msg


def test_config_is_frozen():
    cfg = Config.default()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.model.kind = "full"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.model = cfg.model  # type: ignore[misc]


# -- TOML ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper", "default"])
def test_toml_round_trip(tmp_path, name):
    cfg = Config.preset(name).replace(
        {
            "integration.time_step": 5e-4,
            "bit_rock.a2": 5.6720000000001e-8,  # needs all 17 digits
            "study.rpm": [85, 95.5],
            "study.seed": 2**63 + 5,
            "model.kind": "full",
            "fatigue.cycles": "rainflow",
            "study.common_random_numbers": False,
        }
    )
    path = cfg.to_toml(tmp_path / "c.toml")
    back = Config.from_toml(path)
    assert back == cfg
    assert back.to_dict() == cfg.to_dict()
    assert back.fingerprint() == cfg.fingerprint()
    # a complete file does not depend on the preset it is read over
    assert Config.from_toml(path, preset="paper") == cfg
    assert Config.from_toml_str(cfg.to_toml_str()) == cfg


def test_written_file_is_complete(tmp_path):
    import tomllib

    path = Config.default().to_toml(tmp_path / "c.toml")
    data = tomllib.loads(path.read_text())
    assert list(data) == list(SECTIONS)
    for name in SECTIONS:
        assert set(data[name]) == set(ARCHITECTURE_VALUES[name]), name


def test_partial_file_overrides_default_preset(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[model]\nkind = 'full'\n[integration]\nduration = 3\n")
    cfg = Config.from_toml(path)
    assert cfg.model.kind == "full"
    assert cfg.integration.duration == 3.0 and isinstance(cfg.integration.duration, float)
    assert cfg.model.axial_modes == DEFAULT_AXIAL_MODES  # rest from the default preset
    assert cfg.replace(**{"model.kind": "reduced", "integration.duration": 100.0}) == (
        Config.default()
    )


def test_partial_file_with_paper_preset(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('preset = "paper"\n[limits]\nrisk = 0.05\n')
    cfg = Config.from_toml(path)
    assert cfg == Config.paper().replace(**{"limits.risk": 0.05})
    # an explicit preset argument (the CLI's --preset) wins over the file's key
    assert Config.from_toml(path, preset="default").model == Config.default().model


def test_bad_preset_key_in_file(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('preset = "fast"\n')
    with pytest.raises(ValueError, match="fast"):
        Config.from_toml(path)


def test_unknown_key_names_field_and_lists_allowed(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[integration]\ndurration = 3.0\n")
    with pytest.raises(ValueError) as err:
        Config.from_toml(path)
    msg = str(err.value)
    assert "integration.durration" in msg
    assert "duration" in msg and "window_start" in msg  # allowed keys listed
    assert str(path) in msg


def test_unknown_section_lists_sections():
    with pytest.raises(ValueError) as err:
        Config.from_dict({"modle": {"kind": "full"}})
    msg = str(err.value)
    assert "modle" in msg
    for name in SECTIONS:
        assert name in msg


@pytest.mark.parametrize(
    ("data", "field", "expected"),
    [
        ({"string": {"elements": 120.5}}, "string.elements", "integer"),
        ({"string": {"elements": True}}, "string.elements", "integer"),
        ({"integration": {"duration": "long"}}, "integration.duration", "number"),
        ({"damping": {"alpha": False}}, "damping.alpha", "number"),
        ({"model": {"kind": "half"}}, "model.kind", "'reduced', 'full'"),
        ({"model": {"basis": 3}}, "model.basis", "'free-free', 'clamped-top'"),
        ({"fatigue": {"cycles": "peaks"}}, "fatigue.cycles", "'rainflow'"),
        ({"study": {"rpm": 100.0}}, "study.rpm", "list"),
        ({"study": {"wob": [90.0, "a"]}}, "study.wob[1]", "number"),
        ({"study": {"common_random_numbers": 1}}, "study.common_random_numbers", "boolean"),
    ],
)
def test_wrong_type_names_field_and_type(data, field, expected):
    with pytest.raises(ValueError) as err:
        Config.from_dict(data)
    msg = str(err.value)
    assert field in msg
    assert expected in msg


def test_section_not_a_table():
    with pytest.raises(ValueError, match=r"\[model\]"):
        Config.from_dict({"model": "full"})


def test_invalid_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nkind = 1\n")
    with pytest.raises(ValueError, match="invalid TOML"):
        Config.from_toml(bad)
    with pytest.raises(ValueError, match="cannot read"):
        Config.from_toml(tmp_path / "missing.toml")


# -- Python-side validation ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "allowed"),
    [
        ("limits.risk", 0.0, "0.0 < limits.risk < 1.0"),
        ("limits.risk", 1.0, "0.0 < limits.risk < 1.0"),
        ("limits.confidence", 1.5, "0.0 < limits.confidence < 1.0"),
        ("limits.stress_max", -1.0, "limits.stress_max"),
        ("limits.damage_max", 0.0, "limits.damage_max"),
        ("limits.stick_slip_max", math.nan, "limits.stick_slip_max"),
        ("study.samples", 0, ">= 1"),
        ("study.seed", -1, ">= 0"),
        ("study.seed", 2**64, "2^64"),
        ("study.refine", -1, ">= 0"),
        ("study.max_samples", -1, ">= 0"),
        ("study.max_samples", 50, "study.samples = 100"),
        ("study.rpm", [], "study.rpm"),
        ("study.wob", [100.0, -5.0], "study.wob[1]"),
        ("study.rpm", [math.inf], "study.rpm[0]"),
    ],
)
def test_python_side_ranges(key, value, allowed):
    with pytest.raises(drillopt.InvalidParameterError) as err:
        Config.default().replace(**{key: value})
    msg = str(err.value)
    assert key.split(".")[1] in msg
    assert allowed in msg


def test_valid_limits_accepted():
    cfg = Config.default().replace(**{"limits.risk": 0.5, "study.samples": 1, "study.seed": 0})
    assert cfg.limits.risk == 0.5 and cfg.study.samples == 1 and cfg.study.seed == 0


# -- replace / get ---------------------------------------------------------------------------


def test_dotted_replace_returns_modified_copy():
    cfg = Config.default()
    new = cfg.replace(**{"model.kind": "full", "integration.time_step": 5e-4})
    assert new.model.kind == "full"
    assert new.integration.time_step == 5e-4
    assert cfg.model.kind == "reduced"  # original untouched
    assert cfg.integration.time_step == 1e-3
    assert new.string == cfg.string
    assert new.get("model.kind") == "full"


def test_replace_by_section_mapping_and_object():
    cfg = Config.default()
    a = cfg.replace(study={"samples": 7}, limits=cfg.limits)
    assert a.study.samples == 7 and a.study.seed == cfg.study.seed
    b = cfg.replace({"study.samples": 7})
    assert a == b


def test_replace_unknown_key_and_wrong_type():
    cfg = Config.default()
    with pytest.raises(ValueError, match=r"model\.modes"):
        cfg.replace(**{"model.modes": 3})
    with pytest.raises(ValueError, match="modle"):
        cfg.replace(**{"modle.kind": "full"})
    with pytest.raises(ValueError, match=r"model\.axial_modes.*integer"):
        cfg.replace(**{"model.axial_modes": "4"})
    with pytest.raises(ValueError, match="unknown key"):
        cfg.get("model.nope")


def test_ints_become_floats():
    cfg = Config.default().replace(**{"integration.duration": 3, "study.rpm": [100]})
    assert isinstance(cfg.integration.duration, float)
    assert cfg.study.rpm == (100.0,) and isinstance(cfg.study.rpm[0], float)


# -- JSON for the engine, fingerprint --------------------------------------------------------


def test_engine_json_has_engine_sections_only():
    data = json.loads(Config.paper().engine_json())
    assert list(data) == list(ENGINE_SECTIONS)
    for name in ENGINE_SECTIONS:
        assert data[name] == ARCHITECTURE_VALUES[name]
    assert isinstance(data["string"]["elements"], int)
    assert isinstance(data["integration"]["duration"], float)


def test_dict_round_trip():
    cfg = Config.default().replace(**{"study.wob": [95.0, 100.0]})
    assert Config.from_dict(cfg.to_dict()) == cfg


def test_fingerprint_stable_and_sensitive():
    a, b = Config.default(), Config.default()
    assert a.fingerprint() == b.fingerprint()
    assert len(a.fingerprint()) == 64
    assert a.fingerprint() != Config.paper().fingerprint()
    c = a.replace(**{"limits.risk": 0.2})
    assert c.fingerprint() != a.fingerprint()
    assert c.fingerprint(ENGINE_SECTIONS) == a.fingerprint(ENGINE_SECTIONS)
    with pytest.raises(ValueError, match="nope"):
        a.fingerprint(["nope"])


def test_units_documented():
    assert Config.default().integration.units()["time_step"] == "s"
    assert Config.default().limits.units()["stress_max"] == "MPa"
    assert Config.default().study.units()["wob"] == "kN"


# -- engine validation (needs the extension) -------------------------------------------------


def test_paper_preset_matches_engine_defaults(core):
    assert json.loads(core.default_parameters()) == Config.paper().engine_dict()


@pytest.mark.parametrize("name", ["paper", "default"])
def test_presets_pass_engine_validation(core, name):
    cfg = Config.preset(name)
    assert cfg.validate() is cfg


def test_engine_validation_names_field(core):
    cfg = Config.default().replace(**{"integration.time_step": -1e-3})
    with pytest.raises(ValueError) as err:
        cfg.validate()
    assert isinstance(err.value, core.InvalidParameterError)
    assert "time_step" in str(err.value)


# -- one exception hierarchy -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("updates", "message"),
    [
        ({"model.kind": "banana"}, "model.kind: expected one of 'reduced', 'full'"),
        ({"model.axial_modes": -3}, "model.axial_modes: must be an integer >= 0, got -3"),
        ({"string.elements": 2**64}, "string.elements: must be an integer < 2^64"),
        ({"integration.time_step": math.nan}, "integration.time_step: must be a finite number"),
        ({"study.deterministic_model": "half"}, "study.deterministic_model"),
        ({"study.escalate": True}, "study.escalate: expected one of"),
        ({"model.modes": 3}, "unknown key 'model.modes'"),
        ({"modle.kind": "full"}, "modle"),
    ],
)
def test_every_config_error_is_invalid_parameter(updates, message):
    with pytest.raises(drillopt.InvalidParameterError) as err:
        Config.default().replace(**updates)
    assert message in str(err.value)
    assert "line" not in str(err.value) and "column" not in str(err.value)


def test_max_samples_names_both_keys():
    cfg = Config.default()  # max_samples = 800
    with pytest.raises(drillopt.InvalidParameterError) as err:
        cfg.replace(**{"study.samples": 1000})
    assert "study.max_samples" in str(err.value) and "study.samples" in str(err.value)
    assert cfg.replace(**{"study.samples": 1000, "study.max_samples": 0}).study.max_samples == 0
    assert cfg.replace(**{"study.samples": 800}).study.samples == 800


def test_file_errors_are_invalid_parameter(tmp_path):
    for text in ("[model\n", "[model]\nkind = 'banana'\n", "[nope]\n"):
        path = tmp_path / "c.toml"
        path.write_text(text)
        with pytest.raises(drillopt.InvalidParameterError, match=str(path)):
            Config.from_toml(path)
    with pytest.raises(drillopt.InvalidParameterError):
        Config.preset("papper")
