"""The paper's study figures: Figs 7-10 (deterministic problem) and 13-16 (robust problem).

Every function takes the combined study Dataset (``study.nc``, see :mod:`drillopt.study`), a
:class:`~drillopt.study.StudyResult`, or the path of a study directory / ``study.nc``, and
returns the :class:`~matplotlib.figure.Figure` it drew on (one-panel figures take ``ax=``).
:func:`plot_study` writes them all as PNG files. Only the initial grid points
(``level == 0``) are drawn in the per-weight-on-bit line plots; the feasibility maps show
every point, refinement points included. No engine is needed: a stored study re-renders
anywhere.
"""

from __future__ import annotations

import gc
import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from drillopt import stats
from drillopt._system import usable_cores
from drillopt.plot._common import (
    SharedRendererCanvas,
    figure_of,
    inner_out_of_layout,
    new_axes,
    new_figure,
)
from drillopt.robust import FEASIBLE, INFEASIBLE, UNDECIDED

__all__ = [
    "FIGURES",
    "as_dataset",
    "constraint",
    "convergence",
    "feasibility",
    "line_plot",
    "objective",
    "plot_study",
]

#: File names of the figures written by :func:`plot_study`, by key.
FIGURES: dict[str, str] = {
    "fig07": "fig07_J_deterministic.png",
    "fig08": "fig08_stick_slip_deterministic.png",
    "fig09": "fig09_damage_deterministic.png",
    "fig10": "fig10_feasibility_deterministic.png",
    "stress_det": "figS1_stress_deterministic.png",
    "fig13": "fig13_J_robust.png",
    "fig14": "fig14_stick_slip_robust.png",
    "fig15": "fig15_damage_robust.png",
    "fig16": "fig16_feasibility_robust.png",
    "stress_robust": "figS2_stress_robust.png",
    "convergence": "figS3_convergence_robust_optimum.png",
}

_MARKERS = ["o", "s", "^", "D", "v", "P", "X", "*", "<", ">"]


def as_dataset(source: Any):
    """The study Dataset from a Dataset, a StudyResult or a path (directory or study.nc).

    The arrays of :func:`drillopt.study.arrays.read_study_arrays` (study.nc read without
    xarray) are returned as they are: every figure draws from them too.
    """
    from drillopt.study.arrays import StudyArrays

    if isinstance(source, StudyArrays):
        return source
    import xarray as xr

    if isinstance(source, xr.Dataset):
        return source
    if hasattr(source, "dataset") and callable(source.dataset):
        return source.dataset()
    path = Path(os.fspath(source))
    if path.is_dir():
        path = path / "study.nc"
    return xr.load_dataset(path, engine="h5netcdf")


def _deterministic(ds, name: str) -> np.ndarray:
    """The deterministic values of metric ``name`` from the model that decides the
    deterministic problem (``deterministic_model`` attribute)."""
    model = str(ds.attrs.get("deterministic_model", "reduced"))
    return np.asarray(ds[f"det_{name}"].sel(det_model=model).values, dtype=float)


def _limit(ds, name: str) -> float:
    return float(ds[f"limit_{name}"].values)


def _grid(ds) -> np.ndarray:
    return np.asarray(ds["level"].values) == 0


def _wob_lines(ds, values, lows=None, highs=None):
    """Yield (wob, rpm array, value array, low, high) for the grid points, by wob."""
    g = _grid(ds)
    rpm = np.asarray(ds["rpm"].values, float)
    wob = np.asarray(ds["wob"].values, float)
    for w in sorted(set(wob[g])):
        sel = g & (wob == w)
        order = np.argsort(rpm[sel])
        lo = None if lows is None else lows[sel][order]
        hi = None if highs is None else highs[sel][order]
        yield w, rpm[sel][order], values[sel][order], lo, hi


def _new_ax(title: str, ylabel: str, ax: Axes | None) -> Axes:
    ax = new_axes(ax, figsize=(6.4, 4.6), layout="tight")
    # y=1.0: where matplotlib puts the title unless top tick labels or a y offset text are
    # in its way, and these axes have none at the top but a possible offset text at the left
    # end, clear of a centred title. Placed by hand, it is not placed again (a full update
    # of the y axis' ticks and labels) at each of the layout's measures and at the draw.
    ax.set_title(title, fontsize=10, y=1.0)
    ax.set_xlabel(r"rotational speed at the top $\omega_{RPM}$ [RPM]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return ax


def _spans_decades(*arrays) -> bool:
    v = np.concatenate([np.asarray(a, float).ravel() for a in arrays if a is not None])
    v = v[np.isfinite(v) & (v > 0)]
    return v.size > 1 and v.max() / v.min() > 10.0


def line_plot(
    source: Any,
    values: np.ndarray,
    title: str,
    ylabel: str,
    *,
    limit: float | None = None,
    lows: np.ndarray | None = None,
    highs: np.ndarray | None = None,
    log: bool | None = None,
    ax: Axes | None = None,
) -> Figure:
    """One value per design point versus omega_RPM, one line per weight on bit (grid points
    only), with confidence intervals (``lows``, ``highs``; an open bound is an arrow) and a
    dashed ``limit``. ``log=None`` picks a log scale when the values span more than a decade.
    """
    ds = as_dataset(source)
    ax = _new_ax(title, ylabel, ax)
    open_bounds = False
    for i, (w, r, v, lo, hi) in enumerate(_wob_lines(ds, values, lows, highs)):
        m = _MARKERS[i % len(_MARKERS)]
        if lo is None:
            ax.plot(r, v, marker=m, label=f"$f_c$ = {w:g} kN")
            continue
        err_lo = np.where(np.isfinite(lo), v - lo, np.nan)
        err_hi = np.where(np.isfinite(hi), hi - v, np.nan)
        line = ax.errorbar(
            r, v, yerr=np.vstack([err_lo, err_hi]), marker=m, capsize=3, label=f"$f_c$ = {w:g} kN"
        )
        color = line[0].get_color()
        up = ~np.isfinite(hi) & np.isfinite(v)
        down = ~np.isfinite(lo) & np.isfinite(v)
        for flag, dy in ((up, 22), (down, -22)):
            for x, y in zip(r[flag], v[flag], strict=True):
                open_bounds = True
                ax.annotate(
                    "",
                    xy=(x, y),
                    xytext=(0, dy),
                    textcoords="offset points",
                    arrowprops=dict(arrowstyle="<-", color=color, lw=1.2),
                )
    if limit is not None:
        ax.axhline(limit, color="k", linestyle="--", linewidth=1.2, label=f"limit {limit:g}")
    use_log = log if log is not None else _spans_decades(values, lows, highs)
    if use_log:
        ax.set_yscale("log")
    handles, labels = ax.get_legend_handles_labels()
    if open_bounds:
        handles.append(Line2D([], [], linestyle="none", marker=r"$\uparrow$", color="0.3", ms=10))
        labels.append("arrow: CI bound open (too few samples)")
    if lows is not None:
        title_note = "error bars: confidence intervals"
        ax.text(0.01, 0.01, title_note, transform=ax.transAxes, fontsize=7, color="0.4")
    ax.legend(handles, labels, fontsize=8)
    inner_out_of_layout(ax)
    return figure_of(ax)


def _map_plot(ds, status, optimum, title, ax: Axes | None) -> Figure:
    ax = new_axes(ax, figsize=(6.4, 5.6))
    fig = figure_of(ax)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_ylabel(r"$f_c$ [kN]")
    rpm = np.asarray(ds["rpm"].values, float)
    wob = np.asarray(ds["wob"].values, float)
    grid = _grid(ds)
    size = np.where(grid, 60.0, 30.0)
    styles: list[tuple[int, dict[str, Any], str]] = [
        (FEASIBLE, dict(marker="o", color="tab:green"), "feasible"),
        (INFEASIBLE, dict(marker="x", color="tab:red"), "infeasible (crossed)"),
        (UNDECIDED, dict(marker="$?$", color="tab:orange"), "undecided (CI straddles a limit)"),
    ]
    for code, kw, label in styles:
        sel = status == code
        if sel.any():
            ax.scatter(
                rpm[sel],
                wob[sel],
                s=size[sel] * (1.8 if code == UNDECIDED else 1),
                **kw,
                label=label,
                zorder=3,
            )
    other = ~np.isin(status, [FEASIBLE, INFEASIBLE, UNDECIDED])
    if other.any():
        ax.scatter(rpm[other], wob[other], s=size[other], marker=".", color="0.5", label="n/a")
    if optimum is not None:
        r, w, jv = optimum
        ax.scatter(
            [r],
            [w],
            s=420,
            facecolors="none",
            edgecolors="k",
            linewidths=2,
            zorder=4,
            label=f"optimum {r:g} RPM / {w:g} kN\nJ = {jv:.4g} m/s",
        )
    else:
        ax.text(
            0.5,
            1.01,
            "no feasible point: no optimum",
            transform=ax.transAxes,
            ha="center",
            va="bottom",
            color="tab:red",
            fontsize=9,
        )
    if (~grid).any():
        ax.scatter(
            [],
            [],
            s=30,
            marker="o",
            facecolors="none",
            edgecolors="0.5",
            label="smaller markers: refinement points",
        )
    pad_r = 0.06 * max(rpm.max() - rpm.min(), 1.0)
    pad_w = 0.06 * max(wob.max() - wob.min(), 1.0)
    ax.set_xlim(rpm.min() - pad_r, rpm.max() + pad_r)
    ax.set_ylim(wob.min() - pad_w, wob.max() + pad_w)
    ax.grid(True, alpha=0.3)
    inner_out_of_layout(ax)
    fig.legend(fontsize=7, loc="outside lower center", ncol=2)
    return fig


def _optimum(ds, which: str):
    if f"{which}_rpm" not in ds.attrs:
        return None
    return (
        float(ds.attrs[f"{which}_rpm"]),
        float(ds.attrs[f"{which}_wob"]),
        float(ds.attrs[f"{which}_J"]),
    )


def convergence(source: Any) -> Figure | None:
    """Running J = E[R] (with CI) and running constraint quantiles (with CIs) versus n_s at the
    robust optimum (or the point with the largest J if there is none); None without robust
    results."""
    ds = as_dataset(source)
    if "J_robust" not in ds:
        return None
    optimum = _optimum(ds, "optimum_robust")
    if optimum is not None:
        sel = (np.asarray(ds.rpm.values) == optimum[0]) & (np.asarray(ds.wob.values) == optimum[1])
        i = int(np.nonzero(sel)[0][0])
        where = f"robust optimum {optimum[0]:g} RPM / {optimum[1]:g} kN"
    else:
        j = np.asarray(ds.J_robust.values, float)
        if not np.isfinite(j).any():
            return None
        i = int(np.nanargmax(j))
        where = f"{float(ds.rpm[i]):g} RPM / {float(ds.wob[i]):g} kN (no feasible point)"
    m = int(ds.decided_by.values[i])
    model = str(ds.model.values[m])
    ok = np.asarray(ds.ok.values[m, i]) == 1
    level = float(ds.attrs.get("quantile_level", 0.9))
    conf = float(ds.attrs.get("confidence", 0.95))
    fig, grid = new_figure(2, 2, figsize=(10, 6.5), layout="tight")
    axes = grid.ravel()
    fig.suptitle(f"Monte Carlo convergence at the {where} ({model} model)", fontsize=10)
    panels = [
        ("rate_of_penetration", "J = E[R] [m/s]", None),
        ("stick_slip_factor", f"S quantile {100 * level:g}%", "stick_slip_factor"),
        ("fatigue_damage", f"D quantile {100 * level:g}%", "fatigue_damage"),
        ("von_mises_max", f"sigma quantile {100 * level:g}% [MPa]", "von_mises_max"),
    ]
    for ax, (key, label, cname) in zip(axes, panels, strict=True):
        var = f"mc_{key}"
        if var not in ds:
            ax.set_visible(False)
            continue
        x = np.asarray(ds[var].values[m, i], float)
        x = x[ok & np.isfinite(x)]
        if x.size == 0:
            ax.set_visible(False)
            continue
        n = np.arange(1, x.size + 1)
        if cname is None:
            v, lo, hi = stats.running_mean_ci(x, conf)
        else:
            v, lo, hi = stats.running_quantile_ci(x, level, conf)
        ax.plot(n, v, color="tab:blue", label="estimate")
        lo_f = np.where(np.isfinite(lo), lo, np.nan)
        hi_f = np.where(np.isfinite(hi), hi, np.nan)
        ax.fill_between(n, lo_f, hi_f, color="tab:blue", alpha=0.2, label=f"{100 * conf:g}% CI")
        if cname is not None:
            lim = _limit(ds, cname)
            ax.axhline(lim, color="k", linestyle="--", linewidth=1, label=f"limit {lim:g}")
        ax.set_xlabel("$n_s$ (realizations)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        inner_out_of_layout(ax)
    return fig


def _problem(robust: bool) -> tuple[str, str, str]:
    return (
        ("robust", "feasible_robust", "optimum_robust")
        if robust
        else (
            "deterministic",
            "feasible_deterministic",
            "optimum_deterministic",
        )
    )


def objective(source: Any, *, robust: bool = False, ax: Axes | None = None) -> Figure:
    """Fig. 7 (deterministic J = R) or Fig. 13 (robust J = E[R] with its confidence
    interval) versus omega_RPM, one line per weight on bit."""
    ds = as_dataset(source)
    if not robust:
        return line_plot(
            ds,
            np.asarray(ds.J_deterministic.values, float),
            "Fig. 7 - deterministic: $J^{det}$ = R versus $\\omega_{RPM}$",
            r"$J^{det}$ [m/s]",
            log=False,
            ax=ax,
        )
    conf = f"{100 * float(ds.attrs.get('confidence', 0.95)):g}%"
    return line_plot(
        ds,
        np.asarray(ds.J_robust.values, float),
        f"Fig. 13 - robust: J = E[R] with {conf} CI",
        "J [m/s]",
        lows=np.asarray(ds.J_robust_low.values, float),
        highs=np.asarray(ds.J_robust_high.values, float),
        log=False,
        ax=ax,
    )


_CONSTRAINT_TITLES = {
    # name: (deterministic title, robust title, symbol, log scale)
    "stick_slip_factor": (
        "Fig. 8 - deterministic: stick-slip factor ss",
        "Fig. 14 - robust: stick-slip quantile",
        ("ss [-]", "S"),
        False,
    ),
    "fatigue_damage": (
        "Fig. 9 - deterministic: fatigue damage d",
        "Fig. 15 - robust: damage quantile",
        ("d [-]", "D"),
        None,
    ),
    "von_mises_max": (
        "deterministic: maximum von Mises stress",
        "robust: von Mises quantile",
        (r"$\sigma_{max}$ [MPa]", r"\sigma"),
        False,
    ),
}


def constraint(source: Any, name: str, *, robust: bool = False, ax: Axes | None = None) -> Figure:
    """One constraint versus omega_RPM with its limit: the deterministic value (Figs 8, 9 and
    the stress) or the ``1 - risk`` quantile with its confidence interval (Figs 14, 15 and the
    stress). ``name`` is a constrained metric (:data:`drillopt.robust.CONSTRAINT_NAMES`)."""
    ds = as_dataset(source)
    det_title, rob_title, (det_label, symbol), log = _CONSTRAINT_TITLES[name]
    if not robust:
        values = _deterministic(ds, name)
        return line_plot(ds, values, det_title, det_label, limit=_limit(ds, name), log=log, ax=ax)
    lvl = float(ds.attrs.get("quantile_level", 0.9))
    pct = rf"{100 * lvl:g}\%"  # inside mathtext
    conf = f"{100 * float(ds.attrs.get('confidence', 0.95)):g}%"
    unit = " [MPa]" if name == "von_mises_max" else " [-]"
    return line_plot(
        ds,
        np.asarray(ds[f"q_{name}"].values, float),
        f"{rob_title} with {conf} CI",
        f"${symbol}_{{{pct}}}${unit}",
        limit=_limit(ds, name),
        lows=np.asarray(ds[f"q_{name}_low"].values, float),
        highs=np.asarray(ds[f"q_{name}_high"].values, float),
        log=log,
        ax=ax,
    )


def feasibility(source: Any, *, robust: bool = False, ax: Axes | None = None) -> Figure:
    """Fig. 10 (deterministic) or Fig. 16 (robust): the feasibility map over (omega_RPM, f_c)
    with the optimum circled (crossed: infeasible, ?: undecided)."""
    ds = as_dataset(source)
    _, status, opt = _problem(robust)
    title = (
        "Fig. 16 - robust problem: best point (circle), crossed infeasible, ? undecided"
        if robust
        else "Fig. 10 - deterministic problem: best point (circle), crossed points infeasible"
    )
    return _map_plot(ds, np.asarray(ds[status].values), _optimum(ds, opt), title, ax)


def figure_jobs(ds) -> dict[str, Any]:
    """``{key: callable}``: each figure of :data:`FIGURES` that the dataset has, as a function
    that draws it (the robust ones only with a robust part)."""
    ss, dmg, vm = "stick_slip_factor", "fatigue_damage", "von_mises_max"
    jobs: dict[str, Any] = {
        "fig07": lambda: objective(ds),
        "fig08": lambda: constraint(ds, ss),
        "fig09": lambda: constraint(ds, dmg),
        "stress_det": lambda: constraint(ds, vm),
        "fig10": lambda: feasibility(ds),
    }
    if "J_robust" in ds:
        jobs.update(
            fig13=lambda: objective(ds, robust=True),
            fig14=lambda: constraint(ds, ss, robust=True),
            fig15=lambda: constraint(ds, dmg, robust=True),
            stress_robust=lambda: constraint(ds, vm, robust=True),
            fig16=lambda: feasibility(ds, robust=True),
            convergence=lambda: convergence(ds),
        )
    return jobs


#: Resolution of the saved figures (dots per inch).
DPI = 110
#: Pillow's options for the PNG files: zlib level 1 instead of Pillow's default (6). The pixels
#: are the same; the study's files are 4-10 % larger and encode in 40 % less time.
PNG_OPTIONS: dict[str, Any] = {"compress_level": 1}
#: Relative drawing cost of the slower figures (CPU time on the default study with these
#: layouts, the mean of four runs; the others count 1, about 0.2 s): :func:`render` starts with
#: the slowest and ends with the quickest, so that its workers finish together.
_COST = {
    "rom_error": 5.2,
    "convergence": 3.3,
    "certificate": 2.1,
    "fig15": 1.9,
    "fig16": 1.4,
    "fig14": 1.35,
    "fig10": 1.3,
    "fig13": 1.25,
    "fig09": 1.2,
    "stress_robust": 1.2,
}

_JOBS: dict[str, Any] = {}
#: The Agg renderers of the figures drawn by :func:`render`, by (width, height, dpi); None
#: outside :func:`render`.
_RENDERERS: dict[tuple[int, int, float], Any] | None = None


def _save(fig: Figure, path: str, renderers: dict | None = None) -> None:
    """``fig.savefig(path, dpi=DPI, pil_kwargs=PNG_OPTIONS)`` (PNG), with one draw instead of
    two.

    ``savefig`` draws a figure that has a layout engine twice: once without rendering, to lay
    it out, then once more with the layout frozen, to render. Here the layout runs inside the
    one draw that renders, then the canvas is written as ``savefig`` writes it: the same file,
    byte for byte, without the second pass over every artist. Under non-default
    ``savefig.*`` rcParams (tight bounding box, transparency, colours) the figure goes through
    ``savefig`` itself.

    With ``renderers`` (a dict) the figure is drawn by the renderer of its size in that dict,
    shared with the figures drawn before it (:class:`~drillopt.plot._common.
    SharedRendererCanvas`): the text metrics and the mathtext parses that matplotlib caches
    per renderer are then computed once for all the figures instead of once per figure. The
    pixels are the same.
    """
    import matplotlib as mpl

    rc = mpl.rcParams
    if (
        rc["savefig.bbox"] is not None
        or rc["savefig.transparent"]
        or rc["savefig.facecolor"] != "auto"
        or rc["savefig.edgecolor"] != "auto"
    ):
        fig.savefig(path, dpi=DPI, pil_kwargs=dict(PNG_OPTIONS))
        return
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.image import imsave

    if renderers is not None:
        canvas = SharedRendererCanvas(fig, renderers)
    elif isinstance(fig.canvas, FigureCanvasAgg):
        canvas = fig.canvas
    else:
        canvas = FigureCanvasAgg(fig)
    fig.dpi = DPI
    canvas.draw()
    # a copy of the options: imsave adds the PNG metadata to the dict it is given
    imsave(path, canvas.buffer_rgba(), format="png", origin="upper", dpi=DPI,
           pil_kwargs=dict(PNG_OPTIONS))  # fmt: skip


def _render(item: tuple[str, str]) -> str | None:
    key, path = item
    fig = _JOBS[key]()
    if fig is None:
        return None
    _save(fig, path, _RENDERERS)
    return path


def _warm_up() -> None:
    """Draw a small figure with text: the font manager and the renderer are loaded here, once,
    instead of in every forked worker."""
    import io

    fig = Figure(figsize=(1, 1))
    fig.text(0.5, 0.5, "$J$ [m/s]")
    fig.savefig(io.BytesIO(), dpi=20)


def _fork_context() -> Any:
    """The ``fork`` multiprocessing context, None where there is none (the figures are then
    drawn in this process)."""
    import multiprocessing as mp

    if mp.current_process().daemon:  # a daemonic process may not have children
        return None
    try:
        return mp.get_context("fork")
    except ValueError:  # pragma: no cover - no fork on this platform
        return None


def _render_forked(ctx: Any, items: list[tuple[str, str]], workers: int) -> list[str | None]:
    """:func:`_render` of every item in ``workers`` forked processes, in the order of
    ``items``. An error in a worker is raised here as it is (with the worker's traceback and
    a note naming the figure); a worker that dies is a RuntimeError naming the figures left
    undrawn; the figures not started are then cancelled."""
    from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(workers, mp_context=ctx)
    try:
        futures = [pool.submit(_render, item) for item in items]
        wait(futures, return_when=FIRST_EXCEPTION)
        lost: list[tuple[str, BaseException]] = []
        for (key, _), fut in zip(items, futures, strict=True):
            exc = fut.exception() if fut.done() and not fut.cancelled() else None
            if isinstance(exc, BrokenProcessPool):
                lost.append((key, exc))
            elif exc is not None:
                if hasattr(exc, "add_note"):  # Python >= 3.11
                    exc.add_note(f"(while drawing figure {key!r} in a worker process)")
                raise exc
        if lost:
            keys = ", ".join(repr(k) for k, _ in lost)
            raise RuntimeError(
                f"a figure worker process died; figures not drawn: {keys}"
            ) from lost[0][1]
        return [fut.result() for fut in futures]
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def render(jobs: dict[str, Any], paths: dict[str, Path], workers: int | None = None):
    """Draw and save ``jobs`` (``{key: callable returning a Figure or None}``) to ``paths``;
    with several cores, in forked worker processes (the figures are independent), else (or
    without fork) here, one after the other. Returns ``{key: path}`` of the figures
    written."""
    global _JOBS, _RENDERERS
    # the slowest figures first, the quickest last, so that the workers finish together
    items = sorted(((k, str(paths[k])) for k in jobs), key=lambda it: -_COST.get(it[0], 1))
    workers = min(len(items), usable_cores() if workers is None else workers)
    _JOBS = jobs
    _RENDERERS = {}  # each worker fills its own copy
    try:
        ctx = _fork_context() if workers > 1 and len(items) > 2 else None
        if ctx is None:
            done = [_render(item) for item in items]
        else:
            _warm_up()  # fonts and the Agg renderer loaded once, before the fork
            # The workers (forked in _render_forked) run without the cyclic garbage collector:
            # its passes take 5-10 % of their time, for about 1 MB of reference cycles left
            # per figure (a figure and its artists point to each other), freed when the
            # worker ends. Nor do they write then to the pages of the objects they share with
            # this process (copy-on-write).
            enabled = gc.isenabled()
            gc.disable()
            try:
                done = _render_forked(ctx, items, workers)
            finally:
                if enabled:
                    gc.enable()
        return {k: Path(p) for (k, _), p in zip(items, done, strict=True) if p}
    finally:
        _JOBS = {}
        _RENDERERS = None


def plot_study(
    source: Any, out_dir: str | os.PathLike[str], workers: int | None = None
) -> dict[str, Path]:
    """Write the study figures to ``out_dir``; returns ``{key: path}`` (see :data:`FIGURES`).

    The robust figures are written only if the study has a robust part; with several cores the
    figures are drawn in parallel (``workers`` processes, default: the cores).
    """
    ds = as_dataset(source)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = figure_jobs(ds)
    return render(jobs, {k: out / FIGURES[k] for k in jobs}, workers)
