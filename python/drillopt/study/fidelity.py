"""How much a study's answers depend on the model order, and where a decision must be left to
a converged model (issue "Trustworthy answers"; docs/verification.md).

Three certificates, from the cheapest:

1. **Mean-model certificate** (every point): the relative error of the reduced model's
   deterministic run against the full-order run, :func:`rom_error`, for the rate of
   penetration, the stick-slip factor, the maximum and alternating stress, the damage and the
   cycle count.
2. **Statistical certificate** (decisive points): the robust decision of the fast screening
   model is compared with the one of a converged model (:func:`compare`). A screening decision
   is *final* when every constraint's quantile interval clears its limit by a margin larger
   than the reduced model's error there (:func:`screening_verdict`); a point that is not final
   and could still be the optimum is decided by the converged model instead.
3. **Sample adequacy**: a point whose quantile interval straddles a limit gets more
   realizations, in doubling rounds (:func:`drillopt.robust.sample_schedule`).

The converged model is the full-order model with the random bit-rock law where the structural
dispersions are measured to be negligible (:func:`structural_effect`): the nonparametric
structural germs act on reduced matrices only, so the full-order model cannot carry them.
Where they are not negligible, the basis is doubled until two successive orders agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from drillopt.robust import (
    CONSTRAINT_NAMES,
    FEASIBLE,
    INFEASIBLE,
    OBJECTIVE,
    UNDECIDED,
    limits_of,
)

__all__ = [
    "MARGIN_FACTOR",
    "MARGIN_FLOOR",
    "ROM_ERROR_METRICS",
    "compare",
    "margins",
    "rom_error",
    "screening_verdict",
    "structural_effect",
]

#: Metrics of the mean-model certificate (keys of ``drillopt simulate --json``).
ROM_ERROR_METRICS: tuple[str, ...] = (
    "rate_of_penetration",
    "stick_slip_factor",
    "von_mises_max",
    "stress_amplitude",
    "fatigue_damage",
    "fatigue_cycles",
)

#: A screening decision must clear each limit by at least this relative margin ...
MARGIN_FLOOR = 0.05
#: ... and by this many times the reduced model's mean-model error on that metric.
MARGIN_FACTOR = 2.0


def rom_error(reduced: Mapping[str, float] | None, full: Mapping[str, float] | None):
    """``{metric: (reduced - full) / |full|}`` over :data:`ROM_ERROR_METRICS` (NaN where a run
    failed or the reference is zero)."""
    out: dict[str, float] = {}
    for k in ROM_ERROR_METRICS:
        try:
            r, f = float(reduced[k]), float(full[k])  # type: ignore[index]
        except (TypeError, KeyError):
            out[k] = math.nan
            continue
        out[k] = (r - f) / abs(f) if f != 0 and math.isfinite(f) else math.nan
    return out


def margins(errors: Mapping[str, float]) -> dict[str, float]:
    """The relative margin each constraint's screening decision must clear:
    ``max(MARGIN_FLOOR, MARGIN_FACTOR |error|)`` (infinite where the error is unknown)."""
    out = {}
    for c in CONSTRAINT_NAMES:
        e = float(errors.get(c, math.nan))
        out[c] = math.inf if math.isnan(e) else max(MARGIN_FLOOR, MARGIN_FACTOR * abs(e))
    return out


def screening_verdict(
    summary: Mapping[str, Any], errors: Mapping[str, float], limits: Any
) -> tuple[bool, str]:
    """Whether the screening model's robust decision at a point is final, and why.

    Final *infeasible*: one constraint's interval lies above its limit even when the interval
    is moved down by the margin (``low (1 - m) > limit``). Final *feasible*: every interval
    lies below its limit even when moved up by the margin (``high (1 + m) <= limit``). The
    margin ``m`` (see :func:`margins`) covers the reduced model's error at the point: a
    decision that a model error of that size could flip is not final. Returns
    ``(final, reason)`` with reason ``"final"``, ``"undecided"`` or ``"near a limit"``.
    """
    lim = limits_of(limits)
    m = margins(errors)
    q = summary["quantiles"]
    for c in CONSTRAINT_NAMES:
        if q[c]["status"] == INFEASIBLE and q[c]["low"] * (1.0 - m[c]) > lim[c]:
            return True, "final"
    if all(
        q[c]["status"] == FEASIBLE and q[c]["high"] * (1.0 + m[c]) <= lim[c]
        for c in CONSTRAINT_NAMES
    ):
        return True, "final"
    return False, "undecided" if summary["feasible"] == UNDECIDED else "near a limit"


def _estimates(s: Mapping[str, Any]) -> dict[str, tuple[float, float, float]]:
    out = {OBJECTIVE: (s["J"]["value"], s["J"]["low"], s["J"]["high"])}
    for c in CONSTRAINT_NAMES:
        q = s["quantiles"][c]
        out[c] = (q["value"], q["low"], q["high"])
    return out


def _inside(x: float, lo: float, hi: float) -> bool:
    return not math.isnan(x) and not math.isnan(lo) and not math.isnan(hi) and lo <= x <= hi


def _overlap(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    """Whether two confidence intervals ``(value, low, high)`` overlap (a missing bound is
    infinite; an interval without data overlaps nothing)."""
    if math.isnan(a[0]) or math.isnan(b[0]):
        return False

    def lo(x: tuple[float, float, float]) -> float:
        return -math.inf if math.isnan(x[1]) else x[1]

    def hi(x: tuple[float, float, float]) -> float:
        return math.inf if math.isnan(x[2]) else x[2]

    return lo(a) <= hi(b) and lo(b) <= hi(a)


def compare(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    """Two models' robust summaries at one point: ``agree`` (the same decision), ``overlap``
    (for J and every quantile the two confidence intervals overlap: the estimates do not move
    beyond their sampling error), ``within_ci`` (stricter: each model's values lie inside the
    other's intervals), and the values compared."""
    ea, eb = _estimates(a), _estimates(b)
    within = all(_inside(ea[k][0], *eb[k][1:]) and _inside(eb[k][0], *ea[k][1:]) for k in ea)
    return {
        "agree": bool(a["feasible"] == b["feasible"]),
        "overlap": bool(all(_overlap(ea[k], eb[k]) for k in ea)),
        "within_ci": bool(within),
        "values": {k: {"a": list(ea[k]), "b": list(eb[k])} for k in ea},
    }


def structural_effect(every: Mapping[str, Any], bit_only: Mapping[str, Any]) -> dict[str, Any]:
    """The effect of the structural dispersions at a point: the screening model with every
    dispersion against the same model with the random bit-rock law only (the same germs
    ``G_b``, realization by realization). They are *negligible* when the confidence intervals
    of J and of every quantile overlap (the bit-rock law alone gives the same estimates within
    their sampling error); also the relative change of each value."""
    c = compare(every, bit_only)
    change = {}
    for k, v in c["values"].items():
        x, y = v["a"][0], v["b"][0]
        change[k] = (y - x) / abs(x) if x and math.isfinite(x) and math.isfinite(y) else math.nan
    return {"negligible": c["overlap"], "relative_change": change, "values": c["values"]}
