"""Tests of the Dask execution of the study (``run_study(scheduler=..., client=...)``).

A LocalCluster of two worker processes runs a small study with the real engine; the results
must equal a local run bit for bit (except the ``wall_time_s`` timings), whatever the chunking,
and a worker killed in the middle of the study must not change them.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import sys

import pytest

pytest.importorskip("dask.distributed")
import distributed  # noqa: E402
import xarray as xr  # noqa: E402

from drillopt import study  # noqa: E402
from drillopt.config import Config  # noqa: E402
from drillopt.study import executor  # noqa: E402
from drillopt.study.journal import Journal  # noqa: E402


def small_config(**updates) -> Config:
    """A 2 x 2 grid, 8 samples (up to 16), 4 s simulations, escalation on (the default)."""
    base = {
        "study.rpm": [100.0, 120.0],
        "study.wob": [100.0, 110.0],
        "study.samples": 8,
        "study.max_samples": 16,
        "study.seed": 7,
        "integration.duration": 4.0,
        "integration.window_start": 2.0,
        "integration.window_end": 4.0,
        "limits.risk": 0.5,
        "limits.stick_slip_max": 1.2,
    }
    base.update(updates)
    return Config.default().replace(**base)


def _cluster(n_workers: int = 2):
    return distributed.LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # a free port: never "8787 already in use"
        silence_logs=logging.CRITICAL,
    )


@pytest.fixture(scope="module")
def cluster(core):
    with _cluster() as c:
        yield c


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster, set_as_default=False) as c:
        yield c


@pytest.fixture(scope="module")
def local_run(core, tmp_path_factory):
    """The reference: the same study run locally."""
    out = tmp_path_factory.mktemp("local") / "s"
    study.run_study(small_config(), out, progress=False)
    return out


def _without_wall_time(ds: xr.Dataset) -> xr.Dataset:
    return ds.drop_vars([v for v in ds.data_vars if "wall_time" in str(v)])


def assert_same_study(a, b):
    """Same study.nc and summary.json, bit for bit except the timings."""
    da, db = study.load_study(a), study.load_study(b)
    assert "mc_rate_of_penetration" in da and da.sizes["realization"] >= 8
    xr.testing.assert_identical(_without_wall_time(da), _without_wall_time(db))
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    for s in (sa, sb):
        s.pop("timings_s")
        s.pop("journal_size")  # the records' order (and so the bytes) may differ
    assert sa == sb


@pytest.mark.parametrize("chunk_size", [3, 8])
def test_same_results_as_local(client, local_run, tmp_path, chunk_size):
    out = tmp_path / "dask"
    res = study.run_study(
        small_config(), out, client=client, chunk_size=chunk_size, threads=1, progress=False
    )
    assert len(res.points) == 4
    assert_same_study(local_run, out)


def test_scheduler_address_and_resume(cluster, local_run, tmp_path, monkeypatch):
    # a store with the first records of the local run: the cluster computes the others
    out = tmp_path / "mixed"
    shutil.copytree(local_run, out)
    j = Journal(out / "journal.drj")
    records = list(j.read())
    (out / "journal.drj").unlink()
    mc = [r for r in records if r.meta["kind"] == "mc"]
    assert len(mc) >= 2
    for rec in [r for r in records if r.meta["kind"] == "det"] + mc[: len(mc) // 2]:
        j.append(rec.meta, rec.arrays)
    sent = []
    real = executor.DaskExecutor.monte_carlo

    def spy(self, jobs):
        sent.extend(jobs)
        return real(self, jobs)

    monkeypatch.setattr(executor.DaskExecutor, "monte_carlo", spy)
    study.run_study(small_config(), out, scheduler=cluster.scheduler_address, progress=False)
    assert sent and sum(j.count for j in sent) < sum(
        r.meta["count"] for r in records if r.meta["kind"] == "mc"
    )
    assert_same_study(local_run, out)


def test_killed_worker(local_run, tmp_path, monkeypatch):
    """A worker process killed (SIGKILL) after the first results: its tasks are rescheduled
    and the study ends with the same results."""
    real_as_completed = distributed.as_completed
    killed = {}

    with _cluster() as cluster, distributed.Client(cluster, set_as_default=False) as client:

        def killing_as_completed(futures, *args, **kwargs):
            for i, fut in enumerate(real_as_completed(futures, *args, **kwargs)):
                if i == 0:
                    pids = client.run(os.getpid)
                    busy = client.processing()
                    victim = max(busy, key=lambda w: len(busy[w]))
                    os.kill(pids[victim], signal.SIGKILL)
                    killed.update(pid=pids[victim], keys=list(busy[victim]))
                yield fut

        monkeypatch.setattr(distributed, "as_completed", killing_as_completed)
        out = tmp_path / "killed"
        study.run_study(small_config(), out, client=client, chunk_size=2, progress=False)
        assert killed["keys"], "the killed worker had no task in flight"
        # the killed process serves no more (its nanny starts a new worker process, which may
        # get the freed port back: the address alone does not tell the two apart)
        assert killed["pid"] not in client.run(os.getpid).values()
        # the scheduler took a task in flight back from the dead worker, then recomputed it
        events = [ev for ev in client.story(*killed["keys"]) if ev[0] == "scheduler"]
        lost = {("processing", "released"), ("memory", "released")}
        pairs = [(a, b) for ev in events for a, b in zip(ev[:-1], ev[1:], strict=True)]
        assert any(p in lost for p in pairs if all(isinstance(x, str) for x in p)), events
    assert_same_study(local_run, out)


def test_without_dask(tmp_path, monkeypatch, capsys):
    from drillopt.cli import main

    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    # the local path needs no dask: nothing is imported
    with pytest.raises(ImportError, match=r"pip install 'drillopt\[dask\]'"):
        study.run_study(small_config(), tmp_path / "s", scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ImportError, match=r"pip install 'drillopt\[dask\]'"):
        study.run_study(small_config(), tmp_path / "s", client=object())
    assert not (tmp_path / "s").exists()  # raised before anything was written
    # the CLI: the same message on one line, exit status 2 (no traceback)
    argv = ["optimize", "--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "c")]
    assert main(argv) == 2
    assert "pip install 'drillopt[dask]'" in capsys.readouterr().err


def test_failed_task_is_retried_then_reported(core, local_run, tmp_path, monkeypatch):
    """A task that raises is retried (``DASK_RETRIES``), then the study stops with its error,
    and a rerun resumes from the points already on disk. (In-process workers, so that the
    engine can be replaced by one that fails.)"""
    import threading
    import types

    import drillopt.api as real

    calls = []
    lock = threading.Lock()

    def monte_carlo(rpm, wob, samples, seed, config=None, threads=None, progress=None, first=0,
                    keep_bit_speed=0):  # fmt: skip
        if (rpm, wob, first) == (120.0, 110.0, 4) and config.model.kind == "reduced":
            with lock:
                calls.append(first)
            raise RuntimeError("disk full on the worker")
        return real.monte_carlo(rpm, wob, samples, seed, config, threads, progress, first)

    fake = types.ModuleType("drillopt.api")
    fake.simulate, fake.monte_carlo = real.simulate, monte_carlo
    monkeypatch.setitem(sys.modules, "drillopt.api", fake)
    out = tmp_path / "s"
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        with pytest.raises(RuntimeError, match="disk full"):
            study.run_study(small_config(), out, client=client, chunk_size=4, progress=False)
        assert calls == [4] * (1 + executor.DASK_RETRIES)
        done = [r.meta for r in Journal(out / "journal.drj").read()]
        assert done and not any(
            m["kind"] == "mc" and (m["rpm"], m["wob"], m["first"]) == (120.0, 110.0, 4)
            for m in done
        )
        monkeypatch.setitem(sys.modules, "drillopt.api", real)
        study.run_study(small_config(), out, client=client, chunk_size=4, progress=False)
    assert_same_study(local_run, out)


def test_envelope_on_dask_equals_local(client, tmp_path):
    from drillopt.study.envelope import EnvelopeSettings, run_envelope

    st = EnvelopeSettings(rpm=(110.0,), wob=(100.0, 110.0), samples=8, max_samples=16, refine=1)
    cfg = small_config()
    run_envelope(cfg, tmp_path / "local", settings=st, progress=False)
    run_envelope(cfg, tmp_path / "dask", settings=st, client=client, chunk_size=3,
                 threads=1, progress=False)  # fmt: skip
    a = json.loads((tmp_path / "local" / "envelope.json").read_text())
    b = json.loads((tmp_path / "dask" / "envelope.json").read_text())
    for key in ("robust", "deterministic", "realizations", "escalated"):
        assert a[key] == b[key], key


def test_task_keys_and_chunks():
    ex = executor.DaskExecutor.__new__(executor.DaskExecutor)
    ex.fingerprint = "ab" * 32
    jobs = [
        executor.McJob((100.0, 100.0), "reduced", "{}", 7, 0, 6),
        executor.McJob((100.0, 110.0), "reduced", "{}", 7, 0, 6),
        executor.McJob((100.0, 100.0), "reduced", "{}", 8, 0, 6),  # another seed
        executor.McJob((100.0, 100.0), "full", "{}", 7, 0, 6),  # another model
    ]
    keys = [ex._key("mc", j, f, 3) for j in jobs for f in (0, 3)]
    keys += [ex._key("det", executor.DetJob((100.0, 100.0), m, "{}")) for m in ("full", "reduced")]
    ex.fingerprint = "cd" * 32
    keys.append(ex._key("mc", jobs[0], 0, 3))  # another study
    assert len(set(keys)) == len(keys)
    ex.fingerprint = "ab" * 32
    assert ex._key("mc", jobs[0], 3, 3) == keys[1]  # deterministic
    with pytest.raises(drillopt_errors().InvalidParameterError, match="chunk_size"):
        study.run_study(small_config(), "/nonexistent/never", chunk_size=0)


def drillopt_errors():
    import drillopt.errors

    return drillopt.errors


def test_worker_check(monkeypatch):
    class FakeClient:
        def __init__(self, answer):
            self.answer = answer

        def run(self, func, **kwargs):
            return self.answer

    here = executor.engine_kernel()
    ex = executor.DaskExecutor.__new__(executor.DaskExecutor)
    ex.notes = []
    ex.client = FakeClient({"tcp://a:1": ("1.0", here)})
    ex._check_workers("1.0")
    assert ex.notes == []
    ex.client = FakeClient({"tcp://a:1": ("0.9", here)})
    with pytest.warns(UserWarning, match="another drillopt version.*tcp://a:1: 0.9"):
        ex._check_workers("1.0")
    ex.client = FakeClient({"tcp://a:1": ("1.0", "other-kernel")})
    with pytest.warns(UserWarning, match="another engine kernel.*tcp://a:1: other-kernel"):
        ex._check_workers("1.0")
    assert ex.notes and "round-off" in ex.notes[0]
    # avx512 computes the bits of avx2: a mixed cluster of the two is not reported
    monkeypatch.setattr(executor, "engine_kernel", lambda: "avx2")
    ex.notes = []
    ex.client = FakeClient({"tcp://a:1": ("1.0", "avx512"), "tcp://c:1": ("1.0", "avx2")})
    ex._check_workers("1.0")
    assert ex.notes == []
    ex.client = FakeClient({"tcp://a:1": ("1.0", "portable")})
    with pytest.warns(UserWarning, match="another engine kernel.*portable"):
        ex._check_workers("1.0")
    ex.client = FakeClient({"tcp://b:1": ModuleNotFoundError("drillopt")})
    with pytest.raises(RuntimeError, match="tcp://b:1 cannot run drillopt"):
        ex._check_workers("1.0")
