"""The operating envelope: for each top speed, the largest weight on bit that keeps the
constraints (with the band where the frontier lies at the CI confidence), and the speed where
the expected rate of penetration along that envelope is highest (``drillopt envelope``).

It runs on a fine grid (default 21 speeds x 21 weights on bit over the paper's ranges) with the
study's machinery (:mod:`drillopt.study.runner`): the same models, certificates, store (resumable,
growable, crash-safe) and Dask execution. What differs:

- **sequential sampling**: every point starts with ``envelope.samples`` realizations of the
  screening model and gets more (doubling, up to ``envelope.max_samples``) only while one of its
  quantile intervals straddles a limit: points far from every limit stop early;
- **futility stopping** (``envelope.futility``): a point whose quantile intervals would still
  straddle their limits at ``max_samples``, narrowed as ``1/sqrt(n)`` about their estimates,
  stops growing and stays undecided (it widens the band, as it would at ``max_samples``);
- **frontier points are decided by a converged model**: at each speed, the points between the
  last point decided feasible and the first decided infeasible whose screening decision is not
  final (:func:`drillopt.study.fidelity.screening_verdict`) are escalated, as in the study, from
  the lowest up to the first one that the converged model leaves undecided (the band's lower
  end is then fixed; its upper end is the first settled infeasible point);
- **refinement along the weight on bit**: ``envelope.refine`` (deterministic) and
  ``envelope.refine_robust`` levels of bisection between the frontier's bracketing points
  locate it between grid points; the robust levels at the speeds that can hold the best
  robust J (:func:`best_candidates`, ``envelope.refine_robust_speeds = "best"``) or at every
  speed (``"all"``).

The deterministic envelope is the same construction on the deterministic runs of the model
that decides the deterministic problem (``study.deterministic_model``).

The envelope's realizations leave out the displacement norm (``displacement_norm_integral``
is NaN in ``envelope.nc``): it serves only the paper's ``conv(n_s)`` (Fig. 11, not drawn
here), and at 30 + 60 modes, the model that decides the frontier, it is about a fifth of a
realization. Every other metric has the bits it has with the norm.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_args

import numpy as np

from drillopt.api import check_int as _check_int
from drillopt.config import Config
from drillopt.errors import InvalidParameterError
from drillopt.robust import CONSTRAINTS, FEASIBLE, INFEASIBLE, UNDECIDED, limits_of
from drillopt.sections import RefineSpeeds

from .decide import PointDecision
from .envelope_text import format_envelope, write_envelope_report
from .frontier import Band, FrontierPoint, band
from .grid import grid_points
from .results import PointResult, StudyResult
from .runner import _Runner, open_run
from .store import strict_json

__all__ = [
    "EnvelopeResult",
    "EnvelopeSettings",
    "best_candidates",
    "format_envelope",
    "run_envelope",
    "write_envelope_report",
]

ENVELOPE_JSON = "envelope.json"
ENVELOPE_NC = "envelope.nc"


@dataclass(frozen=True)
class EnvelopeSettings:
    """The envelope's grid and sampling (the ``[envelope]`` section of the configuration).

    ``rpm`` in RPM, ``wob`` in kN; ``samples`` the realizations of the first round at every
    point, ``max_samples`` the most a point gets, ``refine`` and ``refine_robust`` the bisection
    levels along the weight on bit at each speed of the deterministic and the robust frontier
    (the robust levels at the speeds of :func:`best_candidates` with ``refine_robust_speeds =
    "best"``, at every speed with ``"all"``), ``futility`` stops a point's sampling once
    ``max_samples`` is predicted not to decide it (:func:`drillopt.study.decide.futile`).
    """

    rpm: tuple[float, ...] = tuple(80.0 + 2.0 * i for i in range(21))
    wob: tuple[float, ...] = tuple(90.0 + 1.0 * i for i in range(21))
    samples: int = 40
    max_samples: int = 200
    refine: int = 2
    refine_robust: int = 1
    refine_robust_speeds: str = "best"
    futility: bool = True

    @classmethod
    def from_config(cls, config: Config) -> EnvelopeSettings:
        sec = getattr(config, "envelope", None)
        if sec is None:
            return cls()
        return cls(**{k: getattr(sec, k) for k in cls.__dataclass_fields__})


def _ratio(summary: Mapping[str, Any], limits: Any) -> float:
    """The largest (1 - risk) quantile-to-limit ratio of a robust summary."""
    lim = limits_of(limits)
    return max(summary["quantiles"][c]["value"] / lim[c] for c in lim)


def _det_ratio(metrics: Mapping[str, float] | None, limits: Any) -> float:
    if metrics is None:
        return math.inf
    lim = limits_of(limits)
    return max(float(metrics.get(c, math.nan)) / lim[c] for c in lim)


def _status(d: PointDecision) -> int | None:
    """A point's decision for the frontier: a complete escalation's, or a final screening's;
    None while it is not settled."""
    if d.escalated:
        return d.summary["feasible"] if d.complete else None
    if d.final and d.screen is not None:
        return d.screen["feasible"]
    return None


def frontier_strategy(dec: Mapping[Any, PointDecision], keys: list[Any]) -> list[Any]:
    """The envelope's escalation rounds: at each speed (the speeds are independent, so
    together), the lowest point between the last point settled feasible and the first settled
    infeasible that is not settled yet. A speed stops at its first point that a converged
    model leaves undecided: the band's lower end is then fixed, and its upper end is the first
    settled infeasible point above (the unsettled points between count as undecided,
    :func:`_band_status`)."""
    by_rpm: dict[float, list[Any]] = defaultdict(list)
    for k in keys:
        by_rpm[k[0]].append(k)
    out = []
    for rpm in sorted(by_rpm):
        pts = sorted(by_rpm[rpm], key=lambda k: k[1])
        i = 0
        while i < len(pts) and _status(dec[pts[i]]) == FEASIBLE:
            i += 1
        for k in pts[i:]:
            s = _status(dec[k])
            if s == INFEASIBLE:
                break
            if s is None and not dec[k].escalated:
                out.append(k)
                break
            if s is None:  # escalated, not complete yet: its outcome moves the bracket
                break
            if dec[k].escalated:  # left undecided by a converged model: the lower end is fixed
                break
    return out


#: the strategy waits by itself for the outcome at each speed: its rounds can overlap.
frontier_strategy.concurrent = True  # type: ignore[attr-defined]


def _band_status(d: PointDecision) -> int:
    """A point's status in a band: its settled decision (:func:`_status`), UNDECIDED while
    it is not settled (a screening decision within the reduced model's error of a limit)."""
    s = _status(d)
    return UNDECIDED if s is None else s


@dataclass
class EnvelopeResult:
    """The envelope rows of both problems, the best speeds, and the study of every point."""

    study: StudyResult
    settings: EnvelopeSettings
    robust: list[dict[str, Any]] = field(default_factory=list)
    deterministic: list[dict[str, Any]] = field(default_factory=list)

    @staticmethod
    def _best(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
        ok = [r for r in rows if r["J"] is not None and r["wob_max"] is not None]
        if not ok:
            return None
        r = max(ok, key=lambda r: r["J"])
        return {"rpm": r["rpm"], "wob": r["wob_max"], "J": r["J"], "wob_low": r["wob_low"],
                "J_low": r["J_low"]}  # fmt: skip

    @property
    def best_robust(self) -> dict[str, Any] | None:
        return self._best(self.robust)

    @property
    def best_deterministic(self) -> dict[str, Any] | None:
        return self._best(self.deterministic)

    def to_json(self) -> dict[str, Any]:
        s = self.study
        st = self.settings
        realizations: dict[str, int] = defaultdict(int)
        for p in s.points:
            d = p.decision
            if d is None:
                continue
            realizations["reduced"] += d.screen_n
            if d.escalated and d.summary is not None:
                realizations[d.model] += d.n
            if d.probe is not None:
                realizations["reduced-bit"] += d.probe_n
        return strict_json(
            {
                "robust": self.robust,
                "deterministic": self.deterministic,
                "best_robust": self.best_robust,
                "best_deterministic": self.best_deterministic,
                "grid": {"rpm": list(st.rpm), "wob": list(st.wob)},
                "samples": st.samples,
                "max_samples": st.max_samples,
                "refine": st.refine,
                "refine_robust": st.refine_robust,
                "refine_robust_speeds": st.refine_robust_speeds,
                "futility": bool(st.futility),
                "stopped_futile": sum(
                    1 for p in s.points if p.decision is not None and p.decision.futile
                ),
                "deterministic_model": s.config.study.deterministic_model,
                "points": len(s.points),
                "robust_points": sum(1 for p in s.points if p.decision is not None),
                "escalated": [
                    [p.rpm, p.wob]
                    for p in s.points
                    if p.decision is not None and p.decision.escalated
                ],  # fmt: skip
                "realizations": dict(realizations),
                "models": s.models,
                "units": {
                    "rpm": "RPM",
                    "wob_max": "kN",
                    "wob_low": "kN",
                    "wob_high": "kN",
                    "J": "m/s",
                },  # fmt: skip
                "version": s.version,
                "kernels": s.kernels,
                "timings_s": {k: round(v, 3) for k, v in s.timings.items()},
            }
        )


def _row(rpm: float, b: Band) -> dict[str, Any]:
    return {
        "rpm": rpm,
        "wob_max": b.wob_max,
        "wob_low": b.wob_low,
        "wob_high": b.wob_high,
        "J": b.J,
        "J_low": b.J_low,
        "beyond_range": b.top,
        "feasible_above": list(b.feasible_above),
    }


def _robust_bands(points: list[PointResult], limits: Any) -> dict[float, Band]:
    by: dict[float, list[FrontierPoint]] = defaultdict(list)
    for p in points:
        d = p.decision
        if d is None or d.summary is None:
            continue
        s = d.summary
        by[p.rpm].append(FrontierPoint(p.wob, _band_status(d), _ratio(s, limits), s["J"]["value"]))
    return {r: band(v) for r, v in sorted(by.items())}


def _det_bands(points: list[PointResult], limits: Any) -> dict[float, Band]:
    by: dict[float, list[FrontierPoint]] = defaultdict(list)
    for p in points:
        if not p.det:
            continue
        by[p.rpm].append(
            FrontierPoint(
                p.wob, p.feasible_deterministic, _det_ratio(p.deterministic, limits),
                p.J_deterministic,
            )
        )  # fmt: skip
    return {r: band(v) for r, v in sorted(by.items())}


def _bisection(bands: Mapping[float, Band], points: list[PointResult], robust: bool):
    """The next points of the refinement along the weight on bit: at each speed, the midpoint
    between the band's lower end and the next point above it."""
    have: dict[float, list[float]] = defaultdict(list)
    for p in points:
        if (p.decision is not None and p.decision.summary is not None) or (not robust and p.det):
            have[p.rpm].append(p.wob)
    out = []
    for rpm, b in bands.items():
        if b.wob_low is None or b.top:
            continue
        above = sorted(w for w in have[rpm] if w > b.wob_low)
        if above:
            out.append((rpm, round(0.5 * (b.wob_low + above[0]), 9)))
    return out


def best_candidates(bands: Mapping[float, Band]) -> set[float]:
    """The speeds whose robust envelope can hold the best answer: those whose J at
    ``wob_max`` reaches the largest J of a point decided feasible (``J_low``, over every
    speed). Refining the frontier elsewhere moves rows that cannot become the best one, at
    the price of a Monte Carlo (usually of the full-order model) per speed and level."""
    lows = [b.J_low for b in bands.values() if b.J_low is not None]
    if not lows:
        return set(bands)
    best = max(lows)
    return {r for r, b in bands.items() if b.J is not None and b.J >= best}


def _resolve(config: Config | None, settings: EnvelopeSettings | None) -> tuple[Config, Any]:
    config = Config.default() if config is None else config
    if not isinstance(config, Config):
        raise InvalidParameterError(f"config: expected a drillopt.Config, got {type(config)}")
    st = settings or EnvelopeSettings.from_config(config)
    _check_int("envelope.samples", st.samples, 1)
    _check_int("envelope.max_samples", st.max_samples, 0)
    _check_int("envelope.refine", st.refine, 0)
    _check_int("envelope.refine_robust", st.refine_robust, 0)
    if st.max_samples and st.max_samples < st.samples:
        raise InvalidParameterError(
            f"envelope.max_samples: must be 0 or >= envelope.samples ({st.samples}), "
            f"got {st.max_samples}"
        )
    choices = get_args(RefineSpeeds)
    if st.refine_robust_speeds not in choices:
        raise InvalidParameterError(
            f"envelope.refine_robust_speeds: must be {' or '.join(map(repr, choices))}, "
            f"got {st.refine_robust_speeds!r}"
        )
    if not st.rpm or not st.wob:
        raise InvalidParameterError("envelope.rpm and envelope.wob must not be empty")
    run_cfg = config.replace(
        **{
            "study.rpm": list(st.rpm),
            "study.wob": list(st.wob),
            "study.samples": int(st.samples),
            "study.max_samples": int(st.max_samples),
            "study.refine": 0,
        }
    )
    return run_cfg, st


def run_envelope(
    config: Config | None = None,
    out: str | os.PathLike[str] = "drillopt-envelope",
    *,
    settings: EnvelopeSettings | None = None,
    deterministic_only: bool = False,
    threads: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    chunk_size: int | None = None,
    progress: bool = True,
) -> EnvelopeResult:
    """Compute (or resume) the operating envelope of ``config`` and write it to ``out``:
    ``envelope.json`` (the rows, the best speeds), ``envelope.nc`` (every point), and the
    store of :mod:`drillopt.study.store`. See the module docstring for the method."""
    t_start = time.perf_counter()
    run_cfg, st = _resolve(config, settings)
    with open_run(
        run_cfg, out, threads=threads, scheduler=scheduler, client=client,
        chunk_size=chunk_size, progress=progress,
    ) as (store, executor, version, show):  # fmt: skip
        runner = _Runner(
            run_cfg, store, executor, robust=not deterministic_only, show=show,
            futility=bool(st.futility), grow_unsettled=False, displacement_norm=False,
        )  # fmt: skip
        runner.add(grid_points(st.rpm, st.wob), 0)
        runner.compute(frontier_strategy)
        lim = run_cfg.limits
        for level in range(1, max(st.refine, st.refine_robust) + 1):
            res = runner.result(Path(out), deterministic_only, version)
            new_robust = []
            if not deterministic_only and level <= st.refine_robust:
                bands = _robust_bands(res.points, lim)
                if st.refine_robust_speeds == "best":
                    keep = best_candidates(bands)
                    bands = {r: b for r, b in bands.items() if r in keep}
                new_robust = _bisection(bands, res.points, True)
            new_det = (
                _bisection(_det_bands(res.points, lim), res.points, False)
                if level <= st.refine
                else []
            )
            runner.add(new_robust, level, robust=True)
            runner.add([k for k in new_det if k not in new_robust], level, robust=False)
            runner.compute(frontier_strategy)
        res = runner.result(Path(out), deterministic_only, version)
        result = EnvelopeResult(res, st)
        if not deterministic_only:
            result.robust = [_row(r, b) for r, b in _robust_bands(res.points, lim).items()]
        result.deterministic = [_row(r, b) for r, b in _det_bands(res.points, lim).items()]
        t0 = time.perf_counter()
        if store.appended or not (Path(out) / ENVELOPE_JSON).exists():
            store.write_dataset(res.dataset(), name=ENVELOPE_NC)
            res.timings["total"] = time.perf_counter() - t_start
            store.write_text(
                ENVELOPE_JSON, json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n"
            )
        res.timings["outputs"] = time.perf_counter() - t0
        res.timings["total"] = time.perf_counter() - t_start
        return result


def probability_of_feasibility(result: StudyResult, point: PointResult) -> float:
    """The fraction of the deciding model's successful realizations at ``point`` that keep
    every constraint (the chance constraints ask for at least ``1 - risk`` of them)."""
    d = point.decision
    if d is None or d.summary is None:
        return math.nan
    metrics, ok = result.samples_of(point.rpm, point.wob, d.model, d.n)
    lim = limits_of(result.config.limits)
    good = np.asarray(ok, bool).copy()
    keep = good.copy()
    for c in CONSTRAINTS:
        x = np.asarray(metrics[c.metric], float)
        good &= ~np.isnan(x)
        keep &= x <= lim[c.metric]
    return float(keep[good].mean()) if good.any() else math.nan
