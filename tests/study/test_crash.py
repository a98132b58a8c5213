"""kill -9 in the middle of a study: nothing finished is lost, the rerun gives the result of an
uninterrupted study (real engine, 3 s runs, in subprocesses)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

ARGS = [
    "optimize",
    "--set", "integration.duration=3", "--set", "integration.window_start=1",
    "--set", "integration.window_end=3", "--set", "study.rpm=[100, 120]",
    "--set", "study.wob=[100, 110]", "--samples", "40", "--max-samples", "80",
    "--set", "limits.risk=0.5",
]  # fmt: skip


def _run(out, wait=True):
    cmd = [sys.executable, "-m", "drillopt", *ARGS, "--out", str(out)]
    kw = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    return (
        subprocess.run(cmd, check=True, timeout=600, **kw) if wait else subprocess.Popen(cmd, **kw)
    )


def _points(out):
    s = json.loads((out / "summary.json").read_text())
    return s["points"], s["robust"], s["deterministic"]


def test_kill_minus_nine_then_resume(core, tmp_path):
    out = tmp_path / "killed"
    proc = _run(out, wait=False)
    journal = out / "journal.drj"
    # kill it once it has journaled something (or whenever it ends: the result must not change)
    deadline = time.monotonic() + 300
    while proc.poll() is None and time.monotonic() < deadline:
        if journal.exists() and journal.stat().st_size > 20_000:
            os.kill(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait(timeout=300)
    _run(out)
    _run(tmp_path / "fresh")
    assert _points(out) == _points(tmp_path / "fresh")
