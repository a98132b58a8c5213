"""Benchmark of the whole default study (5 x 5 grid, deterministic + robust problems).

    python benches/study.py                       # 100 realizations per point, all threads
    python benches/study.py --samples 20 --baseline   # and the same with --threads 1
    python benches/study.py --preset paper --out /tmp/bench-study

Reports wall time, time per design point and per realization, and the peak resident set size
of this process (``resource.getrusage``: ru_maxrss, KiB on Linux). Each run writes into its own
fresh directory (a temporary one unless ``--out`` is given), so nothing is resumed.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
if (HERE.parent / "python" / "drillopt").is_dir() and "drillopt" not in sys.modules:
    sys.path.insert(0, str(HERE.parent / "python"))  # run from a source checkout

from drillopt.config import Config  # noqa: E402
from drillopt.study import format_summary, run_study  # noqa: E402


def _peak_rss_mib() -> float:
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / (1024.0 * 1024.0) if sys.platform == "darwin" else rss / 1024.0


def _run(cfg: Config, out: Path, samples: int, threads: int | None, progress: bool) -> dict:
    t0 = time.perf_counter()
    res = run_study(cfg, out, samples=samples, threads=threads, progress=progress)
    wall = time.perf_counter() - t0
    n = len(res.points)
    return {
        "threads": "all" if threads is None else str(threads),
        "points": n,
        "samples": samples,
        "wall_s": wall,
        "per_point_s": wall / n,
        "per_realization_ms": 1e3 * wall / (n * (samples + 1)),
        "peak_rss_mib": _peak_rss_mib(),
        "result": res,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=100, help="realizations per point (100)")
    ap.add_argument("--out", type=Path, help="parent directory of the study stores (temp)")
    ap.add_argument("--preset", default="default", help="config preset (default)")
    ap.add_argument("--threads", type=int, help="threads of the main run (default: all)")
    ap.add_argument("--baseline", action="store_true", help="also run with --threads 1")
    ap.add_argument("--quiet", action="store_true", help="no progress bars, no summary table")
    args = ap.parse_args(argv)

    cfg = Config.preset(args.preset)
    parent = args.out or Path(tempfile.mkdtemp(prefix="drillopt-bench-"))
    parent.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    runs = []
    main_dir = parent / f"study-{stamp}-threads-{args.threads or 'all'}"
    runs.append(_run(cfg, main_dir, args.samples, args.threads, not args.quiet))
    if args.baseline:
        runs.append(_run(cfg, parent / f"study-{stamp}-threads-1", args.samples, 1, not args.quiet))

    if not args.quiet:
        print(format_summary(runs[0]["result"]))
        print()
    print(
        f"drillopt study benchmark: preset {args.preset}, {runs[0]['points']} points, "
        f"{args.samples} realizations + 1 deterministic run per point, "
        f"cpu count {os.cpu_count()}, stores under {parent}"
    )
    head = (
        f"{'threads':>7} {'points':>6} {'wall [s]':>10} {'s/point':>9} "
        f"{'ms/run':>8} {'peak RSS [MiB]':>15}"
    )
    print(head)
    print("-" * len(head))
    for r in runs:
        print(
            f"{r['threads']:>7} {r['points']:>6} {r['wall_s']:>10.2f} {r['per_point_s']:>9.3f} "
            f"{r['per_realization_ms']:>8.2f} {r['peak_rss_mib']:>15.1f}"
        )
    if len(runs) == 2:
        print(f"speed-up with all threads: {runs[1]['wall_s'] / runs[0]['wall_s']:.2f}x")
        print("(peak RSS is of the whole process, so the second row includes the first run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
