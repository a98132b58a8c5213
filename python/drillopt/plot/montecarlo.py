"""Figures of one Monte Carlo run: the paper's Figs 11-12, running estimates, histograms.

Each function takes a :class:`drillopt.MonteCarloResult` (or any object with ``metrics``, a
mapping of per-realization arrays, and optionally ``ok``, ``summary``, ``bit_speed_time`` and
``bit_speed``) and returns the :class:`~matplotlib.figure.Figure` it drew on. Failed
realizations (``ok`` false or NaN) are left out of every estimate.

    fig = running_estimates(drillopt.monte_carlo(rpm=100, wob=100, samples=200, seed=1))
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from drillopt.plot._common import METRIC_LABELS, figure_of, new_axes, new_figure, save, title
from drillopt.stats import running_mean_ci, running_quantile_ci

__all__ = [
    "FIGURES",
    "bit_speed_realizations",
    "convergence",
    "histogram",
    "histograms",
    "plot_monte_carlo",
    "running_estimate",
    "running_estimates",
]

#: File names written by :func:`plot_monte_carlo`.
FIGURES: dict[str, str] = {
    "fig11": "fig11_convergence.png",
    "running": "fig11_running_estimates.png",
    "fig12": "fig12_bit_speed_realizations.png",
    "histograms": "mc_histograms.png",
}

#: The panels of :func:`running_estimates`: the objective, then the constrained quantities.
RUNNING_METRICS: tuple[str, ...] = (
    "rate_of_penetration",
    "stick_slip_factor",
    "von_mises_max",
    "fatigue_damage",
)


def _levels(result: Any, risk: float | None, confidence: float | None) -> tuple[float, float]:
    summary = getattr(result, "summary", None)
    summary = summary if isinstance(summary, Mapping) else {}
    risk = float(summary.get("risk", 0.1)) if risk is None else float(risk)
    confidence = float(summary.get("confidence", 0.95)) if confidence is None else float(confidence)
    return 1.0 - risk, confidence


def _good(result: Any, key: str) -> np.ndarray | None:
    """The values of metric ``key`` over the successful realizations (None if none)."""
    if key not in result.metrics:
        return None
    x = np.asarray(result.metrics[key], dtype=float).ravel()
    ok = getattr(result, "ok", None)
    if ok is not None and np.shape(ok) == x.shape:
        x = x[np.asarray(ok, dtype=bool)]
    x = x[np.isfinite(x)]
    return x if x.size else None


def _point(result: Any) -> tuple[Any, Any]:
    return getattr(result, "rpm", None), getattr(result, "wob", None)


def convergence(result: Any, *, ax: Axes | None = None) -> Figure:
    """Fig. 11: conv(n_s), the running mean of ``displacement_norm_integral`` (m^2 s)."""
    ax = new_axes(ax)
    x = _good(result, "displacement_norm_integral")
    if x is not None:
        ns = np.arange(1, x.size + 1)
        ax.plot(ns, np.cumsum(x) / ns, marker="." if x.size < 50 else None, lw=1.0)
    ax.set_xlabel("number of realizations $n_s$")
    ax.set_ylabel("conv($n_s$) (m$^2$ s)")
    ax.set_title(title("Fig. 11 Convergence function", *_point(result)))
    ax.grid(True, alpha=0.3)
    return figure_of(ax)


def running_estimate(
    result: Any,
    metric: str,
    *,
    ax: Axes | None = None,
    risk: float | None = None,
    confidence: float | None = None,
    legend: bool = True,
) -> Figure:
    """Running estimate versus n_s of J = E[R] (``metric="rate_of_penetration"``) or of the
    ``1 - risk`` quantile of another metric, with its confidence interval.

    ``risk`` and ``confidence`` default to the result's summary (else 0.1 and 0.95).
    """
    ax = new_axes(ax)
    level, confidence = _levels(result, risk, confidence)
    unit = METRIC_LABELS.get(metric, metric)
    is_mean = metric == "rate_of_penetration"
    xs = _good(result, metric)
    if xs is not None:
        ns = np.arange(1, xs.size + 1)
        if is_mean:
            est, low, high = running_mean_ci(xs, confidence)
        else:
            est, low, high = running_quantile_ci(xs, level, confidence)
        band = np.isfinite(low) & np.isfinite(high)
        if band.any():
            ax.fill_between(
                ns[band],
                low[band],
                high[band],
                color="tab:blue",
                alpha=0.2,
                lw=0,
                label=f"{confidence:g} confidence interval",
            )
        for bound in (low, high):  # a bound may be infinite for small n_s: draw the rest
            finite = np.isfinite(bound)
            if finite.any() and not band.all():
                ax.plot(ns[finite], bound[finite], lw=0.6, ls="--", color="tab:blue")
        ax.plot(ns, est, lw=1.0, color="tab:blue", label="estimate")
        if legend:
            ax.legend(loc="best", fontsize="small")
    ax.set_xlabel("number of realizations $n_s$")
    ax.set_ylabel("J = E[R] (m/s)" if is_mean else f"{level:g} quantile of {unit}")
    ax.grid(True, alpha=0.3)
    return figure_of(ax)


def running_estimates(
    result: Any, *, risk: float | None = None, confidence: float | None = None
) -> Figure:
    """The convergence figure: :func:`running_estimate` of J and of the three constrained
    quantities (:data:`RUNNING_METRICS`), one panel each (panels without data are left out)."""
    keys = [k for k in RUNNING_METRICS if _good(result, k) is not None] or ["rate_of_penetration"]
    ncols = 2 if len(keys) > 1 else 1
    nrows = math.ceil(len(keys) / ncols)
    fig, axes = new_figure(nrows, ncols, figsize=(9.0, 3.2 * nrows))
    for i, key in enumerate(keys):
        ax = axes[i // ncols, i % ncols]
        running_estimate(result, key, ax=ax, risk=risk, confidence=confidence, legend=i == 0)
    for j in range(len(keys), nrows * ncols):
        axes[j // ncols, j % ncols].set_visible(False)
    fig.suptitle(title("Running estimates", *_point(result)))
    return fig


def _kept_bit_speed(result: Any) -> tuple[np.ndarray, np.ndarray] | None:
    bt = getattr(result, "bit_speed_time", None)
    bs = getattr(result, "bit_speed", None)
    if bt is None or bs is None:
        return None
    bt = np.asarray(bt, dtype=float).ravel()
    bs = np.asarray(bs, dtype=float)
    if bs.ndim == 1:
        bs = bs.reshape(1, -1)
    if not (bt.size and bs.size and bs.shape[-1] == bt.size):
        return None
    return bt, bs


def bit_speed_realizations(result: Any, *, ax: Axes | None = None) -> Figure:
    """Fig. 12: the kept bit-speed realizations (rad/s) versus time."""
    ax = new_axes(ax)
    kept = _kept_bit_speed(result)
    if kept is not None:
        bt, bs = kept
        for k, row in enumerate(bs):
            ax.plot(bt, row, lw=0.7, alpha=0.8, label=f"realization {k}" if k < 5 else None)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("bit speed $\\omega_{bit}$ (rad/s)")
    ax.set_title(title("Fig. 12 Random rotational speed of the bit", *_point(result)))
    ax.grid(True, alpha=0.3)
    return figure_of(ax)


def histogram(result: Any, metric: str, *, ax: Axes | None = None) -> Figure:
    """Histogram of one metric over the successful realizations."""
    from matplotlib.ticker import MaxNLocator

    ax = new_axes(ax, figsize=(3.2, 2.6))
    xs = _good(result, metric)
    if xs is not None:
        bins = int(min(30, max(5, math.isqrt(xs.size) + 1)))
        if np.ptp(xs) == 0:
            ax.axvline(xs[0], lw=2)
        else:
            ax.hist(xs, bins=bins, color="tab:blue", alpha=0.8)
    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4), useOffset=False)
    ax.set_xlabel(METRIC_LABELS.get(metric, metric), fontsize="small")
    ax.set_ylabel("count", fontsize="small")
    ax.tick_params(labelsize="x-small")
    return figure_of(ax)


def histograms(result: Any) -> Figure:
    """A grid of :func:`histogram` panels, one per metric with data."""
    metrics = result.metrics
    keys = [k for k in METRIC_LABELS if k in metrics]
    keys += sorted(k for k in metrics if k not in METRIC_LABELS)
    keys = [k for k in keys if _good(result, k) is not None]
    ncols = max(1, min(4, len(keys)))
    nrows = max(1, math.ceil(len(keys) / ncols))
    fig, axes = new_figure(nrows, ncols, figsize=(3.2 * ncols, 2.6 * nrows))
    for i, key in enumerate(keys):
        histogram(result, key, ax=axes[i // ncols, i % ncols])
    for j in range(len(keys), nrows * ncols):
        axes[j // ncols, j % ncols].set_visible(False)
    n_ok = _good(result, keys[0]).size if keys else 0  # type: ignore[union-attr]
    fig.suptitle(title(f"Histograms over {n_ok} realizations", *_point(result)))
    return fig


def plot_monte_carlo(
    result: Any,
    out_dir: str | Path,
    *,
    risk: float | None = None,
    confidence: float | None = None,
) -> list[Path]:
    """Write the Monte Carlo figures (:data:`FIGURES`) as PNG files into ``out_dir``.

    Fig. 11 needs ``displacement_norm_integral``, Fig. 12 kept bit speeds; a figure without
    its data is skipped. Returns the written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    if _good(result, "displacement_norm_integral") is not None:
        paths.append(save(convergence(result), out, FIGURES["fig11"]))
    if any(_good(result, k) is not None for k in RUNNING_METRICS):
        fig = running_estimates(result, risk=risk, confidence=confidence)
        paths.append(save(fig, out, FIGURES["running"]))
    if _kept_bit_speed(result) is not None:
        paths.append(save(bit_speed_realizations(result), out, FIGURES["fig12"]))
    if any(_good(result, k) is not None for k in result.metrics):
        paths.append(save(histograms(result), out, FIGURES["histograms"]))
    return paths
