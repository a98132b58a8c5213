"""The public simulation API: one deterministic run (or the runs at several top speeds) and a
Monte Carlo at one operating point.

Units of the public API: top speed ``rpm`` in rev/min, weight on bit ``wob`` (the paper's
initial reaction ``f_c``) in **kN**; metrics as listed in :data:`METRIC_UNITS` (stresses in
MPa, the rest SI). Histories are SI (stress in Pa, forces in N). The compiled engine
(:mod:`drillopt._core`) works in SI throughout; it is imported when a function needs it, so
this module imports without it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from drillopt import robust
from drillopt._json import dumps
from drillopt._version import version
from drillopt.config import Config
from drillopt.errors import DrillError, InvalidParameterError
from drillopt.units import (
    HISTORY_LONG_NAMES,
    HISTORY_UNITS,
    METRIC_LONG_NAMES,
    METRIC_UNITS,
    cf_units,
)

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "HISTORY_UNITS",
    "MAX_RPM",
    "MAX_WOB_KN",
    "METRIC_UNITS",
    "MonteCarloResult",
    "SimulationResult",
    "check_int",
    "check_operating_point",
    "core",
    "monte_carlo",
    "provenance",
    "simulate",
    "simulate_speeds",
]

#: The operating points the engine accepts: ``0 < rpm <= MAX_RPM`` rev/min and
#: ``0 <= wob <= MAX_WOB_KN`` kN (the engine's own contract is the same range in N).
MAX_RPM = 1000.0
MAX_WOB_KN = 10_000.0

_STRESS_KEYS = ("von_mises_max", "stress_amplitude", "stress_mean")
#: Dataset names of the history arrays that differ from their keys (``rate_of_penetration``
#: is the metric R; the history is the instantaneous axial velocity of the bit).
_HISTORY_NAMES = {"rate_of_penetration": "bit_velocity"}


def core() -> ModuleType:
    """The compiled engine :mod:`drillopt._core`, or ImportError saying how to build it."""
    try:
        from drillopt import _core
    except ImportError as exc:
        raise ImportError(
            f"drillopt._core (the compiled engine) cannot be imported ({exc}); build it with "
            "`pip install .` or `maturin develop --release`",
            name="drillopt._core",
        ) from exc
    return _core


def provenance(engine: ModuleType | None = None) -> dict[str, str]:
    """``{"drillopt_version", "kernel"}``: the version and the instruction-set kernel of the
    engine (``drillopt._core.kernel()`` where the engine has it, else ``"unknown"``)."""
    engine = core() if engine is None else engine
    kernel = getattr(engine, "kernel", None)
    return {
        "drillopt_version": version(),
        "kernel": str(kernel()) if callable(kernel) else "unknown",
    }


def check_operating_point(rpm: object, wob: object) -> tuple[float, float]:
    """The one check of an operating point, before any computation.

    Parameters
    ----------
    rpm : float
        Top speed omega_RPM, rev/min, in ``(0, MAX_RPM]``.
    wob : float
        Weight on bit f_c, **kN**, in ``[0, MAX_WOB_KN]``.

    Returns
    -------
    (float, float)
        ``(rpm, wob)`` as floats, same units.

    Raises
    ------
    InvalidParameterError
        Naming ``rpm`` or ``wob``, the allowed range and its unit.
    """
    for name, value in (("rpm", rpm), ("wob", wob)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise InvalidParameterError(f"{name}: must be a number, got {value!r}")
    rpm_f, wob_f = float(rpm), float(wob)  # type: ignore[arg-type]
    if not (math.isfinite(rpm_f) and 0.0 < rpm_f <= MAX_RPM):
        raise InvalidParameterError(f"rpm: must be in (0, {MAX_RPM:g}] rev/min, got {rpm_f}")
    if not (math.isfinite(wob_f) and 0.0 <= wob_f <= MAX_WOB_KN):
        raise InvalidParameterError(
            f"wob: must be in [0, {MAX_WOB_KN:g}] kN (the weight on bit is in kN), got {wob_f}"
        )
    return rpm_f, wob_f


def check_int(name: str, value: object, lo: int) -> int:
    """``value`` as an int, or InvalidParameterError naming ``name`` and the allowed range
    (an integer ``lo <= value < 2^64``)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise InvalidParameterError(f"{name}: must be an integer >= {lo}, got {value!r}")
    if value >= 2**64:
        raise InvalidParameterError(f"{name}: must be an integer < 2^64, got {value!r}")
    return int(value)


def _config(config: Config | None) -> Config:
    if config is None:
        return Config.default()
    if not isinstance(config, Config):
        raise TypeError(f"config: expected a drillopt.Config, got {type(config).__name__}")
    return config


def _public_metrics(raw: dict[str, float]) -> dict[str, float]:
    out = {k: float(v) for k, v in raw.items()}
    for k in _STRESS_KEYS:
        out[k] = out[k] * 1e-6
    return out


def _var(dims: Any, values: Any, unit: str, long_name: str) -> tuple[Any, Any, dict[str, str]]:
    return (dims, values, {"units": cf_units(unit), "long_name": long_name})


def _metric_var(dims: Any, key: str, values: Any) -> tuple[Any, Any, dict[str, str]]:
    return _var(dims, values, METRIC_UNITS.get(key, "1"), METRIC_LONG_NAMES.get(key, key))


def _point_attrs(rpm: float, wob: float, config: Config, prov: dict[str, str]) -> dict[str, Any]:
    return {
        "rpm": rpm,
        "rpm_units": "rev/min",
        "wob": wob,
        "wob_units": "kN",
        **prov,
        "config_toml": config.to_toml_str(),
    }


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """One deterministic run.

    Attributes
    ----------
    rpm, wob : float
        The operating point, rev/min and kN.
    metrics : dict of str to float
        Units in :data:`METRIC_UNITS`.
    history : dict of str to ndarray
        Sampled every ``integration.history_interval``, units in :data:`HISTORY_UNITS`
        (``weight_on_bit`` is the bit force ``f_bit``, negative in compression).
    config : Config
        The configuration of the run.
    provenance : dict of str to str
        ``drillopt_version`` and the engine's ``kernel``.
    """

    rpm: float
    wob: float
    metrics: dict[str, float]
    history: dict[str, np.ndarray]
    config: Config
    provenance: dict[str, str] = dataclasses.field(default_factory=dict)

    def to_xarray(self) -> xr.Dataset:
        """The run as a labelled :class:`xarray.Dataset`.

        The histories are variables on the ``time`` coordinate (s); the instantaneous axial
        velocity of the bit is ``bit_velocity`` (the name ``rate_of_penetration`` is the metric
        R). Every metric is a scalar variable named by its key. Every variable has ``units``
        (CF spelling, ``"1"`` for dimensionless) and ``long_name``; the attributes give the
        operating point, the drillopt version, the kernel and the configuration (TOML).
        """
        import xarray as xr

        data_vars: dict[str, Any] = {}
        for key, values in self.history.items():
            if key == "time":
                continue
            data_vars[_HISTORY_NAMES.get(key, key)] = _var(
                "time", np.asarray(values), HISTORY_UNITS[key], HISTORY_LONG_NAMES[key]
            )
        for key, value in self.metrics.items():
            data_vars[key] = _metric_var((), key, value)
        coords = {"time": _var("time", np.asarray(self.history["time"]), "s", "time")}
        attrs = _point_attrs(self.rpm, self.wob, self.config, self.provenance)
        return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def simulate(rpm: float, wob: float, config: Config | None = None) -> SimulationResult:
    """Simulate the deterministic drill string at one operating point.

    Parameters
    ----------
    rpm : float
        Top speed, rev/min.
    wob : float
        Weight on bit f_c, kN.
    config : Config, optional
        Default: ``Config.default()``. Its ``uncertainty`` section is ignored.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InvalidParameterError
        Before any computation, for a bad operating point or configuration.
    ConvergenceError
        When a time step does not converge.

    Examples
    --------
    >>> r = simulate(rpm=100, wob=100)  # doctest: +SKIP
    >>> r.metrics["rate_of_penetration"]  # m/s  # doctest: +SKIP
    """
    cfg = _config(config)
    rpm_f, wob_kn = check_operating_point(rpm, wob)
    engine = core()
    metrics, history = engine.simulate(cfg.engine_json(), rpm_f, wob_kn * 1e3)
    return SimulationResult(
        rpm=rpm_f,
        wob=wob_kn,
        metrics=_public_metrics(metrics),
        history=dict(history),
        config=cfg,
        provenance=provenance(engine),
    )


def simulate_speeds(
    rpms: Sequence[float],
    wob: float,
    config: Config | None = None,
    *,
    errors: str = "raise",
) -> list[SimulationResult | DrillError]:
    """The deterministic runs at several top speeds and one weight on bit.

    The results of ``[simulate(rpm, wob, config) for rpm in rpms]``, bit for bit. The
    full-order model (``model.kind = "full"``) shares its step between the speeds of one
    weight on bit and runs up to eight of them side by side in one loop (with AVX2 about half
    the time per run of a run alone); a reduced model runs them one after the other.

    Parameters
    ----------
    rpms : sequence of float
        Top speeds, rev/min, each in ``(0, MAX_RPM]``.
    wob : float
        Weight on bit f_c, kN.
    config : Config, optional
        Default: ``Config.default()``.
    errors : {"raise", "return"}
        ``"raise"``: raise the error of the first speed whose run failed (after every run);
        ``"return"``: put it in that speed's place in the list.

    Returns
    -------
    list of SimulationResult (or DrillError with ``errors="return"``), in the order of ``rpms``.

    Raises
    ------
    InvalidParameterError
        Before any computation, for a bad operating point, configuration or ``errors``.
    """
    if errors not in ("raise", "return"):
        raise InvalidParameterError(f"errors: one of 'raise', 'return', got {errors!r}")
    if isinstance(rpms, (str, bytes)) or not isinstance(rpms, Sequence | np.ndarray):
        raise InvalidParameterError(
            f"rpms: must be a sequence of top speeds in rev/min, got {type(rpms).__name__}"
        )
    cfg = _config(config)
    points = [check_operating_point(rpm, wob) for rpm in rpms]
    if not points:
        return []
    wob_kn = points[0][1]
    engine = core()
    prov = provenance(engine)
    runs = engine.simulate_speeds(cfg.engine_json(), [r for r, _ in points], wob_kn * 1e3)
    out: list[SimulationResult | DrillError] = []
    for (rpm_f, _), run in zip(points, runs, strict=True):
        if isinstance(run, BaseException):
            if errors == "raise" or not isinstance(run, DrillError):  # e.g. KeyboardInterrupt
                raise run
            out.append(run)
            continue
        metrics, history = run
        out.append(
            SimulationResult(
                rpm=rpm_f, wob=wob_kn, metrics=_public_metrics(metrics), history=dict(history),
                config=cfg, provenance=prov,
            )
        )  # fmt: skip
    return out


@dataclasses.dataclass(frozen=True)
class MonteCarloResult:
    """Realizations ``first .. first + samples`` of the stochastic model at one point.

    Attributes
    ----------
    rpm, wob : float
        The operating point, rev/min and kN.
    seed, first, samples : int
        The study seed and the realizations run.
    metrics : dict of str to ndarray
        One entry per realization (NaN where it failed), units in :data:`METRIC_UNITS`.
    ok : ndarray of bool
        Which realizations succeeded.
    failures : list of (int, int, str)
        ``(index, seed, message)`` of each failed realization.
    summary : dict
        ``J = E[R]`` and the ``1 - risk`` quantiles of the constrained quantities with
        confidence intervals and their status (:func:`drillopt.robust.summarize`).
    bit_speed_time, bit_speed : ndarray
        The decimated bit speed (rad/s) of the first ``keep_bit_speed`` realizations
        (Fig. 12), ``(nt,)`` and ``(k, nt)``.
    config : Config
    provenance : dict of str to str
        ``drillopt_version`` and the engine's ``kernel``.
    """

    rpm: float
    wob: float
    seed: int
    first: int
    samples: int
    metrics: dict[str, np.ndarray]
    ok: np.ndarray
    failures: list[tuple[int, int, str]]
    summary: dict[str, Any]
    bit_speed_time: np.ndarray
    bit_speed: np.ndarray
    config: Config
    provenance: dict[str, str] = dataclasses.field(default_factory=dict)

    def to_xarray(self) -> xr.Dataset:
        """The realizations as a labelled :class:`xarray.Dataset`.

        Dimension ``realization`` (the realization indices ``first .. first + samples``):
        one variable per metric and the ``ok`` mask. The kept bit speeds, if any, are
        ``bit_speed`` on ``(kept_realization, time)``. Every variable has ``units`` and
        ``long_name``. Attributes: the operating point, ``seed``, the drillopt version, the
        kernel, the configuration (TOML), ``summary`` and ``failures`` as JSON text (read them
        with ``json.loads``; NaN and infinite bounds are ``null``).
        """
        import xarray as xr

        index = np.arange(self.first, self.first + self.samples, dtype=np.int64)
        data_vars: dict[str, Any] = {
            key: _metric_var("realization", key, np.asarray(v)) for key, v in self.metrics.items()
        }
        data_vars["ok"] = _var("realization", np.asarray(self.ok), "1", "realization succeeded")
        coords: dict[str, Any] = {
            "realization": _var("realization", index, "1", "realization index (RNG stream)")
        }
        bs = np.asarray(self.bit_speed)
        if bs.size:
            kept = index[: bs.shape[0]]
            coords["kept_realization"] = _var("kept_realization", kept, "1", "realization index")
            coords["time"] = _var("time", np.asarray(self.bit_speed_time), "s", "time")
            data_vars["bit_speed"] = _var(
                ("kept_realization", "time"), bs, "rad/s", HISTORY_LONG_NAMES["bit_speed"]
            )
        attrs = _point_attrs(self.rpm, self.wob, self.config, self.provenance)
        attrs.update(
            seed=str(self.seed),
            first=self.first,
            samples=self.samples,
            summary=dumps(self.summary),
            failures=dumps(self.failures),
        )
        return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def monte_carlo(
    rpm: float,
    wob: float,
    samples: int,
    seed: int,
    config: Config | None = None,
    threads: int | None = None,
    progress: Callable[[int], None] | None = None,
    first: int = 0,
    keep_bit_speed: int = 0,
    max_samples: int = 0,
    displacement_norm: bool = True,
) -> MonteCarloResult:
    """Run realizations of the stochastic model at one operating point.

    SE+ germs act on the reduced mass, damping and stiffness and on the bit-rock law, with the
    dispersions of ``config.uncertainty``. Realization ``j`` (``first <= j < first +
    samples``) draws from its own stream of the study ``seed``: results are identical whatever
    ``threads`` and however a study is split into chunks.

    Parameters
    ----------
    rpm : float
        Top speed, rev/min.
    wob : float
        Weight on bit f_c, kN.
    samples : int
        Number of realizations, >= 1.
    seed : int
        Study seed, ``0 <= seed < 2^64``.
    config : Config, optional
        Default: ``Config.default()``.
    threads : int, optional
        Worker threads (default: all cores).
    progress : callable, optional
        ``progress(done)``, called about every 0.1 s from the calling thread.
    first : int
        Index of the first realization.
    keep_bit_speed : int
        Keep the bit speed history of this many realizations (Fig. 12).
    max_samples : int
        Adaptive sampling (0: off): while a chance constraint's quantile interval straddles
        its limit (``config.limits``), run more realizations in doubling rounds
        (:func:`drillopt.robust.sample_schedule`) up to ``max_samples`` in all. The result
        holds every realization run; ``samples`` is their number.
    displacement_norm : bool
        Compute ``displacement_norm_integral`` (m^2 s + rad^2 s, the paper's conv(n_s),
        Fig. 11). With False that metric is NaN and not computed (about a fifth of a
        30 + 60-mode realization, a few percent of a 19-mode one); every other metric has
        the same bits.

    Returns
    -------
    MonteCarloResult

    Notes
    -----
    Ctrl-C stops the run within a second (``KeyboardInterrupt``).
    """
    cfg = _config(config)
    rpm_f, wob_kn = check_operating_point(rpm, wob)
    samples = check_int("samples", samples, 1)
    seed = check_int("seed", seed, 0)
    first = check_int("first", first, 0)
    keep = check_int("keep_bit_speed", keep_bit_speed, 0)
    if threads is not None:
        threads = check_int("threads", threads, 1)
    max_samples = check_int("max_samples", max_samples, 0)
    if not isinstance(displacement_norm, (bool, np.bool_)):
        raise InvalidParameterError(
            f"displacement_norm: must be True or False, got {displacement_norm!r}"
        )
    try:
        sizes = robust.sample_schedule(samples, max_samples)
    except ValueError:
        raise InvalidParameterError(
            f"max_samples: must be 0 (off) or >= samples ({samples}), got {max_samples}"
        ) from None
    engine = core()
    params = cfg.engine_json()
    parts: list[dict[str, Any]] = []
    done = 0
    for n in sizes:
        if parts:
            summary = robust.summarize(*_merge_parts(parts)[:2], cfg.limits)
            if robust.is_decided(summary["feasible"]):
                break

        def report(k: int, base: int = done) -> None:
            if progress is not None:
                progress(base + int(k))

        parts.append(
            engine.monte_carlo(
                params, rpm_f, wob_kn * 1e3, first + done, n - done, seed, threads,
                None if progress is None else report, keep if not parts else 0,
                bool(displacement_norm),
            )
        )  # fmt: skip
        done = n
    metrics, ok, raw = _merge_parts(parts)
    samples = int(ok.size)
    failures = [(int(i), seed, str(msg)) for i, msg in raw["failed"]]
    return MonteCarloResult(
        rpm=rpm_f,
        wob=wob_kn,
        seed=seed,
        first=first,
        samples=samples,
        metrics=metrics,
        ok=ok,
        failures=failures,
        summary=robust.summarize(metrics, ok, cfg.limits),
        bit_speed_time=np.asarray(raw["time"], dtype=float),
        bit_speed=np.asarray(raw["bit_speed"], dtype=float),
        config=cfg,
        provenance=provenance(engine),
    )


def _merge_parts(parts: list[dict[str, Any]]):
    """The engine's chunks of one point, in order: ``(metrics in public units, ok, first
    chunk's raw dict with the failures of all)``."""
    metrics = {
        k: np.concatenate([np.asarray(p["metrics"][k], dtype=float) for p in parts])
        for k in parts[0]["metrics"]
    }
    for k in _STRESS_KEYS:
        metrics[k] = metrics[k] * 1e-6
    ok = np.concatenate([np.asarray(p["ok"], dtype=bool) for p in parts])
    raw = dict(parts[0], failed=[f for p in parts for f in p["failed"]])
    return metrics, ok, raw
