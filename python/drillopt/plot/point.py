"""Figures of one deterministic run: the paper's Figs 3-6.

Each function takes a :class:`drillopt.SimulationResult` (or any object with a ``history``
mapping: ``time`` in s, ``bit_displacement`` in m, ``rate_of_penetration`` in m/s,
``bit_speed`` in rad/s, ``weight_on_bit`` = f_bit in N, negative in compression,
``von_mises_stress`` in Pa) and returns the :class:`~matplotlib.figure.Figure` it drew on.
``rpm`` (RPM), ``wob`` (kN) and the metric ``window`` ``(t0, t1)`` in s go into the titles and
the shading; they default to the result's ``rpm``, ``wob`` and ``config.integration``.

    fig = bit_speed(drillopt.simulate(rpm=100, wob=100))     # Fig. 4
    fig.savefig("fig04.png")
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from drillopt.plot._common import figure_of, new_axes, new_figure, save, title

__all__ = [
    "FIGURES",
    "bit_displacement",
    "bit_motion",
    "bit_speed",
    "force_on_bit",
    "penetration_rate",
    "plot_simulation",
    "von_mises_stress",
]

#: File names written by :func:`plot_simulation`.
FIGURES: dict[str, str] = {
    "fig03": "fig03_bit_displacement.png",
    "fig04": "fig04_bit_speed.png",
    "fig05": "fig05_force_on_bit.png",
    "fig06": "fig06_von_mises.png",
}

_WINDOW_COLOR = "tab:orange"
Window = tuple[float, float]


def _window(result: Any, window: Window | None) -> Window | None:
    if window is not None:
        return (float(window[0]), float(window[1]))
    integ = getattr(getattr(result, "config", None), "integration", None)
    if integ is not None:
        return (float(integ.window_start), float(integ.window_end))
    return None


def _point(result: Any, rpm: float | None, wob: float | None) -> tuple[Any, Any]:
    return (
        rpm if rpm is not None else getattr(result, "rpm", None),
        wob if wob is not None else getattr(result, "wob", None),
    )


def _series(result: Any, key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """``(time, values)`` of a history, or None if the result does not have it."""
    hist: Mapping[str, Any] = result.history
    if key not in hist:
        return None
    t = np.asarray(hist["time"], dtype=float)
    y = np.asarray(hist[key], dtype=float)
    return (t, y) if y.shape == t.shape and y.size else None


def _time_panel(
    ax: Axes, result: Any, key: str, scale: float, window: Window | None, ylabel: str
) -> None:
    _shade(ax, window)
    data = _series(result, key)
    if data is not None:
        ax.plot(data[0], data[1] * scale, lw=0.8, color="tab:blue")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)


def _shade(ax: Axes, window: Window | None) -> None:
    if window is not None:
        ax.axvspan(window[0], window[1], color=_WINDOW_COLOR, alpha=0.12, lw=0, label="window")


def bit_displacement(
    result: Any, *, ax: Axes | None = None, window: Window | None = None
) -> Figure:
    """Fig. 3(a): the axial displacement of the bit u_bit (m, downward > 0) versus time."""
    ax = new_axes(ax)
    label = "bit displacement $u_{bit}$ (m, downward > 0)"
    _time_panel(ax, result, "bit_displacement", 1.0, _window(result, window), label)
    ax.set_title("(a) axial displacement of the bit")
    return figure_of(ax)


def penetration_rate(
    result: Any, *, ax: Axes | None = None, window: Window | None = None
) -> Figure:
    """Fig. 3(b): the axial velocity of the bit (m/s), the instantaneous rate of penetration."""
    ax = new_axes(ax)
    label = "rate of penetration $\\dot u_{bit}$ (m/s)"
    _time_panel(ax, result, "rate_of_penetration", 1.0, _window(result, window), label)
    ax.set_title("(b) rate of penetration")
    return figure_of(ax)


def bit_motion(
    result: Any,
    *,
    rpm: float | None = None,
    wob: float | None = None,
    window: Window | None = None,
) -> Figure:
    """Fig. 3: panels (a) :func:`bit_displacement` and (b) :func:`penetration_rate`."""
    fig, axes = new_figure(2, 1, figsize=(7.0, 6.0))
    bit_displacement(result, ax=axes[0, 0], window=window)
    penetration_rate(result, ax=axes[1, 0], window=window)
    fig.suptitle(title("Fig. 3", *_point(result, rpm, wob)))
    return fig


def bit_speed(
    result: Any,
    *,
    ax: Axes | None = None,
    rpm: float | None = None,
    wob: float | None = None,
    window: Window | None = None,
) -> Figure:
    """Fig. 4: the rotational speed of the bit omega_bit (rad/s), with the top speed."""
    ax = new_axes(ax)
    rpm, wob = _point(result, rpm, wob)
    _shade(ax, _window(result, window))
    data = _series(result, "bit_speed")
    if data is not None:
        ax.plot(data[0], data[1], lw=0.8, color="tab:blue", label="$\\omega_{bit}$")
    if rpm is not None:
        omega = 2.0 * math.pi * rpm / 60.0
        ax.axhline(
            omega, color="k", ls="--", lw=0.8, label=f"top speed $\\Omega$ = {omega:.3g} rad/s"
        )
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("bit speed $\\omega_{bit}$ (rad/s)")
    ax.set_title(title("Fig. 4 Rotational speed of the bit", rpm, wob))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return figure_of(ax)


def force_on_bit(
    result: Any,
    *,
    ax: Axes | None = None,
    rpm: float | None = None,
    wob: float | None = None,
    window: Window | None = None,
) -> Figure:
    """Fig. 5: the force on the bit as the paper draws it, -f_bit in kN (compression > 0),
    with the weight on bit f_c."""
    ax = new_axes(ax)
    rpm, wob = _point(result, rpm, wob)
    _shade(ax, _window(result, window))
    data = _series(result, "weight_on_bit")
    if data is not None:
        ax.plot(data[0], -data[1] / 1e3, lw=0.8, color="tab:blue", label="$-f_{bit}$")
    if wob is not None:
        ax.axhline(wob, color="k", ls="--", lw=0.8, label=f"$f_c$ = {wob:g} kN")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("force on bit $-f_{bit}$ (kN, compression > 0)")
    ax.set_title(title("Fig. 5 Force at the bit", rpm, wob))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return figure_of(ax)


def von_mises_stress(
    result: Any,
    *,
    ax: Axes | None = None,
    rpm: float | None = None,
    wob: float | None = None,
    window: Window | None = None,
) -> Figure:
    """Fig. 6: the von Mises stress at x = 1400 m (MPa) versus time."""
    ax = new_axes(ax)
    rpm, wob = _point(result, rpm, wob)
    label = "von Mises stress $\\sigma$ (MPa)"
    _time_panel(ax, result, "von_mises_stress", 1e-6, _window(result, window), label)
    ax.set_title(title("Fig. 6 Von Mises stress at x = 1400 m", rpm, wob))
    return figure_of(ax)


def plot_simulation(
    result: Any,
    out_dir: str | Path,
    *,
    rpm: float | None = None,
    wob: float | None = None,
    window: Window | None = None,
) -> list[Path]:
    """Write Figs 3-6 as PNG files into ``out_dir`` (created if needed).

    The files are :data:`FIGURES`; a figure whose history is missing is skipped. Returns the
    written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    kw: dict[str, Any] = {"rpm": rpm, "wob": wob, "window": window}
    figures = [
        (("bit_displacement", "rate_of_penetration"), bit_motion, "fig03"),
        (("bit_speed",), bit_speed, "fig04"),
        (("weight_on_bit",), force_on_bit, "fig05"),
        (("von_mises_stress",), von_mises_stress, "fig06"),
    ]
    paths = []
    for keys, draw, name in figures:
        if any(_series(result, k) is not None for k in keys):
            paths.append(save(draw(result, **kw), out, FIGURES[name]))
    return paths
