"""The frontier of the feasible set along the weight on bit, at one top speed.

At a fixed speed the constraints grow with the weight on bit (the string is more compressed,
the response more irregular), so the feasible set is, to the resolution of the grid, an
interval ``[wob_min, frontier]``. From the decisions at the points of one speed (sorted by
weight on bit):

- ``wob_low``: the largest weight on bit such that it and every point below it are decided
  feasible (None when the lowest point is not);
- ``wob_high``: the smallest weight on bit above ``wob_low`` decided infeasible (None when
  none is: the frontier lies beyond the range);
- the frontier lies in ``[wob_low, wob_high]`` at the confidence of the decisions: undecided
  points (a confidence interval that straddles a limit) widen the band;
- ``wob_max``: the estimate inside the band where the largest quantile-to-limit ratio crosses
  1, by linear interpolation between the last point below 1 and the first above it;
- ``feasible_above``: points above ``wob_high`` decided feasible again. The constraints are not
  monotone everywhere (an irregular response can count fewer stress cycles at a higher weight
  on bit); such points are reported, never taken into the envelope, whose weights on bit below
  ``wob_low`` are all feasible.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from drillopt.robust import FEASIBLE, INFEASIBLE

__all__ = ["Band", "FrontierPoint", "band"]


@dataclass(frozen=True)
class FrontierPoint:
    """One point of a speed: its weight on bit (kN), status, largest quantile-to-limit ratio
    (the constraint closest to or furthest beyond its limit) and J (m/s)."""

    wob: float
    status: int
    ratio: float
    J: float


@dataclass(frozen=True)
class Band:
    """The frontier at one speed (weights on bit in kN, J in m/s; None: not in the range)."""

    wob_low: float | None
    wob_high: float | None
    wob_max: float | None
    J: float | None  # J at wob_max (interpolated)
    J_low: float | None  # J at wob_low (a point decided feasible)
    top: bool  # every point of the range is feasible: the frontier lies beyond it
    feasible_above: tuple[float, ...] = ()  # points above wob_high decided feasible again


def _interp(x0: float, y0: float, x1: float, y1: float, x: float) -> float:
    if x1 == x0:
        return y0
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def band(points: Sequence[FrontierPoint]) -> Band:
    """The frontier band of one speed from its points (any order)."""
    pts = sorted(points, key=lambda p: p.wob)
    if not pts:
        return Band(None, None, None, None, None, False)
    low_i = -1
    for i, p in enumerate(pts):
        if p.status != FEASIBLE:
            break
        low_i = i
    high_i = next((i for i in range(low_i + 1, len(pts)) if pts[i].status == INFEASIBLE), None)
    wob_low = pts[low_i].wob if low_i >= 0 else None
    J_low = pts[low_i].J if low_i >= 0 else None
    if high_i is None:
        if low_i == len(pts) - 1:  # feasible everywhere: the frontier is beyond the range
            p = pts[-1]
            return Band(p.wob, None, p.wob, p.J, p.J, True)
        return Band(wob_low, None, wob_low, J_low, J_low, False)
    wob_high = pts[high_i].wob
    above = tuple(p.wob for p in pts[high_i + 1 :] if p.status == FEASIBLE)
    if low_i < 0:
        return Band(None, wob_high, None, None, None, False, above)
    # the crossing of ratio = 1 between the last point below 1 and the first above it
    seg = pts[low_i : high_i + 1]
    wob_max, J = wob_low, J_low
    for a, b in zip(seg[:-1], seg[1:], strict=True):
        if math.isfinite(a.ratio) and math.isfinite(b.ratio) and a.ratio <= 1.0 < b.ratio:
            w = _interp(a.ratio, a.wob, b.ratio, b.wob, 1.0)
            wob_max = min(max(w, wob_low), wob_high)
            J = _interp(a.wob, a.J, b.wob, b.J, wob_max)
            break
    return Band(wob_low, wob_high, wob_max, J, J_low, False, above)
