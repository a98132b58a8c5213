"""Realizations stored in chunks: what is available, what is missing, what is taken."""

from __future__ import annotations

import numpy as np
import pytest

from drillopt.study.state import McSample


def chunk(first, count):
    idx = np.arange(first, first + count, dtype=float)
    return {"x": idx}, np.ones(count, bool), []


def test_prefix_missing_and_take():
    s = McSample()
    s.add(0, *chunk(0, 10))
    s.add(20, *chunk(20, 5))
    assert s.available() == 10
    assert s.missing(30) == [(10, 10), (25, 5)]
    s.add(10, *chunk(10, 10))
    assert s.available() == 25
    m, ok, _ = s.take(22)
    np.testing.assert_array_equal(m["x"], np.arange(22.0))
    assert ok.all()
    with pytest.raises(ValueError):
        s.take(26)


def test_longer_chunk_wins_and_overlaps_agree():
    s = McSample()
    s.add(0, *chunk(0, 4))
    s.add(0, *chunk(0, 8))
    s.add(0, *chunk(0, 2))  # shorter: ignored
    assert s.available() == 8
    s.add(6, *chunk(6, 6))  # overlaps: the same realizations
    assert s.available() == 12
    np.testing.assert_array_equal(s.take(12)[0]["x"], np.arange(12.0))


def test_failures_in_range():
    s = McSample()
    ok = np.array([True, False, True])
    s.add(5, {"x": np.zeros(3)}, ok, [(6, 1, "boom")])
    s.add(0, *chunk(0, 5))
    _, okt, fails = s.take(8)
    assert fails == [(6, 1, "boom")] and not okt[6]
    assert s.take(6)[2] == []
