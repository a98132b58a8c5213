"""Shared helpers of the figures: new figures on an Agg canvas, titles, saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = [
    "DPI",
    "METRIC_LABELS",
    "figure_of",
    "new_axes",
    "new_figure",
    "point_title",
    "save",
    "title",
]

DPI = 120

#: Axis labels (with public units) of the metrics.
METRIC_LABELS: dict[str, str] = {
    "rate_of_penetration": "rate of penetration R (m/s)",
    "stick_slip_factor": "stick-slip factor ss (-)",
    "von_mises_max": "max von Mises stress (MPa)",
    "stress_amplitude": "stress amplitude $\\sigma_a$ (MPa)",
    "stress_mean": "mean stress $\\sigma_m$ (MPa)",
    "fatigue_cycles": "fatigue cycles n (-)",
    "fatigue_damage": "fatigue damage d (-)",
    "bit_speed_min": "min bit speed (rad/s)",
    "bit_speed_max": "max bit speed (rad/s)",
    "weight_on_bit_mean": "mean weight on bit (N, compression > 0)",
    "bounce_fraction": "bounce fraction (-)",
    "stick_fraction": "stick fraction (-)",
    "drilled_length": "drilled length $p_d$ (m)",
    "displacement_norm_integral": "$\\int ||\\bar{u}||^2 dt$ (m$^2$ s)",
    "wall_time_s": "wall time (s)",
}


def new_figure(
    nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] = (7.0, 4.0)
) -> tuple[Figure, Any]:
    """A new Figure on its own Agg canvas and its axes (2-D array)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def new_axes(ax: Axes | None, *, figsize: tuple[float, float] = (7.0, 4.0)) -> Axes:
    """``ax`` itself, or the one axes of a new figure."""
    if ax is not None:
        return ax
    _, axes = new_figure(figsize=figsize)
    return axes[0, 0]


def figure_of(ax: Axes) -> Figure:
    """The top-level Figure that holds ``ax``."""
    return ax.figure.figure  # type: ignore[union-attr,return-value]  # a SubFigure's root


def save(fig: Figure, out_dir: Path, name: str, dpi: int = DPI) -> Path:
    """Write ``fig`` as ``out_dir/name`` (PNG); returns the path."""
    path = out_dir / name
    fig.savefig(path, dpi=dpi)
    return path


def point_title(rpm: float | None, wob: float | None) -> str:
    """``"omega_RPM = 100 RPM, f_c = 100 kN"`` (the parts that are known)."""
    parts = []
    if rpm is not None:
        parts.append(f"$\\omega_{{RPM}}$ = {rpm:g} RPM")
    if wob is not None:
        parts.append(f"$f_c$ = {wob:g} kN")
    return ", ".join(parts)


def title(text: str, rpm: float | None, wob: float | None) -> str:
    """``text`` followed by the operating point, if known."""
    point = point_title(rpm, wob)
    return f"{text}, {point}" if point else text
