"""Tests of drillopt.verify: the reduced model against the full-order model."""

from __future__ import annotations

import pytest

import drillopt
from checks import RPM, WOB_KN, full_config
from drillopt.config import Config
from drillopt.verify import VERIFY_KEYS

UNSTABLE = ("wall_time_s",)


@pytest.fixture(scope="module")
def full_point() -> drillopt.SimulationResult:
    return drillopt.simulate(RPM, WOB_KN, full_config())


@pytest.fixture(scope="module")
def reduced_point() -> drillopt.SimulationResult:
    return drillopt.simulate(RPM, WOB_KN, Config.default())


def _assert_metrics_close(a, b, rel, skip=()):
    for key in a:
        if key in skip:
            continue
        assert b[key] == pytest.approx(a[key], rel=rel, abs=1e-12), key


def test_verify_report(full_point, reduced_point):
    report = drillopt.verify(
        RPM,
        WOB_KN,
        Config.default(),
        modes=((6, 12),),
        bases=("clamped-top",),
        time_steps=(1e-3, 5e-4),
    )
    assert report["ok"] is True
    assert report["rpm"] == RPM and report["wob"] == WOB_KN
    for key in ("reference", "model", "modes", "time_steps", "wall_time_s"):
        assert key in report
    # the reference is the full-order run and the model the default reduced run
    _assert_metrics_close(full_point.metrics, report["reference"], rel=1e-12, skip=UNSTABLE)
    model = report["model"]
    assert (model["basis"], model["axial_modes"], model["torsional_modes"]) == (
        Config.default().model.basis,
        Config.default().model.axial_modes,
        Config.default().model.torsional_modes,
    )
    _assert_metrics_close(reduced_point.metrics, model["metrics"], rel=1e-12, skip=UNSTABLE)
    for key in VERIFY_KEYS:
        ref = full_point.metrics[key]
        expected = (reduced_point.metrics[key] - ref) / abs(ref)
        assert model["errors"][key] == pytest.approx(expected, rel=1e-9, abs=1e-12), key
    # one mode-count row; it is the default model itself (clamped-top 6 + 12)
    assert len(report["modes"]) == 1
    row = report["modes"][0]
    assert (row["basis"], row["axial_modes"], row["torsional_modes"]) == ("clamped-top", 6, 12)
    assert set(row["errors"]) == set(VERIFY_KEYS)
    for key in VERIFY_KEYS:
        assert row["errors"][key] == pytest.approx(model["errors"][key], rel=1e-9, abs=1e-12)
    # time steps, finest first, change measured against the finest
    steps = report["time_steps"]
    assert [s["time_step"] for s in steps] == [5e-4, 1e-3]
    assert all(s["change"][k] == 0.0 for k in VERIFY_KEYS for s in steps[:1])
    coarse = steps[1]["metrics"]
    _assert_metrics_close(reduced_point.metrics, coarse, rel=1e-12, skip=UNSTABLE)
    text = drillopt.format_verify(report)
    assert "| metric | full order | reduced | error |" in text
    assert "| basis | axial | torsional |" in text
    assert "within 1 %" in text
