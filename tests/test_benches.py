"""The A/B script of ``benches/`` runs against the installed engine (the numbers are never
asserted: only that each build is timed and the pairs are reported)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

import drillopt

BENCHES = Path(__file__).resolve().parent.parent / "benches"


def _ab():
    spec = importlib.util.spec_from_file_location("drillopt_bench_ab", BENCHES / "ab.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ab_times_both_builds_in_pairs(core, tmp_path):
    ab = _ab()
    build = Path(drillopt.__file__).resolve().parent.parent
    out = tmp_path / "ab.json"
    assert ab.main([str(build), str(build), "--rounds", "2", "--samples", "2",
                    "--json", str(out)]) == 0  # fmt: skip
    res = json.loads(out.read_text())
    assert res["rounds"] == 2 and len(res["rows"]) == 2
    for row in res["rows"]:
        assert row["A"] > 0 and row["B"] > 0
        assert math.isclose(row["ratio"], row["A"] / row["B"])
    lo, hi = res["paired_ratio_quartiles"]
    assert lo <= res["paired_ratio_median"] <= hi


def test_ab_rejects_a_directory_without_the_package(tmp_path):
    ab = _ab()
    with pytest.raises(SystemExit, match="no drillopt package there"):
        ab.main([str(tmp_path), str(tmp_path)])
    with pytest.raises(SystemExit):
        ab.main([str(tmp_path), str(tmp_path), "--rounds", "0"])


def test_ab_runs_the_pairs_one_after_the_other_when_asked_or_on_one_core(core, monkeypatch):
    ab = _ab()
    build = Path(drillopt.__file__).resolve().parent.parent
    res = ab.compare(build, build, "19", 1, 1, 100.0, 100.0, 5, sequential=True)
    assert res["side_by_side"] is False and len(res["rows"]) == 1
    monkeypatch.setattr(ab, "_cores", lambda: [0])
    res = ab.compare(build, build, "19", 2, 1, 100.0, 100.0, 5)
    assert res["side_by_side"] is False
    assert [r["A"] > 0 and r["B"] > 0 for r in res["rows"]] == [True, True]
