"""Tests of drillopt.study: feasibility rules, optimum choice, store, resume.

Most tests run against a fake engine (a module installed as ``drillopt.engine``) so that they
need no compiled extension; the tests marked ``engine`` run a small real study.
"""

from __future__ import annotations

import json
import math
import sys
import types
from dataclasses import dataclass

import numpy as np
import pytest
import xarray as xr

from drillopt import study
from drillopt.config import Config
from drillopt.study import FEASIBLE, INFEASIBLE, NOT_AVAILABLE, UNDECIDED

# ------------------------------------------------------------------ the fake engine


@dataclass
class _Sim:
    metrics: dict
    history: dict


@dataclass
class _MC:
    metrics: dict
    ok: np.ndarray
    failures: list
    summary: dict
    seed: int
    samples: int
    first: int


def _fake_point_metrics(rpm: float, wob: float) -> dict:
    ss = 0.5 + (rpm - 80.0) / 100.0 + (wob - 90.0) / 100.0
    return {
        "rate_of_penetration": 1e-3 * (1.0 + rpm / 100.0 + wob / 100.0),
        "stick_slip_factor": ss,
        "von_mises_max": 150.0 + wob / 2.0,
        "fatigue_damage": 0.1 * ss**3,
        "bit_speed_min": 1.0,
        "bit_speed_max": 20.0,
        "wall_time_s": 0.0,
    }


def make_fake_engine(fail_at=None, spread=0.01):
    """A module with ``simulate`` and ``monte_carlo`` following docs/architecture.md.

    Realization j at a point is drawn from ``default_rng([seed, j])``: the same j and seed give
    the same germ at every point (common random numbers), whatever ``first``.
    ``fail_at``: {(rpm, wob): [indices]} realizations that fail.
    """
    mod = types.ModuleType("drillopt.engine")
    calls = {"simulate": [], "monte_carlo": []}
    fail_at = fail_at or {}

    def simulate(rpm, wob, config=None):
        calls["simulate"].append((rpm, wob))
        return _Sim(_fake_point_metrics(rpm, wob), {})

    def monte_carlo(rpm, wob, samples, seed, config=None, threads=None, progress=None, first=0,
                    keep_bit_speed=0):  # fmt: skip
        calls["monte_carlo"].append((rpm, wob, samples, seed, first))
        base = _fake_point_metrics(rpm, wob)
        keys = list(base)
        out = {k: np.empty(samples) for k in keys}
        ok = np.ones(samples, bool)
        failures = []
        bad = set(fail_at.get((rpm, wob), []))
        for i in range(samples):
            j = first + i
            g = np.random.default_rng([seed, j]).normal(size=3)
            if j in bad:
                ok[i] = False
                for k in keys:
                    out[k][i] = math.nan
                failures.append((j, seed, "ConvergenceError: Newton did not converge"))
                continue
            out["rate_of_penetration"][i] = base["rate_of_penetration"] * (1 + spread * g[0])
            out["stick_slip_factor"][i] = base["stick_slip_factor"] * (1 + spread * g[1])
            out["von_mises_max"][i] = base["von_mises_max"] * (1 + spread * g[2])
            out["fatigue_damage"][i] = base["fatigue_damage"] * (1 + spread * g[1]) ** 3
            for k in ("bit_speed_min", "bit_speed_max", "wall_time_s"):
                out[k][i] = base[k]
        if callable(progress):
            progress(samples)
        return _MC(out, ok, failures, {}, seed, samples, first)

    mod.simulate = simulate
    mod.monte_carlo = monte_carlo
    mod.calls = calls
    return mod


@pytest.fixture
def fake_engine(monkeypatch):
    mod = make_fake_engine()
    monkeypatch.setitem(sys.modules, "drillopt.engine", mod)
    return mod


def small_config(**updates) -> Config:
    base = {
        "study.rpm": [100.0, 120.0],
        "study.wob": [100.0, 110.0],
        "study.samples": 8,
        "study.seed": 7,
        "integration.duration": 4.0,
        "integration.window_start": 2.0,
        "integration.window_end": 4.0,
        # 8 samples: the CI of a 90 % quantile has no upper bound; the median's has one
        "limits.risk": 0.5,
        "limits.stick_slip_max": 1.05,
    }
    base.update(updates)
    return Config.default().replace(**base)


def best_from_summary(summary: dict, robust: bool):
    key_f = "feasible_robust" if robust else "feasible_deterministic"
    key_j = "J_robust" if robust else "J_deterministic"
    cands = [p for p in summary["points"] if p[key_f] is True]
    if not cands:
        return None
    best = max(cands, key=lambda p: p[key_j])
    return best["rpm"], best["wob"], best[key_j]


def best_from_dataset(ds: xr.Dataset, robust: bool):
    f = ds["feasible_robust" if robust else "feasible_deterministic"].values == FEASIBLE
    j = ds["J_robust" if robust else "J_deterministic"].values
    if not f.any():
        return None
    i = int(np.argmax(np.where(f, j, -np.inf)))
    return float(ds.rpm[i]), float(ds.wob[i]), float(j[i])


# ------------------------------------------------------------------ rules (synthetic data)


def test_classify_constraint():
    assert study.classify_constraint(0.5, 0.9, 1.0) == FEASIBLE
    assert study.classify_constraint(0.5, 1.0, 1.0) == FEASIBLE  # <= limit
    assert study.classify_constraint(1.1, 1.3, 1.0) == INFEASIBLE
    assert study.classify_constraint(0.9, 1.1, 1.0) == UNDECIDED
    assert study.classify_constraint(1.0, 1.1, 1.0) == UNDECIDED  # low == limit: not > limit
    assert study.classify_constraint(0.5, math.inf, 1.0) == UNDECIDED  # no upper bound
    assert study.classify_constraint(-math.inf, 0.9, 1.0) == FEASIBLE
    assert study.classify_constraint(math.nan, math.nan, 1.0) == UNDECIDED


def test_classify_point():
    assert study.classify_point([FEASIBLE] * 3) == FEASIBLE
    assert study.classify_point([FEASIBLE, UNDECIDED, FEASIBLE]) == UNDECIDED
    assert study.classify_point([UNDECIDED, INFEASIBLE, FEASIBLE]) == INFEASIBLE
    assert study.classify_point([FEASIBLE, NOT_AVAILABLE]) == NOT_AVAILABLE
    assert study.classify_deterministic(1.2, 1.2) == FEASIBLE
    assert study.classify_deterministic(math.nan, 1.2) == INFEASIBLE


def _record(ss, damage, vm, r=None, ok=None):
    n = len(ss)
    metrics = {
        "rate_of_penetration": np.full(n, 3e-3) if r is None else np.asarray(r, float),
        "stick_slip_factor": np.asarray(ss, float),
        "fatigue_damage": np.asarray(damage, float),
        "von_mises_max": np.asarray(vm, float),
    }
    ok = np.ones(n, bool) if ok is None else np.asarray(ok, bool)
    return study.PointRecord(rpm=100, wob=100, index=0, level=0, seed=1, metrics=metrics, ok=ok)


def test_evaluate_undecided_feasible_infeasible():
    # risk 0.5, confidence 0.95, n = 8: median CI = [X_(1), X_(8)] (hand computed in test_stats)
    lim = Config.default().replace(**{"limits.risk": 0.5}).limits
    n = 8
    low = np.linspace(0.5, 0.6, n)
    rec = _record(low, low, 100 + low).evaluate(lim)
    assert rec.feasible_robust == FEASIBLE
    assert rec.quantiles["stick_slip_factor"][1:] == (0.5, 0.6)
    # stick-slip straddles 1.2 -> undecided
    rec = _record(np.linspace(1.0, 1.3, n), low, 100 + low).evaluate(lim)
    assert rec.status_robust["stick_slip_factor"] == UNDECIDED
    assert rec.feasible_robust == UNDECIDED
    # damage entirely above 1 -> infeasible even though stick-slip is undecided
    rec = _record(np.linspace(1.0, 1.3, n), np.linspace(2, 3, n), 100 + low).evaluate(lim)
    assert rec.status_robust["fatigue_damage"] == INFEASIBLE
    assert rec.feasible_robust == INFEASIBLE
    # 90 % quantile with 8 samples: no upper bound -> undecided, never feasible
    lim90 = Config.default().limits
    rec = _record(low, low, 100 + low).evaluate(lim90)
    assert rec.feasible_robust == UNDECIDED
    assert rec.quantiles["stick_slip_factor"][2] == math.inf
    # failed realizations are dropped (NaN) and counted
    ss = low.copy()
    ss[3] = math.nan
    ok = np.ones(n, bool)
    ok[3] = False
    rec = _record(ss, low, 100 + low, ok=ok).evaluate(lim)
    assert rec.n_failed == 1
    assert rec.quantiles["stick_slip_factor"][0] == np.quantile(
        np.delete(low, 3), 0.5, method="inverted_cdf"
    )


def test_best_feasible_ignores_undecided():
    lim = Config.default().replace(**{"limits.risk": 0.5}).limits
    n = 8
    ok_vals = np.linspace(0.5, 0.6, n)
    a = _record(ok_vals, ok_vals, 100 + ok_vals, r=np.full(n, 3e-3)).evaluate(lim)
    b = _record(np.linspace(1.0, 1.3, n), ok_vals, 100 + ok_vals, r=np.full(n, 4e-3))
    b = b.evaluate(lim)
    assert b.feasible_robust == UNDECIDED
    assert study.best_feasible([a, b], robust=True) is a
    assert study.best_feasible([b], robust=True) is None


def test_point_filename():
    assert study.point_filename(100.0, 105.0) == "rpm100_wob105.nc"
    assert study.point_filename(112.5, 102.5) == "rpm112.5_wob102.5.nc"
    assert study.point_filename(100.9375, 90.0) == "rpm100.9375_wob90.nc"


# ------------------------------------------------------------------ studies on the fake engine


def test_study_optimum_is_best_feasible_of_stored_data(tmp_path, fake_engine):
    cfg = small_config()
    res = study.run_study(cfg, tmp_path / "s", progress=False)
    assert len(res.points) == 4
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    ds = xr.open_dataset(tmp_path / "s" / "study.nc", engine="h5netcdf")
    for robust in (False, True):
        exp = best_from_summary(summary, robust)
        assert exp == best_from_dataset(ds, robust)
        key = "robust" if robust else "deterministic"
        got = summary[key]
        assert (got["rpm"], got["wob"], got["J"]) == exp
    # hand check with the fake: (120, 110) has ss = 1.1 > 1.05; best is (120, 100)
    assert summary["deterministic"]["rpm"] == 120 and summary["deterministic"]["wob"] == 100
    assert summary["robust"]["rpm"] == 120 and summary["robust"]["wob"] == 100
    assert res.optimum_robust.rpm == 120 and res.optimum_robust.wob == 100
    text = study.format_summary(res)
    assert "robust optimum: 120 RPM / 100 kN" in text
    assert "paper: 110 RPM / 105 kN" in text
    ds.close()


def test_infeasible_grid_gives_no_optimum(tmp_path, fake_engine):
    cfg = small_config(**{"limits.stick_slip_max": 0.01})
    res = study.run_study(cfg, tmp_path / "s", progress=False, refine=1)
    assert res.optimum_deterministic is None and res.optimum_robust is None
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["deterministic"] is None and summary["robust"] is None
    text = study.format_summary(res)
    assert "deterministic optimum: none" in text
    assert "robust optimum: none" in text
    assert any("refinement level 1 skipped" in n for n in res.notes)
    ds = study.load_study(tmp_path / "s")
    assert ds.attrs["optimum_robust"] == "none"
    assert "optimum_robust_rpm" not in ds.attrs


def test_study_nc_layout(tmp_path, fake_engine):
    out = tmp_path / "s"
    cfg = small_config()
    study.run_study(cfg, out, progress=False)
    ds = xr.open_dataset(out / "study.nc", engine="h5netcdf")
    assert dict(ds.sizes) == {"point": 4, "realization": 8, "constraint": 3}
    for v in ("rpm", "wob", "level"):
        assert ds[v].dims == ("point",)
    assert list(ds.constraint.values) == ["von_mises_max", "fatigue_damage", "stick_slip_factor"]
    for v in (
        "mc_rate_of_penetration",
        "mc_stick_slip_factor",
        "mc_von_mises_max",
        "mc_fatigue_damage",
        "ok",
    ):
        assert ds[v].dims == ("point", "realization"), v
    for v in (
        "det_rate_of_penetration",
        "det_stick_slip_factor",
        "J_deterministic",
        "J_robust",
        "J_robust_low",
        "J_robust_high",
        "feasible_deterministic",
        "feasible_robust",
        "n_failed",
        "seed",
    ):
        assert ds[v].dims == ("point",), v
    for v in ("q_value", "q_low", "q_high", "status_robust", "status_deterministic"):
        assert ds[v].dims == ("point", "constraint"), v
    assert ds["limit"].sel(constraint="stick_slip_factor") == 1.05
    for a in ("config_toml", "fingerprint", "seed", "samples", "version", "risk", "confidence"):
        assert a in ds.attrs, a
    assert Config.from_toml_str(ds.attrs["config_toml"]) == cfg
    assert ds.attrs["samples"] == 8 and ds.attrs["seed"] == "7"
    # J_robust is the mean of the stored realizations
    np.testing.assert_allclose(
        ds.J_robust.values, ds.mc_rate_of_penetration.mean("realization").values, rtol=1e-12
    )
    # the grid is recovered with set_index/unstack
    grid = ds.J_robust.set_index(point=["rpm", "wob"]).unstack("point")
    assert grid.sizes == {"rpm": 2, "wob": 2}
    # point files
    files = sorted(p.name for p in (out / "points").glob("*.nc"))
    assert files == [
        "rpm100_wob100.nc",
        "rpm100_wob110.nc",
        "rpm120_wob100.nc",
        "rpm120_wob110.nc",
    ]
    p = xr.open_dataset(out / "points" / "rpm120_wob100.nc", engine="h5netcdf")
    assert p.attrs["rpm"] == 120 and p.attrs["wob"] == 100
    assert p.attrs["fingerprint"] == ds.attrs["fingerprint"]
    assert p["mc_stick_slip_factor"].dims == ("realization",)
    assert "det_stick_slip_factor" in p
    p.close()
    ds.close()
    sj = json.loads((out / "study.json").read_text())
    assert sj["samples"] == 8 and sj["seed"] == 7 and sj["fingerprint"] == ds.attrs["fingerprint"]
    assert (out / "config.toml").exists()


def test_common_random_numbers(tmp_path, fake_engine):
    study.run_study(small_config(), tmp_path / "crn", progress=False)
    seeds = {c[3] for c in fake_engine.calls["monte_carlo"]}
    assert seeds == {7}
    fake_engine.calls["monte_carlo"].clear()
    cfg = small_config(**{"study.common_random_numbers": False})
    res = study.run_study(cfg, tmp_path / "ind", progress=False)
    assert [c[3] for c in fake_engine.calls["monte_carlo"]] == [7, 8, 9, 10]
    assert [p.seed for p in res.points] == [7, 8, 9, 10]


def test_interrupt_and_resume(tmp_path, fake_engine, monkeypatch):
    cfg = small_config()
    real = study._run_point
    calls = []

    def interrupting(*args, **kwargs):
        calls.append(args[1:3])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "_run_point", interrupting)
    with pytest.raises(KeyboardInterrupt):
        study.run_study(cfg, tmp_path / "a", progress=False)
    assert len(list((tmp_path / "a" / "points").glob("*.nc"))) == 1
    assert not list((tmp_path / "a" / "points").glob(".*"))  # no temp file left

    counting = []

    def count(*args, **kwargs):
        counting.append(args[1:3])
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "_run_point", count)
    study.run_study(cfg, tmp_path / "a", progress=False)
    assert len(counting) == 3
    assert calls[0] not in counting  # the finished point was loaded, not recomputed

    # rerunning a finished study computes nothing
    counting.clear()
    study.run_study(cfg, tmp_path / "a", progress=False)
    assert counting == []

    study.run_study(cfg, tmp_path / "b", progress=False)
    a = xr.load_dataset(tmp_path / "a" / "study.nc", engine="h5netcdf")
    b = xr.load_dataset(tmp_path / "b" / "study.nc", engine="h5netcdf")
    xr.testing.assert_identical(a, b)
    sa = json.loads((tmp_path / "a" / "summary.json").read_text())
    sb = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert sa == sb


def test_changed_config_is_refused(tmp_path, fake_engine):
    out = tmp_path / "s"
    study.run_study(small_config(), out, progress=False)
    with pytest.raises(ValueError, match="different study.*configuration differs"):
        study.run_study(small_config(**{"limits.stick_slip_max": 1.1}), out, progress=False)
    with pytest.raises(ValueError, match="samples differ"):
        study.run_study(small_config(), out, samples=9, progress=False)
    with pytest.raises(ValueError, match="seed differs"):
        study.run_study(small_config(), out, seed=8, progress=False)
    # nothing was overwritten
    sj = json.loads((out / "study.json").read_text())
    assert sj["samples"] == 8 and sj["seed"] == 7


def test_refinement(tmp_path, fake_engine):
    cfg = small_config(
        **{
            "study.rpm": [80.0, 100.0, 120.0],
            "study.wob": [90.0, 100.0, 110.0],
            "limits.stick_slip_max": 1.2,
        }
    )
    res = study.run_study(cfg, tmp_path / "s", refine=2, progress=False)
    grid = [p for p in res.points if p.level == 0]
    assert len(grid) == 9
    keys = [(p.rpm, p.wob) for p in res.points]
    assert len(keys) == len(set(keys))  # nothing computed twice
    lvl1 = [(p.rpm, p.wob) for p in res.points if p.level == 1]
    # level-1 centre: the grid optimum; step halves (10 RPM, 5 kN), clipped to the box
    c = study.best_feasible(grid, robust=True)
    for r, w in lvl1:
        assert abs(r - c.rpm) in (0.0, 10.0) and abs(w - c.wob) in (0.0, 5.0)
        assert 80 <= r <= 120 and 90 <= w <= 110
    lvl2 = [(p.rpm, p.wob) for p in res.points if p.level == 2]
    assert lvl2 and all(r % 5 == 0 and w % 2.5 == 0 for r, w in lvl2)
    assert len(fake_engine.calls["monte_carlo"]) == len(res.points)
    # the optimum is the best feasible of all points
    assert res.optimum_robust is study.best_feasible(res.points, robust=True)
    # refine may grow on the same store; only new points are computed
    n = len(fake_engine.calls["monte_carlo"])
    res3 = study.run_study(cfg, tmp_path / "s", refine=3, progress=False)
    assert len(fake_engine.calls["monte_carlo"]) - n == len(res3.points) - len(res.points)


def test_failures_are_reported(tmp_path, monkeypatch):
    mod = make_fake_engine(fail_at={(100.0, 100.0): [2, 5]})
    monkeypatch.setitem(sys.modules, "drillopt.engine", mod)
    res = study.run_study(small_config(), tmp_path / "s", progress=False)
    p = next(p for p in res.points if (p.rpm, p.wob) == (100.0, 100.0))
    assert p.n_failed == 2
    assert [f[0] for f in p.failures] == [2, 5]
    assert np.isfinite(p.J_robust)
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    sp = next(q for q in summary["points"] if (q["rpm"], q["wob"]) == (100, 100))
    assert sp["n_failed"] == 2 and len(sp["failures"]) == 2
    text = study.format_summary(res)
    assert "failed realizations" in text and "100/100 (2)" in text
    ds = study.load_study(tmp_path / "s")
    assert int(ds.n_failed.sel(point=p.index)) == 2
    # resumed: the failures come back from the point file
    res2 = study.run_study(small_config(), tmp_path / "s", progress=False)
    p2 = next(p for p in res2.points if (p.rpm, p.wob) == (100.0, 100.0))
    assert p2.failures == p.failures


def test_deterministic_only(tmp_path, fake_engine):
    res = study.run_study(small_config(), tmp_path / "s", deterministic_only=True, progress=False)
    assert fake_engine.calls["monte_carlo"] == []
    assert res.optimum_robust is None and res.optimum_deterministic is not None
    ds = study.load_study(tmp_path / "s")
    assert "realization" not in ds.dims and "J_robust" not in ds
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["robust"] is None
    assert all(p["feasible_robust"] is None for p in summary["points"])
    # a later robust run on the same store adds the Monte Carlo part
    res = study.run_study(small_config(), tmp_path / "s", progress=False)
    assert len(fake_engine.calls["monte_carlo"]) == 4
    assert res.optimum_robust is not None


def test_dask_parameters(tmp_path, fake_engine):
    # the Dask execution itself is tested in tests/test_dask.py
    with pytest.raises(ValueError, match="scheduler.*client.*not both"):
        study.run_study(small_config(), tmp_path / "s", scheduler="tcp://x:8786", client=object())
    with pytest.raises(ValueError, match="chunk_size"):
        study.run_study(small_config(), tmp_path / "s", chunk_size=0, progress=False)
    assert not (tmp_path / "s").exists()  # nothing written


# ------------------------------------------------------------------ the real engine


def _real_engine():
    try:
        import drillopt._core  # noqa: F401
        import drillopt.engine as eng
    except ImportError as exc:
        pytest.skip(f"the compiled engine is not available: {exc}")
    return eng


def _drop_wall_time(ds: xr.Dataset) -> xr.Dataset:
    return ds.drop_vars([v for v in ds.data_vars if "wall_time" in str(v)])


def test_real_small_study_and_resume(core, tmp_path, monkeypatch):
    _real_engine()
    cfg = small_config(**{"limits.stick_slip_max": 1.2, "limits.risk": 0.5})
    real = study._run_point
    calls = []

    def interrupting(*args, **kwargs):
        calls.append(args[1:3])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "_run_point", interrupting)
    with pytest.raises(KeyboardInterrupt):
        study.run_study(cfg, tmp_path / "a", progress=False)
    counting = []

    def count(*args, **kwargs):
        counting.append(args[1:3])
        return real(*args, **kwargs)

    monkeypatch.setattr(study, "_run_point", count)
    res = study.run_study(cfg, tmp_path / "a", progress=False)
    assert len(counting) == 3 and calls[0] not in counting
    print(study.format_summary(res))

    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    ds = study.load_study(tmp_path / "a")
    for robust in (False, True):
        exp = best_from_dataset(ds, robust)
        assert best_from_summary(summary, robust) == exp
        got = summary["robust" if robust else "deterministic"]
        assert (None if got is None else (got["rpm"], got["wob"], got["J"])) == exp
    assert ds.sizes["point"] == 4 and ds.sizes["realization"] == 8

    res_b = study.run_study(cfg, tmp_path / "b", progress=False)
    b = study.load_study(tmp_path / "b")
    xr.testing.assert_allclose(_drop_wall_time(ds), _drop_wall_time(b), rtol=0, atol=0)
    assert (res_b.optimum_robust is None) == (res.optimum_robust is None)
    with pytest.raises(ValueError, match="different study"):
        study.run_study(
            cfg.replace(**{"integration.duration": 4.5}), tmp_path / "a", progress=False
        )


# ------------------------------------------------------------------ figures and report


def test_figures_and_report(tmp_path, fake_engine):
    from drillopt import report, study_plots

    cfg = small_config(**{"study.rpm": [100.0, 110.0, 120.0], "study.wob": [100.0, 105.0, 110.0]})
    res = study.run_study(cfg, tmp_path / "s", refine=1, progress=False)
    path = report.write_report(res, tmp_path / "s")
    assert path == tmp_path / "s" / "report.md"
    text = path.read_text()
    for key, name in study_plots.FIGURES.items():
        assert (tmp_path / "s" / "figures" / name).stat().st_size > 1000, key
        assert f"figures/{name}" in text
    assert "120 RPM / 110 kN" in text and "110 RPM / 105 kN" in text  # the paper's optima
    assert "3.92e-03" in text or "0.00392" in text
    assert "13-mode reduced model" in text
    # at the paper's deterministic optimum (120, 110) the fake has ss = 1.1 > 1.05
    assert "stick-slip factor constraint is violated" in text
    # rebuilt from the store alone: same report
    again = report.write_report(tmp_path / "s", tmp_path / "r2")
    assert again.read_text() == text
    # deterministic-only study: only the deterministic figures
    res = study.run_study(cfg, tmp_path / "d", deterministic_only=True, progress=False)
    figs = study_plots.plot_study(res, tmp_path / "d" / "figures")
    assert set(figs) == {"fig07", "fig08", "fig09", "fig10", "stress_det"}
    assert "Robust problem" not in report.write_report(res, tmp_path / "d").read_text()


def test_compare_with_paper_no_optimum(tmp_path, fake_engine):
    from drillopt import report

    res = study.run_study(
        small_config(**{"limits.stick_slip_max": 0.01}), tmp_path / "s", progress=False
    )
    text = report.compare_with_paper(res.summary(), robust=True)
    assert "there is no robust optimum" in text
