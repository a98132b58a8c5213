"""The plain-text summary of a study (what ``drillopt optimize`` prints)."""

from __future__ import annotations

import math
from typing import Any

from .results import PAPER_DETERMINISTIC, PAPER_ROBUST, PointResult, StudyResult

__all__ = ["fmt", "format_summary", "timings_line"]

_STATUS = {1: "yes", 0: "no", 2: "undecided"}


def fmt(x: Any, spec: str = ".4g") -> str:
    """A number for a table: ``"-"`` for None or NaN, ``"inf"``/``"-inf"``, else ``spec``."""
    if x is None:
        return "-"
    x = float(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return format(x, spec)


def timings_line(t: dict[str, float]) -> str:
    """``time: deterministic 1.2 s, ...``: the stages of a run's ``timings_s``."""
    stages = ("deterministic", "screening", "escalation", "outputs", "total")
    return "time: " + ", ".join(f"{k} {v:.1f} s" for k, v in t.items() if k in stages)


def _ci(v: tuple[float, float, float] | None, spec: str = ".3g") -> str:
    if v is None:
        return "-"
    return f"{fmt(v[0], spec)} [{fmt(v[1], spec)}, {fmt(v[2], spec)}]"


def _model(p: PointResult) -> str:
    d = p.decision
    if d is None or d.summary is None:
        return "-"
    if d.escalated:
        return f"{d.model}*"
    return "reduced" + ("~" if not d.final else "")


def format_summary(result: StudyResult) -> str:
    """A plain-text table of the points and the two optima (with the paper's values)."""
    cfg = result.config
    lim, st = cfg.limits, cfg.study
    robust = not result.deterministic_only
    lines = [
        f"drillopt study in {result.out}: {len(result.points)} points"
        + (
            f", {st.samples} realizations each"
            + (f" (up to {st.max_samples} where undecided)" if st.max_samples else "")
            + f", seed {st.seed}, "
            + ("common random numbers" if st.common_random_numbers else "seed + point index")
            if robust
            else " (deterministic only)"
        ),
        f"limits: von Mises <= {lim.stress_max:g} MPa, damage <= {lim.damage_max:g}, "
        f"stick-slip <= {lim.stick_slip_max:g}"
        + (
            f"; robust: {100 * (1 - lim.risk):g}% quantiles, {100 * lim.confidence:g}% CIs"
            if robust
            else ""
        ),
        f"deterministic problem decided by the {st.deterministic_model} model",
        "",
    ]
    head = f"{'rpm':>7} {'wob':>7} {'lvl':>3} | {'J_det':>9} {'sigma':>7} {'damage':>9} "
    head += f"{'ss':>6} {'det':>4} {'rom_d':>7}"
    if robust:
        head += (
            f" | {'J=E[R] [CI]':>31} {'sigma_q [CI]':>26} {'D_q [CI]':>28} "
            f"{'S_q [CI]':>24} {'robust':>9} {'model':>8} {'n':>4} {'fail':>4}"
        )
    lines.append(head)
    lines.append("-" * len(head))
    for p in result.points:
        d = p.deterministic or {}
        row = (
            f"{p.rpm:7g} {p.wob:7g} {p.level:3d} | {fmt(p.J_deterministic):>9} "
            f"{fmt(d.get('von_mises_max', math.nan), '.4g'):>7} "
            f"{fmt(d.get('fatigue_damage', math.nan), '.3g'):>9} "
            f"{fmt(d.get('stick_slip_factor', math.nan), '.3f'):>6} "
            f"{_STATUS.get(p.feasible_deterministic, '-'):>4} "
            f"{fmt(100 * p.rom_error.get('fatigue_damage', math.nan), '+.0f') + '%':>7}"
        )
        if robust:
            row += (
                f" | {_ci((p.J_robust, p.J_robust_low, p.J_robust_high), '.4g'):>31} "
                f"{_ci(p.quantiles.get('von_mises_max'), '.4g'):>26} "
                f"{_ci(p.quantiles.get('fatigue_damage')):>28} "
                f"{_ci(p.quantiles.get('stick_slip_factor')):>24} "
                f"{_STATUS.get(p.feasible_robust, '-'):>9} {_model(p):>8} {p.samples:>4} "
                f"{p.n_failed:>4}"
            )
        if p.deterministic_error:
            row += f"  (deterministic run failed: {p.deterministic_error})"
        lines.append(row)
    lines.append("")
    if robust:
        lines.append(
            "model: reduced = decided by the screening model (~: near a limit, not escalated "
            "because it cannot be the optimum); * = escalated, decided by that converged model; "
            "rom_d = the reduced model's damage error against the full-order model"
        )

    def opt_line(name: str, p: PointResult | None, j: float, paper: dict[str, float]) -> str:
        ref = f"(paper: {paper['rpm']:g} RPM / {paper['wob']:g} kN, J = {paper['J']:.3g} m/s)"
        if p is None:
            return f"{name} optimum: none - no point satisfies all constraints {ref}"
        return (
            f"{name} optimum: {p.rpm:g} RPM / {p.wob:g} kN, J = {j:.4g} m/s "
            f"({j * 3600:.2f} m/h) {ref}"
        )

    od = result.optimum_deterministic
    lines.append(
        opt_line("deterministic", od, od.J_deterministic if od else 0, PAPER_DETERMINISTIC)
    )
    if robust:
        orb = result.optimum_robust
        lines.append(opt_line("robust", orb, orb.J_robust if orb else 0, PAPER_ROBUST))
        und = result.undecided
        if und:
            lines.append(
                "undecided (a quantile CI straddles a limit; never chosen): "
                + ", ".join(f"{p.rpm:g}/{p.wob:g} ({p.samples} realizations)" for p in und)
            )
        cert = result.certificate
        if cert:
            flips = [c for c in cert if not c["agree"]]
            lines.append(
                f"statistical certificate: {len(cert)} point(s) decided by a converged model; "
                + (
                    "the screening model's decision differs at "
                    + ", ".join(f"{c['rpm']:g}/{c['wob']:g}" for c in flips)
                    if flips
                    else "the screening model's decision agrees at all of them"
                )
            )
    flips = result.rom_flips
    if flips:
        lines.append(
            "deterministic feasibility differs between the reduced and the full-order model at: "
            + ", ".join(f"{p.rpm:g}/{p.wob:g}" for p in flips)
        )
    failed = [p for p in result.points if p.n_failed]
    if failed:
        lines.append(
            "points with failed realizations (dropped from the estimates): "
            + ", ".join(f"{p.rpm:g}/{p.wob:g} ({p.n_failed})" for p in failed)
        )
    for n in result.notes:
        lines.append(f"note: {n}")
    t = result.timings
    if t:
        lines.append(
            "time: "
            + ", ".join(
                f"{k} {v:.1f} s"
                for k, v in t.items()
                if k in ("deterministic", "screening", "escalation", "outputs", "total")
            )  # fmt: skip
        )
    return "\n".join(lines)
