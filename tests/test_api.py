"""Tests of the public simulation API (drillopt.engine) against independent values.

Expected values come from SPEC section 7 (computed independently of this code), from analytic
results (static bar under gravity, the initial rigid motion, Eq. 45, Appendix C) or from
relations between two runs (bases, threads, chunks, seeds); none was read off this code.
"""

from __future__ import annotations

import _thread
import json
import math
import time

import numpy as np
import pytest

import drillopt
from drillopt.config import Config
from drillopt.engine import HISTORY_UNITS, METRIC_UNITS, VERIFY_KEYS

RPM, WOB_KN = 100.0, 100.0
OMEGA = 2.0 * math.pi * RPM / 60.0  # rad/s
FC = WOB_KN * 1e3  # N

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


def full_config() -> Config:
    return Config.default().replace(**{"model.kind": "full"})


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

SPEC_METRICS = {
    "rate_of_penetration": 3.236e-3,  # m/s
    "stick_slip_factor": 0.921,
    "von_mises_max": 187.1,  # MPa
    "stress_amplitude": 57.4,  # MPa
    "stress_mean": 129.7,  # MPa
    "bit_speed_min": 0.954,  # rad/s
    "bit_speed_max": 23.11,  # rad/s
    "fatigue_cycles": 15.0,
    "fatigue_damage": 0.206,
    "weight_on_bit_mean": 99.98e3,  # N, positive in compression
}
SPEC_FREE_FREE_TORSIONAL = [0.838, 1.845, 2.926, 4.029, 5.132, 6.215, 7.225]  # Hz, elastic
SPEC_FREE_FREE_AXIAL = [0.0, 1.417, 3.018, 4.726, 6.471]  # Hz, rigid first
SPEC_CLAMPED_TOP_TORSIONAL = [0.398, 1.326, 2.381, 3.476, 4.581, 5.678, 6.735]  # Hz
SPEC_STATIC_BIT_DISPLACEMENT = 0.4572  # m


@pytest.mark.parametrize(("key", "expected"), sorted(SPEC_METRICS.items()))
def test_spec_check_values(full_point, key, expected):
    assert full_point.metrics[key] == pytest.approx(expected, rel=0.01)


def test_spec_modes(core):
    freqs = core.modes(full_config().engine_json(), FC)
    assert set(freqs) == {"free_free_axial", "free_free_torsional", "clamped_top_torsional"}
    nodes = Config.default().string.elements + 1
    assert freqs["free_free_axial"].shape == (nodes,)
    assert freqs["free_free_torsional"].shape == (nodes,)
    assert freqs["clamped_top_torsional"].shape == (nodes - 1,)  # the top node is clamped
    for name, f in freqs.items():
        assert np.all(np.diff(f) >= 0), f"{name} not in ascending order"
    # rigid modes first in the free-free arrays
    assert abs(freqs["free_free_torsional"][0]) < 1e-3
    assert abs(freqs["free_free_axial"][0]) < 1e-3
    np.testing.assert_allclose(
        freqs["free_free_torsional"][1:8], SPEC_FREE_FREE_TORSIONAL, rtol=0.01
    )
    np.testing.assert_allclose(freqs["free_free_axial"][1:5], SPEC_FREE_FREE_AXIAL[1:], rtol=0.01)
    np.testing.assert_allclose(
        freqs["clamped_top_torsional"][:7], SPEC_CLAMPED_TOP_TORSIONAL, rtol=0.01
    )
    # the only torsional rigid mode is removed by the clamp: clamped-top starts well above 0
    assert freqs["clamped_top_torsional"][0] > 0.1


def _analytic_static(cfg: Config, fc: float, x: np.ndarray) -> np.ndarray:
    """u_S(x) of the bar clamped at the top under its weight and the bit reaction f_c
    (K u_S = f_g + f_c; linear elements give the exact nodal values)."""
    s = cfg.string
    a_dp = math.pi / 4 * (s.pipe_outer_diameter**2 - s.inner_diameter**2)
    a_dc = math.pi / 4 * (s.collar_outer_diameter**2 - s.inner_diameter**2)
    rg, e = s.density * s.gravity, s.young_modulus
    l_dp, length = s.drill_pipe_length, s.drill_pipe_length + s.drill_collar_length
    n0 = rg * (a_dp * l_dp + a_dc * s.drill_collar_length) - fc  # tension at the top

    def pipe(y):
        return (n0 * y - rg * a_dp * y**2 / 2) / (e * a_dp)

    def collar(y):
        return pipe(l_dp) + (
            (rg * a_dc * length - fc) * (y - l_dp) - rg * a_dc * (y**2 - l_dp**2) / 2
        ) / (e * a_dc)

    return np.where(x <= l_dp, pipe(x), collar(x))


def test_static_displacement_spec_and_analytic(core):
    cfg = full_config()
    u = core.static_displacement(cfg.engine_json(), FC)
    n = cfg.string.elements
    assert u.shape == (n + 1, 2)
    assert u[-1, 0] == pytest.approx(SPEC_STATIC_BIT_DISPLACEMENT, rel=0.01)
    x = np.linspace(0.0, cfg.string.drill_pipe_length + cfg.string.drill_collar_length, n + 1)
    np.testing.assert_allclose(u[:, 0], _analytic_static(cfg, FC, x), rtol=1e-8, atol=1e-12)
    np.testing.assert_array_equal(u[:, 1], 0.0)  # no static twist
    # another weight on bit: linear in f_c with slope -sum(dx / EA)
    u2 = core.static_displacement(cfg.engine_json(), 50e3)
    np.testing.assert_allclose(u2[:, 0], _analytic_static(cfg, 50e3, x), rtol=1e-8, atol=1e-12)


# =============================================================================================
# relations between the metrics and analytic formulas


def test_stick_slip_factor_is_eq45(full_point):
    m = full_point.metrics
    wmin, wmax = m["bit_speed_min"], m["bit_speed_max"]
    assert m["stick_slip_factor"] == pytest.approx((wmax - wmin) / (wmax + wmin), rel=1e-12)


def test_stress_metrics_and_drilled_length_relations(full_point):
    m = full_point.metrics
    # sigma_a, sigma_m from the max and min of sigma over the window (Eq. 54)
    assert m["von_mises_max"] == pytest.approx(m["stress_amplitude"] + m["stress_mean"], rel=1e-12)
    integ = full_point.config.integration
    window = integ.window_end - integ.window_start
    assert m["drilled_length"] == pytest.approx(m["rate_of_penetration"] * window, rel=1e-12)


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
    u_bit0 = _analytic_static(cfg, FC, np.array([x_bit]))[0]
    assert h["bit_displacement"][0] == pytest.approx(u_bit0, rel=1e-8)


def test_initial_stress_is_static_von_mises(full_point):
    """At t = 0 the twist is zero: sigma = k_f E (u' + u'^2/2) with u' the static strain of the
    drill-pipe element that ends at x = 1400 m."""
    cfg = full_point.config
    s = cfg.string
    le = (s.drill_pipe_length + s.drill_collar_length) / s.elements
    u = _analytic_static(cfg, FC, np.array([s.drill_pipe_length - le, s.drill_pipe_length]))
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
    """The project's claim for its default preset (config.DEFAULT_* docstring)."""
    assert reduced_point.config.model.kind == "reduced"
    for key in ("rate_of_penetration", "stick_slip_factor", "stress_amplitude", "von_mises_max"):
        assert reduced_point.metrics[key] == pytest.approx(full_point.metrics[key], rel=0.01), key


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


# =============================================================================================
# bad inputs

BAD_CONFIG = [
    ("string.drill_pipe_length", -1400.0),
    ("string.inner_diameter", 0.12),  # == pipe_outer_diameter
    ("string.inner_diameter", 0.13),
    ("string.elements", 0),
    ("model.torsional_modes", 121),  # > 120 elements
    ("integration.time_step", 0.0),
    ("integration.time_step", -1e-3),
    ("integration.window_end", 100.5),  # > duration
    ("uncertainty.bit_rock", 0.9),
]


def _raises_fast(fn, *names):
    """``fn()`` raises InvalidParameterError naming ``names`` before any computation.

    No timer decides this: the Monte Carlo calls below ask for 10^6 realizations (hours of
    work), so raising at all shows that the check came first. The bound is only a guard
    against a hang and is generous enough for a machine that is busy with something else.
    """
    t0 = time.perf_counter()
    with pytest.raises(drillopt.InvalidParameterError) as info:
        fn()
    elapsed = time.perf_counter() - t0
    assert elapsed < 60.0, f"validation after {elapsed:.2f} s"
    for name in names:
        assert name in str(info.value), (name, str(info.value))
    return info.value


#: Realizations asked for by the validation tests: far more than could run before a timeout.
_HOURS_OF_WORK = 1_000_000


def test_invalid_parameter_error_is_value_error():
    assert issubclass(drillopt.InvalidParameterError, ValueError)
    assert issubclass(drillopt.InvalidParameterError, drillopt.DrillError)


@pytest.mark.parametrize(("field", "value"), BAD_CONFIG)
def test_bad_config_rejected_before_running(field, value):
    cfg = Config.default().replace(**{field: value})  # engine ranges are the engine's
    _raises_fast(lambda: drillopt.simulate(RPM, WOB_KN, cfg), field)
    _raises_fast(lambda: drillopt.monte_carlo(RPM, WOB_KN, _HOURS_OF_WORK, 0, cfg), field)
    _raises_fast(cfg.validate, field)


@pytest.mark.parametrize(("field", "value"), BAD_CONFIG)
def test_engine_validates_json(core, field, value):
    section, key = field.split(".")
    params = json.loads(Config.default().engine_json())
    params[section][key] = value
    text = json.dumps(params)
    _raises_fast(lambda: core.simulate(text, RPM, FC), field)
    _raises_fast(lambda: core.monte_carlo(text, RPM, FC, 0, _HOURS_OF_WORK, 0), field)
    _raises_fast(lambda: core.validate(text), field)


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
    _raises_fast(lambda: drillopt.simulate(rpm, wob, cfg), *names)
    _raises_fast(lambda: drillopt.monte_carlo(rpm, wob, 1000, 0, cfg), *names)


@pytest.mark.parametrize(
    ("kwargs", "name"), [({"samples": 0}, "samples"), ({"threads": 0}, "threads")]
)
def test_bad_monte_carlo_arguments(kwargs, name):
    args = {"samples": 1000, "seed": 0, "config": Config.default(), **kwargs}
    _raises_fast(lambda: drillopt.monte_carlo(RPM, WOB_KN, **args), name)


def test_engine_rejects_bad_point_in_newtons(core):
    text = Config.default().engine_json()
    _raises_fast(lambda: core.simulate(text, 0.0, FC), "rpm")
    _raises_fast(lambda: core.simulate(text, RPM, -1.0), "wob")
    _raises_fast(lambda: core.monte_carlo(text, RPM, FC, 0, _HOURS_OF_WORK, 0, 0), "threads")


@pytest.mark.parametrize(("section", "key"), [("model", "foo"), ("integration", "time_stepp")])
def test_unknown_engine_key(core, section, key):
    params = json.loads(Config.default().engine_json())
    params[section][key] = 1.0
    _raises_fast(lambda: core.validate(json.dumps(params)), f"{section}.{key}")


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

    def progress(done: int) -> None:
        if done >= 1 and "t" not in fired:
            fired["t"] = time.perf_counter()
            _thread.interrupt_main()

    samples = 100_000  # hours of work on two cores: cannot finish before the interrupt
    with pytest.raises(KeyboardInterrupt):
        drillopt.monte_carlo(RPM, WOB_KN, samples, 3, Config.default(), progress=progress)
    stop = time.perf_counter()
    assert "t" in fired, "the interrupt was never fired"
    # a cancelled worker stops within about a thousand time steps of each realization
    assert stop - fired["t"] < 30.0, f"KeyboardInterrupt {stop - fired['t']:.2f} s after Ctrl-C"
    # the engine is usable afterwards
    after = drillopt.monte_carlo(RPM, WOB_KN, 2, 3, short_config(), threads=2)
    assert after.ok.all()


# =============================================================================================
# rainflow counting against the independent `rainflow` package

ASTM = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0]


def _pairs_core(core, series):
    ranges, means, counts = core.rainflow_cycles(np.asarray(series, dtype=float))
    assert ranges.shape == means.shape == counts.shape
    return np.array(sorted(zip(ranges.tolist(), counts.tolist(), strict=True))).reshape(-1, 2)


def _pairs_reference(series):
    import rainflow

    cycles = [(rng, count) for rng, _mean, count, _i, _j in rainflow.extract_cycles(series)]
    return np.array(sorted(cycles)).reshape(-1, 2)


def test_rainflow_astm_example(core):
    ranges, means, counts = core.rainflow_cycles(ASTM)
    by_range: dict[float, float] = {}
    for r, c in zip(ranges, counts, strict=True):
        by_range[float(r)] = by_range.get(float(r), 0.0) + float(c)
    assert by_range == pytest.approx({3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5})
    assert set(counts.tolist()) <= {0.5, 1.0}
    a, b = _pairs_core(core, ASTM), _pairs_reference(ASTM)
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b)
    # means of the ASTM cycles: (max + min) / 2 of each reversal pair lie within the series
    assert np.all((means >= min(ASTM)) & (means <= max(ASTM)))


def test_rainflow_random_series(core):
    rng = np.random.default_rng(0)
    for i in range(20):
        series = (
            rng.normal(size=int(rng.integers(5, 400))).cumsum()
            if i % 2
            else rng.normal(size=int(rng.integers(5, 400)))
        )
        a, b = _pairs_core(core, series), _pairs_reference(series)
        assert a.shape == b.shape, i
        np.testing.assert_allclose(a, b, err_msg=f"series {i}")
        assert a[:, 1].sum() == pytest.approx(b[:, 1].sum())
