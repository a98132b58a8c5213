"""The reduced model checked against the full-order model (``drillopt verify``).

At one operating point, :func:`verify` runs the full-order model (the reference), the
configured reduced model, a table of mode counts over both bases, and the configured model at
several time steps; :func:`format_verify` renders the report as Markdown tables. The default
preset's claim (within 1 % of the full-order model on the first four :data:`VERIFY_KEYS` at
100 RPM / 100 kN) is what ``ok`` says. Needs the compiled engine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from typing import Any

from drillopt.api import _config, simulate
from drillopt.config import Config
from drillopt.units import METRIC_UNITS

__all__ = ["DECISIVE_KEYS", "VERIFY_KEYS", "format_verify", "verify"]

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
        assert finest is not None  # time_steps is not empty
        s["change"] = _relative_errors(s["metrics"], finest)  # type: ignore[arg-type]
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
