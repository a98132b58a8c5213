"""The chance constraints of the robust problem (Eq. 48) and the deterministic ones (Eq. 49):
their one definition and their one evaluation (pure Python: importable without the engine).

The robust problem keeps a design point when, for each constrained quantity ``X`` (the maximum
von Mises stress, the fatigue damage, the stick-slip factor), ``Prob{X <= limit} >= 1 - P_risk``,
i.e. when the ``(1 - risk)`` quantile of ``X`` is within its limit (Eq. 40, 43, 47). The
quantile is estimated from a Monte Carlo sample with a distribution-free confidence interval
(:func:`drillopt.stats.quantile_ci`); a constraint is

- **feasible** if the interval's upper bound is ``<= limit``,
- **infeasible** if its lower bound is ``> limit``,
- **undecided** otherwise (the interval straddles the limit, or a bound does not exist at this
  sample size).

A point is infeasible if one constraint is, feasible if all three are, undecided otherwise.
The objective is ``J = E[R]`` (Eq. 37) with the Student-t interval of the mean.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "CONSTRAINTS",
    "CONSTRAINT_NAMES",
    "FEASIBLE",
    "INFEASIBLE",
    "NOT_AVAILABLE",
    "OBJECTIVE",
    "UNDECIDED",
    "Constraint",
    "classify_constraint",
    "classify_deterministic",
    "classify_point",
    "evaluate_deterministic",
    "is_decided",
    "limits_of",
    "sample_schedule",
    "summarize",
]

#: The objective's metric: the mean rate of penetration R of a realization (Eq. 38), m/s.
OBJECTIVE = "rate_of_penetration"


@dataclass(frozen=True)
class Constraint:
    """One integrity limit: the metric it constrains and the ``[limits]`` key of its limit."""

    metric: str  #: metric key (``drillopt simulate --json``)
    limit_key: str  #: key in the ``[limits]`` section
    unit: str  #: unit of the metric and of its limit
    label: str  #: words for reports
    symbol: str  #: the paper's symbol
    equation: str  #: the paper's equation of the chance constraint


#: The three constraints of Eq. 48-49 (in the order the summaries have always listed them).
CONSTRAINTS: tuple[Constraint, ...] = (
    Constraint("stick_slip_factor", "stick_slip_max", "1", "stick-slip factor", "ss", "Eq. 47"),
    Constraint("von_mises_max", "stress_max", "MPa", "max von Mises stress", "sigma", "Eq. 40"),
    Constraint("fatigue_damage", "damage_max", "1", "fatigue damage", "d", "Eq. 43"),
)
#: The constrained metrics, in the order of :data:`CONSTRAINTS`.
CONSTRAINT_NAMES: tuple[str, ...] = tuple(c.metric for c in CONSTRAINTS)

#: Status codes (stored in study.nc as CF ``flag_values``).
INFEASIBLE = 0
FEASIBLE = 1
UNDECIDED = 2
NOT_AVAILABLE = -1


def limits_of(limits: Any) -> dict[str, float]:
    """``{metric: limit}`` from a ``[limits]`` section (a LimitsConfig or a mapping)."""
    get = limits.get if isinstance(limits, Mapping) else lambda k: getattr(limits, k)
    return {c.metric: float(get(c.limit_key)) for c in CONSTRAINTS}


def classify_constraint(low: float, high: float, limit: float) -> int:
    """Status of one chance constraint from the confidence interval ``[low, high]`` of its
    ``(1 - risk)`` quantile: FEASIBLE if ``high <= limit``, INFEASIBLE if ``low > limit``,
    UNDECIDED otherwise (NaN bounds, i.e. no data, are UNDECIDED)."""
    if not math.isnan(high) and high <= limit:
        return FEASIBLE
    if not math.isnan(low) and low > limit:
        return INFEASIBLE
    return UNDECIDED


def classify_deterministic(value: float, limit: float) -> int:
    """Status of a deterministic constraint: FEASIBLE if ``value <= limit`` else INFEASIBLE
    (NaN, i.e. a failed run, is INFEASIBLE)."""
    return FEASIBLE if (not math.isnan(value) and value <= limit) else INFEASIBLE


def classify_point(statuses: Iterable[int]) -> int:
    """Combine constraint statuses: NOT_AVAILABLE if any is, INFEASIBLE if any constraint is
    violated, FEASIBLE if all hold, UNDECIDED otherwise."""
    statuses = list(statuses)
    if any(s == NOT_AVAILABLE for s in statuses):
        return NOT_AVAILABLE
    if any(s == INFEASIBLE for s in statuses):
        return INFEASIBLE
    if all(s == FEASIBLE for s in statuses):
        return FEASIBLE
    return UNDECIDED


def evaluate_deterministic(metrics: Mapping[str, float] | None, limits: Any) -> dict[str, Any]:
    """The deterministic problem at one point (Eq. 49-50): ``{"J", "status": {metric: code},
    "feasible": code}``; ``metrics`` None (a failed run) gives NaN and INFEASIBLE."""
    lim = limits_of(limits)
    m = metrics or {}
    status = {c: classify_deterministic(float(m.get(c, math.nan)), lim[c]) for c in lim}
    return {
        "J": float(m.get(OBJECTIVE, math.nan)),
        "status": status,
        "feasible": classify_point(status.values()),
    }


def summarize(
    metrics: Mapping[str, np.ndarray], ok: np.ndarray | None, limits: Any
) -> dict[str, Any]:
    """The robust problem at one point (Eq. 37 and 48) from a Monte Carlo sample.

    ``metrics`` holds one array per metric (one entry per realization), ``ok`` says which
    realizations succeeded (None: all), ``limits`` is the ``[limits]`` section (risk,
    confidence and the three limits). A realization counts when it succeeded and its
    objective and constrained metrics are not NaN; the others are counted in ``failed``.

    Returns ``{"samples", "used", "failed", "risk", "confidence", "J": {value, low, high},
    "quantiles": {metric: {level, value, low, high, limit, status}}, "feasible"}`` with the
    status codes of this module. Without any usable realization the values are NaN, the
    bounds infinite and every status UNDECIDED.
    """
    from drillopt import stats

    get = limits.get if isinstance(limits, Mapping) else lambda k: getattr(limits, k)
    risk, confidence = float(get("risk")), float(get("confidence"))
    lim = limits_of(limits)
    n = int(np.asarray(metrics[OBJECTIVE]).size)
    good = np.ones(n, dtype=bool) if ok is None else np.asarray(ok, dtype=bool).copy()
    for key in (OBJECTIVE, *CONSTRAINT_NAMES):
        good &= ~np.isnan(np.asarray(metrics[key], dtype=np.float64))
    used = int(good.sum())
    level = 1.0 - risk
    out: dict[str, Any] = {
        "samples": n,
        "used": used,
        "failed": n - used,
        "risk": risk,
        "confidence": confidence,
    }
    if used:
        r = np.asarray(metrics[OBJECTIVE], dtype=np.float64)[good]
        value, low, high = stats.mean_ci(r, confidence)
        out["J"] = {"value": float(value), "low": float(low), "high": float(high)}
    else:
        out["J"] = {"value": math.nan, "low": math.nan, "high": math.nan}
    quantiles = {}
    for key in CONSTRAINT_NAMES:
        if used:
            x = np.asarray(metrics[key], dtype=np.float64)[good]
            v, lo, hi = stats.quantile_ci(x, level, confidence)
        else:
            v, lo, hi = math.nan, -math.inf, math.inf
        quantiles[key] = {
            "level": level,
            "value": float(v),
            "low": float(lo),
            "high": float(hi),
            "limit": lim[key],
            "status": classify_constraint(lo, hi, lim[key]),
        }
    out["quantiles"] = quantiles
    out["feasible"] = classify_point(q["status"] for q in quantiles.values())
    return out


def is_decided(status: int) -> bool:
    """Whether a point status is a decision (FEASIBLE or INFEASIBLE)."""
    return status in (FEASIBLE, INFEASIBLE)


def sample_schedule(samples: int, max_samples: int = 0) -> list[int]:
    """The sample sizes of the adaptive rounds: ``samples``, then doubling, up to
    ``max_samples`` (0: no adaptive round). A point stops at the first size where it is
    decided; the sizes depend on ``samples`` and ``max_samples`` only, so a point's result is
    the same whether its realizations were computed now or stored by an earlier run."""
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if max_samples and max_samples < samples:
        raise ValueError(f"max_samples ({max_samples}) must be 0 or >= samples ({samples})")
    sizes = [int(samples)]
    while max_samples and sizes[-1] < max_samples:
        sizes.append(min(2 * sizes[-1], int(max_samples)))
    return sizes
