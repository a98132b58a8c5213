"""Running a study's work: deterministic runs and chunks of realizations, on this machine or
on a Dask cluster (docs/dask.md). The results are the same either way, to the last bit on
machines that run the same kernel (docs/architecture.md, "Seeds").

The work is two pure functions of their arguments, :func:`det_task` and :func:`mc_task`, that
return plain picklable data; an executor runs lists of jobs and yields each job's result as
soon as it is complete, so that the runner can journal it at once.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import json
import sys
import threading
import warnings
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt._system import usable_cores

__all__ = [
    "DASK_RETRIES",
    "DEFAULT_CHUNK_SIZE",
    "DaskExecutor",
    "DetJob",
    "LocalExecutor",
    "McJob",
    "det_groups",
    "det_speeds_task",
    "det_task",
    "engine_kernel",
    "mc_task",
]

#: Default number of realizations of one Dask task.
DEFAULT_CHUNK_SIZE = 25
#: Retries of a Dask task that raised (a task whose worker died is rescheduled by Dask anyway).
DASK_RETRIES = 2
#: The module with ``simulate`` and ``monte_carlo`` (looked up at call time, so that tests can
#: substitute a fake engine).
ENGINE_MODULES: tuple[str, ...] = ("drillopt.api", "drillopt.engine")

_DASK_MISSING = (
    "running a study on a Dask cluster needs dask.distributed: pip install 'drillopt[dask]'"
)


def _engine():
    for name in ENGINE_MODULES:
        mod = sys.modules.get(name)
        if mod is not None:
            return mod
    last: Exception | None = None
    for name in ENGINE_MODULES:
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            last = exc
    raise ImportError(f"no drillopt engine module ({', '.join(ENGINE_MODULES)})") from last


#: kernels that compute the same bits: AVX-512 runs the AVX2 kernel's arithmetic in wider lanes.
SAME_BITS = {"avx512": "avx2"}


def same_bits(a: str, b: str) -> bool:
    """Whether kernels ``a`` and ``b`` give bit-identical realizations."""
    return SAME_BITS.get(a, a) == SAME_BITS.get(b, b)


def engine_kernel() -> str:
    """The kernel of the compiled engine that runs here ("avx512", "avx2", "portable", ...),
    or "unknown" when the engine does not say."""
    try:
        core = importlib.import_module("drillopt._core")
    except ImportError:
        return "unavailable"
    kernel = getattr(core, "kernel", None)
    return str(kernel()) if callable(kernel) else "unknown"


@dataclass(frozen=True)
class DetJob:
    """One deterministic run of model ``model`` (config JSON ``cfg_json``) at ``key``."""

    key: tuple[float, float]
    model: str
    cfg_json: str


@dataclass(frozen=True)
class McJob:
    """Realizations ``first .. first + count`` of model ``model`` at ``key``; without
    ``displacement_norm`` their ``displacement_norm_integral`` is NaN (not computed)."""

    key: tuple[float, float]
    model: str
    cfg_json: str
    seed: int
    first: int
    count: int
    displacement_norm: bool = True


@functools.lru_cache(maxsize=32)
def _as_config(cfg_json: str):
    """The (frozen) configuration of a job, parsed once per configuration: a study's jobs
    share a few (about 4 ms each to parse)."""
    from drillopt.config import Config

    return Config.from_dict(json.loads(cfg_json))


def _det_out(res: Any, kernel: str) -> dict[str, Any]:
    """A deterministic job's result from a run's ``SimulationResult`` or its error."""
    out: dict[str, Any] = {"metrics": None, "error": None, "kernel": kernel}
    if isinstance(res, ArithmeticError):  # ConvergenceError / NumericalError
        out["error"] = f"{type(res).__name__}: {res}"
    elif isinstance(res, BaseException):
        raise res
    else:
        out["metrics"] = {k: float(v) for k, v in res.metrics.items()}
    return out


def det_task(cfg_json: str, rpm: float, wob: float) -> dict[str, Any]:
    """The deterministic run at ``(rpm, wob)`` (RPM, kN): ``{"metrics": {...} | None,
    "error": str | None, "kernel": str}``; a ConvergenceError or NumericalError is recorded,
    not raised (a failed run makes the point infeasible, SPEC 6)."""
    return det_speeds_task(cfg_json, [rpm], wob)[0]


def det_speeds_task(cfg_json: str, rpms: Sequence[float], wob: float) -> list[dict[str, Any]]:
    """:func:`det_task` at each of ``rpms`` with one ``wob``, in one call of the engine's
    ``simulate_speeds`` (the full-order model runs the speeds side by side, the same bits)
    when it has one."""
    config = _as_config(cfg_json)
    kernel = engine_kernel()
    engine = _engine()
    many = getattr(engine, "simulate_speeds", None)
    if many is not None:
        runs = many([float(r) for r in rpms], float(wob), config, errors="return")
        return [_det_out(res, kernel) for res in runs]
    out = []
    for rpm in rpms:
        try:
            res: Any = engine.simulate(rpm=float(rpm), wob=float(wob), config=config)
        except ArithmeticError as exc:
            res = exc
        out.append(_det_out(res, kernel))
    return out


#: Speeds of one deterministic task (the eight lanes of the full-order model's batch).
DET_SPEEDS = 8


def det_groups(jobs: Sequence[DetJob]) -> list[list[DetJob]]:
    """``jobs`` in groups of at most :data:`DET_SPEEDS` with the same model, configuration and
    weight on bit (one engine call each), the groups in the order of their first job."""
    by: dict[tuple[str, str, float], list[DetJob]] = {}
    for j in jobs:
        by.setdefault((j.model, j.cfg_json, j.key[1]), []).append(j)
    return [g[i : i + DET_SPEEDS] for g in by.values() for i in range(0, len(g), DET_SPEEDS)]


def mc_task(
    cfg_json: str,
    rpm: float,
    wob: float,
    seed: int,
    first: int,
    count: int,
    threads: int | None,
    progress: Any = None,
    displacement_norm: bool = True,
) -> dict[str, Any]:
    """Realizations ``first .. first + count`` at ``(rpm, wob)``: ``{"metrics": {key: array},
    "ok": bool array, "failures": [(index, seed, message)], "kernel": str}``; without
    ``displacement_norm`` the metric ``displacement_norm_integral`` is NaN."""
    config = _as_config(cfg_json)
    # (the keyword only when it is off: an engine without it still runs the default)
    extra = {} if displacement_norm else {"displacement_norm": False}
    mc = _engine().monte_carlo(
        rpm=float(rpm),
        wob=float(wob),
        samples=int(count),
        seed=int(seed),
        config=config,
        threads=threads,
        progress=progress,
        first=int(first),
        **extra,
    )
    return {
        "metrics": {k: np.asarray(v, dtype=np.float64) for k, v in mc.metrics.items()},
        "ok": np.asarray(mc.ok, dtype=bool),
        "failures": [(int(i), int(s), str(m)) for i, s, m in mc.failures],
        "kernel": engine_kernel(),
    }


#: Realizations of a local Monte Carlo piece (a multiple of the eight lanes of a batch).
LOCAL_PIECE = 40


def _pieces(job: McJob, size: int) -> list[McJob]:
    """``job`` cut into consecutive pieces of at most ``size`` realizations."""
    return [
        dataclasses.replace(job, first=f, count=min(size, job.first + job.count - f))
        for f in range(job.first, job.first + job.count, size)
    ]


class _Bar:
    """A tqdm bar (a callable ``(done) -> None``) or nothing."""

    def __init__(self, enabled: bool, total: int, desc: str):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="real", leave=False)

    @property
    def n(self) -> int:
        return int(self.bar.n) if self.bar is not None else 0

    def __call__(self, done: int) -> None:
        if self.bar is not None:
            self.bar.update(max(0, int(done) - self.bar.n))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _side_by_side(task: Any, jobs: Sequence[Any], workers: int) -> Iterator[tuple[Any, Any]]:
    """``(job, task(job))`` for each job, as they finish, computed by ``workers`` threads (the
    engine releases the GIL); the jobs not started yet are cancelled if the caller stops."""
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(task, j): j for j in jobs}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()


class LocalExecutor:
    """This machine: deterministic runs side by side (one per core, the engine releases the
    GIL); Monte Carlo jobs cut into pieces of at most :data:`LOCAL_PIECE` realizations, run
    side by side on one engine thread each when there are at least as many pieces as cores,
    else one after the other on ``threads`` engine threads (default: all cores). Realization
    ``i`` depends on the seed and ``i`` alone, so the pieces give the bits of one call."""

    def __init__(self, threads: int | None = None, show: bool = False):
        self.threads = threads
        self.show = show

    def deterministic(self, jobs: Sequence[DetJob]) -> Iterator[tuple[DetJob, dict[str, Any]]]:
        groups = det_groups(jobs)
        if not groups:
            return
        workers = max(1, min(len(groups), self.threads or usable_cores()))

        def task(g: list[DetJob]) -> list[dict[str, Any]]:
            return det_speeds_task(g[0].cfg_json, [j.key[0] for j in g], g[0].key[1])

        for group, raws in _side_by_side(task, groups, workers):
            yield from zip(group, raws, strict=True)

    def monte_carlo(self, jobs: Sequence[McJob]) -> Iterator[tuple[McJob, dict[str, Any]]]:
        cores = self.threads or usable_cores()
        pieces = [p for j in jobs for p in _pieces(j, LOCAL_PIECE)]
        if cores <= 1 or len(pieces) < cores:
            yield from self._one_by_one(jobs)
            return
        bar = _Bar(self.show, sum(p.count for p in pieces), f"{len(jobs)} Monte Carlo job(s)")
        lock = threading.Lock()

        def piece(job: McJob) -> dict[str, Any]:
            seen = [0]

            def progress(done: int) -> None:
                with lock:
                    bar(bar.n + int(done) - seen[0])
                    seen[0] = int(done)

            return mc_task(
                job.cfg_json, job.key[0], job.key[1], job.seed, job.first, job.count, 1,
                progress=progress if bar.bar is not None else None,
                displacement_norm=job.displacement_norm,
            )  # fmt: skip

        try:
            yield from _side_by_side(piece, pieces, cores)
        finally:
            bar.close()

    def _one_by_one(self, jobs: Sequence[McJob]) -> Iterator[tuple[McJob, dict[str, Any]]]:
        for j in jobs:
            bar = _Bar(self.show, j.count, f"{j.model} rpm={j.key[0]:g} wob={j.key[1]:g}")
            try:
                raw = mc_task(
                    j.cfg_json, j.key[0], j.key[1], j.seed, j.first, j.count, self.threads,
                    progress=bar if bar.bar is not None else None,
                    displacement_norm=j.displacement_norm,
                )  # fmt: skip
            finally:
                bar.close()
            yield j, raw

    def close(self) -> None:
        pass


def _import_distributed():
    """dask.distributed, imported only when a scheduler or client is given."""
    try:
        import dask.distributed  # noqa: F401
        import distributed
    except ImportError as exc:
        raise ImportError(f"{_DASK_MISSING} ({exc})", name="distributed") from None
    return distributed


def _worker_threads() -> int:
    """Engine threads of one task on this Dask worker: its cores / its Dask threads."""
    try:
        from distributed import get_worker

        nthreads = int(get_worker().state.nthreads)
    except Exception:  # not on a worker (e.g. called directly)
        nthreads = 1
    return max(1, usable_cores() // max(1, nthreads))


def _dask_det(cfg_json: str, rpms: list[float], wob: float) -> list[dict[str, Any]]:
    return det_speeds_task(cfg_json, rpms, wob)


def _dask_mc(
    cfg_json, rpm, wob, seed, first, count, threads, displacement_norm=True
) -> dict[str, Any]:
    return mc_task(
        cfg_json, rpm, wob, seed, first, count, threads or _worker_threads(),
        displacement_norm=displacement_norm,
    )  # fmt: skip


def _worker_identity() -> tuple[str, str]:
    from drillopt.study.store import drillopt_version

    return drillopt_version(), engine_kernel()


def _merge_chunks(chunks: list[dict[str, Any]]) -> dict[str, Any]:
    """One result from a job's chunks (each with its ``first``), in realization order."""
    chunks = sorted(chunks, key=lambda c: c["first"])
    nxt = chunks[0]["first"]
    for c in chunks:
        if c["first"] != nxt:
            raise RuntimeError(f"inconsistent chunk at {c['first']} (expected {nxt})")
        nxt += int(c["ok"].size)
    keys = list(chunks[0]["metrics"])
    kernels = sorted({c["kernel"] for c in chunks})
    return {
        "metrics": {k: np.concatenate([c["metrics"][k] for c in chunks]) for k in keys},
        "ok": np.concatenate([c["ok"] for c in chunks]),
        "failures": [f for c in chunks for f in c["failures"]],
        "kernel": "+".join(kernels),
    }


class DaskExecutor:
    """A dask.distributed cluster: per job one task (deterministic) or tasks of ``chunk``
    realizations; earlier jobs have a higher priority, so that they finish first."""

    def __init__(
        self,
        *,
        scheduler: str | None = None,
        client: Any = None,
        threads: int | None = None,
        chunk: int = DEFAULT_CHUNK_SIZE,
        fingerprint: str = "",
        version: str = "",
        show: bool = False,
    ):
        self.distributed = _import_distributed()
        self.own = client is None
        self.client = client or self.distributed.Client(scheduler, set_as_default=False)
        self.threads = threads
        self.chunk = chunk
        self.fingerprint = fingerprint
        self.show = show
        self.notes: list[str] = []
        try:
            self._check_workers(version)
        except BaseException:
            self.close()
            raise

    def _check_workers(self, version: str) -> None:
        """Fail if a worker cannot run drillopt; warn (and note) if one runs another version
        or another kernel than this machine (its results then agree to round-off only)."""
        try:
            found = self.client.run(_worker_identity, on_error="return")
        except Exception as exc:  # pragma: no cover - scheduler trouble: the tasks report it
            warnings.warn(f"could not query the Dask workers: {exc}", stacklevel=3)
            return
        broken = {w: v for w, v in found.items() if isinstance(v, BaseException)}
        if broken:
            w, exc = next(iter(broken.items()))
            raise RuntimeError(
                f"Dask worker {w} cannot run drillopt ({type(exc).__name__}: {exc}); install "
                "the same drillopt (with its compiled engine) in every worker's environment"
            )
        here = engine_kernel()
        other_v = {w: v for w, (v, _) in found.items() if v != version}
        if other_v:
            warnings.warn(
                f"Dask workers run another drillopt version than this one ({version}): "
                + ", ".join(f"{w}: {v}" for w, v in sorted(other_v.items()))
                + "; results may differ from a local run",
                stacklevel=3,
            )
        other_k = {w: k for w, (_, k) in found.items() if not same_bits(k, here)}
        if other_k:
            msg = (
                f"Dask workers run another engine kernel than this machine ({here}): "
                + ", ".join(f"{w}: {k}" for w, k in sorted(other_k.items()))
                + "; their realizations agree with a local run to round-off, not bit for bit "
                "(docs/dask.md)"
            )
            warnings.warn(msg, stacklevel=3)
            self.notes.append(msg)

    def _key(self, kind: str, job: Any, first: int = 0, count: int = 0) -> str:
        r, w = (f"{x:.12g}" for x in job.key)
        key = f"drillopt-{kind}-{self.fingerprint[:16]}-{job.model}-rpm{r}-wob{w}"
        if kind == "mc":
            key += f"-{job.seed}-{first}-{count}"
            if not job.displacement_norm:
                key += "-nonorm"
        return key

    def _run(self, submissions: list[tuple[Any, Any, int]], total: dict[int, int], jobs):
        """Wait for ``submissions`` ((future, job index, first)); yield each job's chunks
        once all of them are in."""
        futures = {f: (n, first) for f, n, first in submissions}
        parts: dict[int, list[Any]] = {n: [] for n in total}
        bar = _Bar(self.show, len(futures), f"{len(jobs)} jobs on Dask")
        done = 0
        try:
            for fut in self.distributed.as_completed(list(futures), loop=self.client.loop):
                n, first = futures.pop(fut)
                try:
                    raw = fut.result()  # raises the task's error (after its retries)
                finally:
                    fut.release()  # a rerun must compute it again, not get an erred task
                if first is not None:
                    raw = dict(raw, first=first)
                parts[n].append(raw)
                done += 1
                bar(done)
                if len(parts[n]) == total[n]:
                    yield jobs[n], parts.pop(n)
        finally:
            bar.close()
            if futures:  # interrupted or failed: do not leave the cluster computing
                self.client.cancel(list(futures))

    def deterministic(self, jobs: Sequence[DetJob]):
        groups = det_groups(jobs)
        subs = []
        for n, g in enumerate(groups):
            rpms = [j.key[0] for j in g]
            key = self._key("det", g[0]) + "".join(f"-{r:.12g}" for r in rpms[1:])
            f = self.client.submit(
                _dask_det, g[0].cfg_json, rpms, g[0].key[1], key=key,
                retries=DASK_RETRIES, priority=len(groups) - n,
            )  # fmt: skip
            subs.append((f, n, None))
        for group, parts in self._run(subs, dict.fromkeys(range(len(groups)), 1), groups):
            yield from zip(group, parts[0], strict=True)

    def monte_carlo(self, jobs: Sequence[McJob]):
        subs, total = [], {}
        for n, j in enumerate(jobs):
            firsts = list(range(j.first, j.first + j.count, self.chunk))
            total[n] = len(firsts)
            for first in firsts:
                count = min(self.chunk, j.first + j.count - first)
                f = self.client.submit(
                    _dask_mc, j.cfg_json, j.key[0], j.key[1], j.seed, first, count, self.threads,
                    j.displacement_norm, key=self._key("mc", j, first, count),
                    retries=DASK_RETRIES,
                    priority=len(jobs) - n,
                )  # fmt: skip
                subs.append((f, n, first))
        for job, parts in self._run(subs, total, list(jobs)):
            yield job, _merge_chunks(parts)

    def close(self) -> None:
        if self.own:
            self.client.close()


def run_all(executor, det: Iterable[DetJob] = (), mc: Iterable[McJob] = ()):
    """Every job of ``det`` then of ``mc``, results as they come: ``(job, raw)``."""
    yield from executor.deterministic(list(det))
    yield from executor.monte_carlo(list(mc))
