"""Shared helpers of the figures: new figures on an Agg canvas, titles, saving."""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends import backend_agg
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import TightLayoutEngine

__all__ = [
    "DPI",
    "METRIC_LABELS",
    "SharedRendererCanvas",
    "TextCachingRendererAgg",
    "TightLayoutMeasuredOnce",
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


class TightLayoutMeasuredOnce(TightLayoutEngine):
    """matplotlib's tight layout, with each axes measured once per layout instead of twice.

    :class:`~matplotlib.layout_engine.TightLayoutEngine` fits the axes twice, the second time
    inside its ``rect`` (``(0, 0, 1, 1)`` by default) from the margins of the first, and each
    fit measures the tight box of every axes: its ticks updated, every tick label, axis label
    and title laid out. Nothing changes between the two fits, so here the second one gets the
    boxes of the first: the same layout, the same pixels, about half the layout's work.
    """

    def execute(self, fig: Any) -> None:
        patched = []
        for ax in fig.axes:
            if "get_tightbbox" not in vars(ax):  # (an axes' own override is left alone)
                ax.get_tightbbox = _measured_once(ax.get_tightbbox)
                patched.append(ax)
        try:
            super().execute(fig)
        finally:
            for ax in patched:
                del ax.get_tightbbox


def _measured_once(measure: Any) -> Any:
    """``measure`` (a bound ``get_tightbbox``) that returns, for the same arguments (by
    identity), a copy of the box it returned the first time."""
    boxes: dict[tuple, Any] = {}

    def once(*args: Any, **kwargs: Any) -> Any:
        key = (tuple(map(id, args)), tuple((k, id(v)) for k, v in sorted(kwargs.items())))
        if key not in boxes:
            boxes[key] = measure(*args, **kwargs)
        box = boxes[key]
        return box.frozen() if box is not None else None

    return once


def _layout_engine(layout: str) -> Any:
    """The layout engine of a new figure: :class:`TightLayoutMeasuredOnce` for ``"tight"``,
    else the name (matplotlib's engine)."""
    return TightLayoutMeasuredOnce() if layout == "tight" else layout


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
    plots (the figures of :mod:`drillopt.plot.study` that have nothing outside the axes). The
    tight layout is :class:`TightLayoutMeasuredOnce`: matplotlib's, without its second
    measure of every axes (the same layout).
    """
    fig = Figure(figsize=figsize, layout=_layout_engine(layout))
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


#: The rcParams that choose and shape the fonts of a text: a renderer's text caches (its own,
#: :class:`TextCachingRendererAgg`'s, and matplotlib's cache of text metrics) hold for one
#: setting of them.
_TEXT_RC = (
    "font.family", "font.style", "font.variant", "font.weight", "font.stretch", "font.size",
    "font.serif", "font.sans-serif", "font.cursive", "font.fantasy", "font.monospace",
    "text.hinting", "text.hinting_factor", "text.kerning_factor", "text.parse_math",
)  # fmt: skip


def _text_rc() -> tuple[str, ...]:
    """The current values of :data:`_TEXT_RC`."""
    rc = mpl.rcParams
    return tuple(str(rc[k]) for k in _TEXT_RC)


def _font_key(prop: Any) -> tuple:
    """What a FontProperties' font and size depend on (its ``__hash__``'s tuple)."""
    return (
        tuple(prop.get_family()), prop.get_style(), prop.get_variant(), prop.get_weight(),
        prop.get_stretch(), prop.get_size_in_points(), prop.get_file(),
        prop.get_math_fontfamily(),
    )  # fmt: skip


class TextCachingRendererAgg(RendererAgg):
    """matplotlib's Agg renderer that keeps, from figure to figure, what it computes to draw
    a text: the line metrics of each font, the glyphs of each string (HarfBuzz's layout) and
    each glyph's bitmap at each sub-pixel offset. The pixels are those of
    :class:`~matplotlib.backends.backend_agg.RendererAgg`, bit for bit.

    matplotlib (3.11) draws a text glyph by glyph: FreeType places every glyph at
    ``(x, y)`` in 1/64 pixel and renders its bitmap, and ``Text`` asks the font's OS/2 or
    hhea table for its line metrics at every layout. A study's figures draw the same tick
    labels, axis labels and legend entries again and again, and a glyph's bitmap depends on
    its position only through the sub-pixel part ``(64 x) mod 64``: translating an outline by
    whole pixels moves its bitmap by as many pixels and changes none of its values. Here a
    glyph's bitmap is rendered once per font, size, transform, sub-pixel offset, hinting and
    render mode, and placed at its whole-pixel position. A third of the drawing time of the
    study's figures was spent in FreeType and HarfBuzz for texts drawn before.

    The overridden methods are matplotlib 3.11's own, with the caches added:
    :func:`text_caching_supported` says whether this matplotlib is one they were written for
    (:class:`SharedRendererCanvas` uses a plain RendererAgg otherwise). The caches are
    dropped when one of the font rcParams (:data:`_TEXT_RC`) changes between two draws.
    """

    def __init__(self, width: int, height: int, dpi: float) -> None:
        super().__init__(width, height, dpi)
        self._rc: tuple | None = None
        self._heights: dict[tuple, tuple] = {}
        self._layouts: dict[tuple, list] = {}
        self._glyphs: dict[tuple, tuple] = {}

    def clear(self) -> None:
        # called at the start of every draw of a figure (FigureCanvasAgg.draw)
        super().clear()
        rc = _text_rc()
        if rc != self._rc:
            self._rc = rc
            self._heights.clear()
            self._layouts.clear()
            self._glyphs.clear()

    def _get_font_height_metrics(self, prop: Any) -> tuple:
        # Text._get_layout asks a renderer that has this method for (ascent, descent, line
        # gap) in pixels, and otherwise reads them from the font's tables itself, as here
        key = _font_key(prop)
        out = self._heights.get(key)
        if out is None:
            out = self._heights[key] = self._font_height_metrics(prop)
        return out

    def _font_height_metrics(self, prop: Any) -> tuple:
        # matplotlib 3.11, Text._get_layout (the figure's dpi is this renderer's)
        from matplotlib.font_manager import fontManager, get_font

        font = get_font(fontManager._find_fonts_by_props(prop))
        for table_name, linegap_key, ascent_key, descent_key in (
            ("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
            ("hhea", "lineGap", "ascent", "descent"),
        ):
            table = font.get_sfnt_table(table_name)
            if table is None:
                continue
            fontsize = prop.get_size_in_points()
            units_per_em = font.get_sfnt_table("head")["unitsPerEm"]
            scale = 1 / units_per_em * fontsize * self.dpi / 72
            return (table[ascent_key] * scale, -table[descent_key] * scale,
                    table[linegap_key] * scale)  # fmt: skip
        return (None, None, None)

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):  # noqa: D102
        # matplotlib 3.11's RendererAgg.draw_text, the layout of each string kept
        if ismath:
            return self.draw_mathtext(gc, x, y, s, prop, angle)
        flags = backend_agg.get_hinting_flag()
        features = mtext.get_fontfeatures() if mtext is not None else None
        language = mtext.get_language() if mtext is not None else None
        key = (s, _font_key(prop), flags, None if features is None else tuple(features),
               language)  # fmt: skip
        items = self._layouts.get(key)
        if items is None:
            font = self._prepare_font(prop)
            laid = font._layout(s, flags=flags, features=features, language=language)
            items = self._layouts[key] = [(i.ft_object, i.glyph_index, i.x, i.y) for i in laid]
        size = prop.get_size_in_points()
        self._draw_text_glyphs_and_boxes(
            gc, x, y, angle, ((f, size, g, 0, 1, gx, gy) for f, g, gx, gy in items), []
        )
        return None

    def _draw_text_glyphs_and_boxes(self, gc, x, y, angle, glyphs, boxes):
        # matplotlib 3.11's, each glyph's bitmap kept by its sub-pixel offset
        from matplotlib.ft2font import RenderMode

        cos = math.cos(math.radians(angle))
        sin = math.sin(math.radians(angle))
        load_flags = backend_agg.get_hinting_flag()
        antialiased = gc.get_antialiased()
        mode = RenderMode.NORMAL if antialiased else RenderMode.MONO
        height = self.height
        cache = self._glyphs
        for font, size, glyph_index, slant, extend, dx, dy in glyphs:  # dy is upwards.
            # the glyph's origin in 1/64 pixel (FreeType's y upwards)
            tx = round(0x40 * (x + dx * cos - dy * sin))
            ty = round(0x40 * (height - y + dx * sin + dy * cos))
            key = (font, size, glyph_index, cos, sin, slant, extend, tx & 63, ty & 63,
                   load_flags, mode)  # fmt: skip
            hit = cache.get(key)
            if hit is None:
                font.set_size(size, self.dpi)
                font._set_transform(
                    (0x10000 * np.array([[cos, -sin], [sin, cos]])
                     @ [[extend, extend * slant], [0, 1]]).round().astype(int),
                    [tx, ty],
                )  # fmt: skip
                bitmap = font._render_glyph(glyph_index, load_flags, mode)
                buffer = bitmap.buffer
                if not antialiased:
                    buffer *= 0xFF
                # the bitmap's corner relative to the whole pixel of the origin
                hit = cache[key] = (buffer, bitmap.left - (tx >> 6), bitmap.top - (ty >> 6))
            buffer, left, top = hit
            # draw_text_image's y is downwards & the bitmap bottom side.
            self._renderer.draw_text_image(
                buffer, left + (tx >> 6), int(height) - (top + (ty >> 6)) + buffer.shape[0],
                0, gc,
            )  # fmt: skip
        if boxes:  # mathtext's rules: matplotlib's own code (no glyphs)
            super()._draw_text_glyphs_and_boxes(gc, x, y, angle, (), boxes)


@functools.cache
def text_caching_supported() -> bool:
    """Whether this matplotlib draws text as :class:`TextCachingRendererAgg`'s overrides
    assume (3.11: glyph by glyph, with sub-pixel placement, and line metrics asked of the
    renderer)."""
    from matplotlib.text import Text

    version = tuple(int(p) for p in mpl.__version__.split(".")[:2] if p.isdigit())
    return (
        version == (3, 11)
        and hasattr(RendererAgg, "_draw_text_glyphs_and_boxes")
        and "_get_font_height_metrics" in Text._get_layout.__code__.co_names
    )


class SharedRendererCanvas(FigureCanvasAgg):
    """An Agg canvas that draws with the renderer ``renderers[(width, height, dpi, font
    rcParams)]``, made by the first figure of that size.

    matplotlib caches text metrics and mathtext parses per renderer, and every canvas makes
    its own renderer: figures that repeat their tick labels, axis labels and legend entries
    (a study's) measured and parsed them all again, figure after figure. A renderer is
    cleared at the start of each draw, so sharing it changes no pixel; the figures that share
    one are drawn one after the other (each one's buffer read before the next draw), with the
    same font rcParams (:data:`_TEXT_RC`: another setting gets another renderer, since
    matplotlib caches text metrics per renderer without them). Where
    this matplotlib allows it (:func:`text_caching_supported`), the renderers are
    :class:`TextCachingRendererAgg`, which keep their texts' glyphs from figure to figure.
    """

    def __init__(self, figure: Figure, renderers: dict[Any, Any]) -> None:
        super().__init__(figure)
        self._renderers = renderers

    def get_renderer(self) -> Any:
        # FigureCanvasAgg.get_renderer (matplotlib 3.7-3.11), the renderers kept in the shared
        # dict instead of one per canvas
        w, h = self.get_width_height(physical=True)
        key = (w, h, self.figure.dpi, _text_rc())
        renderer = self._renderers.get(key)
        if renderer is None:
            make = TextCachingRendererAgg if text_caching_supported() else RendererAgg
            renderer = self._renderers[key] = make(w, h, self.figure.dpi)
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
