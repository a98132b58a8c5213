"""The append-only journal: round trip, torn tails, corruption."""

from __future__ import annotations

import numpy as np
import pytest

from drillopt.study.journal import Journal


def test_round_trip(tmp_path):
    j = Journal(tmp_path / "j.drj")
    a = np.array([1.5, np.nan, -np.inf, 3e-300])
    ok = np.array([True, False, True, True])
    j.append({"kind": "mc", "n": 1, "x": [1, "two"]}, {"a": a, "ok": ok})
    j.append({"kind": "det", "metrics": {"r": 3.2e-3}})
    recs = list(j.read())
    assert [r.meta["kind"] for r in recs] == ["mc", "det"]
    np.testing.assert_array_equal(recs[0].arrays["a"], a)  # NaN and inf survive, bit for bit
    assert recs[0].arrays["a"].tobytes() == a.tobytes()
    np.testing.assert_array_equal(recs[0].arrays["ok"].astype(bool), ok)
    assert recs[1].arrays == {} and recs[1].meta["metrics"] == {"r": 3.2e-3}


@pytest.mark.parametrize("cut", [1, 5, 20, 40])
def test_torn_tail_is_cut_and_appends_go_on(tmp_path, cut):
    """An append interrupted at any byte (kill -9) loses that record only."""
    j = Journal(tmp_path / "j.drj")
    j.append({"i": 0}, {"a": np.arange(3.0)})
    good = j.size()
    j.append({"i": 1}, {"a": np.arange(5.0)})
    with open(j.path, "r+b") as fh:
        fh.truncate(j.size() - cut)
    assert [r.meta["i"] for r in j.read()] == [0]
    assert j.size() == good  # repaired
    j.append({"i": 2})
    assert [r.meta["i"] for r in j.read()] == [0, 2]


def test_corrupt_record_ends_the_journal(tmp_path):
    j = Journal(tmp_path / "j.drj")
    j.append({"i": 0}, {"a": np.arange(3.0)})
    j.append({"i": 1}, {"a": np.arange(3.0)})
    data = bytearray(j.path.read_bytes())
    data[-3] ^= 0xFF  # a flipped bit in the last payload: its checksum fails
    j.path.write_bytes(bytes(data))
    assert [r.meta["i"] for r in j.read(repair=False)] == [0]


def test_missing_journal_is_empty(tmp_path):
    assert list(Journal(tmp_path / "none.drj").read()) == []
    assert Journal(tmp_path / "none.drj").size() == 0


def test_only_flat_arrays(tmp_path):
    with pytest.raises(ValueError, match="1-D"):
        Journal(tmp_path / "j.drj").append({}, {"a": np.zeros((2, 2))})
