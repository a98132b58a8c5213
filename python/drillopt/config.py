"""Typed configuration of drillopt: engine parameters plus the Python-only study settings.

A :class:`Config` holds the sections of ``docs/architecture.md`` under the same names
(:mod:`drillopt.sections`):

* engine sections (sent to the Rust engine as JSON): ``string``, ``bit_rock``, ``damping``,
  ``model``, ``integration``, ``fatigue``, ``uncertainty``;
* Python-only sections: ``limits`` (optimisation constraints) and ``study`` (design grid,
  Monte Carlo size, seed, and how the study decides its answers).

Every value comes from a preset file, ``drillopt/presets/<name>.toml``: ``paper.toml`` gives
every key (the paper's data and numerics), ``default.toml`` starts from it with
``preset = "paper"`` and overrides a few keys, the same rule as a user's file. Every value is
SI unless its unit says otherwise (the limits in MPa, the study's weights on bit in kN, speeds
in RPM, as in the paper). Configs are immutable: use :meth:`Config.replace` to get a modified
copy::

    cfg = Config.preset("paper").replace(**{"model.kind": "full", "integration.duration": 10.0})

TOML files may give only some keys; they override a preset named by an optional top-level key
``preset = "paper" | "default"`` (default ``"default"``)::

    preset = "paper"
    [model]
    kind = "full"

Type checks, integer checks and the Python-side ranges happen when a config is built; the
physical checks of the engine sections are the engine's (:meth:`Config.validate`). Every error
is a :class:`drillopt.InvalidParameterError` naming ``section.key``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from drillopt.errors import InvalidParameterError
from drillopt.sections import (
    SECTION_TYPES,
    BitRockConfig,
    DampingConfig,
    EnvelopeConfig,
    FatigueConfig,
    IntegrationConfig,
    LimitsConfig,
    ModelConfig,
    Section,
    StringConfig,
    StudyConfig,
    UncertaintyConfig,
    describe,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "DEFAULT_AXIAL_MODES",
    "DEFAULT_BASIS",
    "DEFAULT_TORSIONAL_MODES",
    "ENGINE_SECTIONS",
    "PRESETS",
    "PYTHON_SECTIONS",
    "SECTIONS",
    "BitRockConfig",
    "Config",
    "DampingConfig",
    "FatigueConfig",
    "IntegrationConfig",
    "LimitsConfig",
    "ModelConfig",
    "StringConfig",
    "StudyConfig",
    "EnvelopeConfig",
    "UncertaintyConfig",
    "preset_path",
]

#: Names accepted by :meth:`Config.preset` (files ``drillopt/presets/<name>.toml``).
PRESETS: tuple[str, ...] = ("paper", "default")

#: Sections sent to the engine, in the engine's order.
ENGINE_SECTIONS: tuple[str, ...] = (
    "string",
    "bit_rock",
    "damping",
    "model",
    "integration",
    "fatigue",
    "uncertainty",
)
#: Sections used by the Python layer only.
PYTHON_SECTIONS: tuple[str, ...] = ("limits", "study", "envelope")
#: All sections, in file order.
SECTIONS: tuple[str, ...] = ENGINE_SECTIONS + PYTHON_SECTIONS


def _unknown_section(name: object, where: str = "") -> InvalidParameterError:
    return InvalidParameterError(
        f"unknown section {name!r}{where}; allowed sections: " + ", ".join(SECTIONS)
    )


# --------------------------------------------------------------------------------------------
# Preset files


def preset_path(name: str) -> Path:
    """The file of preset ``name`` (one of :data:`PRESETS`) inside the installed package."""
    if name not in PRESETS:
        raise InvalidParameterError(
            f"unknown preset {name!r}; allowed presets: " + ", ".join(PRESETS)
        )
    return Path(str(resources.files("drillopt") / "presets" / f"{name}.toml"))


@functools.cache
def _preset_tables(name: str) -> dict[str, dict[str, Any]]:
    """Every key of preset ``name``: its file's tables over the preset it names (if any)."""
    path = preset_path(name)
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    base = data.pop("preset", None)
    if base is None:
        return {k: dict(v) for k, v in data.items()}
    if base == name:
        raise InvalidParameterError(f"{path}: preset {name!r} names itself as its base")
    tables = {k: dict(v) for k, v in _preset_tables(base).items()}
    for section, table in data.items():
        if section not in tables:
            raise _unknown_section(section, f" in {path}")
        tables[section].update(table)
    return tables


@functools.cache
def _preset_config(name: str) -> Config:
    tables = _preset_tables(name)
    for section in tables:
        if section not in SECTION_TYPES:
            raise _unknown_section(section, f" in {preset_path(name)}")
    sections = {
        s: cls.from_table(tables.get(s, {}), f"preset {name!r}: ")
        for s, cls in SECTION_TYPES.items()
    }
    return Config(**sections)  # type: ignore[arg-type]


def _paper_section(name: str) -> Any:
    return getattr(_preset_config("paper"), name)


def _paper(name: str) -> Any:
    return field(default_factory=functools.partial(_paper_section, name))


# --------------------------------------------------------------------------------------------
# Config


@dataclass(frozen=True)
class Config:
    """The whole configuration: seven engine sections and two Python-only sections.

    Build one with :meth:`paper`, :meth:`default`, :meth:`preset`, :meth:`from_toml` or
    :meth:`from_dict`; derive variants with :meth:`replace`. ``Config()`` is the paper preset;
    a section given as a mapping overrides the paper preset's section.
    """

    string: StringConfig = _paper("string")
    bit_rock: BitRockConfig = _paper("bit_rock")
    damping: DampingConfig = _paper("damping")
    model: ModelConfig = _paper("model")
    integration: IntegrationConfig = _paper("integration")
    fatigue: FatigueConfig = _paper("fatigue")
    uncertainty: UncertaintyConfig = _paper("uncertainty")
    limits: LimitsConfig = _paper("limits")
    study: StudyConfig = _paper("study")
    envelope: EnvelopeConfig = _paper("envelope")

    def __post_init__(self) -> None:
        for name, cls in SECTION_TYPES.items():
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, _paper_section(name).updated(value))
            elif not isinstance(value, cls):
                raise InvalidParameterError(
                    f"[{name}]: expected a {cls.__name__} or a table, got {describe(value)}"
                )

    # -- presets -----------------------------------------------------------------------------

    @classmethod
    def paper(cls) -> Config:
        """The paper's data and numerics (``presets/paper.toml``: Appendix D; free-free basis,
        4 axial + 7 torsional elastic modes plus the 2 rigid modes)."""
        return _preset_config("paper")

    @classmethod
    def default(cls) -> Config:
        """The paper's data with the project's verified numerics (``presets/default.toml``:
        clamped-top basis, 6 axial + 12 torsional elastic modes, docs/verification.md)."""
        return _preset_config("default")

    @classmethod
    def preset(cls, name: str) -> Config:
        """The preset ``name``, one of :data:`PRESETS` (``"paper"``, ``"default"``)."""
        preset_path(name)  # rejects an unknown name, listing the allowed ones
        return _preset_config(name)

    # -- dict / TOML / JSON ------------------------------------------------------------------

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """``{section: {key: value}}`` with every section and key (lists for the study grid)."""
        return {name: getattr(self, name).to_dict() for name in SECTIONS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, preset: str | None = None) -> Config:
        """Build a config from a (possibly partial) ``{section: {key: value}}`` mapping.

        Missing keys come from a preset: ``preset`` if given, else the mapping's top-level
        ``"preset"`` key, else ``"default"``. Unknown sections or keys and wrong types raise
        InvalidParameterError naming ``section.key``.
        """
        if not isinstance(data, Mapping):
            raise InvalidParameterError(f"configuration must be a table, got {describe(data)}")
        data = dict(data)
        file_preset = data.pop("preset", None)
        if file_preset is not None and not isinstance(file_preset, str):
            raise InvalidParameterError(
                f"preset: expected a string (one of {', '.join(PRESETS)}), "
                f"got {describe(file_preset)}"
            )
        base = cls.preset(preset or file_preset or "default")
        for name in data:
            if name not in SECTION_TYPES:
                raise InvalidParameterError(
                    f"unknown section {name!r}; allowed sections: "
                    + ", ".join(SECTIONS)
                    + " (and the top-level key 'preset')"
                )
        updates: dict[str, Any] = {}
        for name, table in data.items():
            if not isinstance(table, Mapping):
                raise InvalidParameterError(f"[{name}] must be a table, got {describe(table)}")
            updates[name] = getattr(base, name).updated(table)
        return dataclasses.replace(base, **updates)

    @classmethod
    def from_toml_str(cls, text: str, *, preset: str | None = None) -> Config:
        """Parse TOML text (see :meth:`from_dict` for the rules)."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InvalidParameterError(f"invalid TOML: {exc}") from None
        return cls.from_dict(data, preset=preset)

    @classmethod
    def from_toml(cls, path: str | Path, *, preset: str | None = None) -> Config:
        """Read a TOML file (see :meth:`from_dict` for the rules)."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except OSError as exc:
            raise InvalidParameterError(
                f"cannot read config file {str(path)!r}: {exc.strerror}"
            ) from None
        except tomllib.TOMLDecodeError as exc:
            raise InvalidParameterError(f"{path}: invalid TOML: {exc}") from None
        try:
            return cls.from_dict(data, preset=preset)
        except InvalidParameterError as exc:
            raise InvalidParameterError(f"{path}: {exc}") from None

    def to_toml_str(self) -> str:
        """The complete configuration as TOML text (round-trips exactly)."""
        import tomli_w

        header = (
            "# drillopt configuration. SI units unless noted: limits.stress_max in MPa,\n"
            "# study.rpm in RPM, study.wob in kN (see docs/architecture.md).\n"
        )
        return header + tomli_w.dumps(self.to_dict())

    def to_toml(self, path: str | Path) -> Path:
        """Write the complete configuration to ``path``; returns the path."""
        path = Path(path)
        path.write_text(self.to_toml_str(), encoding="utf-8")
        return path

    def engine_dict(self) -> dict[str, dict[str, Any]]:
        """The engine sections only, as a dict."""
        return {name: getattr(self, name).to_dict() for name in ENGINE_SECTIONS}

    def engine_json(self) -> str:
        """The JSON parameters that :mod:`drillopt._core` takes (engine sections only)."""
        return json.dumps(self.engine_dict())

    def fingerprint(self, sections: Iterable[str] | None = None) -> str:
        """sha256 (hex) of the canonical JSON of the config, or of the given sections only."""
        names = SECTIONS if sections is None else tuple(sections)
        for name in names:
            if name not in SECTION_TYPES:
                raise _unknown_section(name)
        data = {name: getattr(self, name).to_dict() for name in names}
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode("utf-8")).hexdigest()

    # -- access and modification -------------------------------------------------------------

    def get(self, key: str) -> Any:
        """Value of a dotted key, e.g. ``cfg.get("model.kind")``."""
        section, _, name = key.partition(".")
        if section not in SECTION_TYPES:
            raise _unknown_section(section)
        sec = getattr(self, section)
        if not name:
            return sec
        if name not in sec.keys():
            raise InvalidParameterError(
                f"unknown key '{key}'; allowed keys in [{section}]: " + ", ".join(sec.keys())
            )
        return getattr(sec, name)

    def replace(self, updates: Mapping[str, Any] | None = None, /, **kwargs: Any) -> Config:
        """A modified copy. Keys are dotted ``"section.key"`` names, or section names with a
        mapping (or a section object) as value::

            cfg.replace(**{"model.kind": "full", "integration.time_step": 5e-4})
            cfg.replace({"model.kind": "full"}, study={"samples": 20})
        """
        merged: dict[str, Any] = dict(updates or {})
        merged.update(kwargs)
        per_section: dict[str, dict[str, Any]] = {}
        whole: dict[str, Section] = {}
        for key, value in merged.items():
            section, dot, name = key.partition(".")
            if section not in SECTION_TYPES:
                raise _unknown_section(section, f" in {key!r}")
            if dot:
                per_section.setdefault(section, {})[name] = value
            elif isinstance(value, SECTION_TYPES[section]):
                whole[section] = value
            elif isinstance(value, Mapping):
                per_section.setdefault(section, {}).update(value)
            else:
                raise InvalidParameterError(
                    f"{key}: expected a mapping or a {SECTION_TYPES[section].__name__}, "
                    f"got {describe(value)}"
                )
        new: dict[str, Any] = dict(whole)
        for section, values in per_section.items():
            new[section] = new.get(section, getattr(self, section)).updated(values)
        return dataclasses.replace(self, **new)

    # -- engine validation -------------------------------------------------------------------

    def validate(self) -> Config:
        """Check the engine sections with the engine (``drillopt._core.validate``).

        Raises :class:`drillopt.InvalidParameterError` naming the field. Returns ``self`` so
        that calls can be chained. Needs the compiled engine.
        """
        from drillopt import _core

        _core.validate(self.engine_json())
        return self


_DEFAULT_MODEL = _preset_tables("default")["model"]
#: Numerics of the ``default`` preset, read from ``presets/default.toml``: the clamped-top
#: basis with 6 axial + 12 torsional elastic modes and the rigid axial mode (19 modes), the
#: smallest model within 1 % of the full-order model at the SPEC check point
#: (``drillopt verify``; table in docs/verification.md).
DEFAULT_BASIS: str = _DEFAULT_MODEL["basis"]
DEFAULT_AXIAL_MODES: int = _DEFAULT_MODEL["axial_modes"]
DEFAULT_TORSIONAL_MODES: int = _DEFAULT_MODEL["torsional_modes"]
