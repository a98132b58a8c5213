"""Typed configuration of drillopt: engine parameters plus the Python-only study settings.

A :class:`Config` holds the sections of ``docs/architecture.md`` under the same names:

* engine sections (sent to the Rust engine as JSON): ``string``, ``bit_rock``, ``damping``,
  ``model``, ``integration``, ``fatigue``, ``uncertainty``;
* Python-only sections: ``limits`` (optimisation constraints) and ``study`` (design grid,
  Monte Carlo size, seed).

Every value is SI unless its docstring says otherwise (the limits are in MPa, the study's weights
on bit in kN, speeds in RPM, as in the paper). Configs are immutable: use :meth:`Config.replace`
to get a modified copy::

    cfg = Config.preset("paper").replace(**{"model.kind": "full", "integration.duration": 10.0})

TOML files may give only some keys; they override a preset named by an optional top-level key
``preset = "paper" | "default"`` (default ``"default"``)::

    preset = "paper"
    [model]
    kind = "full"

Type and Python-side range checks happen when a config is built; the physical checks are the
engine's (:meth:`Config.validate`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
import sys
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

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
    "UncertaintyConfig",
]

#: Numerics of the ``default`` preset (the paper preset keeps the paper's free-free 4 + 7 modes):
#: the clamped-top basis with 6 axial + 12 torsional elastic modes and the rigid axial mode
#: (19 modes), the smallest model within 1 % of the full-order model on the rate of
#: penetration, stick-slip factor, stress amplitude and max stress at the SPEC check point
#: (``drillopt verify``; table in docs/verification.md).
DEFAULT_BASIS: str = "clamped-top"
DEFAULT_AXIAL_MODES: int = 6
DEFAULT_TORSIONAL_MODES: int = 12

#: Names accepted by :meth:`Config.preset`.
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
PYTHON_SECTIONS: tuple[str, ...] = ("limits", "study")
#: All sections, in file order.
SECTIONS: tuple[str, ...] = ENGINE_SECTIONS + PYTHON_SECTIONS

ModelKind = Literal["reduced", "full"]
Basis = Literal["free-free", "clamped-top"]
CycleCount = Literal["crossings", "revolutions", "rainflow"]


def _unit(unit: str) -> dict[str, str]:
    return {"unit": unit}


# --------------------------------------------------------------------------------------------
# Type coercion and checks
# --------------------------------------------------------------------------------------------


def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _type_name(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if hint is float:
        return "a number (float)"
    if hint is int:
        return "an integer"
    if hint is bool:
        return "a boolean (true/false)"
    if hint is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(c) for c in typing.get_args(hint))
    if origin is tuple:
        return "a list of numbers"
    return str(hint)


def _describe(value: object) -> str:
    return f"{type(value).__name__} {value!r}"


def _coerce(where: str, hint: Any, value: object) -> object:
    """``value`` converted to the field type ``hint``; ValueError naming ``where`` if it is not."""
    origin = typing.get_origin(hint)
    bad = ValueError(f"{where}: expected {_type_name(hint)}, got {_describe(value)}")
    if hint is float:
        if not _is_real(value):
            raise bad
        return float(value)  # type: ignore[arg-type]
    if hint is int:
        if not _is_int(value):
            raise bad
        return int(value)  # type: ignore[call-overload]
    if hint is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if hint is str:
        if not isinstance(value, str):
            raise bad
        return value
    if origin is Literal:
        choices = typing.get_args(hint)
        if not isinstance(value, str) or value not in choices:
            raise bad
        return value
    if origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise bad
        items = list(value)
        out = []
        for i, item in enumerate(items):
            if not _is_real(item):
                raise ValueError(f"{where}[{i}]: expected a number (float), got {_describe(item)}")
            out.append(float(item))
        return tuple(out)
    raise TypeError(f"{where}: unsupported field type {hint!r}")  # pragma: no cover


def _check_range(
    where: str,
    value: float,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> None:
    ok = math.isfinite(value)
    ok = ok and (gt is None or value > gt) and (ge is None or value >= ge)
    ok = ok and (lt is None or value < lt) and (le is None or value <= le)
    if ok:
        return
    lower = f"{gt} < " if gt is not None else (f"{ge} <= " if ge is not None else "")
    upper = f" < {lt}" if lt is not None else (f" <= {le}" if le is not None else "")
    allowed = f"{lower}{where}{upper}" if (lower or upper) else "a finite number"
    raise ValueError(f"{where} = {value!r} is out of range: allowed {allowed}")


class _Section:
    """Base of the section dataclasses: type coercion on construction, range checks."""

    _name: ClassVar[str] = ""

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = _coerce(f"{self._name}.{f.name}", hints[f.name], getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        self._check()

    def _check(self) -> None:
        """Python-side range checks (the engine sections are checked by the engine)."""

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The keys of this section, in file order."""
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    @classmethod
    def units(cls) -> dict[str, str]:
        """Unit of each key (``"-"`` for dimensionless or non-numeric keys)."""
        return {
            f.name: f.metadata.get("unit", "-")
            for f in dataclasses.fields(cls)  # type: ignore[arg-type]
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain ``{key: value}`` (lists instead of tuples), ready for TOML or JSON."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def _updated(self, updates: Mapping[str, Any]) -> _Section:
        allowed = self.keys()
        for key in updates:
            if key not in allowed:
                raise ValueError(
                    f"unknown key '{self._name}.{key}'; allowed keys in [{self._name}]: "
                    + ", ".join(allowed)
                )
        return dataclasses.replace(self, **dict(updates))  # type: ignore[type-var]


# --------------------------------------------------------------------------------------------
# Engine sections
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StringConfig(_Section):
    """Geometry and material of the drill string (Appendix D).

    Attributes:
        drill_pipe_length: m.
        drill_collar_length: m.
        inner_diameter: m (drill pipe and collar).
        pipe_outer_diameter: m.
        collar_outer_diameter: m.
        young_modulus: Pa.
        density: kg/m^3.
        poisson_ratio: dimensionless.
        gravity: m/s^2.
        elements: number of finite elements of the whole string.
    """

    _name: ClassVar[str] = "string"

    drill_pipe_length: float = field(default=1400.0, metadata=_unit("m"))
    drill_collar_length: float = field(default=200.0, metadata=_unit("m"))
    inner_diameter: float = field(default=0.095, metadata=_unit("m"))
    pipe_outer_diameter: float = field(default=0.12, metadata=_unit("m"))
    collar_outer_diameter: float = field(default=0.15, metadata=_unit("m"))
    young_modulus: float = field(default=2.1e11, metadata=_unit("Pa"))
    density: float = field(default=7850.0, metadata=_unit("kg/m^3"))
    poisson_ratio: float = field(default=0.29, metadata=_unit("-"))
    gravity: float = field(default=9.81, metadata=_unit("m/s^2"))
    elements: int = field(default=120, metadata=_unit("-"))


@dataclass(frozen=True)
class BitRockConfig(_Section):
    """Bit-rock interaction law (Eq. 17-18).

    Attributes:
        a1: m/s.
        a2: m/(N s).
        a3: m/rad.
        a4: N rad.
        a5: N m.
        regularization: rad/s, the ``e`` of ``Z(w) = w / sqrt(w^2 + e^2)``.
    """

    _name: ClassVar[str] = "bit_rock"

    a1: float = field(default=3.429e-3, metadata=_unit("m/s"))
    a2: float = field(default=5.672e-8, metadata=_unit("m/(N s)"))
    a3: float = field(default=1.374e-4, metadata=_unit("m/rad"))
    a4: float = field(default=9.537e6, metadata=_unit("N rad"))
    a5: float = field(default=1.475e3, metadata=_unit("N m"))
    regularization: float = field(default=2.0, metadata=_unit("rad/s"))


@dataclass(frozen=True)
class DampingConfig(_Section):
    """Rayleigh damping ``C = alpha M + beta (K + Kg)``.

    Attributes:
        alpha: 1/s.
        beta: s.
    """

    _name: ClassVar[str] = "damping"

    alpha: float = field(default=0.1, metadata=_unit("1/s"))
    beta: float = field(default=8e-5, metadata=_unit("s"))


@dataclass(frozen=True)
class ModelConfig(_Section):
    """Discretisation of the dynamics.

    Attributes:
        kind: ``"reduced"`` (modal reduction, Eq. 24-26) or ``"full"`` (full-order FE model).
        basis: ``"free-free"`` (the paper's, rotation imposed by a Lagrange multiplier) or
            ``"clamped-top"`` (top-clamped torsional modes, ``theta = Omega t + theta_rel``).
        axial_modes: elastic axial modes kept (the rigid axial mode is always kept).
        torsional_modes: elastic torsional modes kept (free-free: plus the rigid torsional mode).
    """

    _name: ClassVar[str] = "model"

    kind: ModelKind = "reduced"
    basis: Basis = "free-free"
    axial_modes: int = 4
    torsional_modes: int = 7


@dataclass(frozen=True)
class IntegrationConfig(_Section):
    """Newmark time integration and the metric window.

    Attributes:
        time_step: s.
        duration: s, simulated time T.
        window_start: s, t0 of the metric window.
        window_end: s, t1 of the metric window (``<= duration``).
        history_interval: s, decimation of the stored time histories.
        newton_tolerance: relative tolerance on the two bit velocities.
        newton_max_iterations: Newton iterations per step before failing.
    """

    _name: ClassVar[str] = "integration"

    time_step: float = field(default=1e-3, metadata=_unit("s"))
    duration: float = field(default=100.0, metadata=_unit("s"))
    window_start: float = field(default=60.0, metadata=_unit("s"))
    window_end: float = field(default=100.0, metadata=_unit("s"))
    history_interval: float = field(default=0.01, metadata=_unit("s"))
    newton_tolerance: float = field(default=1e-10, metadata=_unit("-"))
    newton_max_iterations: int = 50


@dataclass(frozen=True)
class FatigueConfig(_Section):
    """Fatigue damage (Appendix C).

    Attributes:
        stress_concentration: k_f, dimensionless.
        ultimate_strength: Pa, Goodman's sigma_max.
        wohler_exponent: b, dimensionless.
        wohler_coefficient: c, with stresses in MPa (the paper's units).
        reference_penetration: m, p_r of Eq. 42.
        cycles: how the number of cycles n is counted: ``"crossings"`` (up-crossings of the mean
            with a hysteresis band), ``"revolutions"`` or ``"rainflow"`` (ASTM E1049).
        hysteresis: crossing band, fraction of sigma_a.
    """

    _name: ClassVar[str] = "fatigue"

    stress_concentration: float = field(default=3.0, metadata=_unit("-"))
    ultimate_strength: float = field(default=6.5e8, metadata=_unit("Pa"))
    wohler_exponent: float = field(default=3.0, metadata=_unit("-"))
    wohler_coefficient: float = field(default=4.16e11, metadata=_unit("MPa^b"))
    reference_penetration: float = field(default=2000.0, metadata=_unit("m"))
    cycles: CycleCount = "crossings"
    hysteresis: float = field(default=0.1, metadata=_unit("-"))


@dataclass(frozen=True)
class UncertaintyConfig(_Section):
    """Dispersions of the SE+ germs (dimensionless; 0 = deterministic).

    Attributes:
        mass: delta_M.
        damping: delta_C.
        stiffness: delta_K.
        bit_rock: delta_G of the bit-rock law.
    """

    _name: ClassVar[str] = "uncertainty"

    mass: float = 0.001
    damping: float = 0.001
    stiffness: float = 0.001
    bit_rock: float = 0.005


# --------------------------------------------------------------------------------------------
# Python-only sections
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LimitsConfig(_Section):
    """Constraints of the optimisation problems (Eq. 48-49).

    Attributes:
        stress_max: MPa, limit on the von Mises stress.
        damage_max: dimensionless, limit on the fatigue damage.
        stick_slip_max: dimensionless, limit on the stick-slip factor.
        risk: P_risk in (0, 1); the chance constraints use the (1 - risk) quantile.
        confidence: in (0, 1), level of the quantile confidence intervals.
    """

    _name: ClassVar[str] = "limits"

    stress_max: float = field(default=650.0, metadata=_unit("MPa"))
    damage_max: float = field(default=1.0, metadata=_unit("-"))
    stick_slip_max: float = field(default=1.2, metadata=_unit("-"))
    risk: float = field(default=0.10, metadata=_unit("-"))
    confidence: float = field(default=0.95, metadata=_unit("-"))

    def _check(self) -> None:
        _check_range("limits.stress_max", self.stress_max, gt=0.0)
        _check_range("limits.damage_max", self.damage_max, gt=0.0)
        _check_range("limits.stick_slip_max", self.stick_slip_max, gt=0.0)
        _check_range("limits.risk", self.risk, gt=0.0, lt=1.0)
        _check_range("limits.confidence", self.confidence, gt=0.0, lt=1.0)


@dataclass(frozen=True)
class StudyConfig(_Section):
    """The design grid and the Monte Carlo settings of a study.

    Attributes:
        rpm: top rotational speeds omega_RPM of the grid, RPM.
        wob: weights on bit f_c of the grid, kN.
        samples: Monte Carlo realizations per design point.
        seed: the study seed (realization j uses stream j of it), 0 <= seed < 2^64.
        refine: number of grid refinements around the best feasible point.
        common_random_numbers: use the same realizations at every design point.
    """

    _name: ClassVar[str] = "study"

    rpm: tuple[float, ...] = field(default=(80.0, 90.0, 100.0, 110.0, 120.0), metadata=_unit("RPM"))
    wob: tuple[float, ...] = field(default=(90.0, 95.0, 100.0, 105.0, 110.0), metadata=_unit("kN"))
    samples: int = 100
    seed: int = 2010
    refine: int = 0
    common_random_numbers: bool = True
    deterministic_model: Literal["full", "reduced"] = "reduced"
    escalate: bool = False
    max_samples: int = 0

    def _check(self) -> None:
        for name in ("rpm", "wob"):
            values = getattr(self, name)
            if not values:
                raise ValueError(f"study.{name} must not be empty: give at least one value > 0")
            for i, v in enumerate(values):
                _check_range(f"study.{name}[{i}]", v, gt=0.0)
        if self.samples < 1:
            raise ValueError(f"study.samples = {self.samples} is out of range: allowed >= 1")
        if not 0 <= self.seed < 2**64:
            raise ValueError(
                f"study.seed = {self.seed} is out of range: allowed 0 <= study.seed < 2^64"
            )
        if self.refine < 0:
            raise ValueError(f"study.refine = {self.refine} is out of range: allowed >= 0")
        if self.max_samples != 0 and self.max_samples < self.samples:
            raise ValueError(
                f"study.max_samples = {self.max_samples} is out of range: allowed 0 (off) or "
                f">= study.samples = {self.samples}"
            )


_SECTION_TYPES: dict[str, type[_Section]] = {
    "string": StringConfig,
    "bit_rock": BitRockConfig,
    "damping": DampingConfig,
    "model": ModelConfig,
    "integration": IntegrationConfig,
    "fatigue": FatigueConfig,
    "uncertainty": UncertaintyConfig,
    "limits": LimitsConfig,
    "study": StudyConfig,
}


# --------------------------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Config:
    """The whole configuration: seven engine sections and two Python-only sections.

    Build one with :meth:`paper`, :meth:`default`, :meth:`preset`, :meth:`from_toml` or
    :meth:`from_dict`; derive variants with :meth:`replace`.
    """

    string: StringConfig = field(default_factory=StringConfig)
    bit_rock: BitRockConfig = field(default_factory=BitRockConfig)
    damping: DampingConfig = field(default_factory=DampingConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    fatigue: FatigueConfig = field(default_factory=FatigueConfig)
    uncertainty: UncertaintyConfig = field(default_factory=UncertaintyConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    study: StudyConfig = field(default_factory=StudyConfig)

    def __post_init__(self) -> None:
        for name, cls in _SECTION_TYPES.items():
            value = getattr(self, name)
            if isinstance(value, Mapping):
                value = cls()._updated(value)
                object.__setattr__(self, name, value)
            elif not isinstance(value, cls):
                raise ValueError(
                    f"[{name}]: expected a {cls.__name__} or a table, got {_describe(value)}"
                )

    # -- presets -----------------------------------------------------------------------------

    @classmethod
    def paper(cls) -> Config:
        """The paper's data and numerics (Appendix D; free-free basis, 4 axial + 7 torsional
        elastic modes plus the 2 rigid modes)."""
        return cls()

    @classmethod
    def default(cls) -> Config:
        """The paper's data with the project's default numerics (:data:`DEFAULT_BASIS`,
        :data:`DEFAULT_AXIAL_MODES`, :data:`DEFAULT_TORSIONAL_MODES`)."""
        return cls(
            model=ModelConfig(
                kind="reduced",
                basis=DEFAULT_BASIS,  # type: ignore[arg-type]
                axial_modes=DEFAULT_AXIAL_MODES,
                torsional_modes=DEFAULT_TORSIONAL_MODES,
            ),
            study=StudyConfig(deterministic_model="full", escalate=True, max_samples=800),
        )

    @classmethod
    def preset(cls, name: str) -> Config:
        """The preset ``name``, one of :data:`PRESETS` (``"paper"``, ``"default"``)."""
        if name == "paper":
            return cls.paper()
        if name == "default":
            return cls.default()
        raise ValueError(f"unknown preset {name!r}; allowed presets: " + ", ".join(PRESETS))

    # -- dict / TOML / JSON ------------------------------------------------------------------

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """``{section: {key: value}}`` with every section and key (lists for the study grid)."""
        return {name: getattr(self, name).to_dict() for name in SECTIONS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, preset: str | None = None) -> Config:
        """Build a config from a (possibly partial) ``{section: {key: value}}`` mapping.

        Missing keys come from a preset: ``preset`` if given, else the mapping's top-level
        ``"preset"`` key, else ``"default"``. Unknown sections or keys and wrong types raise
        ValueError naming ``section.key``.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"configuration must be a table, got {_describe(data)}")
        data = dict(data)
        file_preset = data.pop("preset", None)
        if file_preset is not None and not isinstance(file_preset, str):
            raise ValueError(
                f"preset: expected a string (one of {', '.join(PRESETS)}), "
                f"got {_describe(file_preset)}"
            )
        base = cls.preset(preset or file_preset or "default")
        for name in data:
            if name not in _SECTION_TYPES:
                raise ValueError(
                    f"unknown section {name!r}; allowed sections: "
                    + ", ".join(SECTIONS)
                    + " (and the top-level key 'preset')"
                )
        updates: dict[str, Any] = {}
        for name, table in data.items():
            if not isinstance(table, Mapping):
                raise ValueError(f"[{name}] must be a table, got {_describe(table)}")
            updates[name] = getattr(base, name)._updated(table)
        return dataclasses.replace(base, **updates)

    @classmethod
    def from_toml_str(cls, text: str, *, preset: str | None = None) -> Config:
        """Parse TOML text (see :meth:`from_dict` for the rules)."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"invalid TOML: {exc}") from None
        return cls.from_dict(data, preset=preset)

    @classmethod
    def from_toml(cls, path: str | Path, *, preset: str | None = None) -> Config:
        """Read a TOML file (see :meth:`from_dict` for the rules)."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except OSError as exc:
            raise ValueError(f"cannot read config file {str(path)!r}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: invalid TOML: {exc}") from None
        try:
            return cls.from_dict(data, preset=preset)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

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
            if name not in _SECTION_TYPES:
                raise ValueError(
                    f"unknown section {name!r}; allowed sections: " + ", ".join(SECTIONS)
                )
        data = {name: getattr(self, name).to_dict() for name in names}
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode("utf-8")).hexdigest()

    # -- access and modification -------------------------------------------------------------

    def get(self, key: str) -> Any:
        """Value of a dotted key, e.g. ``cfg.get("model.kind")``."""
        section, _, name = key.partition(".")
        if section not in _SECTION_TYPES:
            raise ValueError(
                f"unknown section {section!r}; allowed sections: " + ", ".join(SECTIONS)
            )
        sec = getattr(self, section)
        if not name:
            return sec
        if name not in sec.keys():
            raise ValueError(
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
        whole: dict[str, Any] = {}
        for key, value in merged.items():
            section, dot, name = key.partition(".")
            if section not in _SECTION_TYPES:
                raise ValueError(
                    f"unknown section {section!r} in {key!r}; allowed sections: "
                    + ", ".join(SECTIONS)
                )
            if dot:
                per_section.setdefault(section, {})[name] = value
            elif isinstance(value, _SECTION_TYPES[section]):
                whole[section] = value
            elif isinstance(value, Mapping):
                per_section.setdefault(section, {}).update(value)
            else:
                raise ValueError(
                    f"{key}: expected a mapping or a {_SECTION_TYPES[section].__name__}, "
                    f"got {_describe(value)}"
                )
        new: dict[str, Any] = dict(whole)
        for section, values in per_section.items():
            new[section] = new.get(section, getattr(self, section))._updated(values)
        return dataclasses.replace(self, **new)

    # -- engine validation -------------------------------------------------------------------

    def validate(self) -> Config:
        """Check the engine sections with the engine (``drillopt._core.validate``).

        Raises ``drillopt._core.InvalidParameterError`` (a ValueError) naming the field.
        Returns ``self`` so that calls can be chained.
        """
        from drillopt import _core

        _core.validate(self.engine_json())
        return self
