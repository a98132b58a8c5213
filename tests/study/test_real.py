"""The study with the real engine (3 s runs): its certificates against independent runs,
growth bit for bit, adaptive sampling of a single point."""

from __future__ import annotations

import json

import numpy as np
import pytest

import drillopt
from drillopt.config import Config
from drillopt.study import run_study
from drillopt.study.fidelity import ROM_ERROR_METRICS

SHORT = {"integration.duration": 3.0, "integration.window_start": 1.0,
         "integration.window_end": 3.0}  # fmt: skip


def config(**kw) -> Config:
    base = {
        **SHORT,
        "study.rpm": [100.0, 120.0],
        "study.wob": [100.0, 110.0],
        "study.samples": 8,
        "study.max_samples": 16,
        "limits.risk": 0.5,
    }
    base.update(kw)
    return Config.default().replace(**base)


def test_certificate_matches_independent_runs(core, tmp_path):
    cfg = config()
    run_study(cfg, tmp_path / "s", progress=False)
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    for p in s["points"]:
        full = drillopt.simulate(p["rpm"], p["wob"], cfg.replace(**{"model.kind": "full"}))
        red = drillopt.simulate(p["rpm"], p["wob"], cfg)
        # the deterministic problem is the full-order run's, bit for bit
        assert p["J_deterministic"] == full.metrics["rate_of_penetration"]
        assert p["deterministic"]["fatigue_damage"] == full.metrics["fatigue_damage"]
        for k in ROM_ERROR_METRICS:
            f, r = full.metrics[k], red.metrics[k]
            want = (r - f) / abs(f) if f else None
            assert p["rom_error"][k] == pytest.approx(want, rel=1e-12, abs=0), k


def test_growth_is_bit_for_bit(core, tmp_path):
    run_study(config(), tmp_path / "a", samples=8, max_samples=16, progress=False)
    run_study(config(), tmp_path / "a", samples=12, max_samples=24, progress=False)
    run_study(config(), tmp_path / "b", samples=12, max_samples=24, progress=False)
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["points"] == b["points"]


def test_adaptive_single_point(core):
    cfg = Config.default().replace(**SHORT, **{"limits.risk": 0.5})
    plain = drillopt.monte_carlo(100, 100, 16, 3, cfg)
    grown = drillopt.monte_carlo(100, 100, 4, 3, cfg, max_samples=16)
    n = grown.samples
    assert n in (4, 8, 16)
    for k, v in grown.metrics.items():
        if k != "wall_time_s":
            np.testing.assert_array_equal(v, plain.metrics[k][:n], err_msg=k)
    if n < 16:
        assert grown.summary["feasible"] in (0, 1)  # it stopped because it was decided
    with pytest.raises(drillopt.InvalidParameterError, match="max_samples"):
        drillopt.monte_carlo(100, 100, 8, 3, cfg, max_samples=4)
