"""Saving and rendering the study figures (drillopt.plot.study.render): one draw per figure,
forked workers, errors raised (not hung on), serial drawing without fork."""

from __future__ import annotations

import io
import os

import matplotlib as mpl
import numpy as np
import pytest

from drillopt.plot import study as plots
from drillopt.plot._common import new_axes


def _figure(label: str = "a"):
    """A small figure with a constrained layout, a legend (best location) and mathtext."""
    ax = new_axes(None, figsize=(3.0, 2.0))
    x = np.linspace(0.0, 1.0, 9)
    ax.plot(x, x**2, marker="o", label=f"$f_c$ = {label}")
    ax.axhline(0.5, linestyle="--", label="limit")
    ax.set_title(r"$J^{det}$ versus $\omega_{RPM}$", fontsize=10)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    return ax.figure


def _savefig(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=plots.DPI, pil_kwargs=dict(plots.PNG_OPTIONS))
    return buf.getvalue()


def _pixels(fig) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    fig.dpi = plots.DPI
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def test_save_writes_what_savefig_writes(tmp_path):
    path = tmp_path / "one.png"
    plots._save(_figure(), str(path))
    assert path.read_bytes() == _savefig(_figure())
    with mpl.rc_context({"savefig.bbox": "tight"}):  # not the defaults: savefig itself
        plots._save(_figure(), str(path))
        assert path.read_bytes() == _savefig(_figure())
    assert plots.PNG_OPTIONS == {"compress_level": 1}  # imsave adds to the dict it is given


def test_png_options_keep_the_pixels(tmp_path):
    from PIL import Image

    fast, default = tmp_path / "fast.png", tmp_path / "default.png"
    plots._save(_figure(), str(fast))
    _figure().savefig(default, format="png", dpi=plots.DPI)
    assert fast.read_bytes() != default.read_bytes()
    assert np.array_equal(np.asarray(Image.open(fast)), np.asarray(Image.open(default)))


def test_shared_renderers_draw_what_new_canvases_draw(tmp_path):
    renderers: dict = {}
    figures = {"a": lambda: _figure("a"), "b": lambda: _figure("bb"), "c": lambda: _figure("a")}
    wide = new_axes(None, figsize=(4.0, 2.0))  # another size: another renderer
    wide.plot([1, 2, 3], label="$x$\non two lines")  # a line gap
    wide.legend(fontsize=7)
    wide.set_ylabel("y", fontsize=12)
    figures["wide"] = lambda: wide.figure
    for key, make in figures.items():
        path = tmp_path / f"{key}.png"
        plots._save(make(), str(path), renderers)
        assert path.read_bytes() == _savefig(make()), key
    assert len(renderers) == 2


@pytest.mark.parametrize("log", [False, True])
def test_inner_out_of_layout_and_title_change_no_pixel(log):
    from drillopt.plot._common import inner_out_of_layout

    def figure(helped: bool):
        fig = _figure()
        ax = fig.axes[0]
        if not log:
            ax.set_yscale("linear")
        if helped:  # the title placed where matplotlib places it, the legend left out
            ax.set_title("a title", y=1.0)
            inner_out_of_layout(ax)
        else:
            ax.set_title("a title")
        return fig

    plain, helped = figure(False), figure(True)
    assert np.array_equal(_pixels(plain), _pixels(helped))
    ax = helped.axes[0]
    assert ax.get_legend() is not None and not ax.get_legend().get_in_layout()
    assert not any(spine.get_in_layout() for spine in ax.spines.values())


def _jobs():
    return {"a": lambda: _figure("a"), "b": lambda: _figure("b"), "c": lambda: _figure("c"),
            "none": lambda: None}  # fmt: skip


def _paths(tmp_path, jobs):
    return {k: tmp_path / f"{k}.png" for k in jobs}


needs_fork = pytest.mark.skipif(plots._fork_context() is None, reason="no fork here")


@needs_fork
def test_workers_and_serial_draw_the_same(tmp_path, monkeypatch):
    (tmp_path / "w").mkdir()
    (tmp_path / "s").mkdir()
    jobs = _jobs()
    forked = plots.render(jobs, _paths(tmp_path / "w", jobs), workers=2)
    monkeypatch.setattr(plots, "_fork_context", lambda: None)  # a platform without fork
    serial = plots.render(jobs, _paths(tmp_path / "s", jobs), workers=2)
    assert set(forked) == set(serial) == {"a", "b", "c"}  # None: no figure, no file
    assert not (tmp_path / "w" / "none.png").exists()
    for key in forked:
        assert forked[key].read_bytes() == serial[key].read_bytes() == _savefig(_figure(key))


@needs_fork
def test_an_error_in_a_worker_is_raised(tmp_path):
    def broken():
        raise ValueError("no such variable")

    jobs = dict(_jobs(), broken=broken)
    with pytest.raises(ValueError, match="no such variable") as info:
        plots.render(jobs, _paths(tmp_path, jobs), workers=2)
    if hasattr(info.value, "__notes__"):
        assert "'broken'" in " ".join(info.value.__notes__)
    assert plots._JOBS == {}


@needs_fork
def test_a_worker_that_dies_is_an_error_not_a_hang(tmp_path):
    parent = os.getpid()

    def dies():
        if os.getpid() != parent:  # only ever in a forked worker
            os._exit(3)
        raise AssertionError("drawn in the test process")

    jobs = dict(_jobs(), dies=dies)
    with pytest.raises(RuntimeError, match="worker process died; figures not drawn: .*'dies'"):
        plots.render(jobs, _paths(tmp_path, jobs), workers=2)


def test_one_worker_draws_here(tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "_fork_context", lambda: pytest.fail("forked"))
    jobs = _jobs()
    assert set(plots.render(jobs, _paths(tmp_path, jobs), workers=1)) == {"a", "b", "c"}


def _texts(fig, dx: float = 0.0) -> None:
    """Texts that take each path of the text drawing: repeated strings at many sub-pixel
    offsets, rotated, without antialiasing, mathtext with rules (a fraction), several lines,
    a fallback glyph."""
    for i in range(12):
        fig.text(0.05 + 0.0731 * i + dx, 0.1 + 0.0537 * i, "+0.1 kN", fontsize=7)
        fig.text(0.9 - 0.0613 * i, 0.2 + 0.041 * i + dx, "+0.1 kN", fontsize=7, rotation=33)
    fig.text(0.02, 0.5, "rate of penetration R (m/s)", rotation=90)
    fig.text(0.3, 0.85, "no antialiasing 12", antialiased=False)
    fig.text(0.5, 0.6, r"$\frac{\sigma_a}{\sigma_{max}} \sqrt{f_c}$", fontsize=11)
    fig.text(0.55, 0.4, "two\nlines", linespacing=1.7)
    fig.text(0.15, 0.7, "ω ≥ 100 RPM", fontsize=9)


def _text_figure(dx: float = 0.0, size: tuple[float, float] = (3.0, 2.0)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    _texts(fig, dx)
    return fig


@pytest.mark.skipif(
    not __import__("drillopt.plot._common", fromlist=["x"]).text_caching_supported(),
    reason="another matplotlib: plain RendererAgg",
)
def test_the_text_caching_renderer_draws_the_pixels_of_renderer_agg():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from drillopt.plot._common import SharedRendererCanvas, TextCachingRendererAgg

    renderers: dict = {}

    def cached(fig):
        canvas = SharedRendererCanvas(fig, renderers)
        fig.dpi = plots.DPI
        canvas.draw()
        return np.asarray(canvas.buffer_rgba()).copy()

    def plain(fig):
        canvas = FigureCanvasAgg(fig)
        fig.dpi = plots.DPI
        canvas.draw()
        return np.asarray(canvas.buffer_rgba()).copy()

    # the same texts drawn again, then moved by fractions of a pixel: hits and misses of the
    # glyph cache; the study's figure (a layout, a legend, mathtext) between them
    for dx in (0.0, 0.0, 0.0013, 0.37 / 330, 0.0):
        assert np.array_equal(cached(_text_figure(dx)), plain(_text_figure(dx))), dx
        assert np.array_equal(cached(_figure("a")), plain(_figure("a")))
    (renderer,) = {id(r): r for r in renderers.values() if r.width == 330}.values()
    assert isinstance(renderer, TextCachingRendererAgg)
    glyphs = len(renderer._glyphs)
    assert glyphs > 0 and renderer._layouts and renderer._heights
    assert np.array_equal(cached(_text_figure()), plain(_text_figure()))
    assert len(renderer._glyphs) == glyphs  # drawn before: nothing rendered again
    # a font rcParam changed between two draws: the caches are dropped, the pixels follow
    with mpl.rc_context({"font.size": 13.0, "text.hinting": "no_hinting"}):
        assert np.array_equal(cached(_text_figure()), plain(_text_figure()))
        assert np.array_equal(cached(_figure("b")), plain(_figure("b")))
    assert np.array_equal(cached(_text_figure()), plain(_text_figure()))


def test_shared_renderers_are_plain_where_the_text_cache_does_not_apply(monkeypatch):
    from matplotlib.backends.backend_agg import RendererAgg

    from drillopt.plot import _common

    monkeypatch.setattr(_common, "text_caching_supported", lambda: False)
    renderers: dict = {}
    plots._save(_text_figure(), os.devnull, renderers)
    assert [type(r) for r in renderers.values()] == [RendererAgg]


@pytest.mark.skipif(
    not __import__("drillopt.plot._common", fromlist=["x"]).text_caching_supported(),
    reason="another matplotlib: plain RendererAgg",
)
def test_the_text_caches_are_dropped_when_a_font_rcparam_changes():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from drillopt.plot._common import TextCachingRendererAgg

    renderer = TextCachingRendererAgg(330, 220, plots.DPI)

    class Fixed(FigureCanvasAgg):  # always this renderer, whatever the rcParams
        def get_renderer(self):
            self.renderer = renderer
            return renderer

    def draw(fig, canvas):
        fig.dpi = plots.DPI
        canvas.draw()
        return np.asarray(canvas.buffer_rgba()).copy()

    fig = _text_figure()
    draw(fig, Fixed(fig))
    strings = len(renderer._layouts)  # one layout per string and font
    with mpl.rc_context({"font.sans-serif": ["DejaVu Serif"], "font.size": 8.0}):
        fig, other = _text_figure(), _text_figure()
        assert np.array_equal(draw(fig, Fixed(fig)), draw(other, FigureCanvasAgg(other)))
        assert len(renderer._layouts) == strings  # the first font's layouts dropped


def test_the_tight_layout_measures_each_axes_once_and_lays_out_as_matplotlib(monkeypatch):
    from matplotlib.axes import Axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from drillopt.plot._common import TightLayoutMeasuredOnce, new_figure

    def figure(layout):
        fig = Figure(figsize=(6.0, 4.0), layout=layout)
        FigureCanvasAgg(fig)
        for i, ax in enumerate(fig.subplots(2, 2).ravel()):
            ax.plot(np.arange(5) * 10.0**i, label=f"$f_c$ = {i}")
            ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
            ax.set_ylabel("stick-slip factor ss (-)" if i % 2 else "R (m/s)")
            ax.set_title(f"panel {i}", y=1.0)
            ax.legend()
        fig.suptitle("a suptitle")
        return fig

    calls = []
    measure = Axes.get_tightbbox

    def counted(self, *args, **kwargs):
        calls.append(self)
        return measure(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "get_tightbbox", counted)
    ours, theirs = figure(TightLayoutMeasuredOnce()), figure("tight")
    assert np.array_equal(_pixels(ours), _pixels(theirs))
    assert ours.subplotpars.left == theirs.subplotpars.left  # the same fit, to the bit
    assert ours.subplotpars.wspace == theirs.subplotpars.wspace
    calls.clear()
    ours.get_layout_engine().execute(ours)
    assert len(calls) == len(set(calls)) == 4  # each axes once (matplotlib's: twice)
    assert all("get_tightbbox" not in vars(ax) for ax in ours.axes)  # nothing left behind
    assert isinstance(new_figure(layout="tight")[0].get_layout_engine(), TightLayoutMeasuredOnce)
