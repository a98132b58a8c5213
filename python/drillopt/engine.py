"""The public simulation API: one deterministic run, a Monte Carlo, and the reduced-model check.

Units of the public API: top speed ``rpm`` in rev/min, weight on bit ``wob`` (the paper's
initial reaction ``f_c``) in **kN**; metrics as listed in :data:`METRIC_UNITS` (stresses in
MPa, the rest SI). Histories are SI (stress in Pa, forces in N). The compiled engine
(:mod:`drillopt._core`) works in SI throughout.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from . import _core, robust
from .config import Config
from .units import HISTORY_UNITS, METRIC_UNITS

__all__ = [
    "HISTORY_UNITS",
    "METRIC_UNITS",
    "MonteCarloResult",
    "SimulationResult",
    "format_verify",
    "monte_carlo",
    "simulate",
    "verify",
]

_STRESS_KEYS = ("von_mises_max", "stress_amplitude", "stress_mean")
_MAX_WOB_KN = 10_000.0


def _check_point(rpm: float, wob: float) -> tuple[float, float]:
    """Validate the operating point before any computation; return ``(rpm, wob in N)``."""
    for name, value in (("rpm", rpm), ("wob", wob)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise _core.InvalidParameterError(f"{name}: must be a number, got {value!r}")
    rpm, wob = float(rpm), float(wob)
    if not (math.isfinite(rpm) and 0.0 < rpm <= 1000.0):
        raise _core.InvalidParameterError(f"rpm: must be in (0, 1000] rev/min, got {rpm}")
    if not (math.isfinite(wob) and 0.0 <= wob <= _MAX_WOB_KN):
        raise _core.InvalidParameterError(
            f"wob: must be in [0, {_MAX_WOB_KN:g}] kN (the weight on bit is in kN), got {wob}"
        )
    return rpm, wob * 1e3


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


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """One deterministic run.

    ``metrics``: dict of floats (units in :data:`METRIC_UNITS`); ``history``: dict of numpy
    arrays sampled every ``integration.history_interval`` (units in :data:`HISTORY_UNITS`;
    ``weight_on_bit`` is the bit force ``f_bit``, negative in compression).
    """

    rpm: float
    wob: float
    metrics: dict[str, float]
    history: dict[str, np.ndarray]
    config: Config


def simulate(rpm: float, wob: float, config: Config | None = None) -> SimulationResult:
    """Simulate the deterministic drill-string at top speed ``rpm`` (rev/min) and weight on
    bit ``wob`` (kN); the uncertainty section of ``config`` is ignored.

    >>> r = simulate(rpm=100, wob=100)  # doctest: +SKIP
    >>> r.metrics["rate_of_penetration"]  # m/s  # doctest: +SKIP
    """
    cfg = _config(config)
    rpm_f, wob_n = _check_point(rpm, wob)
    metrics, history = _core.simulate(cfg.engine_json(), rpm_f, wob_n)
    return SimulationResult(
        rpm=rpm_f,
        wob=float(wob),
        metrics=_public_metrics(metrics),
        history=dict(history),
        config=cfg,
    )


@dataclasses.dataclass(frozen=True)
class MonteCarloResult:
    """Realizations ``first .. first + samples`` of the stochastic model at one point.

    ``metrics``: dict of float arrays (one entry per realization, NaN where it failed);
    ``ok``: bool array; ``failures``: ``(index, seed, message)`` of each failed realization;
    ``summary``: ``J = E[R]`` and the ``1 - risk`` quantiles of the constrained quantities with
    confidence intervals and their status (see :func:`drillopt.robust.summarize`);
    ``bit_speed_time`` / ``bit_speed``: the decimated bit speed (rad/s) of the first
    ``keep_bit_speed`` realizations (Fig. 12).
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
) -> MonteCarloResult:
    """Run ``samples`` realizations of the stochastic model (SE+ germs on the reduced mass,
    damping and stiffness and on the bit-rock law, dispersions from ``config.uncertainty``) at
    ``rpm`` (rev/min) and ``wob`` (kN).

    Realization ``j`` (``first <= j < first + samples``) draws from its own stream of the
    study ``seed``: results are identical whatever ``threads`` (default: all cores) and however
    a study is split into chunks. ``progress(done)`` is called about every 0.1 s from the
    calling thread. Ctrl-C stops the run within a second (``KeyboardInterrupt``).
    """
    cfg = _config(config)
    rpm_f, wob_n = _check_point(rpm, wob)
    for name, value, lo in (("samples", samples, 1), ("seed", seed, 0), ("first", first, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
            raise _core.InvalidParameterError(f"{name}: must be an integer >= {lo}, got {value!r}")
    if seed >= 2**64:
        raise _core.InvalidParameterError(f"seed: must be < 2**64, got {seed}")
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1
    ):
        raise _core.InvalidParameterError(
            f"threads: must be an integer >= 1 or None, got {threads!r}"
        )
    raw = _core.monte_carlo(
        cfg.engine_json(),
        rpm_f,
        wob_n,
        int(first),
        int(samples),
        int(seed),
        None if threads is None else int(threads),
        progress,
        int(keep_bit_speed),
    )
    metrics = {k: np.asarray(v, dtype=float) for k, v in raw["metrics"].items()}
    for k in _STRESS_KEYS:
        metrics[k] = metrics[k] * 1e-6
    ok = np.asarray(raw["ok"], dtype=bool)
    failures = [(int(i), int(seed), str(msg)) for i, msg in raw["failed"]]
    summary = robust.summarize(metrics, ok, cfg.limits)
    return MonteCarloResult(
        rpm=rpm_f,
        wob=float(wob),
        seed=int(seed),
        first=int(first),
        samples=int(samples),
        metrics=metrics,
        ok=ok,
        failures=failures,
        summary=summary,
        bit_speed_time=np.asarray(raw["time"], dtype=float),
        bit_speed=np.asarray(raw["bit_speed"], dtype=float),
        config=cfg,
    )


# ---------------------------------------------------------------------------------------------
# verification of the reduced model against the full-order model

#: Metrics compared by :func:`verify`; the first four decide the default reduced model.
VERIFY_KEYS: tuple[str, ...] = (
    "rate_of_penetration",
    "stick_slip_factor",
    "stress_amplitude",
    "von_mises_max",
    "stress_mean",
    "fatigue_damage",
)
DECISIVE_KEYS: tuple[str, ...] = VERIFY_KEYS[:4]


def _relative_errors(m: dict[str, float], ref: dict[str, float]) -> dict[str, float]:
    return {k: (m[k] - ref[k]) / abs(ref[k]) if ref[k] != 0 else math.nan for k in VERIFY_KEYS}


def verify(
    rpm: float = 100.0,
    wob: float = 100.0,
    config: Config | None = None,
    *,
    modes: Sequence[tuple[int, int]] = ((4, 7), (6, 12), (10, 20), (20, 40)),
    bases: Iterable[str] = ("free-free", "clamped-top"),
    time_steps: Sequence[float] = (2e-3, 1e-3, 5e-4),
) -> dict[str, Any]:
    """Compare the reduced model of ``config`` with the full-order model at ``(rpm, wob)``.

    Returns a dict with ``reference`` (full-order metrics), ``model`` (the config's reduced
    model and its relative errors), ``modes`` (a mode-count table over ``bases``) and
    ``time_steps`` (the config's model at each ``Δt``, with the change from the finest).
    """
    cfg = _config(config)
    full_cfg = cfg.replace(**{"model.kind": "full"})
    t0 = time.perf_counter()
    ref = simulate(rpm, wob, full_cfg).metrics
    model_cfg = cfg.replace(**{"model.kind": "reduced"})
    own = simulate(rpm, wob, model_cfg).metrics
    rows = []
    for basis in bases:
        for ax, tor in modes:
            c = cfg.replace(
                **{
                    "model.kind": "reduced",
                    "model.basis": basis,
                    "model.axial_modes": ax,
                    "model.torsional_modes": tor,
                }
            )
            m = simulate(rpm, wob, c).metrics
            rows.append(
                {
                    "basis": basis,
                    "axial_modes": ax,
                    "torsional_modes": tor,
                    "errors": _relative_errors(m, ref),
                    "wall_time_s": m["wall_time_s"],
                }
            )
    steps = []
    finest = None
    for dt in sorted(time_steps):
        c = model_cfg.replace(**{"integration.time_step": float(dt)})
        m = simulate(rpm, wob, c).metrics
        if finest is None:
            finest = m
        steps.append({"time_step": float(dt), "metrics": m})
    for s in steps:
        s["change"] = _relative_errors(s["metrics"], finest)
    errors = _relative_errors(own, ref)
    return {
        "rpm": float(rpm),
        "wob": float(wob),
        "ok": all(abs(errors[k]) <= 0.01 for k in DECISIVE_KEYS),
        "reference": ref,
        "model": {
            "basis": cfg.model.basis,
            "axial_modes": cfg.model.axial_modes,
            "torsional_modes": cfg.model.torsional_modes,
            "metrics": own,
            "errors": errors,
        },
        "modes": rows,
        "time_steps": steps,
        "wall_time_s": time.perf_counter() - t0,
    }


def _pct(x: float) -> str:
    return f"{100 * x:+7.2f}%"


def format_verify(report: dict[str, Any]) -> str:
    """A plain-text rendering of :func:`verify`'s report (Markdown-compatible tables)."""
    ref = report["reference"]
    own = report["model"]
    heads = " | ".join(f"{k}" for k in VERIFY_KEYS)
    lines = [
        f"Reduced model vs full-order model at {report['rpm']:g} RPM, {report['wob']:g} kN",
        "",
        "| metric | full order | reduced | error |",
        "| --- | --- | --- | --- |",
    ]
    for k in VERIFY_KEYS:
        lines.append(
            f"| {k} ({METRIC_UNITS[k]}) | {ref[k]:.5g} | {own['metrics'][k]:.5g} |"
            f" {_pct(own['errors'][k])} |"
        )
    worst = max(abs(own["errors"][k]) for k in DECISIVE_KEYS)
    lines += [
        "",
        f"model: {own['basis']}, {own['axial_modes']} axial + {own['torsional_modes']} torsional"
        f" elastic modes; largest error on {', '.join(DECISIVE_KEYS)}: {100 * worst:.2f}%"
        f" ({'within' if worst <= 0.01 else 'OUTSIDE'} 1 %)",
        "",
        "Mode-count convergence (relative error against the full-order model):",
        "",
        f"| basis | axial | torsional | {heads} | wall (s) |",
        "| --- | --- | --- | " + " | ".join("---" for _ in VERIFY_KEYS) + " | --- |",
    ]
    for r in report["modes"]:
        errs = " | ".join(_pct(r["errors"][k]) for k in VERIFY_KEYS)
        lines.append(
            f"| {r['basis']} | {r['axial_modes']} | {r['torsional_modes']} | {errs} |"
            f" {r['wall_time_s']:.3f} |"
        )
    lines += [
        "",
        "Time-step convergence of the configured model (change against the finest step):",
        "",
        f"| time step (s) | {heads} |",
        "| --- | " + " | ".join("---" for _ in VERIFY_KEYS) + " |",
    ]
    for s in report["time_steps"]:
        errs = " | ".join(_pct(s["change"][k]) for k in VERIFY_KEYS)
        lines.append(f"| {s['time_step']:g} | {errs} |")
    return "\n".join(lines)
