"""Saving and rendering the study figures (drillopt.plot.study.render): one draw per figure,
forked workers, errors raised (not hung on), serial drawing without fork."""

from __future__ import annotations

import io
import os

import matplotlib as mpl
import numpy as np
import pytest

from drillopt.plot import study as plots
from drillopt.plot._common import new_axes


def _figure(label: str = "a"):
    """A small figure with a constrained layout, a legend (best location) and mathtext."""
    ax = new_axes(None, figsize=(3.0, 2.0))
    x = np.linspace(0.0, 1.0, 9)
    ax.plot(x, x**2, marker="o", label=f"$f_c$ = {label}")
    ax.axhline(0.5, linestyle="--", label="limit")
    ax.set_title(r"$J^{det}$ versus $\omega_{RPM}$", fontsize=10)
    ax.set_xlabel(r"$\omega_{RPM}$ [RPM]")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    return ax.figure


def _savefig(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=plots.DPI)
    return buf.getvalue()


def test_save_writes_what_savefig_writes(tmp_path):
    path = tmp_path / "one.png"
    plots._save(_figure(), str(path))
    assert path.read_bytes() == _savefig(_figure())
    with mpl.rc_context({"savefig.bbox": "tight"}):  # not the defaults: savefig itself
        plots._save(_figure(), str(path))
        assert path.read_bytes() == _savefig(_figure())


def _jobs():
    return {"a": lambda: _figure("a"), "b": lambda: _figure("b"), "c": lambda: _figure("c"),
            "none": lambda: None}  # fmt: skip


def _paths(tmp_path, jobs):
    return {k: tmp_path / f"{k}.png" for k in jobs}


needs_fork = pytest.mark.skipif(plots._fork_context() is None, reason="no fork here")


@needs_fork
def test_workers_and_serial_draw_the_same(tmp_path, monkeypatch):
    (tmp_path / "w").mkdir()
    (tmp_path / "s").mkdir()
    jobs = _jobs()
    forked = plots.render(jobs, _paths(tmp_path / "w", jobs), workers=2)
    monkeypatch.setattr(plots, "_fork_context", lambda: None)  # a platform without fork
    serial = plots.render(jobs, _paths(tmp_path / "s", jobs), workers=2)
    assert set(forked) == set(serial) == {"a", "b", "c"}  # None: no figure, no file
    assert not (tmp_path / "w" / "none.png").exists()
    for key in forked:
        assert forked[key].read_bytes() == serial[key].read_bytes() == _savefig(_figure(key))


@needs_fork
def test_an_error_in_a_worker_is_raised(tmp_path):
    def broken():
        raise ValueError("no such variable")

    jobs = dict(_jobs(), broken=broken)
    with pytest.raises(ValueError, match="no such variable") as info:
        plots.render(jobs, _paths(tmp_path, jobs), workers=2)
    if hasattr(info.value, "__notes__"):
        assert "'broken'" in " ".join(info.value.__notes__)
    assert plots._JOBS == {}


@needs_fork
def test_a_worker_that_dies_is_an_error_not_a_hang(tmp_path):
    parent = os.getpid()

    def dies():
        if os.getpid() != parent:  # only ever in a forked worker
            os._exit(3)
        raise AssertionError("drawn in the test process")

    jobs = dict(_jobs(), dies=dies)
    with pytest.raises(RuntimeError, match="worker process died; figures not drawn: .*'dies'"):
        plots.render(jobs, _paths(tmp_path, jobs), workers=2)


def test_one_worker_draws_here(tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "_fork_context", lambda: pytest.fail("forked"))
    jobs = _jobs()
    assert set(plots.render(jobs, _paths(tmp_path, jobs), workers=1)) == {"a", "b", "c"}
