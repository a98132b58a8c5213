"""Tests of the public simulation API (drillopt.api) against independent values.

Expected values come from SPEC section 7 (computed independently of this code), from analytic
results (static bar under gravity, the initial rigid motion, Eq. 45, Appendix C) or from
relations between two runs (bases, threads, chunks, seeds); none was read off this code.
"""

from __future__ import annotations

import _thread
import json
import math
import signal
import time

import numpy as np
import pytest

import drillopt
from checks import (
    BAD_CONFIG,
    FC,
    HOURS_OF_WORK,
    RPM,
    SPEC_METRICS,
    WOB_KN,
    analytic_static,
    full_config,
    raises_fast,
)
from drillopt.api import HISTORY_UNITS, METRIC_UNITS
from drillopt.config import Config

OMEGA = 2.0 * math.pi * RPM / 60.0  # rad/s

#: A 4 s run with its metric window on (2, 4) s, for the Monte Carlo tests.
SHORT = {
    "integration.duration": 4.0,
    "integration.window_start": 2.0,
    "integration.window_end": 4.0,
}
ZERO_DISPERSION = {
    "uncertainty.mass": 0.0,
    "uncertainty.damping": 0.0,
    "uncertainty.stiffness": 0.0,
    "uncertainty.bit_rock": 0.0,
}
#: Metrics that legitimately differ between two otherwise equivalent runs.
UNSTABLE = ("wall_time_s",)


def short_config() -> Config:
    return Config.default().replace(**SHORT)


@pytest.fixture(scope="module")
def full_point() -> drillopt.SimulationResult:
    """The full-order model at the SPEC check point (100 RPM, 100 kN, 100 s)."""
    return drillopt.simulate(RPM, WOB_KN, full_config())


@pytest.fixture(scope="module")
def reduced_point() -> drillopt.SimulationResult:
    """The default preset (reduced model) at the SPEC check point."""
    return drillopt.simulate(RPM, WOB_KN, Config.default())


def _window(result: drillopt.SimulationResult) -> np.ndarray:
    t = result.history["time"]
    integ = result.config.integration
    eps = 1e-9 * integ.duration
    return (t >= integ.window_start - eps) & (t <= integ.window_end + eps)


def _index(result: drillopt.SimulationResult, t: float) -> int:
    times = result.history["time"]
    i = int(np.argmin(np.abs(times - t)))
    assert times[i] == pytest.approx(t, abs=1e-9)
    return i


# =============================================================================================
# SPEC section 7 check values (full-order model, 100 RPM, 100 kN)


@pytest.mark.parametrize(("key", "expected"), sorted(SPEC_METRICS.items()))
def test_spec_check_values(full_point, key, expected):
    assert full_point.metrics[key] == pytest.approx(expected, rel=0.01)


# =============================================================================================
# relations between the metrics and analytic formulas


def test_stick_slip_factor_from_history(full_point):
    """Eq. 45 on the recorded bit speed over the window (decimated every 10 ms, so the
    extremes of the record can only be inside those of the metric)."""
    w = full_point.history["bit_speed"][_window(full_point)]
    expected = (w.max() - w.min()) / (w.max() + w.min())
    assert full_point.metrics["stick_slip_factor"] == pytest.approx(expected, rel=5e-3)


def test_drilled_length_from_history(full_point):
    """p_d is the bit's advance between t0 and t1, read on the displacement record."""
    h, integ = full_point.history, full_point.config.integration
    i0, i1 = _index(full_point, integ.window_start), _index(full_point, integ.window_end)
    advance = h["bit_displacement"][i1] - h["bit_displacement"][i0]
    assert full_point.metrics["drilled_length"] == pytest.approx(advance, rel=1e-9)


def _goodman_damage(m: dict[str, float], cfg: Config, cycles: float) -> float:
    """Appendix C and Eq. 42 with the stresses in MPa."""
    f = cfg.fatigue
    s_eq = m["stress_amplitude"] / (1.0 - m["stress_mean"] / (f.ultimate_strength * 1e-6))
    return (
        cycles
        / f.wohler_coefficient
        * s_eq**f.wohler_exponent
        * (f.reference_penetration / m["drilled_length"])
    )


def test_fatigue_damage_is_goodman_wohler_miner(full_point):
    m = full_point.metrics
    expected = _goodman_damage(m, full_point.config, m["fatigue_cycles"])
    assert m["fatigue_damage"] == pytest.approx(expected, rel=1e-9)


def test_crossing_count_matches_history(full_point):
    """SPEC section 5: up-crossings of sigma_m with a +-0.1 sigma_a band, counted again on the
    (decimated) stress history."""
    m = full_point.metrics
    s = full_point.history["von_mises_stress"][_window(full_point)] * 1e-6
    band = full_point.config.fatigue.hysteresis * m["stress_amplitude"]
    low, high = m["stress_mean"] - band, m["stress_mean"] + band
    count, was_low = 0, False
    for v in s:
        if v < low:
            was_low = True
        elif v > high:
            count += was_low
            was_low = False
    assert abs(count - m["fatigue_cycles"]) <= 1


@pytest.mark.parametrize("rpm", [100.0, 90.0])
def test_fatigue_revolutions(reduced_point, rpm):
    base = Config.default()
    crossings = reduced_point if rpm == RPM else drillopt.simulate(rpm, WOB_KN, base)
    rev = drillopt.simulate(rpm, WOB_KN, base.replace(**{"fatigue.cycles": "revolutions"}))
    integ = base.integration
    expected_n = rpm / 60.0 * (integ.window_end - integ.window_start)
    assert rev.metrics["fatigue_cycles"] == pytest.approx(expected_n, rel=1e-12)
    # same stresses, only n changes: the damage scales by the ratio of the cycle counts
    for key in ("stress_amplitude", "stress_mean", "drilled_length"):
        assert rev.metrics[key] == crossings.metrics[key]
    ratio = rev.metrics["fatigue_cycles"] / crossings.metrics["fatigue_cycles"]
    assert rev.metrics["fatigue_damage"] == pytest.approx(
        crossings.metrics["fatigue_damage"] * ratio, rel=1e-12
    )
    assert rev.metrics["fatigue_damage"] == pytest.approx(
        _goodman_damage(rev.metrics, base, expected_n), rel=1e-9
    )


def test_fatigue_rainflow(full_point):
    import rainflow

    cfg = full_config().replace(**{"fatigue.cycles": "rainflow"})
    r = drillopt.simulate(RPM, WOB_KN, cfg)
    d = r.metrics["fatigue_damage"]
    assert math.isfinite(d) and d > 0
    assert r.metrics["fatigue_cycles"] > 0
    # the same stresses as the crossings run
    assert r.metrics["stress_amplitude"] == full_point.metrics["stress_amplitude"]
    # Goodman per rainflow cycle (independent `rainflow` package) on the decimated history
    f = cfg.fatigue
    s = r.history["von_mises_stress"][_window(r)] * 1e-6
    dtilde = sum(
        count
        / f.wohler_coefficient
        * ((rng / 2) / (1 - mean / (f.ultimate_strength * 1e-6))) ** f.wohler_exponent
        for rng, mean, count, _, _ in rainflow.extract_cycles(s)
    )
    expected = dtilde * f.reference_penetration / r.metrics["drilled_length"]
    assert d == pytest.approx(expected, rel=0.02)


# =============================================================================================
# histories and units


def test_history_keys_lengths_and_initial_state(full_point):
    h, m = full_point.history, full_point.metrics
    assert set(m) == set(METRIC_UNITS)
    assert set(h) == set(HISTORY_UNITS)
    integ = full_point.config.integration
    n = round(integ.duration / integ.history_interval) + 1
    for key, arr in h.items():
        assert isinstance(arr, np.ndarray) and arr.shape == (n,), key
        assert np.all(np.isfinite(arr)), key
    np.testing.assert_allclose(h["time"], np.arange(n) * integ.history_interval, atol=1e-9)
    # SPEC section 3: rigid-motion start at the prestressed state
    br = full_point.config.bit_rock
    z = OMEGA / math.sqrt(OMEGA**2 + br.regularization**2)
    u_dot0 = z**2 * (br.a2 * FC - br.a1) + br.a3 * OMEGA * z
    assert h["rate_of_penetration"][0] == pytest.approx(u_dot0, rel=1e-9)
    assert h["bit_speed"][0] == pytest.approx(OMEGA, rel=1e-12)
    assert h["weight_on_bit"][0] == pytest.approx(-FC, rel=1e-9)  # negative in compression
    cfg = full_point.config
    x_bit = cfg.string.drill_pipe_length + cfg.string.drill_collar_length
    u_bit0 = analytic_static(cfg, FC, np.array([x_bit]))[0]
    assert h["bit_displacement"][0] == pytest.approx(u_bit0, rel=1e-8)


def test_initial_stress_is_static_von_mises(full_point):
    """At t = 0 the twist is zero: sigma = k_f E (u' + u'^2/2) with u' the static strain of the
    drill-pipe element that ends at x = 1400 m."""
    cfg = full_point.config
    s = cfg.string
    le = (s.drill_pipe_length + s.drill_collar_length) / s.elements
    u = analytic_static(cfg, FC, np.array([s.drill_pipe_length - le, s.drill_pipe_length]))
    strain = (u[1] - u[0]) / le
    sigma = cfg.fatigue.stress_concentration * s.young_modulus * abs(strain + 0.5 * strain**2)
    assert full_point.history["von_mises_stress"][0] == pytest.approx(sigma, rel=1e-6)


def test_history_consistent_with_metrics(full_point):
    h, m = full_point.history, full_point.metrics
    w = _window(full_point)
    # stress: history in Pa, metrics in MPa; the decimated max cannot exceed the true max
    vm = h["von_mises_stress"][w] * 1e-6
    assert vm.max() <= m["von_mises_max"] * (1 + 1e-12)
    assert vm.max() == pytest.approx(m["von_mises_max"], rel=5e-3)
    assert (vm.max() - vm.min()) / 2 == pytest.approx(m["stress_amplitude"], rel=5e-3)
    assert (vm.max() + vm.min()) / 2 == pytest.approx(m["stress_mean"], rel=5e-3)
    # bit speed extremes
    ws = h["bit_speed"][w]
    span = m["bit_speed_max"] - m["bit_speed_min"]
    assert m["bit_speed_min"] - 1e-12 <= ws.min() <= m["bit_speed_min"] + 0.01 * span
    assert m["bit_speed_max"] - 0.01 * span <= ws.max() <= m["bit_speed_max"] + 1e-12
    # weight on bit: history is f_bit (negative), metric positive in compression
    assert np.mean(h["weight_on_bit"][w]) == pytest.approx(-m["weight_on_bit_mean"], rel=1e-4)
    # rate of penetration, Eq. 38, from the samples at t0 and t1
    integ = full_point.config.integration
    i0, i1 = _index(full_point, integ.window_start), _index(full_point, integ.window_end)
    t = h["time"]
    rop = (h["bit_displacement"][i1] - h["bit_displacement"][i0]) / (t[i1] - t[i0])
    assert rop == pytest.approx(m["rate_of_penetration"], rel=1e-9)


# =============================================================================================
# bases and reduced models


def _assert_metrics_close(a, b, rel, skip=()):
    for key in a:
        if key in skip:
            continue
        assert b[key] == pytest.approx(a[key], rel=rel, abs=1e-12), key


def test_full_order_free_free_equals_clamped_top(full_point):
    assert full_point.config.model.basis == "clamped-top"
    ff = drillopt.simulate(RPM, WOB_KN, full_config().replace(**{"model.basis": "free-free"}))
    _assert_metrics_close(
        full_point.metrics,
        ff.metrics,
        rel=1e-7,
        skip=("wall_time_s", "newton_iterations_max", "displacement_norm_integral"),
    )


@pytest.mark.parametrize("basis", ["clamped-top", "free-free"])
def test_reduced_with_all_modes_equals_full(basis):
    """Keeping every mode spans the whole space: the reduced model is the full-order one."""
    short = {
        "integration.duration": 10.0,
        "integration.window_start": 5.0,
        "integration.window_end": 10.0,
    }
    full = drillopt.simulate(RPM, WOB_KN, full_config().replace(**short, **{"model.basis": basis}))
    n = Config.default().string.elements
    every = {
        "model.kind": "reduced",
        "model.basis": basis,
        "model.axial_modes": n,
        "model.torsional_modes": n,
    }
    red = drillopt.simulate(RPM, WOB_KN, Config.default().replace(**short, **every))
    _assert_metrics_close(
        full.metrics,
        red.metrics,
        rel=1e-6,
        skip=("wall_time_s", "newton_iterations_max", "displacement_norm_integral"),
    )


def test_default_reduced_model_within_one_percent(full_point, reduced_point):
    """The project's claim for its default preset (docs/verification.md)."""
    assert reduced_point.config.model.kind == "reduced"
    for key in ("rate_of_penetration", "stick_slip_factor", "stress_amplitude", "von_mises_max"):
        assert reduced_point.metrics[key] == pytest.approx(full_point.metrics[key], rel=0.01), key


# =============================================================================================
# bad inputs


def test_simulate_speeds_gives_the_bits_of_each_run_alone():
    # eleven speeds: the full-order model runs them side by side (lanes of eight, two, one),
    # the reduced model one after the other; each speed must be its own run, bit for bit.
    rpms = [80.0 + 4.0 * i for i in range(11)]
    for cfg in (full_config().replace(**SHORT), short_config()):
        together = drillopt.simulate_speeds(rpms, 105.0, cfg)
        assert len(together) == len(rpms)
        for rpm, t in zip(rpms, together, strict=True):
            assert isinstance(t, drillopt.SimulationResult)
            alone = drillopt.simulate(rpm, 105.0, cfg)
            assert (t.rpm, t.wob, t.config) == (rpm, 105.0, cfg)
            for k, v in alone.metrics.items():
                if k not in UNSTABLE:
                    assert t.metrics[k] == v, (rpm, k)
            assert t.history.keys() == alone.history.keys()
            for k, v in alone.history.items():
                np.testing.assert_array_equal(t.history[k], v, err_msg=f"{rpm} RPM {k}")
    assert drillopt.simulate_speeds([], WOB_KN) == []


def test_simulate_speeds_errors(monkeypatch):
    # a failed speed: raised by default (after every run), returned in its place on request.
    import drillopt.api as api

    good = ({"rate_of_penetration": 1.0, "von_mises_max": 2e8, "stress_amplitude": 1e8,
             "stress_mean": 1e8}, {"time": np.zeros(1)})  # fmt: skip
    failed = drillopt.ConvergenceError("Newton did not converge at step 7")

    class Engine:
        def simulate_speeds(self, params_json, rpms, wob):
            return [good, failed, good][: len(rpms)]

        def kernel(self):
            return "fake"

    monkeypatch.setattr(api, "core", lambda: Engine())
    out = drillopt.simulate_speeds([80.0, 90.0, 100.0], WOB_KN, errors="return")
    assert out[1] is failed and out[0].metrics["von_mises_max"] == 200.0  # MPa
    with pytest.raises(drillopt.ConvergenceError, match="step 7"):
        drillopt.simulate_speeds([80.0, 90.0, 100.0], WOB_KN)
    with pytest.raises(drillopt.InvalidParameterError, match="errors"):
        drillopt.simulate_speeds([80.0], WOB_KN, errors="ignore")
    for bad in (100.0, "100", None):
        with pytest.raises(drillopt.InvalidParameterError, match="rpms: must be a sequence"):
            drillopt.simulate_speeds(bad, WOB_KN)
    assert len(drillopt.simulate_speeds(np.array([80.0, 90.0]), WOB_KN, errors="return")) == 2


def test_invalid_parameter_error_is_value_error():
    assert issubclass(drillopt.InvalidParameterError, ValueError)
    assert issubclass(drillopt.InvalidParameterError, drillopt.DrillError)


@pytest.mark.parametrize(("field", "value"), BAD_CONFIG)
def test_bad_config_rejected_before_running(field, value):
    cfg = Config.default().replace(**{field: value})  # engine ranges are the engine's
    raises_fast(lambda: drillopt.simulate(RPM, WOB_KN, cfg), field)
    raises_fast(lambda: drillopt.monte_carlo(RPM, WOB_KN, HOURS_OF_WORK, 0, cfg), field)
    raises_fast(cfg.validate, field)


@pytest.mark.parametrize(
    ("rpm", "wob", "names"),
    [
        (0.0, WOB_KN, ("rpm",)),
        (-10.0, WOB_KN, ("rpm",)),
        (math.nan, WOB_KN, ("rpm",)),
        (RPM, -1.0, ("wob", "kN")),
        (RPM, 1e6, ("wob", "kN")),  # a weight given in N by mistake
        (RPM, math.inf, ("wob", "kN")),
    ],
)
def test_bad_operating_point(rpm, wob, names):
    cfg = Config.default()
    raises_fast(lambda: drillopt.simulate(rpm, wob, cfg), *names)
    raises_fast(lambda: drillopt.monte_carlo(rpm, wob, 1000, 0, cfg), *names)
    raises_fast(lambda: drillopt.simulate_speeds([RPM] * 1000 + [rpm], wob, cfg), *names)


@pytest.mark.parametrize(
    ("kwargs", "name"), [({"samples": 0}, "samples"), ({"threads": 0}, "threads")]
)
def test_bad_monte_carlo_arguments(kwargs, name):
    args = {"samples": 1000, "seed": 0, "config": Config.default(), **kwargs}
    raises_fast(lambda: drillopt.monte_carlo(RPM, WOB_KN, **args), name)


# =============================================================================================
# Monte Carlo


def _same_realizations(a, b):
    for key in a.metrics:
        if key in UNSTABLE:
            continue
        np.testing.assert_array_equal(a.metrics[key], b.metrics[key], err_msg=key)


@pytest.fixture(scope="module")
def mc6() -> drillopt.MonteCarloResult:
    return drillopt.monte_carlo(RPM, WOB_KN, 6, 7, short_config(), threads=1)


def test_monte_carlo_without_the_displacement_norm(mc6):
    """Leaving out conv(n_s)'s norm changes no other metric's bits."""
    b = drillopt.monte_carlo(RPM, WOB_KN, 6, 7, short_config(), threads=2,
                             displacement_norm=False)  # fmt: skip
    assert np.isfinite(mc6.metrics["displacement_norm_integral"]).all()
    assert np.isnan(b.metrics["displacement_norm_integral"]).all()
    assert b.ok.all() and b.summary == mc6.summary
    for key in mc6.metrics:
        if key not in UNSTABLE and key != "displacement_norm_integral":
            np.testing.assert_array_equal(mc6.metrics[key], b.metrics[key], err_msg=key)
    raises_fast(
        lambda: drillopt.monte_carlo(RPM, WOB_KN, 1000, 0, displacement_norm="no"),
        "displacement_norm",
    )


def test_monte_carlo_structure(mc6):
    sim = drillopt.simulate(RPM, WOB_KN, short_config())
    assert set(mc6.metrics) == set(sim.metrics)
    for key, arr in mc6.metrics.items():
        assert arr.shape == (6,), key
    assert mc6.ok.shape == (6,) and mc6.ok.dtype == bool and mc6.ok.all()
    assert mc6.failures == []
    assert (mc6.seed, mc6.samples, mc6.first) == (7, 6, 0)
    s = mc6.summary
    assert s["samples"] == 6 and s["failed"] == 0
    assert s["risk"] == pytest.approx(0.1) and s["confidence"] == pytest.approx(0.95)
    j = s["J"]
    assert set(j) == {"value", "low", "high"}
    assert j["value"] == pytest.approx(np.mean(mc6.metrics["rate_of_penetration"]), rel=1e-12)
    assert j["low"] <= j["value"] <= j["high"]
    assert set(s["quantiles"]) == {"stick_slip_factor", "von_mises_max", "fatigue_damage"}
    for key, q in s["quantiles"].items():
        assert set(q) == {"level", "value", "low", "high", "limit", "status"}
        assert q["level"] == pytest.approx(0.9)
        assert q["status"] in (0, 1, 2)
        values = mc6.metrics[key]
        assert values.min() <= q["value"] <= values.max()
        assert q["low"] <= q["value"] <= q["high"]
    # von_mises_max in MPa as in simulate: same order of magnitude as the deterministic run
    assert 0.5 < np.median(mc6.metrics["von_mises_max"]) / sim.metrics["von_mises_max"] < 2.0


def test_monte_carlo_threads_and_repeat(mc6):
    cfg = short_config()
    _same_realizations(mc6, drillopt.monte_carlo(RPM, WOB_KN, 6, 7, cfg, threads=2))
    _same_realizations(mc6, drillopt.monte_carlo(RPM, WOB_KN, 6, 7, cfg, threads=1))
    other = drillopt.monte_carlo(RPM, WOB_KN, 6, 8, cfg, threads=2)
    rop, rop_other = mc6.metrics["rate_of_penetration"], other.metrics["rate_of_penetration"]
    assert np.all(rop != rop_other)
    # realizations of one seed differ from one another
    assert len(set(rop.tolist())) == 6


def test_monte_carlo_chunks(mc6):
    tail = drillopt.monte_carlo(RPM, WOB_KN, 3, 7, short_config(), threads=2, first=3)
    assert tail.first == 3 and tail.samples == 3
    for key in mc6.metrics:
        if key not in UNSTABLE:
            np.testing.assert_array_equal(tail.metrics[key], mc6.metrics[key][3:], err_msg=key)


def test_zero_dispersion_reproduces_simulate():
    cfg = short_config().replace(**ZERO_DISPERSION)
    sim = drillopt.simulate(RPM, WOB_KN, cfg)
    mc = drillopt.monte_carlo(RPM, WOB_KN, 3, 11, cfg, threads=2, keep_bit_speed=2)
    for key, value in sim.metrics.items():
        if key in UNSTABLE:
            continue
        assert np.all(mc.metrics[key] == value), (key, mc.metrics[key], value)
    # the kept bit-speed histories are the deterministic one
    np.testing.assert_array_equal(mc.bit_speed_time, sim.history["time"])
    assert mc.bit_speed.shape == (2, sim.history["time"].size)
    for row in mc.bit_speed:
        np.testing.assert_array_equal(row, sim.history["bit_speed"])


def test_progress_callback():
    calls: list[int] = []
    cfg = Config.default().replace(
        **{
            "integration.duration": 20.0,
            "integration.window_start": 10.0,
            "integration.window_end": 20.0,
        }
    )
    drillopt.monte_carlo(RPM, WOB_KN, 24, 1, cfg, threads=2, progress=calls.append)
    assert calls, "progress never called"
    assert all(isinstance(c, int) for c in calls)
    assert all(0 <= c <= 24 for c in calls)
    assert calls == sorted(calls)
    assert calls[-1] == 24


def test_ctrl_c_interrupts_monte_carlo():
    """Ctrl-C during a Monte Carlo raises KeyboardInterrupt and cancels the workers.

    Load-proof: the interrupt is fired from the progress callback once a realization has
    finished (so the run has really started, whatever the machine's speed), and the run asks
    for far more realizations than could finish before the interrupt is seen. The only time
    bound is a generous one on the reaction to the interrupt.
    """
    fired: dict[str, float] = {}
    # Python's own SIGINT handler, whatever an earlier test or library left installed:
    # interrupt_main() does nothing while SIGINT is ignored or at its default action
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)

    def progress(done: int) -> None:
        if done >= 1 and "t" not in fired:
            fired["t"] = time.perf_counter()
            _thread.interrupt_main()
        elif "t" in fired and time.perf_counter() - fired["t"] > 120.0:
            # never hang the suite: an error raised here cancels the run, and the test fails
            raise RuntimeError("no KeyboardInterrupt 120 s after interrupt_main()")

    samples = 100_000  # hours of work on two cores: cannot finish before the interrupt
    try:
        with pytest.raises(KeyboardInterrupt):
            drillopt.monte_carlo(RPM, WOB_KN, samples, 3, Config.default(), progress=progress)
    finally:
        signal.signal(signal.SIGINT, previous)
    stop = time.perf_counter()
    assert "t" in fired, "the interrupt was never fired"
    # a cancelled worker stops within about a thousand time steps of each realization
    assert stop - fired["t"] < 30.0, f"KeyboardInterrupt {stop - fired['t']:.2f} s after Ctrl-C"
    # the engine is usable afterwards
    after = drillopt.monte_carlo(RPM, WOB_KN, 2, 3, short_config(), threads=2)
    assert after.ok.all()


# =============================================================================================
# labelled results


def _assert_self_describing(ds):
    for name, var in {**ds.data_vars, **ds.coords}.items():
        assert var.attrs.get("units"), f"{name} has no units"
        assert var.attrs.get("long_name"), f"{name} has no long_name"
    assert ds.attrs["drillopt_version"] == drillopt.__version__
    assert ds.attrs["kernel"]
    assert Config.from_toml_str(ds.attrs["config_toml"]) is not None


def test_simulation_to_xarray(reduced_point, tmp_path):
    import xarray as xr

    ds = reduced_point.to_xarray()
    assert isinstance(ds, xr.Dataset)
    _assert_self_describing(ds)
    h = reduced_point.history
    np.testing.assert_array_equal(ds["time"].values, h["time"])
    assert ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["bit_velocity"].values, h["rate_of_penetration"])
    assert ds["von_mises_stress"].attrs["units"] == "Pa"
    assert ds["von_mises_max"].attrs["units"] == "MPa"  # the metric, a scalar
    assert ds["von_mises_max"].ndim == 0
    assert float(ds["rate_of_penetration"]) == reduced_point.metrics["rate_of_penetration"]
    assert ds["stick_slip_factor"].attrs["units"] == "1"
    assert (ds.attrs["rpm"], ds.attrs["wob"], ds.attrs["wob_units"]) == (RPM, WOB_KN, "kN")
    # a self-describing file: netCDF round trip keeps units and values
    path = tmp_path / "run.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    back = xr.load_dataset(path, engine="h5netcdf")
    _assert_self_describing(back)
    xr.testing.assert_identical(back, ds)


def test_monte_carlo_to_xarray(tmp_path):
    import xarray as xr

    mc = drillopt.monte_carlo(RPM, WOB_KN, 4, 7, short_config(), first=3, keep_bit_speed=2)
    ds = mc.to_xarray()
    _assert_self_describing(ds)
    assert list(ds["realization"].values) == [3, 4, 5, 6]
    assert ds["ok"].dtype == bool and bool(ds["ok"].all())
    np.testing.assert_array_equal(ds["fatigue_damage"].values, mc.metrics["fatigue_damage"])
    assert ds["von_mises_max"].attrs["units"] == "MPa"
    assert ds["bit_speed"].dims == ("kept_realization", "time")
    assert list(ds["kept_realization"].values) == [3, 4]
    summary = json.loads(ds.attrs["summary"])
    assert summary["J"]["value"] == pytest.approx(mc.summary["J"]["value"], rel=1e-15)
    assert summary["quantiles"].keys() == mc.summary["quantiles"].keys()
    assert json.loads(ds.attrs["failures"]) == []
    assert int(ds.attrs["seed"]) == 7
    path = tmp_path / "mc.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    back = xr.load_dataset(path, engine="h5netcdf")
    _assert_self_describing(back)
    np.testing.assert_array_equal(back["ok"].values, ds["ok"].values)


# =============================================================================================
# reproducibility across kernels


def test_portable_kernel_matches_vector_kernel(core):
    """The portable kernel and the vector (SIMD, FMA) kernel agree to 1e-9 at a regular point:
    the FMA changes rounding, not the result (docs/architecture.md states the guarantee)."""
    if not hasattr(core, "set_kernel"):
        pytest.skip("this engine has no set_kernel() yet (the Rust branch adds it)")
    cfg = Config.default()
    try:
        core.set_kernel("portable")
        portable = drillopt.simulate(RPM, WOB_KN, cfg)
        core.set_kernel("auto")
        vector = drillopt.simulate(RPM, WOB_KN, cfg)
    finally:
        core.set_kernel("auto")
    assert portable.provenance["kernel"] != "unknown"
    assert portable.to_xarray().attrs["kernel"] == portable.provenance["kernel"]
    for key, value in vector.metrics.items():
        if key in ("wall_time_s", "newton_iterations_max"):
            continue
        assert portable.metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-300), key
