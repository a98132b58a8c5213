"""The study runner against a fake engine: decisions, certificates, growth, resume, store."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import drillopt
from drillopt.study import StoreError, run_study
from drillopt.study.fidelity import ROM_ERROR_METRICS


def _summary(out):
    return json.loads((out / "summary.json").read_text())


def _point(summary, rpm, wob):
    return next(p for p in summary["points"] if p["rpm"] == rpm and p["wob"] == wob)


@pytest.fixture
def tight(small):
    """Damage limit 0.15: the fake reduced model says 120/110 is infeasible (damage +60 %),
    the full-order model says it is feasible."""
    return small(**{"limits.damage_max": 0.15})


def test_decisions_certificates_and_optima(tmp_path, fake_engine, tight):
    res = run_study(tight, tmp_path / "s", progress=False)
    s = _summary(tmp_path / "s")
    # the mean-model certificate at every point, keyed by the metric names of `simulate --json`
    for p in s["points"]:
        assert set(p["rom_error"]) == set(ROM_ERROR_METRICS)
    top = _point(s, 120.0, 110.0)
    assert top["rom_error"]["fatigue_damage"] == pytest.approx(0.6)
    # the deterministic problem is decided by the full-order model (default preset)
    assert s["deterministic_model"] == "full" and top["feasible_deterministic"] is True
    assert s["deterministic"] == {"rpm": 120.0, "wob": 110.0, "J": top["J_deterministic"],
                                  "model": "full"}  # fmt: skip
    assert top["feasible_deterministic_by_model"] == {"full": True, "reduced": False}
    assert s["rom_flips"] == [[120.0, 110.0]]
    # 120/110: screened infeasible (the reduced model's bias), escalated, decided feasible by
    # the full-order model; it is the robust optimum
    assert top["screening"]["feasible"] is False and top["escalated"] is True
    assert top["model"] == "full" and top["feasible_robust"] is True
    assert s["robust"]["rpm"] == 120.0 and s["robust"]["wob"] == 110.0
    cert = {(c["rpm"], c["wob"]): c for c in s["certificate"]}
    assert cert[(120.0, 110.0)]["agree"] is False
    assert cert[(120.0, 110.0)]["structural"]["negligible"] is True
    # 100/110 is near its limit by the reduced model's error: with escalate = "all" (the
    # default preset) the full-order model decides it too
    low = _point(s, 100.0, 110.0)
    assert low["screening"]["final"] is False and low["screening"]["reason"] == "near a limit"
    assert low["escalated"] is True and low["model"] == "full" and (100.0, 110.0) in cert
    assert res.optimum_robust.rpm == 120.0


def test_escalating_only_optimum_candidates(tmp_path, fake_engine, tight):
    """escalate = "optimum": a non-final point that cannot be the optimum keeps its screening
    decision and says why; the optimum is the same."""
    run_study(tight.replace(**{"study.escalate": "optimum"}), tmp_path / "s", progress=False)
    s = _summary(tmp_path / "s")
    low = _point(s, 100.0, 110.0)
    assert low["escalated"] is False and low["model"] == "reduced"
    assert low["screening"]["final"] is False and low["screening"]["reason"] == "near a limit"
    assert (100.0, 110.0) not in {(c["rpm"], c["wob"]) for c in s["certificate"]}
    assert (s["robust"]["rpm"], s["robust"]["wob"]) == (120.0, 110.0)


def test_paper_preset_decides_with_its_own_model(tmp_path, fake_engine, tight):
    cfg = tight.replace(**{"study.escalate": "none", "study.deterministic_model": "reduced",
                           "study.max_samples": 0})  # fmt: skip
    run_study(cfg, tmp_path / "s", progress=False)
    s = _summary(tmp_path / "s")
    assert s["certificate"] == [] and all(p["model"] == "reduced" for p in s["points"])
    assert all(p["samples"] == 40 for p in s["points"])
    # the reduced model's deterministic damage bias (+60 %) makes 120/110 infeasible
    top = _point(s, 120.0, 110.0)
    assert top["feasible_deterministic"] is False
    assert top["feasible_deterministic_by_model"] == {"full": True, "reduced": False}


def test_samples_grow_bit_for_bit_and_cost_less(tmp_path, make_engine, tight):
    eng = make_engine()
    run_study(tight, tmp_path / "a", samples=40, max_samples=160, progress=False)
    first = sum(c[4] for c in eng.calls["monte_carlo"])
    eng.calls["monte_carlo"].clear()
    run_study(tight, tmp_path / "a", samples=60, max_samples=240, progress=False)
    grown = sum(c[4] for c in eng.calls["monte_carlo"])
    eng.calls["monte_carlo"].clear()
    run_study(tight, tmp_path / "b", samples=60, max_samples=240, progress=False)
    fresh = sum(c[4] for c in eng.calls["monte_carlo"])
    assert _summary(tmp_path / "a")["points"] == _summary(tmp_path / "b")["points"]
    assert first > 0 and grown < fresh / 2


def test_undecided_points_get_samples_up_to_the_maximum(tmp_path, fake_engine, small):
    # a limit on the 90 % quantile of the stick-slip factor at 100/100 (ss = 0.8): undecided
    cfg = small(**{"limits.stick_slip_max": 0.8 * (1 + 0.02 * 1.2816)})
    run_study(cfg, tmp_path / "s", progress=False)
    s = _summary(tmp_path / "s")
    for p in s["points"]:
        if p["feasible_robust"] == "undecided":
            assert p["samples"] == 160, p
    assert any(p["feasible_robust"] == "undecided" for p in s["points"])
    assert s["undecided"]


def test_max_samples_below_samples_is_refused(tmp_path, fake_engine, small):
    with pytest.raises(drillopt.errors.InvalidParameterError) as info:
        run_study(small(), tmp_path / "s", samples=100, max_samples=50, progress=False)
    assert "study.max_samples" in str(info.value) and "study.samples" in str(info.value)
    assert not (tmp_path / "s").exists()


def test_interrupt_and_resume(tmp_path, make_engine, tight):
    eng = make_engine()
    real = eng.monte_carlo
    n = {"calls": 0}

    def flaky(*args, **kw):
        n["calls"] += 1
        if n["calls"] == 5:
            raise KeyboardInterrupt
        return real(*args, **kw)

    eng.monte_carlo = flaky
    with pytest.raises(KeyboardInterrupt):
        run_study(tight, tmp_path / "a", progress=False)
    eng.monte_carlo = real
    run_study(tight, tmp_path / "a", progress=False)
    run_study(tight, tmp_path / "b", progress=False)
    assert _summary(tmp_path / "a")["points"] == _summary(tmp_path / "b")["points"]


def test_changed_config_is_refused(tmp_path, fake_engine, small):
    run_study(small(), tmp_path / "s", progress=False)
    with pytest.raises(StoreError, match="configuration differs"):
        run_study(small(**{"limits.risk": 0.2}), tmp_path / "s", progress=False)
    with pytest.raises(drillopt.errors.InvalidParameterError):
        run_study(small(**{"study.seed": 8}), tmp_path / "s", progress=False)


def test_store_of_an_older_identity_rule_is_reused(tmp_path, make_engine, small):
    # a store whose fingerprint was taken by a rule that kept more keys: its stored config has
    # this study's identity under the current rule, so it is resumed, not refused
    eng = make_engine()
    run_study(small(), tmp_path / "s", progress=False)
    sj = tmp_path / "s" / "study.json"
    content = json.loads(sj.read_text())
    content["fingerprint"] = "0" * 64
    sj.write_text(json.dumps(content))
    eng.calls["monte_carlo"].clear()
    eng.calls["simulate"].clear()
    run_study(small(), tmp_path / "s", progress=False)
    assert eng.calls == {"simulate": [], "monte_carlo": []}
    assert json.loads(sj.read_text())["fingerprint"] != "0" * 64


def test_foreign_directory_is_refused(tmp_path, fake_engine, small):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not empty"):
        run_study(small(), tmp_path / "s", progress=False)


def test_reopen_rewrites_nothing(tmp_path, make_engine, small):
    eng = make_engine()
    run_study(small(), tmp_path / "s", progress=False)
    nc = tmp_path / "s" / "study.nc"
    stamp = nc.stat().st_mtime_ns
    eng.calls["monte_carlo"].clear()
    eng.calls["simulate"].clear()
    run_study(small(), tmp_path / "s", progress=False)
    assert eng.calls == {"simulate": [], "monte_carlo": []}
    assert nc.stat().st_mtime_ns == stamp


def test_deterministic_only_then_robust(tmp_path, make_engine, small):
    eng = make_engine()
    res = run_study(small(), tmp_path / "s", deterministic_only=True, progress=False)
    assert eng.calls["monte_carlo"] == [] and res.optimum_robust is None
    assert all(p.feasible_robust == -1 for p in res.points)
    res = run_study(small(), tmp_path / "s", progress=False)
    assert eng.calls["monte_carlo"] and res.optimum_robust is not None


def test_refinement_around_the_robust_optimum(tmp_path, fake_engine, small):
    res = run_study(small(**{"study.refine": 1}), tmp_path / "s", progress=False)
    levels = {(p.rpm, p.wob): p.level for p in res.points}
    assert sum(1 for v in levels.values() if v == 1) >= 3
    assert all(100.0 <= r <= 120.0 and 100.0 <= w <= 110.0 for r, w in levels)


def test_failed_realizations_are_counted(tmp_path, make_engine, small):
    make_engine(fail_at={(100.0, 100.0): [3, 7]})
    run_study(small(), tmp_path / "s", progress=False)
    p = _point(_summary(tmp_path / "s"), 100.0, 100.0)
    assert p["n_failed"] == 2 and [f[0] for f in p["failures"]] == [3, 7]


def test_structural_effect_sends_the_point_up_the_ladder(tmp_path, make_engine, tight):
    """With large structural dispersions the full-order model (which cannot carry them) is not
    a valid reference: the escalated point is decided by the basis-doubling ladder."""
    make_engine(structural=40.0)
    cfg = tight.replace(**{"uncertainty.mass": 0.05, "model.axial_modes": 30,
                           "model.torsional_modes": 60})  # fmt: skip
    run_study(cfg, tmp_path / "s", progress=False)
    s = _summary(tmp_path / "s")
    cert = s["certificate"]
    assert cert and all(c["structural"]["negligible"] is False for c in cert)
    assert all(c["decision"]["model"].startswith("reduced:") for c in cert)
    assert all(c["ladder"] for c in cert)


def test_dataset_is_self_describing(tmp_path, fake_engine, tight):
    import xarray as xr

    run_study(tight, tmp_path / "s", progress=False)
    ds = xr.load_dataset(tmp_path / "s" / "study.nc", engine="h5netcdf")
    for name, var in ds.data_vars.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert ds["q_fatigue_damage"].attrs["units"] == "1"
    assert ds["q_von_mises_max"].attrs["units"] == "MPa"
    assert ds.attrs["Conventions"] == "CF-1.8" and ds.attrs["kernel"]
    i = int(np.flatnonzero((ds.rpm.values == 120) & (ds.wob.values == 110))[0])
    assert str(ds.model.values[int(ds["decided_by"].values[i])]) == "full"
    n = int(ds["samples"].values[i])
    model = list(ds.model.values).index("full")
    assert np.isfinite(ds["mc_rate_of_penetration"].values[model, i, :n]).all()
    assert math.isnan(ds.attrs.get("optimum_robust_J", math.nan)) is False


def test_deterministic_runs_of_one_weight_on_bit_go_to_the_engine_together(
    tmp_path, make_engine, small
):
    # an engine with simulate_speeds gets each model's speeds of one weight on bit in one call
    # (at most executor.DET_SPEEDS), and the study is the one of an engine without it.
    from drillopt.study import executor

    cfg = small(**{"study.rpm": [80.0 + 2.0 * i for i in range(10)], "study.wob": [100.0, 110.0]})
    plain = make_engine()
    run_study(cfg, tmp_path / "a", deterministic_only=True, progress=False)
    eng = make_engine()
    groups = []

    def simulate_speeds(rpms, wob, config=None, errors="raise"):
        groups.append((tuple(rpms), wob, config.model.kind))
        return [eng.simulate(r, wob, config) for r in rpms]

    eng.simulate_speeds = simulate_speeds
    run_study(cfg, tmp_path / "b", deterministic_only=True, progress=False)
    assert sorted((r, w, k) for g, w, k in groups for r in g) == sorted(plain.calls["simulate"])
    assert all(len(g) <= executor.DET_SPEEDS for g, _, _ in groups)
    assert len(groups) == 2 * 2 * 2  # 2 models x 2 weights on bit x (8 + 2 speeds)
    a, b = _summary(tmp_path / "a"), _summary(tmp_path / "b")
    for s in (a, b):
        s.pop("timings_s")
        s.pop("journal_size")
    assert a == b


def test_det_groups():
    from drillopt.study.executor import DET_SPEEDS, DetJob, det_groups

    jobs = [DetJob((r, w), m, "{}") for m in ("full", "reduced") for w in (100.0, 105.0)
            for r in range(11)]  # fmt: skip
    jobs.append(DetJob((3.0, 100.0), "full", '{"other": 1}'))
    groups = det_groups(jobs)
    assert sorted(id(j) for g in groups for j in g) == sorted(id(j) for j in jobs)
    for g in groups:
        assert len(g) <= DET_SPEEDS
        assert len({(j.model, j.cfg_json, j.key[1]) for j in g}) == 1
    assert [len(g) for g in groups] == [8, 3] * 4 + [1]
