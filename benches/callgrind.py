"""Instructions per realization of the engine, counted by valgrind's callgrind.

    python benches/callgrind.py BUILD                        # 30 + 60 modes, 1 and 3 realizations
    python benches/callgrind.py A B --case 19 --counts 4 12  # two builds, the default 19 modes
    python benches/callgrind.py A --json cg.json --top 40

``BUILD`` (``A``, ``B``) is a directory that holds a ``drillopt`` package with its compiled
extension, as for ``ab.py``. For names of the engine's functions build it with line tables:
``CARGO_PROFILE_RELEASE_DEBUG=line-tables-only cargo build --release -p drill-py``, then copy
``target/release/lib_core.so`` to ``drillopt/_core.abi3.so`` in a copy of ``python/``.

Each build runs ``drillopt.monte_carlo(rpm, wob, samples=n, threads=1)`` of the case under
``valgrind --tool=callgrind`` once for each of the two counts ``n1 < n2`` (the two runs side
by side, numpy's BLAS on one thread). The difference of the two runs divided by ``n2 - n1``
is the cost of one realization: Python's start-up, the imports and the mean model (its
modes, its step maps) are the same in both runs and cancel. Reported: the instructions per
realization, and per function (its own instructions, code inlined into it included, summed
over the source files the line tables name), the largest first; with two builds, both and
their ratio.

Realizations that share a batch (one loop, one lane each) share the cost of its law and
Newton iteration, so a run's count per realization depends on its batch widths: for the
models that run in batches give two multiples of the widest batch (AVX2: four lanes for the
13- and 19-mode models, ``--counts 4 12``; eight for the full-order model, ``--counts 8 24``).
The 30 + 60-mode model runs one realization at a time (its coefficients fill the L1 cache),
so any two counts do (the default, ``1 3``).

Why count instructions: on the project's VMs a wall or CPU time varies by 15 to 50 % from one
minute to the next, an instruction count hardly at all (two runs of one build, 2026-12-21,
30 + 60 modes at 120 RPM / 105 kN: 240.1 and 240.5 M per realization). It is not a time: a
change that saves instructions but misses the cache more can be slower (``ab.py`` times
builds). Needs ``valgrind`` and ``callgrind_annotate`` (Debian's ``valgrind`` package),
``addr2line`` (binutils) to name the code without symbols. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from ab import _build, child_env  # noqa: E402  (a build and its child as ab.py has them)
from cases import CASES  # noqa: E402

# the child process: one Monte Carlo of the engine found on its sys.path, on one thread.
_CHILD = r"""
import json, sys
here, case, rpm, wob, samples, seed = json.loads(sys.argv[1])
sys.path.append(here)
import drillopt
from cases import config
drillopt.monte_carlo(rpm, wob, samples=samples, seed=seed, config=config(case), threads=1)
"""

# a line of callgrind_annotate's function table: "1,234,567 (12.34%)  file:function [object]"
_ROW = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*?)\s*$")


def _tools() -> tuple[str, str]:
    """The paths of ``valgrind`` and ``callgrind_annotate``; a SystemExit naming what is
    missing."""
    found = {name: shutil.which(name) for name in ("valgrind", "callgrind_annotate")}
    missing = [name for name, path in found.items() if path is None]
    if missing:
        raise SystemExit(
            f"{' and '.join(missing)} not found on PATH: install valgrind "
            "(Debian: apt-get install valgrind)"
        )
    return found["valgrind"], found["callgrind_annotate"]  # type: ignore[return-value]


def function_of(entry: str) -> str:
    """The function of a table entry ``file:function [object]``: the file and the object are
    dropped (code inlined from several files is counted under one function); an entry
    without a symbol (``???:0x...``) keeps its address and its object (see
    :func:`name_addresses`)."""
    entry = entry.strip()
    if entry.startswith("???"):
        return entry
    entry = re.sub(r"\s+\[[^\]]*\]$", "", entry)
    # the file is everything up to the first ':' not part of a '::' path separator
    m = re.match(r"^(.*?[^:]):(?!:)(.*)$", entry)
    return m.group(2) if m else entry


def parse_annotate(text: str) -> tuple[int, dict[str, int]]:
    """The program total and the instructions of each function (:func:`function_of`) in the
    output of ``callgrind_annotate --auto=no``."""
    total: int | None = None
    per: dict[str, int] = defaultdict(int)
    for line in text.splitlines():
        m = _ROW.match(line)
        if not m:
            continue
        count, entry = int(m.group(1).replace(",", "")), m.group(2)
        if entry.startswith("PROGRAM TOTALS"):
            total = count
        elif total is not None:
            per[function_of(entry)] += count
    if total is None:
        raise ValueError("no PROGRAM TOTALS line: not the output of callgrind_annotate")
    return total, dict(per)


def name_addresses(functions: dict[str, Any]) -> dict[str, Any]:
    """``functions`` with each ``???:0x... [object]`` entry named by ``addr2line`` where it
    can name it (code without line tables, such as the gemm micro-kernels faer calls, that
    callgrind leaves unnamed): ``name (0x...)``. Unchanged without ``addr2line``."""
    tool = shutil.which("addr2line")
    unnamed = [k for k in functions if re.match(r"^\?\?\?:0x[0-9a-f]+ \[.+\]$", k)]
    if tool is None or not unnamed:
        return functions
    names: dict[str, str] = {}
    by_object: dict[str, list[str]] = defaultdict(list)
    for k in unnamed:
        by_object[k[k.index("[") + 1 : -1]].append(k)
    for obj, keys in by_object.items():
        addrs = [k[4 : k.index(" ")] for k in keys]
        try:
            out = subprocess.run(
                [tool, "-f", "-C", "-e", obj, *addrs],
                capture_output=True,
                text=True,
                check=True,
                timeout=60,
            ).stdout.splitlines()
        except (OSError, subprocess.SubprocessError):
            continue
        for k, addr, name in zip(keys, addrs, out[::2], strict=False):
            if name and name != "??":
                names[k] = f"{name} ({addr})"
    return {names.get(k, k): v for k, v in functions.items()}


def per_realization(
    small: tuple[int, dict[str, int]], large: tuple[int, dict[str, int]], runs: int
) -> dict[str, Any]:
    """The cost of one realization from two runs that differ by ``runs`` realizations:
    ``{"total": instructions, "functions": {name: instructions}}``, the functions whose
    difference is positive."""
    if runs < 1:
        raise ValueError(f"the two runs must differ by at least one realization, got {runs}")
    (t1, f1), (t2, f2) = small, large
    funcs = {k: (f2.get(k, 0) - f1.get(k, 0)) / runs for k in set(f1) | set(f2)}
    return {
        "total": (t2 - t1) / runs,
        "functions": dict(
            sorted(((k, v) for k, v in funcs.items() if v > 0), key=lambda kv: -kv[1])
        ),
    }


def count(
    build: Path, case: str, counts: tuple[int, int], rpm: float, wob: float, seed: int
) -> dict[str, Any]:
    """:func:`per_realization` of ``build`` on ``case`` (the two runs under callgrind side by
    side)."""
    valgrind, annotate = _tools()
    env = child_env(build, ("RAYON_NUM_THREADS",))
    with tempfile.TemporaryDirectory() as tmp:
        outs = [Path(tmp) / f"callgrind.{n}.out" for n in counts]
        procs = [
            subprocess.Popen(
                [
                    valgrind,
                    "--tool=callgrind",
                    f"--callgrind-out-file={out}",
                    sys.executable,
                    "-c",
                    _CHILD,
                    json.dumps([str(HERE), case, rpm, wob, n, seed]),
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            for n, out in zip(counts, outs, strict=True)
        ]
        for n, proc in zip(counts, procs, strict=True):
            _, err = proc.communicate()
            if proc.returncode != 0:
                raise SystemExit(
                    f"{build}: the run of {n} realizations failed under valgrind "
                    f"(exit status {proc.returncode}):\n{err[-3000:]}"
                )
        parsed = [
            parse_annotate(
                subprocess.run(
                    [annotate, "--auto=no", "--threshold=100", str(out)],
                    capture_output=True,
                    text=True,
                    check=True,
                ).stdout
            )
            for out in outs
        ]
    res = per_realization(parsed[0], parsed[1], counts[1] - counts[0])
    res["functions"] = name_addresses(res["functions"])
    res["path"] = str(build)
    return res


def _report(results: dict[str, dict[str, Any]], top: int) -> str:
    names = list(results)
    lines = []
    for name in names:
        lines.append(
            f"{name}: {results[name]['total'] / 1e6:.1f} M instructions per realization"
            f" ({results[name]['path']})"
        )
    if len(names) == 2:
        a, b = (results[n]["total"] for n in names)
        lines.append(f"A/B {a / b:.4f} (above 1: B runs fewer instructions)")
    keys: list[str] = []
    for name in names:
        keys += [k for k in list(results[name]["functions"])[:top] if k not in keys]
    keys.sort(key=lambda k: -max(results[n]["functions"].get(k, 0.0) for n in names))
    lines.append("")
    lines.append("  ".join(f"{n:>9s}" for n in names) + "  function (M per realization)")
    for k in keys[:top]:
        cells = "  ".join(f"{results[n]['functions'].get(k, 0.0) / 1e6:9.2f}" for n in names)
        lines.append(f"{cells}  {k[:110]}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", help="directory holding build A's drillopt package")
    ap.add_argument("b", nargs="?", help="directory holding build B's drillopt package")
    ap.add_argument("--case", choices=sorted(CASES), default="91")
    ap.add_argument(
        "--counts",
        type=int,
        nargs=2,
        default=(1, 3),
        metavar=("N1", "N2"),
        help="realizations of the two runs, N1 < N2 (default 1 3; a batched model: multiples"
        " of its batch, e.g. 4 12)",
    )
    ap.add_argument("--rpm", type=float, default=120.0, help="top speed [RPM] (default 120)")
    ap.add_argument("--wob", type=float, default=105.0, help="weight on bit [kN] (default 105)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--top", type=int, default=25, help="functions listed (default 25)")
    ap.add_argument("--json", help="also write every number to this file")
    args = ap.parse_args(argv)
    n1, n2 = args.counts
    if not 1 <= n1 < n2:
        ap.error(f"--counts must be two numbers 1 <= N1 < N2, got {n1} {n2}")
    if args.top < 1:
        ap.error(f"--top must be at least 1, got {args.top}")
    builds = {"A": _build(args.a)}
    if args.b is not None:
        builds["B"] = _build(args.b)
    _tools()  # before any run: a clear error if valgrind is missing
    results = {
        name: count(path, args.case, (n1, n2), args.rpm, args.wob, args.seed)
        for name, path in builds.items()
    }
    print(
        f"case {args.case} at {args.rpm:g} RPM / {args.wob:g} kN, runs of {n1} and {n2} "
        "realizations on one thread:"
    )
    print(_report(results, args.top))
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "case": args.case,
                    "counts": [n1, n2],
                    "rpm": args.rpm,
                    "wob": args.wob,
                    "builds": results,
                },
                indent=2,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
