"""Figures of one run (drillopt.plot.point): synthetic results (no extension needed) and one
real short simulation."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from matplotlib.figure import Figure

from drillopt.plot import point
from drillopt.plot.montecarlo import plot_monte_carlo
from drillopt.plot.point import plot_simulation

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SIM_FILES = {
    "fig03_bit_displacement.png",
    "fig04_bit_speed.png",
    "fig05_force_on_bit.png",
    "fig06_von_mises.png",
}


def assert_pngs(paths: list[Path], expected_names: set[str], out_dir: Path) -> None:
    assert {p.name for p in paths} == expected_names
    for p in paths:
        assert p.parent == out_dir
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC), p
        assert len(data) > 5000, p  # an actual picture, not an empty canvas


def synthetic_simulation() -> SimpleNamespace:
    t = np.linspace(0.0, 3.0, 301)
    omega = 2 * np.pi * 100 / 60
    history = {
        "time": t,
        "bit_displacement": 3.2e-3 * t,
        "rate_of_penetration": 3.2e-3 + 1e-3 * np.sin(2 * np.pi * t),
        "bit_speed": omega + 5 * np.sin(2 * np.pi * 0.8 * t),
        "weight_on_bit": -100e3 + 5e3 * np.sin(2 * np.pi * 1.4 * t),  # N, f_bit < 0
        "torque_on_bit": 1e3 + 0 * t,
        "von_mises_stress": 130e6 + 50e6 * np.sin(2 * np.pi * 0.8 * t),  # Pa
    }
    return SimpleNamespace(metrics={"rate_of_penetration": 3.2e-3}, history=history)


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
        bit_speed_time=t,
        bit_speed=np.stack([10 + np.sin(t + k) for k in range(keep)]) if keep else np.empty((0, 0)),
    )


def test_plot_simulation_synthetic(tmp_path):
    out = tmp_path / "figs" / "sim"  # created by the function
    paths = plot_simulation(synthetic_simulation(), out, rpm=100, wob=100, window=(1.0, 3.0))
    assert_pngs(paths, SIM_FILES, out)


def test_plot_simulation_skips_missing_history(tmp_path):
    res = synthetic_simulation()
    del res.history["von_mises_stress"]
    paths = plot_simulation(res, tmp_path)
    assert {p.name for p in paths} == SIM_FILES - {"fig06_von_mises.png"}


def test_plot_simulation_uses_result_attributes(tmp_path):
    res = synthetic_simulation()
    res.rpm, res.wob = 80.0, 95.0
    res.config = SimpleNamespace(integration=SimpleNamespace(window_start=1.0, window_end=3.0))
    paths = plot_simulation(res, tmp_path)
    assert len(paths) == 4


def test_no_pyplot_figures_leak(tmp_path):
    plot_simulation(synthetic_simulation(), tmp_path / "a")
    plot_monte_carlo(synthetic_monte_carlo(), tmp_path / "b")
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:  # imported by someone: no figure of ours may be left open in it
        assert pyplot.get_fignums() == []


# -- with the real engine --------------------------------------------------------------------


def test_plot_real_simulation(core, short_config, tmp_path):
    from drillopt import simulate

    res = simulate(rpm=100, wob=100, config=short_config)
    paths = plot_simulation(res, tmp_path, rpm=100, wob=100, window=(1.0, 3.0))
    assert_pngs(paths, SIM_FILES, tmp_path)


def test_figures_are_returned_not_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = synthetic_simulation()
    for draw in (point.bit_motion, point.bit_speed, point.force_on_bit, point.von_mises_stress):
        fig = draw(res, rpm=100, wob=100, window=(1.0, 3.0))
        assert isinstance(fig, Figure) and fig.axes
    assert list(tmp_path.iterdir()) == []


def test_one_panel_functions_draw_into_ax():
    fig = Figure()
    axes = fig.subplots(1, 5)
    res = synthetic_simulation()
    for ax, draw in zip(
        axes,
        (
            point.bit_displacement,
            point.penetration_rate,
            point.bit_speed,
            point.force_on_bit,
            point.von_mises_stress,
        ),
        strict=True,
    ):
        assert draw(res, ax=ax) is fig
        assert ax.lines, draw.__name__
    # Fig. 4 draws the top speed Omega = 2 pi rpm / 60 as a reference line
    fig4 = point.bit_speed(res, rpm=120)
    omega = [line.get_ydata()[0] for line in fig4.axes[0].lines if line.get_linestyle() == "--"]
    assert omega and abs(omega[0] - 4 * np.pi) < 1e-12
