"""The operating envelope against the fake engine: rows, bands, refinement, store."""

from __future__ import annotations

import json

import pytest

from drillopt.errors import InvalidParameterError
from drillopt.study.envelope import (
    EnvelopeSettings,
    best_candidates,
    frontier_strategy,
    run_envelope,
)
from drillopt.study.envelope_text import format_envelope, write_envelope_report
from drillopt.study.frontier import Band

SETTINGS = EnvelopeSettings(
    rpm=(100.0, 120.0),
    wob=(90.0, 100.0, 110.0),
    samples=40,
    max_samples=160,
    refine=2,
    refine_robust_speeds="all",
)


@pytest.fixture
def cfg(small):
    # damage limit 0.1: the fake full-order damage 0.1 ss^3 crosses it inside the grid
    return small(**{"limits.damage_max": 0.1})


def test_rows_bands_and_best(tmp_path, fake_engine, cfg):
    res = run_envelope(cfg, tmp_path / "e", settings=SETTINGS, progress=False)
    env = json.loads((tmp_path / "e" / "envelope.json").read_text())
    assert [r["rpm"] for r in env["robust"]] == [100.0, 120.0]
    for row in env["robust"] + env["deterministic"]:
        assert set(row) >= {"rpm", "wob_max", "wob_low", "wob_high", "J"}
        if row["wob_low"] is not None and row["wob_high"] is not None:
            assert row["wob_low"] <= row["wob_max"] <= row["wob_high"]
            # refinement: the band is narrower than the grid step
            assert row["wob_high"] - row["wob_low"] < 10.0
    for key in ("best_robust", "best_deterministic"):
        assert set(env[key]) >= {"rpm", "wob", "J"}
    # the deterministic envelope follows the full-order damage 0.1 ss^3 <= 0.1, i.e. ss <= 1:
    # at 120 RPM, ss = 0.9 + (wob - 90) / 100 <= 1 up to wob = 100
    det120 = next(r for r in env["deterministic"] if r["rpm"] == 120.0)
    assert det120["wob_low"] <= 100.0 <= det120["wob_high"]
    assert res.best_deterministic["rpm"] in (100.0, 120.0)
    assert "operating envelope" in format_envelope(res)
    report = write_envelope_report(res)
    assert (
        report.exists() and (tmp_path / "e" / "figures" / "figE1_envelope_ratio_map.png").exists()
    )


def test_the_envelope_leaves_out_the_displacement_norm_and_the_study_does_not(
    tmp_path, fake_engine, cfg
):
    """The envelope's realizations skip conv(n_s)'s norm; the study's keep it."""
    from drillopt.study import run_study

    run_envelope(cfg, tmp_path / "e", settings=SETTINGS, progress=False)
    asked = fake_engine.norm_calls
    assert asked and not any(asked)
    fake_engine.norm_calls.clear()
    run_study(cfg, tmp_path / "s", progress=False)
    asked = fake_engine.norm_calls
    assert asked and all(asked)


def test_resume_computes_nothing_more(tmp_path, make_engine, cfg):
    eng = make_engine()
    run_envelope(cfg, tmp_path / "e", settings=SETTINGS, progress=False)
    first = json.loads((tmp_path / "e" / "envelope.json").read_text())
    eng.calls["monte_carlo"].clear()
    eng.calls["simulate"].clear()
    run_envelope(cfg, tmp_path / "e", settings=SETTINGS, progress=False)
    assert eng.calls == {"simulate": [], "monte_carlo": []}
    again = json.loads((tmp_path / "e" / "envelope.json").read_text())
    assert again["robust"] == first["robust"]


def test_frontier_points_are_escalated(tmp_path, fake_engine, small):
    # the fake reduced model's damage bias (+60 % at 110 kN) puts its decision within its own
    # error of the limit there: the frontier point goes to the full-order model
    cfg = small(**{"limits.damage_max": 0.15})
    res = run_envelope(cfg, tmp_path / "e", settings=SETTINGS, progress=False)
    esc = [(p.rpm, p.wob) for p in res.study.points if p.decision and p.decision.escalated]
    assert esc and all(p[1] >= 100.0 for p in esc)


def _summary(n, *quantiles):
    return {
        "samples": n,
        "quantiles": {
            f"c{i}": {"value": v, "low": lo, "high": hi, "limit": 1.0, "status": st}
            for i, (v, lo, hi, st) in enumerate(quantiles)
        },
    }


def test_futility_predicts_whether_max_samples_can_decide():
    from drillopt.robust import FEASIBLE, UNDECIDED
    from drillopt.study.decide import futile

    # at 40 of 160 samples an interval narrows by sqrt(1/4) = 1/2 about its estimate
    near = _summary(40, (0.95, 0.8, 1.2, UNDECIDED))  # -> [0.875, 1.075]: still straddles
    far = _summary(40, (0.6, 0.4, 1.3, UNDECIDED))  # -> [0.5, 0.95]: may clear the limit
    assert futile(near, 160) and not futile(far, 160)
    assert not futile(near, 40)  # the last size is never futile
    # every straddling constraint must be hopeless; a settled one does not count
    both = _summary(40, (0.95, 0.8, 1.2, UNDECIDED), (0.6, 0.4, 1.3, UNDECIDED))
    assert not futile(both, 160)
    assert futile(_summary(40, (0.95, 0.8, 1.2, UNDECIDED), (0.2, 0.1, 0.3, FEASIBLE)), 160)
    assert not futile(_summary(40, (float("nan"), -float("inf"), float("inf"), UNDECIDED)), 160)


def test_futility_stops_sampling_early_and_is_reported(tmp_path, make_engine, small):
    # at 120 RPM the fake full-order damage 0.1 ss^3 reaches 0.103 near 98 kN: the frontier
    # point's interval straddles the limit and would still straddle it at 320 realizations
    eng = make_engine()
    cfg = small(**{"limits.damage_max": 0.103})
    grid = {"rpm": (120.0,), "wob": tuple(96.0 + i for i in range(9)), "refine": 0}
    on = EnvelopeSettings(**grid, samples=40, max_samples=320, refine_robust=0, futility=True)
    off = EnvelopeSettings(**grid, samples=40, max_samples=320, refine_robust=0, futility=False)
    run_envelope(cfg, tmp_path / "off", settings=off, progress=False)
    n_off = sum(c[4] for c in eng.calls["monte_carlo"])  # realizations computed
    eng.calls["monte_carlo"].clear()
    res = run_envelope(cfg, tmp_path / "on", settings=on, progress=False)
    n_on = sum(c[4] for c in eng.calls["monte_carlo"])
    env = json.loads((tmp_path / "on" / "envelope.json").read_text())
    stopped = [p for p in res.study.points if p.decision and p.decision.futile]
    assert stopped and env["stopped_futile"] == len(stopped) and env["futility"] is True
    for p in stopped:  # undecided, with fewer realizations than the maximum
        assert p.decision.summary["feasible"] == 2 and p.decision.n < 320
    assert n_on < n_off
    assert "predicted not to decide" in format_envelope(res)


def test_envelope_settings_do_not_enter_the_store_identity(tmp_path, fake_engine, small):
    from drillopt.study.store import identity_fingerprint

    cfg = small()
    assert identity_fingerprint(cfg) == identity_fingerprint(
        cfg.replace(**{"envelope.futility": False, "envelope.samples": 20})
    )
    assert identity_fingerprint(cfg) != identity_fingerprint(cfg.replace(**{"limits.risk": 0.2}))


def test_robust_and_deterministic_refinement_levels(tmp_path, fake_engine, cfg):
    import dataclasses

    st = dataclasses.replace(SETTINGS, refine=2, refine_robust=0)
    res = run_envelope(cfg, tmp_path / "e", settings=st, progress=False)
    refined = [p for p in res.study.points if p.level > 0]
    assert refined and all(p.decision is None for p in refined)  # deterministic runs only
    assert max(p.level for p in refined) == 2
    env = json.loads((tmp_path / "e" / "envelope.json").read_text())
    assert (env["refine"], env["refine_robust"]) == (2, 0)


def test_best_candidates_are_the_speeds_that_reach_the_best_feasible_j():
    def b(J, J_low):
        return Band(95.0, 100.0, 97.0, J, J_low, False)

    bands = {
        100.0: b(0.0030, 0.0029),
        110.0: b(0.0035, 0.0033),  # the best point decided feasible: J_low = 0.0034 at 120
        115.0: b(0.0034, 0.0033),  # its envelope J reaches 0.0034: a candidate
        120.0: b(0.0036, 0.0034),
        125.0: Band(None, 90.0, None, None, None, False),  # infeasible everywhere
    }
    assert best_candidates(bands) == {110.0, 115.0, 120.0}
    # no point decided feasible anywhere: nothing to compare with, every speed is refined
    none = {100.0: Band(None, 95.0, None, None, None, False)}
    assert best_candidates(none) == {100.0}


def test_robust_refinement_only_at_the_best_speeds(tmp_path, fake_engine, small):
    import dataclasses

    from drillopt.study.envelope import _robust_bands

    # the fake stress 150 + wob / 2 (2 % noise) alone decides: the frontier lies between 90
    # and 110 kN at every speed, where J = 1e-3 (1 + rpm / 100 + wob / 100) grows with the
    # speed, so only the fastest speed can hold the best J
    cfg = small(
        **{"limits.stress_max": 210.0, "limits.damage_max": 100.0, "limits.stick_slip_max": 100.0}
    )
    grid = dict(rpm=(80.0, 100.0, 120.0), wob=(90.0, 110.0, 130.0))
    every = dataclasses.replace(SETTINGS, **grid, refine=0, refine_robust=1)
    best = dataclasses.replace(every, refine_robust_speeds="best")
    res_all = run_envelope(cfg, tmp_path / "all", settings=every, progress=False)
    res_best = run_envelope(cfg, tmp_path / "best", settings=best, progress=False)

    def refined(res):
        return {(p.rpm, p.wob) for p in res.study.points if p.level > 0 and p.decision}

    assert refined(res_best) < refined(res_all)  # fewer Monte Carlo points, the same kind
    # the speeds refined are those of the level-0 bands that can hold the best J
    level0 = [p for p in res_best.study.points if p.level == 0]
    keep = best_candidates(_robust_bands(level0, cfg.limits))
    assert keep and {r for r, _ in refined(res_best)} <= keep
    assert {r for r, _ in refined(res_all)} > keep
    env = json.loads((tmp_path / "best" / "envelope.json").read_text())
    assert env["refine_robust_speeds"] == "best"
    # the rows of the speeds not refined are those of the grid alone
    for row in env["robust"]:
        if row["rpm"] not in keep and row["wob_low"] is not None:
            assert row["wob_low"] in grid["wob"]


def test_bad_settings(tmp_path, fake_engine, cfg):
    bad = EnvelopeSettings(rpm=(100.0,), wob=(90.0,), samples=50, max_samples=20, refine=0)
    with pytest.raises(InvalidParameterError, match="envelope.max_samples"):
        run_envelope(cfg, tmp_path / "e", settings=bad, progress=False)
    where = EnvelopeSettings(rpm=(100.0,), wob=(90.0,), refine_robust_speeds="some")
    with pytest.raises(InvalidParameterError, match="envelope.refine_robust_speeds"):
        run_envelope(cfg, tmp_path / "e", settings=where, progress=False)


def test_strategy_picks_the_lowest_unsettled_point_above_the_feasible_run():
    from drillopt.study.decide import PointDecision

    def d(final, feasible):
        pd = PointDecision()
        pd.final = final
        pd.screen = {"feasible": feasible}
        return pd

    keys = [(100.0, 90.0), (100.0, 95.0), (100.0, 100.0), (100.0, 105.0)]
    dec = {keys[0]: d(True, 1), keys[1]: d(False, 1), keys[2]: d(False, 2), keys[3]: d(True, 0)}
    assert frontier_strategy(dec, keys) == [keys[1]]
    dec[keys[1]].escalated = True  # escalated, not complete: nothing more at this speed
    assert frontier_strategy(dec, keys) == []
    dec[keys[1]].complete = True
    dec[keys[1]].summary = {"feasible": 1}
    assert frontier_strategy(dec, keys) == [keys[2]]
    # the speeds are independent: one point of each in the same round
    other = [(110.0, 90.0), (110.0, 95.0)]
    dec.update({other[0]: d(True, 1), other[1]: d(False, 2)})
    assert frontier_strategy(dec, keys + other) == [keys[2], other[1]]
    # a point that the converged model leaves undecided fixes the band's lower end: the points
    # above it are not escalated, and count as undecided in the band until one is settled
    keys5 = [*keys[:3], (100.0, 102.5), keys[3]]
    dec[keys5[3]] = d(False, 0)
    dec[keys[2]].escalated = dec[keys[2]].complete = True
    dec[keys[2]].summary = {"feasible": 2}
    assert frontier_strategy(dec, keys5) == []
    from drillopt.study.envelope import _band_status

    assert [_band_status(dec[k]) for k in keys5] == [1, 1, 2, 2, 0]


def test_consistency_with_a_study():
    from drillopt.study.envelope_text import consistency

    env = {"robust": [{"rpm": 100.0, "wob_low": 95.0, "wob_high": 100.0}]}
    summary = {"points": [
        {"rpm": 100.0, "wob": 95.0, "feasible_robust": True},
        {"rpm": 100.0, "wob": 100.0, "feasible_robust": False},
        {"rpm": 100.0, "wob": 105.0, "feasible_robust": True},   # above wob_high
        {"rpm": 100.0, "wob": 90.0, "feasible_robust": False},   # below wob_low
        {"rpm": 100.0, "wob": 97.0, "feasible_robust": "undecided"},
        {"rpm": 110.0, "wob": 90.0, "feasible_robust": True},    # no such speed
    ]}  # fmt: skip
    c = consistency(env, summary)
    assert c["checked"] == 4
    assert [(v["wob"], v["study"]) for v in c["violations"]] == [
        (105.0, "feasible"),
        (90.0, "infeasible"),
    ]


def test_interrupted_envelope_resumes_to_the_same_result(tmp_path, make_engine, cfg):
    eng = make_engine()
    real = eng.monte_carlo
    n = {"calls": 0}

    def flaky(*args, **kw):
        n["calls"] += 1
        if n["calls"] == 6:
            raise KeyboardInterrupt
        return real(*args, **kw)

    eng.monte_carlo = flaky
    with pytest.raises(KeyboardInterrupt):
        run_envelope(cfg, tmp_path / "a", settings=SETTINGS, progress=False)
    eng.monte_carlo = real
    run_envelope(cfg, tmp_path / "a", settings=SETTINGS, progress=False)
    run_envelope(cfg, tmp_path / "b", settings=SETTINGS, progress=False)
    a = json.loads((tmp_path / "a" / "envelope.json").read_text())
    b = json.loads((tmp_path / "b" / "envelope.json").read_text())
    for key in ("robust", "deterministic", "best_robust", "best_deterministic", "realizations"):
        assert a[key] == b[key], key


def test_envelope_maps_and_report_from_the_stored_arrays(tmp_path, fake_engine, cfg):
    import numpy as np
    import xarray as xr

    from checks import runs_without_xarray
    from drillopt.plot.envelope import grid_maps
    from drillopt.study.arrays import StudyArrays, load_arrays
    from drillopt.study.envelope import probability_of_feasibility

    res = run_envelope(cfg, tmp_path / "e", settings=SETTINGS, progress=False)
    path = tmp_path / "e" / "envelope.nc"
    fast = load_arrays(path)
    assert isinstance(fast, StudyArrays)  # envelope.nc is read without xarray
    maps = grid_maps(fast)
    for key, values in grid_maps(xr.load_dataset(path, engine="h5netcdf")).items():
        np.testing.assert_array_equal(maps[key], values, err_msg=key)
    # the probability of feasibility of every grid point, against the store's realizations
    checked = 0
    for p in res.study.points:
        if p.level == 0 and p.decision is not None and p.decision.summary is not None:
            y, x = np.searchsorted(maps["wob"], p.wob), np.searchsorted(maps["rpm"], p.rpm)
            expected = probability_of_feasibility(res.study, p)
            assert maps["probability"][y, x] == pytest.approx(expected, nan_ok=True)
            checked += 1
    assert checked == len(SETTINGS.rpm) * len(SETTINGS.wob)
    # the report of the stored envelope draws its figures without importing xarray
    figures = tmp_path / "e" / "figures"
    assert not figures.exists()
    runs_without_xarray(
        "from drillopt.study.envelope_text import write_envelope_report\n"
        f"write_envelope_report({str(tmp_path / 'e')!r})"
    )
    assert sorted(p.name for p in figures.iterdir() if p.suffix == ".png") == [
        "figE1_envelope_ratio_map.png",
        "figE2_probability_of_feasibility.png",
        "figE3_J_along_envelope.png",
    ]
