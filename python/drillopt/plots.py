"""Figures of one simulation (paper Figs 3-6) and of one Monte Carlo run (Figs 11-12).

matplotlib is used through :class:`matplotlib.figure.Figure` with the Agg canvas only: no pyplot,
no global state, safe in threads and on machines without a display. Every function writes PNG
files into ``out_dir`` (created if needed) and returns the written paths.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.stats import running_mean_ci, running_quantile_ci

__all__ = ["METRIC_LABELS", "plot_monte_carlo", "plot_simulation"]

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

_DPI = 120
_WINDOW_COLOR = "tab:orange"


def _figure(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] = (7.0, 4.0)):
    """A new Figure on its own Agg canvas and its axes (2-D array)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig: Any, out_dir: Path, name: str) -> Path:
    path = out_dir / name
    fig.savefig(path, dpi=_DPI)
    return path


def _point_title(rpm: float | None, wob: float | None) -> str:
    parts = []
    if rpm is not None:
        parts.append(f"$\\omega_{{RPM}}$ = {rpm:g} RPM")
    if wob is not None:
        parts.append(f"$f_c$ = {wob:g} kN")
    return ", ".join(parts)


def _title(text: str, rpm: float | None, wob: float | None) -> str:
    point = _point_title(rpm, wob)
    return f"{text}, {point}" if point else text


def _shade(ax: Any, window: tuple[float, float] | None) -> None:
    if window is not None:
        ax.axvspan(window[0], window[1], color=_WINDOW_COLOR, alpha=0.12, lw=0, label="window")


def _resolve_window(result: Any, window: tuple[float, float] | None) -> tuple[float, float] | None:
    if window is not None:
        return (float(window[0]), float(window[1]))
    w = getattr(result, "window", None)
    if w is not None:
        return (float(w[0]), float(w[1]))
    cfg = getattr(result, "config", None)
    integ = getattr(cfg, "integration", None)
    if integ is not None:
        return (float(integ.window_start), float(integ.window_end))
    return None


def _attr(result: Any, name: str, given: Any) -> Any:
    return given if given is not None else getattr(result, name, None)


def plot_simulation(
    result: Any,
    out_dir: str | Path,
    *,
    rpm: float | None = None,
    wob: float | None = None,
    window: tuple[float, float] | None = None,
) -> list[Path]:
    """Figs 3-6 of the paper for one deterministic simulation.

    ``result`` is a :class:`drillopt.engine.SimulationResult` (only ``.history`` is needed:
    ``time`` in s, ``bit_displacement`` in m, ``rate_of_penetration`` in m/s, ``bit_speed`` in
    rad/s, ``weight_on_bit`` = f_bit in N (negative in compression), ``von_mises_stress`` in
    Pa). ``rpm`` (RPM), ``wob`` (kN) and the metric ``window`` (t0, t1) in s go into the titles
    and the shading; they default to the result's ``rpm``, ``wob`` and ``window`` (or
    ``config.integration``) attributes when it has them.

    Writes ``fig03_bit_displacement.png`` ((a) bit displacement, (b) rate of penetration),
    ``fig04_bit_speed.png``, ``fig05_force_on_bit.png``, ``fig06_von_mises.png``; a figure whose
    history is missing is skipped. Returns the written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rpm = _attr(result, "rpm", rpm)
    wob = _attr(result, "wob", wob)
    window = _resolve_window(result, window)
    hist: Mapping[str, Any] = result.history
    t = np.asarray(hist["time"], dtype=float)
    paths: list[Path] = []

    def series(key: str) -> np.ndarray | None:
        if key not in hist:
            return None
        y = np.asarray(hist[key], dtype=float)
        return y if y.shape == t.shape and y.size else None

    # Fig 3: (a) bit displacement, (b) rate of penetration.
    u, rop = series("bit_displacement"), series("rate_of_penetration")
    if u is not None or rop is not None:
        fig, axes = _figure(2, 1, figsize=(7.0, 6.0))
        ax_u, ax_r = axes[0, 0], axes[1, 0]
        for ax, y, label, tag in (
            (ax_u, u, "bit displacement $u_{bit}$ (m, downward > 0)", "(a)"),
            (ax_r, rop, "rate of penetration $\\dot u_{bit}$ (m/s)", "(b)"),
        ):
            _shade(ax, window)
            if y is not None:
                ax.plot(t, y, lw=0.8, color="tab:blue")
            ax.set_xlabel("time t (s)")
            ax.set_ylabel(label)
            ax.set_title(
                f"{tag} "
                + ("axial displacement of the bit" if ax is ax_u else "rate of penetration")
            )
            ax.grid(True, alpha=0.3)
        fig.suptitle(_title("Fig. 3", rpm, wob))
        paths.append(_save(fig, out, "fig03_bit_displacement.png"))

    # Fig 4: bit speed.
    w = series("bit_speed")
    if w is not None:
        fig, axes = _figure()
        ax = axes[0, 0]
        _shade(ax, window)
        ax.plot(t, w, lw=0.8, color="tab:blue", label="$\\omega_{bit}$")
        if rpm is not None:
            omega = 2.0 * math.pi * rpm / 60.0
            ax.axhline(
                omega, color="k", ls="--", lw=0.8, label=f"top speed $\\Omega$ = {omega:.3g} rad/s"
            )
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("bit speed $\\omega_{bit}$ (rad/s)")
        ax.set_title(_title("Fig. 4 Rotational speed of the bit", rpm, wob))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        paths.append(_save(fig, out, "fig04_bit_speed.png"))

    # Fig 5: force on bit, plotted as the paper does: positive in compression, about f_c.
    f = series("weight_on_bit")
    if f is not None:
        fig, axes = _figure()
        ax = axes[0, 0]
        _shade(ax, window)
        ax.plot(t, -f / 1e3, lw=0.8, color="tab:blue", label="$-f_{bit}$")
        if wob is not None:
            ax.axhline(wob, color="k", ls="--", lw=0.8, label=f"$f_c$ = {wob:g} kN")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("force on bit $-f_{bit}$ (kN, compression > 0)")
        ax.set_title(_title("Fig. 5 Force at the bit", rpm, wob))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        paths.append(_save(fig, out, "fig05_force_on_bit.png"))

    # Fig 6: von Mises stress.
    s = series("von_mises_stress")
    if s is not None:
        fig, axes = _figure()
        ax = axes[0, 0]
        _shade(ax, window)
        ax.plot(t, s / 1e6, lw=0.8, color="tab:blue")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("von Mises stress $\\sigma$ (MPa)")
        ax.set_title(_title("Fig. 6 Von Mises stress at x = 1400 m", rpm, wob))
        ax.grid(True, alpha=0.3)
        paths.append(_save(fig, out, "fig06_von_mises.png"))
    return paths


def _ok_mask(result: Any, n: int) -> np.ndarray:
    ok = getattr(result, "ok", None)
    if ok is None:
        return np.ones(n, dtype=bool)
    ok = np.asarray(ok, dtype=bool)
    return ok if ok.shape == (n,) else np.ones(n, dtype=bool)


def plot_monte_carlo(
    result: Any,
    out_dir: str | Path,
    *,
    risk: float | None = None,
    confidence: float | None = None,
    rpm: float | None = None,
    wob: float | None = None,
) -> list[Path]:
    """Figures of a Monte Carlo run (:class:`drillopt.engine.MonteCarloResult`).

    * ``fig11_convergence.png``: conv(n_s), the running mean of
      ``metrics["displacement_norm_integral"]`` (m^2 s) over the successful realizations;
    * ``fig11_running_estimates.png``: running estimates versus n_s of J = E[R] (m/s) and of
      the (1 - risk) quantiles of the stick-slip factor, the max von Mises stress (MPa) and the
      fatigue damage, with their confidence intervals (:mod:`drillopt.stats`); ``risk`` and
      ``confidence`` default to ``result.summary["risk"]`` / ``["confidence"]`` (else 0.1, 0.95);
    * ``fig12_bit_speed_realizations.png``: the kept bit speed realizations
      (``result.bit_speed_time`` (nt,), ``result.bit_speed`` (k, nt), rad/s), skipped when empty;
    * ``mc_histograms.png``: histograms of each metric over the successful realizations.

    Returns the written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rpm = _attr(result, "rpm", rpm)
    wob = _attr(result, "wob", wob)
    summary = getattr(result, "summary", None) or {}
    if risk is None:
        risk = float(summary.get("risk", 0.1)) if isinstance(summary, Mapping) else 0.1
    level = 1.0 - float(risk)
    if confidence is None:
        confidence = (
            float(summary.get("confidence", 0.95)) if isinstance(summary, Mapping) else 0.95
        )
    metrics = {k: np.asarray(v, dtype=float).ravel() for k, v in result.metrics.items()}
    n_total = max((v.size for v in metrics.values()), default=0)
    ok = _ok_mask(result, n_total)
    paths: list[Path] = []

    def good(key: str) -> np.ndarray | None:
        if key not in metrics or metrics[key].size != n_total:
            return None
        x = metrics[key][ok]
        x = x[np.isfinite(x)]
        return x if x.size else None

    # Fig 11: conv(n_s).
    x = good("displacement_norm_integral")
    if x is not None:
        ns = np.arange(1, x.size + 1)
        fig, axes = _figure()
        ax = axes[0, 0]
        ax.plot(ns, np.cumsum(x) / ns, marker="." if x.size < 50 else None, lw=1.0)
        ax.set_xlabel("number of realizations $n_s$")
        ax.set_ylabel("conv($n_s$) (m$^2$ s)")
        ax.set_title(_title("Fig. 11 Convergence function", rpm, wob))
        ax.grid(True, alpha=0.3)
        paths.append(_save(fig, out, "fig11_convergence.png"))

    # Running estimates of J and of the constraint quantiles.
    panels = [
        ("rate_of_penetration", "J = E[R] (m/s)", None),
        ("stick_slip_factor", f"{level:g} quantile of ss (-)", level),
        ("von_mises_max", f"{level:g} quantile of max $\\sigma$ (MPa)", level),
        ("fatigue_damage", f"{level:g} quantile of damage (-)", level),
    ]
    available = [(k, label, q, good(k)) for k, label, q in panels]
    available = [p for p in available if p[3] is not None]
    if available:
        ncols = 2 if len(available) > 1 else 1
        nrows = math.ceil(len(available) / ncols)
        fig, axes = _figure(nrows, ncols, figsize=(9.0, 3.2 * nrows))
        for i, (_key, label, q, xs) in enumerate(available):
            ax = axes[i // ncols, i % ncols]
            ns = np.arange(1, xs.size + 1)
            if q is None:
                est, low, high = running_mean_ci(xs, confidence)
            else:
                est, low, high = running_quantile_ci(xs, q, confidence)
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
            if i == 0:
                ax.legend(loc="best", fontsize="small")
            ax.set_xlabel("number of realizations $n_s$")
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        for j in range(len(available), nrows * ncols):
            axes[j // ncols, j % ncols].set_visible(False)
        fig.suptitle(_title("Running estimates", rpm, wob))
        paths.append(_save(fig, out, "fig11_running_estimates.png"))

    # Fig 12: random bit speed realizations.
    bt = getattr(result, "bit_speed_time", None)
    bs = getattr(result, "bit_speed", None)
    if bt is not None and bs is not None:
        bt = np.asarray(bt, dtype=float).ravel()
        bs = np.asarray(bs, dtype=float)
        if bs.ndim == 1:
            bs = bs.reshape(1, -1)
        if bt.size and bs.size and bs.shape[-1] == bt.size:
            fig, axes = _figure()
            ax = axes[0, 0]
            for k, row in enumerate(bs):
                ax.plot(bt, row, lw=0.7, alpha=0.8, label=f"realization {k}" if k < 5 else None)
            ax.set_xlabel("time t (s)")
            ax.set_ylabel("bit speed $\\omega_{bit}$ (rad/s)")
            ax.set_title(_title("Fig. 12 Random rotational speed of the bit", rpm, wob))
            ax.grid(True, alpha=0.3)
            paths.append(_save(fig, out, "fig12_bit_speed_realizations.png"))

    # Histograms of every metric.
    keys = [k for k in METRIC_LABELS if k in metrics] + sorted(
        k for k in metrics if k not in METRIC_LABELS
    )
    hists = [(k, good(k)) for k in keys]
    hists = [(k, xs) for k, xs in hists if xs is not None]
    if hists:
        ncols = min(4, len(hists))
        nrows = math.ceil(len(hists) / ncols)
        fig, axes = _figure(nrows, ncols, figsize=(3.2 * ncols, 2.6 * nrows))
        from matplotlib.ticker import MaxNLocator

        n_ok = int(ok.sum())
        for i, (k, xs) in enumerate(hists):
            ax = axes[i // ncols, i % ncols]
            bins = int(min(30, max(5, math.isqrt(xs.size) + 1)))
            if np.ptp(xs) == 0:
                ax.axvline(xs[0], lw=2)
            else:
                ax.hist(xs, bins=bins, color="tab:blue", alpha=0.8)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4), useOffset=False)
            ax.set_xlabel(METRIC_LABELS.get(k, k), fontsize="small")
            ax.set_ylabel("count", fontsize="small")
            ax.tick_params(labelsize="x-small")
        for j in range(len(hists), nrows * ncols):
            axes[j // ncols, j % ncols].set_visible(False)
        fig.suptitle(_title(f"Histograms over {n_ok} realizations", rpm, wob))
        paths.append(_save(fig, out, "mc_histograms.png"))
    return paths
