"""The frontier band at one speed, on synthetic decisions."""

from __future__ import annotations

import pytest

from drillopt.robust import FEASIBLE, INFEASIBLE, UNDECIDED
from drillopt.study.frontier import FrontierPoint, band

F, X, U = FEASIBLE, INFEASIBLE, UNDECIDED  # X: infeasible


def pts(*rows):
    return [FrontierPoint(w, s, r, j) for w, s, r, j in rows]


def test_interpolated_crossing_inside_the_band():
    b = band(pts((90, F, 0.5, 1.0), (95, F, 0.8, 2.0), (100, X, 1.4, 3.0), (105, X, 2.0, 4.0)))
    assert (b.wob_low, b.wob_high) == (95, 100)
    # ratio 0.8 -> 1.4 crosses 1 at a third of the way
    assert b.wob_max == pytest.approx(95 + 5 / 3)
    assert b.J == pytest.approx(2.0 + 1 / 3)
    assert b.J_low == 2.0 and not b.top


def test_undecided_points_widen_the_band():
    b = band(pts((90, F, 0.5, 1), (95, U, 0.98, 2), (100, U, 1.02, 3), (105, X, 1.5, 4)))
    assert (b.wob_low, b.wob_high) == (90, 105)
    assert b.wob_max == pytest.approx(97.5)  # between the two undecided points


def test_feasible_everywhere_and_nowhere():
    top = band(pts((90, F, 0.5, 1), (95, F, 0.7, 2)))
    assert top.top and (top.wob_low, top.wob_high, top.wob_max) == (95, None, 95)
    none = band(pts((90, X, 1.5, 1), (95, X, 2.0, 2)))
    assert (none.wob_low, none.wob_high, none.wob_max, none.J) == (None, 90, None, None)


def test_feasible_above_an_infeasible_point_is_beyond_the_frontier():
    # a non-monotone speed: the frontier is the first infeasible point above the feasible run
    b = band(pts((90, F, 0.5, 1), (95, X, 1.1, 2), (100, F, 0.9, 3), (105, X, 1.2, 4)))
    assert (b.wob_low, b.wob_high) == (90, 95)
    assert 90 <= b.wob_max <= 95
    assert b.feasible_above == (100,)  # reported, not taken into the envelope
    assert band(pts((90, F, 0.5, 1), (95, X, 1.1, 2))).feasible_above == ()


def test_order_does_not_matter():
    rows = [(100, X, 1.4, 3.0), (90, F, 0.5, 1.0), (95, F, 0.8, 2.0)]
    assert band(pts(*rows)) == band(pts(*sorted(rows)))
