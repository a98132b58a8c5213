"""Figures of the operating envelope (``drillopt envelope``): the envelope over the map of the
quantile-to-limit ratio, the probability of feasibility, and J along the envelope.

Each function takes the envelope's dataset (``envelope.nc``, the point layout of
:mod:`drillopt.study.dataset`) and/or its rows (``envelope.json``) and returns a matplotlib
:class:`~matplotlib.figure.Figure`; one-panel figures take ``ax=``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from drillopt.plot._common import figure_of, new_axes
from drillopt.robust import CONSTRAINT_NAMES

__all__ = ["grid_maps", "plot_envelope_J", "plot_envelope_map", "plot_feasibility_probability"]


def grid_maps(ds) -> dict[str, np.ndarray]:
    """The grid (``level == 0`` points) as 2-D arrays ``[wob, rpm]``: ``rpm``, ``wob`` (1-D
    axes), ``ratio`` (the largest (1 - risk) quantile-to-limit ratio of the deciding model),
    ``probability`` (the fraction of its successful realizations that keep every constraint)
    and ``J``."""
    grid = np.asarray(ds.level.values) == 0
    rpm = np.asarray(ds.rpm.values, float)
    wob = np.asarray(ds.wob.values, float)
    ax_r, ax_w = np.unique(rpm[grid]), np.unique(wob[grid])
    shape = (ax_w.size, ax_r.size)
    out = {k: np.full(shape, math.nan) for k in ("ratio", "probability", "J")}
    if "decided_by" not in ds:
        return {"rpm": ax_r, "wob": ax_w, **out}
    limits = {c: float(ds[f"limit_{c}"].values) for c in CONSTRAINT_NAMES}
    # each variable's values once (reading ``ds.name.values`` of an xarray Dataset in the loop
    # below cost half a second on a 21 x 21 grid)
    decided_by = np.asarray(ds.decided_by.values)
    quantiles = {c: np.asarray(ds[f"q_{c}"].values, float) for c in limits}
    j_robust = np.asarray(ds.J_robust.values, float)
    samples = np.asarray(ds.samples.values)
    ok_all = np.asarray(ds.ok.values)
    mc = {c: np.asarray(ds[f"mc_{c}"].values) for c in limits}
    for i in np.flatnonzero(grid):
        y, x = np.searchsorted(ax_w, wob[i]), np.searchsorted(ax_r, rpm[i])
        m = int(decided_by[i])
        if m < 0:
            continue
        out["ratio"][y, x] = max(float(quantiles[c][i]) / limits[c] for c in limits)
        out["J"][y, x] = float(j_robust[i])
        n = int(samples[i])
        ok = ok_all[m, i, :n] == 1
        keep = ok.copy()
        for c in limits:
            x_c = np.asarray(mc[c][m, i, :n], float)
            ok &= ~np.isnan(x_c)
            keep &= x_c <= limits[c]
        out["probability"][y, x] = float(keep[ok].mean()) if ok.any() else math.nan
    return {"rpm": ax_r, "wob": ax_w, **out}


def _rows(rows: list[Mapping[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray]:
    r = np.array([row["rpm"] for row in rows], float)
    v = np.array([math.nan if row.get(key) is None else row[key] for row in rows], float)
    return r, v


def _draw_envelope(ax: Axes, env: Mapping[str, Any]) -> None:
    rob, det = env.get("robust") or [], env.get("deterministic") or []
    if rob:
        r, w = _rows(rob, "wob_max")
        _, lo = _rows(rob, "wob_low")
        _, hi = _rows(rob, "wob_high")
        hi = np.where(np.isnan(hi) & ~np.isnan(lo), lo, hi)
        ax.fill_between(r, lo, hi, color="k", alpha=0.18, label="robust frontier band")
        ax.plot(r, w, color="k", lw=2, label="robust envelope (wob_max)")
    if det:
        r, w = _rows(det, "wob_max")
        ax.plot(r, w, color="tab:purple", lw=1.5, ls="--", label="deterministic envelope")
    for key, marker, color in (("best_robust", "*", "k"), ("best_deterministic", "P",
                                                          "tab:purple")):  # fmt: skip
        b = env.get(key)
        if b and b.get("wob") is not None:
            ax.scatter([b["rpm"]], [b["wob"]], marker=marker, s=220, color=color, zorder=5,
                       edgecolors="white", label=f"{key.replace('_', ' ')}: {b['rpm']:g} RPM / "
                       f"{b['wob']:.1f} kN")  # fmt: skip


def plot_envelope_map(ds, env: Mapping[str, Any], ax: Axes | None = None) -> Figure:
    """The robust (and deterministic) envelope over the map of the largest (1 - risk)
    quantile-to-limit ratio (contours; the line ratio = 1 is the frontier of the point
    estimates), with the band where the robust frontier lies at the CI confidence."""
    ax = new_axes(ax, figsize=(8.0, 6.0))
    g = grid_maps(ds)
    ratio = g["ratio"]
    if np.isfinite(ratio).any():
        levels = np.unique(np.round(np.geomspace(max(np.nanmin(ratio), 0.05),
                                                 max(np.nanmax(ratio), 1.5), 14), 3))  # fmt: skip
        cs = ax.contourf(g["rpm"], g["wob"], ratio, levels=levels, cmap="RdYlGn_r",
                         norm=_norm(levels))  # fmt: skip
        figure_of(ax).colorbar(cs, ax=ax, label="largest quantile / limit [1]")
        ax.contour(g["rpm"], g["wob"], ratio, levels=[1.0], colors="tab:red", linewidths=1.2)
    _draw_envelope(ax, env)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_ylabel(r"$f_c$ [kN]")
    ax.set_title("Operating envelope over the quantile-to-limit ratio (red line: ratio = 1)")
    ax.legend(fontsize=7, loc="lower left")
    return figure_of(ax)


def _norm(levels: np.ndarray):
    from matplotlib.colors import BoundaryNorm

    return BoundaryNorm(levels, 256)


def plot_feasibility_probability(ds, env: Mapping[str, Any] | None = None, *,
                                 risk: float = 0.1, ax: Axes | None = None) -> Figure:  # fmt: skip
    """The probability that a realization keeps every constraint, over the grid, with the
    ``1 - risk`` contour (the chance constraints ask for at least that) and the envelope."""
    ax = new_axes(ax, figsize=(8.0, 6.0))
    g = grid_maps(ds)
    prob = g["probability"]
    if np.isfinite(prob).any():
        cs = ax.contourf(g["rpm"], g["wob"], prob, levels=np.linspace(0, 1, 11), cmap="viridis")
        figure_of(ax).colorbar(cs, ax=ax, label="P(every constraint kept) [1]")
        ax.contour(g["rpm"], g["wob"], prob, levels=[1.0 - risk], colors="white",
                   linewidths=1.5)  # fmt: skip
    if env is not None:
        _draw_envelope(ax, env)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_ylabel(r"$f_c$ [kN]")
    ax.set_title(f"Probability of feasibility (white: {1 - risk:g})")
    ax.legend(fontsize=7, loc="lower left")
    return figure_of(ax)


def plot_envelope_J(env: Mapping[str, Any], ax: Axes | None = None) -> Figure:
    """J = E[R] along the robust envelope (and J_det along the deterministic one) versus the
    top speed, the best speeds marked."""
    ax = new_axes(ax, figsize=(7.0, 4.5))
    lines = (
        ("robust", "robust: J = E[R] at wob_max", "-o"),
        ("deterministic", "deterministic: J_det at wob_max", "--s"),
    )
    for key, label, style in lines:
        rows = env.get(key) or []
        if rows:
            r, j = _rows(rows, "J")
            ax.plot(r, j, style, ms=4, label=label)
    for key, marker in (("best_robust", "*"), ("best_deterministic", "P")):
        b = env.get(key)
        if b and b.get("J") is not None:
            ax.scatter([b["rpm"]], [b["J"]], marker=marker, s=200, color="k", zorder=5)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_ylabel("J along the envelope [m/s]")
    ax.set_title("Rate of penetration along the envelope (best speed marked)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return figure_of(ax)
