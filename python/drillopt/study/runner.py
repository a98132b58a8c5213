"""``run_study``: the paper's study (Sections 4-5, SPEC section 6) on a grid of design points,
written to a resumable store.

At every point: the deterministic runs of the full-order and of the reduced model (the one
named by ``study.deterministic_model`` decides Eq. 49, the other gives the mean-model
certificate), then, unless ``deterministic_only``, the robust problem (Eq. 48) decided as
:mod:`drillopt.study.decide` says: screened by the reduced model, decided by a converged model
where the decision matters, with more realizations where a point is undecided.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from drillopt.api import check_int as _check_int
from drillopt.config import Config
from drillopt.errors import InvalidParameterError
from drillopt.robust import sample_schedule

from . import fidelity
from .decide import Decider, PointDecision, Request
from .executor import (
    DEFAULT_CHUNK_SIZE,
    DaskExecutor,
    DetJob,
    LocalExecutor,
    McJob,
    _import_distributed,
)
from .grid import grid_points, grid_steps, refinement_points
from .models import DET_MODELS, ModelSpec, deterministic_model, monte_carlo_model
from .results import PointResult, StudyResult
from .state import McSample, PointData, point_key
from .store import STUDY_NC, SUMMARY_JSON, Store, drillopt_version, strict_json

__all__ = ["run_study"]


def _log(enabled: bool, msg: str) -> None:
    if enabled:
        try:
            from tqdm.auto import tqdm

            tqdm.write(msg, file=sys.stderr)
        except Exception:  # pragma: no cover
            print(msg, file=sys.stderr)


class _Runner:
    """One study's points, models and decisions over the levels of its refinement."""

    def __init__(
        self,
        config: Config,
        store: Store,
        executor: Any,
        robust: bool,
        show: bool,
        futility: bool = False,
        grow_unsettled: bool = True,
        displacement_norm: bool = True,
    ):
        self.config = config
        # whether the realizations take the displacement norm (conv(n_s)); NaN without it
        self.displacement_norm = displacement_norm
        self.store = store
        self.executor = executor
        self.robust = robust
        self.show = show
        self.points: dict[tuple[float, float], PointData] = {}
        self.robust_keys: list[tuple[float, float]] = []  # points of the robust problem
        self.specs: dict[tuple[str, str], ModelSpec] = {}
        self.decisions: dict[tuple[float, float], PointDecision] = {}
        self.timings: dict[str, float] = {}
        st = config.study
        self.decider = Decider(
            config,
            available=self._available,
            take=self._take,
            errors=self._errors,
            escalate=str(st.escalate),
            futility=futility,
            grow_unsettled=grow_unsettled,
        )

    # -- models and data -------------------------------------------------------------------

    def spec(self, kind: str, tag: str) -> ModelSpec:
        k = (kind, tag)
        if k not in self.specs:
            make = deterministic_model if kind == "det" else monte_carlo_model
            self.specs[k] = make(self.config, tag)
        return self.specs[k]

    def _sample(self, key, model: str) -> McSample:
        return self.store.mc.get(key, {}).get(model) or McSample()

    def _available(self, key, model: str) -> int:
        return self._sample(key, model).available()

    def _take(self, key, model: str, n: int):
        metrics, ok, _ = self._sample(key, model).take(n)
        return metrics, ok

    def _errors(self, key) -> dict[str, float]:
        det = self.store.det.get(key, {})
        red, full = det.get("reduced"), det.get("full")
        return fidelity.rom_error(red.metrics if red else None, full.metrics if full else None)

    def _timed(self, name: str, t0: float) -> None:
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0

    # -- levels ----------------------------------------------------------------------------

    def add(self, keys: Sequence[tuple[float, float]], level: int, robust: bool = True) -> None:
        """Add design points (deterministic runs only unless ``robust``)."""
        st = self.config.study
        for r, w in keys:
            key = point_key(r, w)
            if key not in self.points:
                index = len(self.points)
                seed = int(st.seed) if st.common_random_numbers else (int(st.seed) + index) % 2**64
                self.points[key] = PointData(key[0], key[1], index, level, seed)
            if robust and self.robust and key not in self.robust_keys:
                self.robust_keys.append(key)

    def compute(self, strategy: Any = None) -> None:
        """Compute whatever the points still need: deterministic runs, then the rounds of the
        robust decision until every point is complete (``strategy``: which points to escalate,
        see :meth:`Decider.decide`)."""
        t0 = time.perf_counter()
        jobs = []
        for key in self.points:
            for tag in DET_MODELS:
                spec = self.spec("det", tag)
                self.store.check(key, "det", tag, spec.fingerprint, None)
                if tag not in self.store.det.get(key, {}):
                    jobs.append(DetJob(key, tag, json.dumps(spec.config.to_dict())))
        for job, raw in self.executor.deterministic(jobs):
            self.store.add_det(job.key, job.model, self.spec("det", job.model).fingerprint, raw)
        self._timed("deterministic", t0)
        if not self.robust:
            return
        keys = list(self.robust_keys)
        while True:
            t0 = time.perf_counter()
            decisions, requests = self.decider.decide(keys, strategy)
            self.decisions = decisions
            self._timed("decisions", t0)
            if not requests:
                break
            self._run(requests)

    def _run(self, requests: list[Request]) -> None:
        jobs = []
        for r in requests:
            spec = self.spec("mc", r.model)
            p = self.points[r.key]
            self.store.check(r.key, "mc", r.model, spec.fingerprint, p.seed)
            cfg_json = json.dumps(spec.config.to_dict())
            for first, count in self._sample(r.key, r.model).missing(r.n):
                jobs.append(
                    McJob(r.key, r.model, cfg_json, p.seed, first, count, self.displacement_norm)
                )
        t_last = time.perf_counter()
        for job, raw in self.executor.monte_carlo(jobs):
            name = "screening" if job.model == "reduced" else "escalation"
            self._timed(name, t_last)
            spec = self.spec("mc", job.model)
            self.store.add_mc(job.key, job.model, spec.fingerprint, job.seed, job.first, raw)
            _log(
                self.show,
                f"rpm={job.key[0]:g} wob={job.key[1]:g} kN: {spec.description}, realizations "
                f"{job.first}..{job.first + job.count - 1}",
            )
            t_last = time.perf_counter()

    # -- results ---------------------------------------------------------------------------

    def result(self, out: Path, deterministic_only: bool, version: str) -> StudyResult:
        st = self.config.study
        pts = []
        for key, p in self.points.items():
            dec = self.decisions.get(key) if self.robust else None
            failures = []
            if dec is not None and dec.summary is not None:
                _, _, failures = self._sample(key, dec.model).take(dec.n)
            pts.append(
                PointResult(
                    rpm=p.rpm,
                    wob=p.wob,
                    index=p.index,
                    level=p.level,
                    seed=p.seed,
                    deterministic_model=st.deterministic_model,
                    det=dict(self.store.det.get(key, {})),
                    rom_error=self._errors(key),
                    decision=dec,
                    failures=failures,
                    limits=self.config.limits,
                )
            )
        models = {f"det:{t}": self.spec("det", t).description for t in DET_MODELS}
        used: list[str] = []
        for d in self.decisions.values():
            tags = ["reduced"] + (["reduced-bit"] if d.probe is not None else [])
            tags += [r["to"] for r in d.ladder] + ([d.model] if d.summary is not None else [])
            used += [t for t in tags if t not in used]
        models.update({t: self.spec("mc", t).description for t in used})
        return StudyResult(
            config=self.config,
            out=out,
            fingerprint=self.store.fingerprint,
            version=version,
            deterministic_only=deterministic_only,
            points=pts,
            models=models,
            kernels=sorted(self.store.kernels),
            timings=dict(self.timings),
            journal_size=self.store.journal.size(),
            take=self._take,
        )


def _resolve(config, samples, max_samples, seed, refine) -> Config:
    config = Config.default() if config is None else config
    if not isinstance(config, Config):
        raise InvalidParameterError(
            f"config: expected a drillopt.Config, got {type(config).__name__}"
        )
    updates: dict[str, Any] = {}
    if samples is not None:
        updates["study.samples"] = _check_int("samples", samples, 1)
    if max_samples is not None:
        updates["study.max_samples"] = _check_int("max_samples", max_samples, 0)
    if seed is not None:
        updates["study.seed"] = _check_int("seed", seed, 0)
    if refine is not None:
        updates["study.refine"] = _check_int("refine", refine, 0)
    n = updates.get("study.samples", config.study.samples)
    m = updates.get("study.max_samples", config.study.max_samples)
    try:
        sample_schedule(int(n), int(m))
    except ValueError:
        raise InvalidParameterError(
            f"study.max_samples (--max-samples): must be 0 (no adaptive rounds) or >= "
            f"study.samples (--samples) = {n}, got {m}"
        ) from None
    if updates:
        try:
            config = config.replace(**updates)
        except InvalidParameterError:
            raise
        except ValueError as exc:
            raise InvalidParameterError(str(exc)) from None
    return config


def _up_to_date(store: Store, summary: dict[str, Any]) -> bool:
    """Whether summary.json and study.nc already hold this result (nothing to rewrite)."""
    path = store.out / SUMMARY_JSON
    if store.appended or not path.exists() or not (store.out / STUDY_NC).exists():
        return False
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except ValueError:
        return False
    old.pop("timings_s", None)
    new = dict(summary)
    new.pop("timings_s", None)
    return old == new


@contextlib.contextmanager
def open_run(
    config: Config,
    out: str | os.PathLike[str],
    *,
    threads: int | None,
    scheduler: str | None,
    client: Any,
    chunk_size: int | None,
    progress: bool,
) -> Iterator[tuple[Store, Any, str, bool]]:
    """The store of ``config`` at ``out`` and the executor of a run: ``(store, executor,
    version, show)``. The arguments are checked and Dask imported (when asked for) before
    anything is written; the executor and the store are closed at the end."""
    if scheduler is not None and client is not None:
        raise InvalidParameterError("give either scheduler (an address) or client, not both")
    if threads is not None:
        _check_int("threads", threads, 1)
    chunk = DEFAULT_CHUNK_SIZE if chunk_size is None else _check_int("chunk_size", chunk_size, 1)
    if scheduler is not None or client is not None:
        _import_distributed()  # a clear error without dask, before anything is written
    version = drillopt_version()
    show = bool(progress) and sys.stderr.isatty()
    store = Store.open(out, config, version)
    executor: Any = None
    try:
        if scheduler is not None or client is not None:
            executor = DaskExecutor(
                scheduler=scheduler, client=client, threads=threads, chunk=chunk,
                fingerprint=store.fingerprint, version=version, show=show,
            )  # fmt: skip
        else:
            executor = LocalExecutor(threads=threads, show=show)
        yield store, executor, version, show
    finally:
        if executor is not None:
            executor.close()
        store.close()


def run_study(
    config: Config | None = None,
    out: str | os.PathLike[str] = "drillopt-out",
    *,
    samples: int | None = None,
    max_samples: int | None = None,
    seed: int | None = None,
    refine: int | None = None,
    deterministic_only: bool = False,
    threads: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    chunk_size: int | None = None,
    progress: bool = True,
) -> StudyResult:
    """Run (or resume, or grow) the paper's study and write it to ``out``.

    The grid is ``config.study.rpm x config.study.wob`` (wob in kN), then ``refine`` levels of
    3 x 3 grids with half the previous step around the best feasible point. ``samples``,
    ``max_samples``, ``seed`` and ``refine`` default to ``config.study``. The store in ``out``
    keeps every finished run (docs/study.md): running again resumes; a larger ``samples``,
    ``max_samples`` or ``refine`` adds only what is missing, and gives the result of a fresh
    study with those settings bit for bit; any other change of the configuration is refused.

    With ``scheduler`` (a dask.distributed address) or ``client`` the work runs on a Dask
    cluster in tasks of ``chunk_size`` realizations (docs/dask.md); ``threads`` is the number
    of engine threads of one local Monte Carlo (default: all cores) or of one Dask task.
    """
    t_start = time.perf_counter()
    config = _resolve(config, samples, max_samples, seed, refine)
    st = config.study
    with open_run(
        config, out, threads=threads, scheduler=scheduler, client=client,
        chunk_size=chunk_size, progress=progress,
    ) as (store, executor, version, show):  # fmt: skip
        runner = _Runner(config, store, executor, robust=not deterministic_only, show=show)
        runner.add(grid_points(st.rpm, st.wob), 0)
        runner.compute()
        notes: list[str] = list(getattr(executor, "notes", []))
        box = ((min(st.rpm), max(st.rpm)), (min(st.wob), max(st.wob)))
        step = (grid_steps(st.rpm), grid_steps(st.wob))
        for level in range(1, int(st.refine) + 1):
            res = runner.result(Path(out), deterministic_only, version)
            centre = res.optimum_deterministic if deterministic_only else res.optimum_robust
            if centre is None:
                notes.append(
                    f"refinement level {level} skipped: no feasible point to refine around"
                )
                break
            runner.add(refinement_points((centre.rpm, centre.wob), level, step, box), level)
            runner.compute()
        result = runner.result(Path(out), deterministic_only, version)
        result.notes.extend(notes)
        t0 = time.perf_counter()
        summary = strict_json(result.summary())
        if not _up_to_date(store, summary):
            store.write_dataset(result.dataset())
            summary["timings_s"]["total"] = round(time.perf_counter() - t_start, 3)
            store.write_text(SUMMARY_JSON, json.dumps(summary, indent=2, allow_nan=False) + "\n")
        result.timings["outputs"] = time.perf_counter() - t0
        result.timings["total"] = time.perf_counter() - t_start
        return result
