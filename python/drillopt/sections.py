"""The sections of a drillopt configuration: one frozen dataclass per TOML table.

Pure Python (importable without the compiled engine). The sections carry the name, type, unit
and meaning of every key, but no value: every value comes from a preset file
(``drillopt/presets/*.toml``) or from the user (see :mod:`drillopt.config`).

Checks made here, on construction:

* types: a key of type ``float`` takes any real number (integers are converted), ``int`` an
  integer (not a bool), ``bool`` a bool, a ``Literal`` one of its strings, a tuple a list of
  numbers;
* integers: every integer key is ``>= 0`` (``>= 1`` where the metadata says so) and
  ``< 2^64``, and every number is finite, so that the engine never sees a value that its
  parser cannot represent;
* the Python-only sections (``limits``, ``study``): their ranges.

The physical ranges of the engine sections (a positive time step, a window inside the run, a
dispersion below its bound, ...) are the engine's contract (:meth:`drillopt.Config.validate`).
Every error is a :class:`drillopt.InvalidParameterError` whose message names ``section.key``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from drillopt.errors import InvalidParameterError

__all__ = [
    "SECTION_TYPES",
    "BitRockConfig",
    "DampingConfig",
    "FatigueConfig",
    "IntegrationConfig",
    "LimitsConfig",
    "ModelConfig",
    "StringConfig",
    "EnvelopeConfig",
    "StudyConfig",
    "UncertaintyConfig",
]

ModelKind = Literal["reduced", "full"]
Escalation = Literal["none", "optimum", "all"]
Basis = Literal["free-free", "clamped-top"]
CycleCount = Literal["crossings", "revolutions", "rainflow"]
RefineSpeeds = Literal["best", "all"]

#: Integers the engine takes are unsigned 64-bit.
_INT_LIMIT = 2**64


def _unit(unit: str, *, minimum: int | None = None) -> Any:
    """A dataclass field without default, with its unit (and, for integers, its minimum)."""
    meta: dict[str, Any] = {"unit": unit}
    if minimum is not None:
        meta["min"] = minimum
    return field(metadata=meta)


# --------------------------------------------------------------------------------------------
# Type coercion and checks


def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _type_name(hint: Any) -> str:
    origin = typing.get_origin(hint)
    names = {float: "a number (float)", int: "an integer", bool: "a boolean (true/false)"}
    if hint in names:
        return names[hint]
    if hint is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(c) for c in typing.get_args(hint))
    if origin is tuple:
        return "a list of numbers"
    return str(hint)


def describe(value: object) -> str:
    """``"<type> <repr>"`` of a bad value, for messages."""
    return f"{type(value).__name__} {value!r}"


def _coerce(where: str, hint: Any, value: object) -> object:
    """``value`` converted to the field type ``hint``, or InvalidParameterError naming
    ``where``."""
    origin = typing.get_origin(hint)
    bad = InvalidParameterError(f"{where}: expected {_type_name(hint)}, got {describe(value)}")
    if hint is float:
        if not _is_real(value):
            raise bad
        return float(value)  # type: ignore[arg-type]
    if hint is int:
        if not _is_int(value):
            raise bad
        return int(value)  # type: ignore[call-overload]
    if hint is bool or hint is str:
        if not isinstance(value, hint):
            raise bad
        return value
    if origin is Literal:
        if not isinstance(value, str) or value not in typing.get_args(hint):
            raise bad
        return value
    if origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise bad
        out = []
        for i, item in enumerate(value):
            if not _is_real(item):
                raise InvalidParameterError(
                    f"{where}[{i}]: expected a number (float), got {describe(item)}"
                )
            out.append(float(item))
        return tuple(out)
    raise TypeError(f"{where}: unsupported field type {hint!r}")  # pragma: no cover


def check_integer(where: str, value: int, minimum: int = 0) -> None:
    """``minimum <= value < 2^64`` or InvalidParameterError
    ("model.axial_modes: must be an integer >= 0, got -3")."""
    if value < minimum:
        raise InvalidParameterError(f"{where}: must be an integer >= {minimum}, got {value}")
    if value >= _INT_LIMIT:
        raise InvalidParameterError(f"{where}: must be an integer < 2^64, got {value}")


def check_range(
    where: str,
    value: float,
    *,
    gt: float | None = None,
    lt: float | None = None,
) -> None:
    """A finite ``value`` with ``gt < value < lt`` (each bound optional), or
    InvalidParameterError naming ``where`` and the allowed range."""
    ok = math.isfinite(value) and (gt is None or value > gt) and (lt is None or value < lt)
    if ok:
        return
    lower = f"{gt} < " if gt is not None else ""
    upper = f" < {lt}" if lt is not None else ""
    allowed = f"{lower}{where}{upper}" if (lower or upper) else "a finite number"
    raise InvalidParameterError(f"{where} = {value!r} is out of range: allowed {allowed}")


class Section:
    """Base of the section dataclasses: type coercion and checks on construction."""

    _name: ClassVar[str] = ""

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            where = f"{self._name}.{f.name}"
            value = _coerce(where, hints[f.name], getattr(self, f.name))
            if hints[f.name] is int:
                check_integer(where, value, f.metadata.get("min", 0))  # type: ignore[arg-type]
            elif hints[f.name] is float and not math.isfinite(value):  # type: ignore[arg-type]
                raise InvalidParameterError(f"{where}: must be a finite number, got {value}")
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

    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str = "") -> Section:
        """A section from a complete ``{key: value}`` table (a preset's); every key must be
        there and no other."""
        cls._reject_unknown(table)
        missing = [k for k in cls.keys() if k not in table]
        if missing:
            raise InvalidParameterError(
                f"{where}[{cls._name}]: missing key(s) " + ", ".join(missing)
            )
        return cls(**dict(table))

    @classmethod
    def _reject_unknown(cls, table: Mapping[str, Any]) -> None:
        allowed = cls.keys()
        for key in table:
            if key not in allowed:
                raise InvalidParameterError(
                    f"unknown key '{cls._name}.{key}'; allowed keys in [{cls._name}]: "
                    + ", ".join(allowed)
                )

    def to_dict(self) -> dict[str, Any]:
        """Plain ``{key: value}`` (lists instead of tuples), ready for TOML or JSON."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def updated(self, updates: Mapping[str, Any]) -> Section:
        """A copy with some keys replaced (unknown keys and bad values raise)."""
        self._reject_unknown(updates)
        return dataclasses.replace(self, **dict(updates))  # type: ignore[type-var]


# --------------------------------------------------------------------------------------------
# Engine sections (sent to the Rust engine as JSON; ranges checked there)


@dataclass(frozen=True)
class StringConfig(Section):
    """Geometry and material of the drill string (Appendix D).

    Attributes
    ----------
    drill_pipe_length, drill_collar_length : float
        L_dp and L_dc, m.
    inner_diameter : float
        D_i of the pipe and the collar, m.
    pipe_outer_diameter, collar_outer_diameter : float
        D_odp and D_odc, m.
    young_modulus : float
        E, Pa.
    density : float
        rho, kg/m^3.
    poisson_ratio : float
        nu, dimensionless.
    gravity : float
        g, m/s^2.
    elements : int
        Two-node finite elements of equal length over the whole string.
    """

    _name: ClassVar[str] = "string"

    drill_pipe_length: float = _unit("m")
    drill_collar_length: float = _unit("m")
    inner_diameter: float = _unit("m")
    pipe_outer_diameter: float = _unit("m")
    collar_outer_diameter: float = _unit("m")
    young_modulus: float = _unit("Pa")
    density: float = _unit("kg/m^3")
    poisson_ratio: float = _unit("-")
    gravity: float = _unit("m/s^2")
    elements: int = _unit("-")


@dataclass(frozen=True)
class BitRockConfig(Section):
    """Bit-rock interaction law (Eq. 17-18).

    Attributes
    ----------
    a1 : float
        m/s.
    a2 : float
        m/(N s).
    a3 : float
        m/rad.
    a4 : float
        N rad.
    a5 : float
        N m.
    regularization : float
        e of ``Z(w) = w / sqrt(w^2 + e^2)``, rad/s.
    """

    _name: ClassVar[str] = "bit_rock"

    a1: float = _unit("m/s")
    a2: float = _unit("m/(N s)")
    a3: float = _unit("m/rad")
    a4: float = _unit("N rad")
    a5: float = _unit("N m")
    regularization: float = _unit("rad/s")


@dataclass(frozen=True)
class DampingConfig(Section):
    """Rayleigh damping ``C = alpha M + beta (K + K_g)``.

    Attributes
    ----------
    alpha : float
        1/s.
    beta : float
        s.
    """

    _name: ClassVar[str] = "damping"

    alpha: float = _unit("1/s")
    beta: float = _unit("s")


@dataclass(frozen=True)
class ModelConfig(Section):
    """Discretisation of the dynamics (Eq. 24-26).

    Attributes
    ----------
    kind : {"reduced", "full"}
        Modal reduction or the full-order finite-element model.
    basis : {"free-free", "clamped-top"}
        The paper's free-free modes (rotation imposed by a Lagrange multiplier) or the
        top-clamped torsional modes (``theta = Omega t + theta_rel``).
    axial_modes : int
        Elastic axial modes kept (the rigid axial mode is always kept).
    torsional_modes : int
        Elastic torsional modes kept (free-free: plus the rigid torsional mode).
    """

    _name: ClassVar[str] = "model"

    kind: ModelKind = _unit("-")
    basis: Basis = _unit("-")
    axial_modes: int = _unit("-")
    torsional_modes: int = _unit("-")


@dataclass(frozen=True)
class IntegrationConfig(Section):
    """Newmark time integration and the metric window (SPEC section 3).

    Attributes
    ----------
    time_step : float
        Delta t, s.
    duration : float
        Simulated time T, s.
    window_start, window_end : float
        t0 and t1 of the metric window, s.
    history_interval : float
        Decimation of the stored time histories, s.
    newton_tolerance : float
        Relative tolerance on the two bit velocities, dimensionless.
    newton_max_iterations : int
        Newton iterations per step before the step fails.
    """

    _name: ClassVar[str] = "integration"

    time_step: float = _unit("s")
    duration: float = _unit("s")
    window_start: float = _unit("s")
    window_end: float = _unit("s")
    history_interval: float = _unit("s")
    newton_tolerance: float = _unit("-")
    newton_max_iterations: int = _unit("-")


@dataclass(frozen=True)
class FatigueConfig(Section):
    """Fatigue damage (Appendix C).

    Attributes
    ----------
    stress_concentration : float
        k_f, dimensionless.
    ultimate_strength : float
        Goodman's sigma_max, Pa.
    wohler_exponent : float
        b, dimensionless.
    wohler_coefficient : float
        c, MPa^b (the paper's units).
    reference_penetration : float
        p_r of Eq. 42, m.
    cycles : {"crossings", "revolutions", "rainflow"}
        How the number of cycles n is counted (SPEC section 5).
    hysteresis : float
        Crossing band as a fraction of sigma_a, dimensionless.
    """

    _name: ClassVar[str] = "fatigue"

    stress_concentration: float = _unit("-")
    ultimate_strength: float = _unit("Pa")
    wohler_exponent: float = _unit("-")
    wohler_coefficient: float = _unit("MPa^b")
    reference_penetration: float = _unit("m")
    cycles: CycleCount = _unit("-")
    hysteresis: float = _unit("-")


@dataclass(frozen=True)
class UncertaintyConfig(Section):
    """Dispersions of the SE+ germs (Eq. 29), dimensionless; 0 = deterministic.

    Attributes
    ----------
    mass, damping, stiffness : float
        delta_M, delta_C, delta_K of the reduced matrices.
    bit_rock : float
        delta_G of the bit-rock law.
    """

    _name: ClassVar[str] = "uncertainty"

    mass: float = _unit("-")
    damping: float = _unit("-")
    stiffness: float = _unit("-")
    bit_rock: float = _unit("-")


# --------------------------------------------------------------------------------------------
# Python-only sections (ranges checked here)


@dataclass(frozen=True)
class LimitsConfig(Section):
    """Constraints of the optimisation problems (Eq. 48-49).

    Attributes
    ----------
    stress_max : float
        Limit on the von Mises stress, MPa.
    damage_max : float
        Limit on the fatigue damage, dimensionless.
    stick_slip_max : float
        Limit on the stick-slip factor, dimensionless.
    risk : float
        P_risk in (0, 1): the chance constraints use the (1 - risk) quantile.
    confidence : float
        Level of the quantile confidence intervals, in (0, 1).
    """

    _name: ClassVar[str] = "limits"

    stress_max: float = _unit("MPa")
    damage_max: float = _unit("-")
    stick_slip_max: float = _unit("-")
    risk: float = _unit("-")
    confidence: float = _unit("-")

    def _check(self) -> None:
        check_range("limits.stress_max", self.stress_max, gt=0.0)
        check_range("limits.damage_max", self.damage_max, gt=0.0)
        check_range("limits.stick_slip_max", self.stick_slip_max, gt=0.0)
        check_range("limits.risk", self.risk, gt=0.0, lt=1.0)
        check_range("limits.confidence", self.confidence, gt=0.0, lt=1.0)


@dataclass(frozen=True)
class StudyConfig(Section):
    """The design grid and the Monte Carlo settings of a study (SPEC section 6).

    Attributes
    ----------
    rpm : tuple of float
        Top speeds omega_RPM of the grid, RPM.
    wob : tuple of float
        Weights on bit f_c of the grid, kN.
    samples : int
        Monte Carlo realizations per design point, >= 1.
    seed : int
        The study seed (realization j uses stream j of it), 0 <= seed < 2^64.
    refine : int
        Grid refinements around the best feasible point.
    common_random_numbers : bool
        The same realizations at every design point.
    deterministic_model : {"reduced", "full"}
        The model that decides the deterministic problem.
    escalate : {"none", "optimum", "all"}
        Which robust points a converged model decides (docs/study.md): ``"all"`` the points
        whose screening decision is not final (undecided or within the reduced model's error
        of a limit), ``"optimum"`` those of them that could still be the optimum, ``"none"``
        none (the paper's numerics).
    max_samples : int
        Adaptive sampling of undecided points up to this many realizations; 0 turns it off,
        otherwise it must be >= ``samples``.
    """

    _name: ClassVar[str] = "study"

    rpm: tuple[float, ...] = _unit("RPM")
    wob: tuple[float, ...] = _unit("kN")
    samples: int = _unit("-", minimum=1)
    seed: int = _unit("-")
    refine: int = _unit("-")
    common_random_numbers: bool = _unit("-")
    deterministic_model: ModelKind = _unit("-")
    escalate: Escalation = _unit("-")
    max_samples: int = _unit("-")

    def _check(self) -> None:
        for name in ("rpm", "wob"):
            values = getattr(self, name)
            if not values:
                raise InvalidParameterError(
                    f"study.{name} must not be empty: give at least one value > 0"
                )
            for i, v in enumerate(values):
                check_range(f"study.{name}[{i}]", v, gt=0.0)
        if self.max_samples != 0 and self.max_samples < self.samples:
            raise InvalidParameterError(
                f"study.max_samples: must be 0 (off) or >= study.samples = {self.samples}, "
                f"got {self.max_samples}"
            )


@dataclass(frozen=True)
class EnvelopeConfig(Section):
    """The operating envelope (``drillopt envelope``): its fine grid and its sampling.

    Attributes
    ----------
    rpm : tuple of float
        Top speeds of the envelope, RPM (one row of the envelope per speed).
    wob : tuple of float
        Weights on bit of the grid, kN, searched for the frontier at each speed.
    samples : int
        Realizations of the first round at every point, >= 1 (points far from every limit
        stop there).
    max_samples : int
        The most realizations a point gets while a quantile interval straddles a limit; 0
        turns sequential sampling off, otherwise it must be >= ``samples``.
    refine : int
        Bisection levels along the weight on bit between the deterministic frontier's
        bracketing points (deterministic runs only: cheap).
    refine_robust : int
        The same for the robust frontier (each new point is a Monte Carlo, often escalated).
    refine_robust_speeds : {"best", "all"}
        Where the robust frontier is bisected: ``"best"`` at the speeds whose envelope J (at
        ``wob_max``) reaches the J of the best point decided feasible, the speeds that can hold
        the best robust answer; ``"all"`` at every speed (each level then costs a Monte Carlo,
        usually of the full-order model, at every speed).
    futility : bool
        Stop a point's sequential sampling early when ``max_samples`` is predicted not to
        decide it (every straddling quantile interval, narrowed by ``sqrt(n / max_samples)``
        about its estimate, would still straddle its limit); the point stays undecided.
    """

    _name: ClassVar[str] = "envelope"

    rpm: tuple[float, ...] = _unit("RPM")
    wob: tuple[float, ...] = _unit("kN")
    samples: int = _unit("-", minimum=1)
    max_samples: int = _unit("-")
    refine: int = _unit("-")
    refine_robust: int = _unit("-")
    refine_robust_speeds: RefineSpeeds = _unit("-")
    futility: bool = _unit("-")

    def _check(self) -> None:
        for name in ("rpm", "wob"):
            values = getattr(self, name)
            if not values:
                raise InvalidParameterError(
                    f"envelope.{name} must not be empty: give at least one value > 0"
                )
            for i, v in enumerate(values):
                check_range(f"envelope.{name}[{i}]", v, gt=0.0)
        if self.max_samples != 0 and self.max_samples < self.samples:
            raise InvalidParameterError(
                f"envelope.max_samples: must be 0 (off) or >= envelope.samples = "
                f"{self.samples}, got {self.max_samples}"
            )


#: The section classes by table name, in file order (engine sections first).
SECTION_TYPES: dict[str, type[Section]] = {
    "string": StringConfig,
    "bit_rock": BitRockConfig,
    "damping": DampingConfig,
    "model": ModelConfig,
    "integration": IntegrationConfig,
    "fatigue": FatigueConfig,
    "uncertainty": UncertaintyConfig,
    "limits": LimitsConfig,
    "study": StudyConfig,
    "envelope": EnvelopeConfig,
}
