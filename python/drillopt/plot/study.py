"""The paper's study figures (Figs 7-10 deterministic, 13-16 robust) as PNG files.

Every function takes the combined study Dataset (``study.nc``, see :mod:`drillopt.study`), a
:class:`~drillopt.study.StudyResult`, or the path of a study directory / ``study.nc``. Only the
initial grid points (``level == 0``) are drawn in the per-weight-on-bit line plots; the
feasibility maps show every point, refinement points included. Matplotlib is used through
:class:`matplotlib.figure.Figure` (Agg), never through pyplot.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from drillopt import stats

__all__ = ["FIGURES", "as_dataset", "plot_study"]

FEASIBLE, INFEASIBLE, UNDECIDED = 1, 0, 2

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
    """The study Dataset from a Dataset, a StudyResult or a path (directory or study.nc)."""
    import xarray as xr

    if isinstance(source, xr.Dataset):
        return source
    if hasattr(source, "dataset") and callable(source.dataset):
        return source.dataset()
    path = Path(os.fspath(source))
    if path.is_dir():
        path = path / "study.nc"
    return xr.load_dataset(path, engine="h5netcdf")


def _constraint(ds, var: str, name: str) -> np.ndarray:
    return np.asarray(ds[var].sel(constraint=name).values, dtype=float)


def _limit(ds, name: str) -> float:
    return float(ds["limit"].sel(constraint=name))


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


def _new_fig(title: str, ylabel: str) -> tuple[Figure, Any]:
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.subplots()
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(r"rotational speed at the top $\omega_{RPM}$ [RPM]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _spans_decades(*arrays) -> bool:
    v = np.concatenate([np.asarray(a, float).ravel() for a in arrays if a is not None])
    v = v[np.isfinite(v) & (v > 0)]
    return v.size > 1 and v.max() / v.min() > 10.0


def _line_plot(ds, values, title, ylabel, path, limit=None, lows=None, highs=None, log=None):
    fig, ax = _new_fig(title, ylabel)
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
    fig.savefig(path, dpi=130)
    return path


def _map_plot(ds, status, j, optimum, title, path):
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    ax = fig.subplots()
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_ylabel(r"$f_c$ [kN]")
    rpm = np.asarray(ds["rpm"].values, float)
    wob = np.asarray(ds["wob"].values, float)
    grid = _grid(ds)
    size = np.where(grid, 60.0, 30.0)
    styles = [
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
    fig.legend(fontsize=7, loc="outside lower center", ncol=2)
    fig.savefig(path, dpi=130)
    return path


def _optimum(ds, which: str):
    if f"{which}_rpm" not in ds.attrs:
        return None
    return (
        float(ds.attrs[f"{which}_rpm"]),
        float(ds.attrs[f"{which}_wob"]),
        float(ds.attrs[f"{which}_J"]),
    )


def _convergence_plot(ds, optimum, path):
    """Running J = E[R] (with CI) and running constraint quantiles (with CIs) versus n_s at the
    robust optimum (or the point with the largest J if there is none)."""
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
    ok = np.asarray(ds.ok.values[i]).astype(bool)
    level = float(ds.attrs.get("quantile_level", 0.9))
    conf = float(ds.attrs.get("confidence", 0.95))
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    fig.suptitle(f"Monte Carlo convergence at the {where}", fontsize=10)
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
        x = np.asarray(ds[var].values[i], float)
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
    fig.savefig(path, dpi=120)
    return path


def plot_study(source: Any, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write the study figures to ``out_dir``; returns ``{key: path}`` (see :data:`FIGURES`).

    The robust figures are written only if the study has a robust part.
    """
    ds = as_dataset(source)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}

    def p(key: str) -> Path:
        return out / FIGURES[key]

    ss, dmg, vm = "stick_slip_factor", "fatigue_damage", "von_mises_max"
    jdet = np.asarray(ds.J_deterministic.values, float)
    paths["fig07"] = _line_plot(
        ds,
        jdet,
        "Fig. 7 - deterministic: $J^{det}$ = R versus "
        r"$\omega_{RPM}$",
        r"$J^{det}$ [m/s]",
        p("fig07"),
        log=False,
    )
    paths["fig08"] = _line_plot(
        ds,
        _constraint(ds, "det_constraint", ss),
        "Fig. 8 - deterministic: stick-slip factor ss",
        "ss [-]",
        p("fig08"),
        limit=_limit(ds, ss),
        log=False,
    )
    paths["fig09"] = _line_plot(
        ds,
        _constraint(ds, "det_constraint", dmg),
        "Fig. 9 - deterministic: fatigue damage d",
        "d [-]",
        p("fig09"),
        limit=_limit(ds, dmg),
    )
    paths["stress_det"] = _line_plot(
        ds,
        _constraint(ds, "det_constraint", vm),
        "deterministic: maximum von Mises stress",
        r"$\sigma_{max}$ [MPa]",
        p("stress_det"),
        limit=_limit(ds, vm),
        log=False,
    )
    paths["fig10"] = _map_plot(
        ds,
        np.asarray(ds.feasible_deterministic.values),
        jdet,
        _optimum(ds, "optimum_deterministic"),
        "Fig. 10 - deterministic problem: best point (circle), crossed points infeasible",
        p("fig10"),
    )
    if "J_robust" not in ds:
        return paths
    lvl = float(ds.attrs.get("quantile_level", 0.9))
    pct = rf"{100 * lvl:g}\%"  # inside mathtext
    conf = f"{100 * float(ds.attrs.get('confidence', 0.95)):g}%"
    paths["fig13"] = _line_plot(
        ds,
        np.asarray(ds.J_robust.values, float),
        f"Fig. 13 - robust: J = E[R] with {conf} CI",
        "J [m/s]",
        p("fig13"),
        lows=np.asarray(ds.J_robust_low.values, float),
        highs=np.asarray(ds.J_robust_high.values, float),
        log=False,
    )
    for key, name, title, ylabel, log in (
        ("fig14", ss, "Fig. 14 - robust: stick-slip quantile", f"$S_{{{pct}}}$ [-]", False),
        ("fig15", dmg, "Fig. 15 - robust: damage quantile", f"$D_{{{pct}}}$ [-]", None),
        ("stress_robust", vm, "robust: von Mises quantile", rf"$\sigma_{{{pct}}}$ [MPa]", False),
    ):
        paths[key] = _line_plot(
            ds,
            _constraint(ds, "q_value", name),
            f"{title} with {conf} CI",
            ylabel,
            p(key),
            limit=_limit(ds, name),
            lows=_constraint(ds, "q_low", name),
            highs=_constraint(ds, "q_high", name),
            log=log,
        )
    paths["fig16"] = _map_plot(
        ds,
        np.asarray(ds.feasible_robust.values),
        np.asarray(ds.J_robust.values, float),
        _optimum(ds, "optimum_robust"),
        "Fig. 16 - robust problem: best point (circle), crossed infeasible, ? undecided",
        p("fig16"),
    )
    conv = _convergence_plot(ds, _optimum(ds, "optimum_robust"), p("convergence"))
    if conv is not None:
        paths["convergence"] = conv
    return paths
