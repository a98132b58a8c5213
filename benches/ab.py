"""Two builds of the engine against each other, in pairs run at the same time.

    python benches/ab.py A B                       # default 19-mode model, 12 rounds
    python benches/ab.py A B --case full --rounds 16 --samples 16
    python benches/ab.py A B --case 91 --json ab.json

``A`` and ``B`` are directories that each hold a ``drillopt`` package with its compiled
extension (a checkout's ``python/`` folder after ``maturin develop`` or after copying
``target/release/lib_core.so`` to ``drillopt/_core.abi3.so``, or a copy of it).

Each round starts ``A`` and ``B`` together, each in its own process pinned to its own core
(swapped every round; which one starts first alternates every other round), and each times
``drillopt.monte_carlo(..., threads=1)`` of the same realizations after a warm-up. Both see
the same phase of the machine: on these shared VMs the speed drifts by 15 to 50 % between
runs a minute apart, so two runs of the same build one after the other often differ more
than two builds do. Run side by side, the two of a pair share that drift (and the last-level
cache and memory bandwidth, symmetrically).

Reported: the median CPU time per realization of each build, the median over the rounds of
the paired ratio ``A / B`` (above 1: ``B`` is faster), its spread (the quartiles) and the
number of rounds in which ``B`` was faster. Nothing is asserted. With ``--sequential``, or
fewer than two usable cores, the pairs run one after the other (said in the output).

Side by side is not quiet for every case: run a build against itself first to know the noise
of a case. On the AVX2 EPYC (2026-12-21) the full-order and 19-mode cases gave quartiles of
the ratio within 4 % of 1, but the 30 + 60-mode one 0.81-0.97 (one run of each pair about
36 ms, the other about 50 ms, whichever build it was).

The cases (``cases.py``) are those of ``numba_baseline.py``'s timing table: ``13`` (the
paper's 13-mode model), ``19`` (the default 19 modes), ``91`` (30 + 60 modes) with random
matrices and law, ``full`` (the full-order model, random bit-rock law only).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from cases import CASES  # noqa: E402

# the child process: times one Monte Carlo of the engine found on its sys.path.
_CHILD = r"""
import json, os, sys, time
cpu = int(sys.argv[1])
if cpu >= 0 and hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {cpu})
here, case, rpm, wob, samples, seed = json.loads(sys.argv[2])
sys.path.append(here)
import drillopt
from cases import config
cfg = config(case)
drillopt.monte_carlo(rpm, wob, samples=min(samples, 8), seed=seed + 1, config=cfg, threads=1)
t0, c0 = time.perf_counter(), time.process_time()
mc = drillopt.monte_carlo(rpm, wob, samples=samples, seed=seed, config=cfg, threads=1)
c1, t1 = time.process_time(), time.perf_counter()
print(json.dumps({
    "cpu_ms": (c1 - c0) / samples * 1e3,
    "wall_ms": (t1 - t0) / samples * 1e3,
    "module": drillopt._core.__file__,
}))
"""


def _build(path: str) -> Path:
    """The directory ``path`` as a build: it must hold ``drillopt/__init__.py``."""
    p = Path(path).resolve()
    if not (p / "drillopt" / "__init__.py").is_file():
        raise SystemExit(f"{path}: no drillopt package there (expected {p}/drillopt/__init__.py)")
    return p


#: numpy's BLAS thread pools, one thread in a timed child (the engine's threads are its own).
ONE_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def child_env(build: Path, extra: tuple[str, ...] = ()) -> dict[str, str]:
    """The environment of a child that imports ``build``'s drillopt, with one BLAS thread (and
    one thread for each variable of ``extra``)."""
    env = dict(os.environ, PYTHONPATH=str(build))
    env.update(dict.fromkeys(ONE_THREAD_VARS + extra, "1"))
    return env


def _start(build: Path, cpu: int, spec: list[Any]) -> subprocess.Popen[str]:
    env = child_env(build)
    return subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(cpu), json.dumps(spec)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _result(proc: subprocess.Popen[str], name: str) -> dict[str, Any]:
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"build {name} failed (exit status {proc.returncode}):\n{err}")
    return json.loads(out.strip().splitlines()[-1])


def _cores() -> list[int]:
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def _quartiles(x: list[float]) -> tuple[float, float]:
    if len(x) < 2:
        return x[0], x[0]
    q = statistics.quantiles(x, n=4, method="inclusive")
    return q[0], q[2]


def compare(a: Path, b: Path, case: str, rounds: int, samples: int, rpm: float, wob: float,
            seed: int, sequential: bool = False) -> dict[str, Any]:  # fmt: skip
    """The paired rounds of builds ``a`` and ``b`` on ``case`` (see the module docstring);
    with ``sequential`` (or fewer than two cores) the two of a pair one after the other."""
    spec = [str(HERE), case, rpm, wob, samples, seed]
    cores = _cores()
    together = len(cores) >= 2 and not sequential
    rows = []
    for r in range(rounds):
        # side by side: the cores swapped every round, which build starts first every other
        # round; one after the other: which runs first every round
        a_first = (r // 2) % 2 == 0 if together else r % 2 == 0
        order = [("A", a), ("B", b)] if a_first else [("B", b), ("A", a)]
        if together:
            cpu = {"A": cores[r % 2], "B": cores[1 - r % 2]}
            procs = {name: _start(path, cpu[name], spec) for name, path in order}
            got = {name: _result(proc, name) for name, proc in procs.items()}
        else:
            got = {name: _result(_start(path, -1, spec), name) for name, path in order}
        ra, rb = got["A"], got["B"]
        rows.append({"A": ra["cpu_ms"], "B": rb["cpu_ms"], "ratio": ra["cpu_ms"] / rb["cpu_ms"]})
        print(
            f"round {r + 1:2d}: A {ra['cpu_ms']:7.2f} ms  B {rb['cpu_ms']:7.2f} ms  "
            f"A/B {rows[-1]['ratio']:.3f}",
            flush=True,
        )
    ratios = [x["ratio"] for x in rows]
    lo, hi = _quartiles(ratios)
    return {
        "case": case,
        "samples": samples,
        "rounds": rounds,
        "side_by_side": together,
        "A": {"path": str(a), "median_cpu_ms": statistics.median(x["A"] for x in rows)},
        "B": {"path": str(b), "median_cpu_ms": statistics.median(x["B"] for x in rows)},
        "paired_ratio_median": statistics.median(ratios),
        "paired_ratio_quartiles": [lo, hi],
        "b_faster_rounds": sum(x > 1.0 for x in ratios),
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", help="directory holding build A's drillopt package")
    ap.add_argument("b", help="directory holding build B's drillopt package")
    ap.add_argument("--case", choices=sorted(CASES), default="19")
    ap.add_argument("--rounds", type=int, default=12, help="paired rounds (default 12)")
    ap.add_argument("--samples", type=int, default=32, help="realizations per run (default 32)")
    ap.add_argument("--rpm", type=float, default=100.0, help="top speed [RPM] (default 100)")
    ap.add_argument("--wob", type=float, default=100.0, help="weight on bit [kN] (default 100)")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--json", help="also write every number to this file")
    ap.add_argument(
        "--sequential",
        action="store_true",
        help="run the two of a pair one after the other, not side by side",
    )
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error(f"--rounds must be at least 1, got {args.rounds}")
    if args.samples < 1:
        ap.error(f"--samples must be at least 1, got {args.samples}")
    a, b = _build(args.a), _build(args.b)
    res = compare(
        a, b, args.case, args.rounds, args.samples, args.rpm, args.wob, args.seed,
        args.sequential,
    )  # fmt: skip
    lo, hi = res["paired_ratio_quartiles"]
    how = "side by side, one core each" if res["side_by_side"] else "one after the other"
    print(
        f"\ncase {args.case}, {args.rounds} rounds of {args.samples} realizations ({how}):\n"
        f"  A median {res['A']['median_cpu_ms']:.2f} ms, B median {res['B']['median_cpu_ms']:.2f}"
        f" ms CPU per realization\n"
        f"  paired A/B median {res['paired_ratio_median']:.3f} (quartiles {lo:.3f}-{hi:.3f}),"
        f" B faster in {res['b_faster_rounds']} of {args.rounds} rounds"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
