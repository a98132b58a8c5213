"""Shared helpers of the figures: new figures on an Agg canvas, titles, saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure

__all__ = [
    "DPI",
    "METRIC_LABELS",
    "SharedRendererCanvas",
    "figure_of",
    "inner_out_of_layout",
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
    nrows: int = 1,
    ncols: int = 1,
    *,
    figsize: tuple[float, float] = (7.0, 4.0),
    layout: str = "constrained",
) -> tuple[Figure, Any]:
    """A new Figure on its own Agg canvas and its axes (2-D array).

    ``layout`` is matplotlib's layout engine: ``"constrained"`` (the default) places legends
    and colour bars outside the axes (``loc="outside ..."``); ``"tight"`` fits a grid of axes
    with their titles, labels, tick labels and a suptitle in one measure of each axes where
    the constrained layout takes two, about a third of the drawing time of a study's line
    plots (the figures of :mod:`drillopt.plot.study` that have nothing outside the axes).
    """
    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def new_axes(
    ax: Axes | None,
    *,
    figsize: tuple[float, float] = (7.0, 4.0),
    layout: str = "constrained",
) -> Axes:
    """``ax`` itself, or the one axes of a new figure (``layout``: :func:`new_figure`)."""
    if ax is not None:
        return ax
    _, axes = new_figure(figsize=figsize, layout=layout)
    return axes[0, 0]


def inner_out_of_layout(ax: Axes) -> None:
    """Leave the legend and the spines of ``ax`` out of its figure's layout (constrained or
    tight).

    Both lie inside the axes' box (a legend placed in the axes, ``loc="best"`` or a corner;
    the spines, but for half a line width), so they do not move the layout; measuring them
    does cost: the layout measures every axes once (tight) or twice (constrained) per draw,
    the legend's best location is searched over the data each time and each spine updates its
    axis' ticks. Call it once the legend is made (a legend made later is measured again).
    """
    legend = ax.get_legend()
    if legend is not None:
        legend.set_in_layout(False)
    for spine in ax.spines.values():
        spine.set_in_layout(False)


class SharedRendererCanvas(FigureCanvasAgg):
    """An Agg canvas that draws with the renderer ``renderers[(width, height, dpi)]``, made by
    the first figure of that size.

    matplotlib caches text metrics and mathtext parses per renderer, and every canvas makes
    its own renderer: figures that repeat their tick labels, axis labels and legend entries
    (a study's) measured and parsed them all again, figure after figure. A renderer is
    cleared at the start of each draw, so sharing it changes no pixel; the figures that share
    one are drawn one after the other (each one's buffer read before the next draw).
    """

    def __init__(self, figure: Figure, renderers: dict[Any, Any]) -> None:
        super().__init__(figure)
        self._renderers = renderers

    def get_renderer(self) -> Any:
        # FigureCanvasAgg.get_renderer (matplotlib 3.7-3.11), the renderers kept in the shared
        # dict instead of one per canvas
        w, h = self.get_width_height(physical=True)
        key = (w, h, self.figure.dpi)
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = self._renderers[key] = RendererAgg(w, h, self.figure.dpi)
        self.renderer = renderer
        return renderer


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
