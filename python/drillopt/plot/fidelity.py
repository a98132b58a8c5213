"""Figures of a study's certificates: how much the answers depend on the model order.

Both functions take the study dataset (``study.nc``, :mod:`drillopt.study.dataset`) and
return a matplotlib :class:`~matplotlib.figure.Figure` (no pyplot, nothing written).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from drillopt.plot._common import inner_out_of_layout, new_axes

__all__ = ["plot_certificate", "plot_rom_error"]

#: Metrics of the mean-model certificate figure and their labels.
_ROM_PANELS = (
    ("rate_of_penetration", "R"),
    ("stick_slip_factor", "ss"),
    ("von_mises_max", r"$\sigma_{max}$"),
    ("stress_amplitude", r"$\sigma_a$"),
    ("fatigue_damage", "d"),
    ("fatigue_cycles", "n (cycles)"),
)


def _grid(ds) -> tuple[np.ndarray, np.ndarray, dict[tuple[float, float], int]]:
    rpm = np.asarray(ds.rpm.values, float)
    wob = np.asarray(ds.wob.values, float)
    index = {(float(r), float(w)): i for i, (r, w) in enumerate(zip(rpm, wob, strict=True))}
    return np.unique(rpm), np.unique(wob), index


def plot_rom_error(ds) -> Figure:
    """The mean-model certificate: the reduced model's relative error against the full-order
    model at every design point, one panel per metric (grid of rpm x wob, colour = error in
    %, the value written in each cell). Cells where the deterministic feasibility differs
    between the two models are framed in black."""
    rpms, wobs, index = _grid(ds)
    # fixed margins: the constrained layout of six panels with colour bars costs a second
    fig = Figure(figsize=(13.0, 7.5))
    axes = fig.subplots(2, 3, gridspec_kw={"left": 0.05, "right": 0.98, "bottom": 0.08,
                                           "top": 0.9, "wspace": 0.35, "hspace": 0.4})  # fmt: skip
    flip = None
    if "feasible_deterministic_full" in ds and "feasible_deterministic_reduced" in ds:
        flip = ds.feasible_deterministic_full.values != ds.feasible_deterministic_reduced.values
    for ax, (key, label) in zip(axes.ravel(), _ROM_PANELS, strict=True):
        var = f"rom_error_{key}"
        grid = np.full((len(wobs), len(rpms)), math.nan)
        if var in ds:
            values = np.asarray(ds[var].values, float)
            for (r, w), i in index.items():
                grid[np.searchsorted(wobs, w), np.searchsorted(rpms, r)] = 100.0 * values[i]
        lim = np.nanmax(np.abs(grid)) if np.isfinite(grid).any() else 1.0
        lim = max(lim, 1.0)
        im = ax.imshow(grid, origin="lower", cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
        ax.set_xticks(range(len(rpms)), [f"{r:g}" for r in rpms])
        ax.set_yticks(range(len(wobs)), [f"{w:g}" for w in wobs])
        ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
        ax.set_ylabel(r"$f_c$ [kN]")
        # y=1.0, where matplotlib would put it (fixed tick labels: no offset text above the
        # axes), but not placed again at the draw (a full update of the y axis)
        ax.set_title(f"{label}: reduced vs full order [%]", y=1.0)
        for (r, w), i in index.items():
            x, y = np.searchsorted(rpms, r), np.searchsorted(wobs, w)
            v = grid[y, x]
            if math.isfinite(v):
                ax.text(x, y, f"{v:+.0f}" if abs(v) >= 10 else f"{v:+.1f}", ha="center",
                        va="center", fontsize=7)  # fmt: skip
            if flip is not None and flip[i]:
                ax.add_patch(_frame(x, y))
        fig.colorbar(im, ax=ax, shrink=0.8, pad=0.02)
    fig.suptitle(
        "Mean-model certificate: relative error of the reduced model against the full-order "
        "model (framed: deterministic feasibility flips)"
    )
    return fig


def _frame(x: float, y: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, edgecolor="black", linewidth=2.0)


def plot_certificate(ds, metric: str = "fatigue_damage", ax=None) -> Figure:
    """The statistical certificate at the escalated points: the ``(1 - risk)`` quantile of
    ``metric`` with its confidence interval, by the screening model (open) and by the model
    that decided (filled), with the limit dashed. One panel (``ax=`` to draw into one)."""
    # one axes, nothing outside it: the tight layout (drillopt.plot._common.new_figure)
    ax = new_axes(ax, figsize=(8.0, 4.5), layout="tight")
    fig = ax.figure
    esc = np.flatnonzero(np.asarray(ds.escalated.values) == 1) if "escalated" in ds else []
    labels = []
    for k, i in enumerate(esc):
        n_screen = int(ds["screen_samples"].values[i]) if "screen_samples" in ds else None
        for dx, prefix, style in ((-0.12, "screen_", "o"), (0.12, "", "s")):
            v = float(ds[f"{prefix}q_{metric}"].values[i])
            n = n_screen if prefix else int(ds["samples"].values[i])
            if n is not None:
                ax.annotate(f"n={n}", (k + dx, v), textcoords="offset points", xytext=(6, 0),
                            fontsize=7, va="center")  # fmt: skip
            lo = float(ds[f"{prefix}q_{metric}_low"].values[i])
            hi = float(ds[f"{prefix}q_{metric}_high"].values[i])
            hi_plot = hi if math.isfinite(hi) else v
            ax.errorbar(
                k + dx, v, yerr=[[max(v - lo, 0) if math.isfinite(lo) else 0], [hi_plot - v]],
                fmt=style, mfc="white" if prefix else None, color="C0" if prefix else "C3",
                capsize=3, label=None,
            )  # fmt: skip
        labels.append(f"{float(ds.rpm[i]):g}/{float(ds.wob[i]):g}")
    limit_var = f"limit_{metric}"
    if limit_var in ds:
        ax.axhline(float(ds[limit_var].values), ls="--", color="k", lw=1)
    ax.set_xticks(range(len(labels)), labels)
    ax.set_xlabel(r"escalated point $\omega_{RPM}$ / $f_c$ [RPM / kN]")
    units = ds[f"q_{metric}"].attrs.get("units", "1") if f"q_{metric}" in ds else "1"
    ax.set_ylabel(f"{metric} quantile [{units}]")
    lvl = float(ds.attrs.get("quantile_level", 0.9))
    ax.set_title(
        f"Statistical certificate: {100 * lvl:g}% quantile, screening model (open) vs "
        "deciding model (filled)"
    )
    from matplotlib.lines import Line2D

    ax.legend(
        handles=[
            Line2D([], [], marker="o", mfc="white", color="C0", ls="", label="screening"),
            Line2D([], [], marker="s", color="C3", ls="", label="deciding model"),
        ],
        loc="best",
    )
    inner_out_of_layout(ax)
    return fig
