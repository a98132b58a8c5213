"""Benchmark of whole runs: the default study, the default envelope, reopening a finished study,
and the deterministic runs of a study's weight on bit.

    python benches/study.py study                  # drillopt optimize, default preset, fresh store
    python benches/study.py study --baseline       # and the same with --threads 1 (same run)
    python benches/study.py envelope [--baseline]  # drillopt envelope, 21 x 21, fresh store
    python benches/study.py reopen DIR             # a finished study: process start to exit
    python benches/study.py reopen DIR --baseline  # and its figures with plain Agg renderers
    python benches/study.py speeds                 # simulate_speeds against simulate, one thread

``study`` and ``envelope`` print the wall time, where it went (the stages of summary.json /
envelope.json ``timings_s``) and the peak resident set size of the run (``ru_maxrss`` of a
child process, so that runs do not add up). ``reopen`` times ``drillopt optimize --out DIR``
on a finished study (nothing to compute; median of repeats, counted from the process start)
and the figures alone (``drillopt report DIR`` after deleting them); with ``--baseline`` the
figures are also drawn, alternately in the same run, by matplotlib's plain Agg renderers
instead of the text-caching ones (``drillopt.plot._common.TextCachingRendererAgg``: the same
pixels), with the paired ratio. Every store is fresh (a
temporary directory unless ``--out`` is given), so nothing is resumed. ``speeds`` times the
full-order model's deterministic runs at the envelope's 21 speeds and one weight on bit with
``drillopt.simulate_speeds`` (side by side) and, as the baseline in the same run, one
``drillopt.simulate`` call per speed (median of interleaved repeats).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _drillopt(*args: str) -> list[str]:
    return [sys.executable, "-m", "drillopt", *args]


def _timed(cmd: list[str], quiet: bool = True) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of one child process."""
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = subprocess.DEVNULL if quiet else None
    subprocess.run(cmd, check=True, stdout=out, stderr=out)
    wall = time.perf_counter() - t0
    rss = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) / 1024.0
    return wall, rss


def _stages(path: Path) -> dict[str, float]:
    return json.loads(path.read_text()).get("timings_s", {})


def _run(kind: str, out: Path, threads: int | None, quiet: bool) -> dict:
    args = [kind, "--out", str(out)]
    if threads is not None:
        args += ["--threads", str(threads)]
    wall, rss = _timed(_drillopt(*args), quiet)
    name = "summary.json" if kind == "optimize" else "envelope.json"
    return {"threads": threads or "all", "wall": wall, "rss": rss, "stages": _stages(out / name)}


def _print_runs(title: str, runs: list[dict]) -> None:
    print(title)
    keys = [k for k in ("deterministic", "screening", "escalation", "outputs")
            if any(k in r["stages"] for r in runs)]  # fmt: skip
    head = f"{'threads':>7} {'wall [s]':>9} " + " ".join(f"{k:>13}" for k in keys) + " peak RSS"
    print(head)
    print("-" * len(head))
    for r in runs:
        cells = " ".join(f"{r['stages'].get(k, 0.0):>13.1f}" for k in keys)
        print(f"{r['threads']:>7} {r['wall']:>9.1f} {cells} {r['rss']:>6.0f} MiB")
    if len(runs) == 2:
        print(f"speed-up with all threads: {runs[1]['wall'] / runs[0]['wall']:.2f}x")


def bench_run(kind: str, args) -> int:
    parent = args.out or Path(tempfile.mkdtemp(prefix="drillopt-bench-"))
    parent.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    runs = [_run(kind, parent / f"{kind}-{stamp}-all", args.threads, args.quiet)]
    if args.baseline:
        runs.append(_run(kind, parent / f"{kind}-{stamp}-1", 1, args.quiet))
    _print_runs(f"drillopt {kind}, default preset, {os.cpu_count()} cpus, stores in {parent}", runs)
    return 0


#: ``drillopt report DIR`` with matplotlib's plain Agg renderers (the baseline of the
#: text-caching ones).
PLAIN_REPORT = (
    "import sys; import drillopt.plot._common as c; c.text_caching_supported = lambda: False; "
    "from drillopt.cli import main; sys.argv = ['drillopt', 'report', sys.argv[1]]; "
    "sys.exit(main())"
)


def _report_runs(d: Path, repeat: int, baseline: bool) -> tuple[list[float], list[float]]:
    """Walls of ``drillopt report DIR`` with its figures deleted first, ``repeat`` times; with
    ``baseline`` each followed by the same with plain renderers (:data:`PLAIN_REPORT`)."""
    runs: tuple[list[float], list[float]] = ([], [])
    commands = [_drillopt("report", str(d))]
    if baseline:
        commands.append([sys.executable, "-c", PLAIN_REPORT, str(d)])
    for _ in range(repeat):
        for walls, cmd in zip(runs[: len(commands)], commands, strict=True):
            shutil.rmtree(d / "figures", ignore_errors=True)
            (d / "report.md").unlink(missing_ok=True)
            walls.append(_timed(cmd)[0])
    return runs


def bench_reopen(args) -> int:
    d = Path(args.dir)
    if not (d / "summary.json").exists():
        raise SystemExit(f"{d}: not a finished study (run drillopt optimize --out {d} first)")
    _timed(_drillopt("optimize", "--out", str(d)))  # warm the file cache, finish anything left
    walls = [_timed(_drillopt("optimize", "--out", str(d)))[0] for _ in range(args.repeat)]
    figs, plain = _report_runs(d, args.repeat, args.baseline)
    print(f"reopen {d} (median of {args.repeat}, from the process start):")
    print(f"  drillopt optimize, nothing to compute: {statistics.median(walls):.2f} s "
          f"(runs: {', '.join(f'{w:.2f}' for w in walls)})")  # fmt: skip
    print(f"  drillopt report, every figure redrawn: {statistics.median(figs):.2f} s "
          f"(runs: {', '.join(f'{w:.2f}' for w in figs)})")  # fmt: skip
    if plain:
        ratios = [a / b for a, b in zip(figs, plain, strict=True)]
        print(f"  same, plain Agg renderers (baseline): {statistics.median(plain):.2f} s "
              f"(runs: {', '.join(f'{w:.2f}' for w in plain)}); paired ratio "
              f"{statistics.median(ratios):.3f}")  # fmt: skip
    return 0


def bench_speeds(args) -> int:
    import drillopt
    from drillopt import Config

    cfg = Config.default().replace(**{"model.kind": "full"})
    rpms = [80.0 + 2.0 * i for i in range(args.count)]
    drillopt.simulate_speeds(rpms[:2], args.wob, cfg)  # warm the model cache's first entries
    together, alone = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        drillopt.simulate_speeds(rpms, args.wob, cfg)
        together.append((time.perf_counter() - t0) / len(rpms))
        t0 = time.perf_counter()
        for r in rpms:
            drillopt.simulate(r, args.wob, cfg)
        alone.append((time.perf_counter() - t0) / len(rpms))
    a, b = statistics.median(together), statistics.median(alone)
    print(f"full-order deterministic runs, {len(rpms)} speeds at {args.wob:g} kN, one thread, "
          f"median of {args.repeat}:")  # fmt: skip
    print(f"  simulate_speeds: {1e3 * a:.1f} ms per run; simulate, one call per speed: "
          f"{1e3 * b:.1f} ms per run; ratio {b / a:.2f}")  # fmt: skip
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    for kind in ("study", "envelope"):
        p = sub.add_parser(kind)
        p.add_argument("--out", type=Path, help="parent directory of the stores (temp)")
        p.add_argument("--threads", type=int, help="threads of the main run (default: all)")
        p.add_argument("--baseline", action="store_true", help="also run with --threads 1")
        p.add_argument("--quiet", action="store_true", help="hide the run's own output")
    p = sub.add_parser("reopen")
    p.add_argument("dir", type=Path)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--baseline", action="store_true",
                   help="also draw the figures with plain Agg renderers, alternately")  # fmt: skip
    p = sub.add_parser("speeds")
    p.add_argument("--count", type=int, default=21, help="speeds from 80 RPM, 2 RPM apart")
    p.add_argument("--wob", type=float, default=100.0, help="kN")
    p.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    if args.what == "reopen":
        return bench_reopen(args)
    if args.what == "speeds":
        return bench_speeds(args)
    return bench_run("optimize" if args.what == "study" else "envelope", args)


if __name__ == "__main__":
    sys.exit(main())
