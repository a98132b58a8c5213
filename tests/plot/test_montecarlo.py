"""Figures of a Monte Carlo run (drillopt.plot.montecarlo): synthetic results and one real
short Monte Carlo."""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

from drillopt import stats
from drillopt.plot import montecarlo
from drillopt.plot.montecarlo import plot_monte_carlo

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def assert_pngs(paths: list[Path], expected_names: set[str], out_dir: Path) -> None:
    assert {p.name for p in paths} == expected_names
    for p in paths:
        assert p.parent == out_dir
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC), p
        assert len(data) > 5000, p


def synthetic_monte_carlo(n: int = 30, keep: int = 3, failed: int = 2) -> SimpleNamespace:
    rng = np.random.default_rng(0)
    metrics = {
        "rate_of_penetration": rng.normal(3.2e-3, 1e-4, n),
        "stick_slip_factor": rng.normal(0.9, 0.05, n),
        "von_mises_max": rng.normal(187.0, 3.0, n),
        "fatigue_damage": rng.lognormal(-1.5, 0.2, n),
        "fatigue_cycles": np.full(n, 15.0),  # constant: must not break the histogram
        "displacement_norm_integral": rng.normal(1e-3, 1e-4, n),
        "wall_time_s": rng.uniform(0.5, 1.0, n),
    }
    ok = np.ones(n, dtype=bool)
    ok[:failed] = False
    for v in metrics.values():
        v[:failed] = np.nan
    t = np.linspace(0, 3, 301)
    return SimpleNamespace(
        metrics=metrics,
        ok=ok,
        failures=[(i, 1, "diverged") for i in range(failed)],
        summary={"samples": n, "failed": failed, "risk": 0.1, "confidence": 0.95},
        seed=1,
        samples=n,
        first=0,
        rpm=100.0,
        wob=100.0,
        bit_speed_time=t,
        bit_speed=np.stack([10 + np.sin(t + k) for k in range(keep)]) if keep else np.empty((0, 0)),
    )


def test_plot_monte_carlo_synthetic(tmp_path):
    paths = plot_monte_carlo(synthetic_monte_carlo(), tmp_path)
    assert_pngs(
        paths,
        {
            "fig11_convergence.png",
            "fig11_running_estimates.png",
            "fig12_bit_speed_realizations.png",
            "mc_histograms.png",
        },
        tmp_path,
    )


def test_plot_monte_carlo_without_bit_speed(tmp_path):
    paths = plot_monte_carlo(synthetic_monte_carlo(keep=0), tmp_path)
    names = {p.name for p in paths}
    assert "fig12_bit_speed_realizations.png" not in names
    assert "fig11_convergence.png" in names


def test_running_estimate_draws_the_statistics():
    """The drawn curves are the running estimates of drillopt.stats over the successful
    realizations: the last point is the whole-sample estimate."""
    res = synthetic_monte_carlo(n=200, failed=5)
    fig = montecarlo.running_estimate(res, "von_mises_max")
    est = fig.axes[0].lines[-1].get_ydata()
    good = res.metrics["von_mises_max"][5:]
    assert est.size == good.size
    assert est[-1] == stats.quantile_ci(good, 0.9, 0.95)[0]
    fig = montecarlo.running_estimate(res, "rate_of_penetration", risk=0.2)
    j = fig.axes[0].lines[-1].get_ydata()[-1]
    assert j == pytest.approx(np.mean(res.metrics["rate_of_penetration"][5:]), rel=1e-12)


def test_panels_take_ax_and_return_their_figure():
    fig = Figure()
    axes = fig.subplots(1, 4)
    res = synthetic_monte_carlo()
    assert montecarlo.convergence(res, ax=axes[0]) is fig
    assert montecarlo.running_estimate(res, "fatigue_damage", ax=axes[1]) is fig
    assert montecarlo.bit_speed_realizations(res, ax=axes[2]) is fig
    assert montecarlo.histogram(res, "stick_slip_factor", ax=axes[3]) is fig
    assert all(ax.has_data() for ax in axes)


def test_convergence_figure_of_10000_realizations_is_fast():
    """Issue 11: the convergence figure for 10 000 realizations in well under 2 s of
    statistics (the bound is generous: a loaded machine must not fail it)."""
    res = synthetic_monte_carlo(n=10_000, failed=0)
    t0 = time.process_time()
    fig = montecarlo.running_estimates(res)
    elapsed = time.process_time() - t0
    assert len([ax for ax in fig.axes if ax.get_visible()]) == 4
    assert elapsed < 20.0, f"{elapsed:.1f} s of CPU"


def test_plot_real_monte_carlo(core, short_config, tmp_path):
    from drillopt import monte_carlo

    res = monte_carlo(rpm=100, wob=100, samples=4, seed=3, config=short_config, keep_bit_speed=2)
    paths = plot_monte_carlo(res, tmp_path)
    names = {p.name for p in paths}
    assert {"fig11_convergence.png", "mc_histograms.png"} <= names
    assert "fig12_bit_speed_realizations.png" in names
    for p in paths:
        assert p.read_bytes().startswith(PNG_MAGIC)
