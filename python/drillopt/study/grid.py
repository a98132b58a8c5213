"""The design grid of a study and its refinement (Section 4.3 of the paper)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["grid_points", "grid_steps", "refinement_points"]


def grid_points(rpm: Sequence[float], wob: Sequence[float]) -> list[tuple[float, float]]:
    """The grid ``rpm x wob`` in study order: row-major, rpm outer (RPM, kN)."""
    return [(float(r), float(w)) for r in rpm for w in wob]


def grid_steps(values: Sequence[float]) -> float:
    """The smallest spacing of a grid axis (0 for a single value)."""
    v = sorted({float(x) for x in values})
    if len(v) < 2:
        return 0.0
    return float(min(b - a for a, b in zip(v[:-1], v[1:], strict=True)))


def refinement_points(
    centre: tuple[float, float],
    level: int,
    step: tuple[float, float],
    box: tuple[tuple[float, float], tuple[float, float]],
) -> list[tuple[float, float]]:
    """The 3 x 3 grid of refinement level ``level`` around ``centre``: spacing
    ``step / 2^level``, clipped to ``box`` = ((rpm_min, rpm_max), (wob_min, wob_max)),
    duplicates removed, in row-major order."""
    (r0, r1), (w0, w1) = box
    dr, dw = step[0] / 2**level, step[1] / 2**level
    out: list[tuple[float, float]] = []
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            r = min(max(centre[0] + i * dr, r0), r1)
            w = min(max(centre[1] + j * dw, w0), w1)
            p = (round(r, 9), round(w, 9))
            if p not in out:
                out.append(p)
    return out
