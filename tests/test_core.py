"""Tests of the compiled engine's own contract (drillopt._core, SI units: weights in N).

Frequencies and the static state against SPEC section 7 and the analytic bar; the engine's
validation of its JSON parameters; its error classes (those of drillopt.errors); rainflow
counting against the independent `rainflow` package.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import drillopt
from checks import (
    BAD_CONFIG,
    FC,
    HOURS_OF_WORK,
    RPM,
    SPEC_CLAMPED_TOP_TORSIONAL,
    SPEC_FREE_FREE_AXIAL,
    SPEC_FREE_FREE_TORSIONAL,
    SPEC_STATIC_BIT_DISPLACEMENT,
    analytic_static,
    full_config,
    raises_fast,
)
from drillopt import errors
from drillopt.config import Config


def test_error_classes_are_drillopt_errors(core):
    for name in errors.__all__:
        assert getattr(core, name) is getattr(errors, name) is getattr(drillopt, name)
    with pytest.raises(errors.InvalidParameterError):
        core.simulate(Config.default().engine_json(), 0.0, FC)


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


def test_static_displacement_spec_and_analytic(core):
    cfg = full_config()
    u = core.static_displacement(cfg.engine_json(), FC)
    n = cfg.string.elements
    assert u.shape == (n + 1, 2)
    assert u[-1, 0] == pytest.approx(SPEC_STATIC_BIT_DISPLACEMENT, rel=0.01)
    x = np.linspace(0.0, cfg.string.drill_pipe_length + cfg.string.drill_collar_length, n + 1)
    np.testing.assert_allclose(u[:, 0], analytic_static(cfg, FC, x), rtol=1e-8, atol=1e-12)
    np.testing.assert_array_equal(u[:, 1], 0.0)  # no static twist
    # another weight on bit: linear in f_c with slope -sum(dx / EA)
    u2 = core.static_displacement(cfg.engine_json(), 50e3)
    np.testing.assert_allclose(u2[:, 0], analytic_static(cfg, 50e3, x), rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize(("field", "value"), BAD_CONFIG)
def test_engine_validates_json(core, field, value):
    section, key = field.split(".")
    params = json.loads(Config.default().engine_json())
    params[section][key] = value
    text = json.dumps(params)
    raises_fast(lambda: core.simulate(text, RPM, FC), field)
    raises_fast(lambda: core.monte_carlo(text, RPM, FC, 0, HOURS_OF_WORK, 0), field)
    raises_fast(lambda: core.validate(text), field)


def test_engine_rejects_bad_point_in_newtons(core):
    text = Config.default().engine_json()
    raises_fast(lambda: core.simulate(text, 0.0, FC), "rpm")
    raises_fast(lambda: core.simulate(text, RPM, -1.0), "wob")
    raises_fast(lambda: core.monte_carlo(text, RPM, FC, 0, HOURS_OF_WORK, 0, 0), "threads")


@pytest.mark.parametrize(("section", "key"), [("model", "foo"), ("integration", "time_stepp")])
def test_unknown_engine_key(core, section, key):
    params = json.loads(Config.default().engine_json())
    params[section][key] = 1.0
    raises_fast(lambda: core.validate(json.dumps(params)), f"{section}.{key}")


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
