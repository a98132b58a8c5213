"""Command line interface: ``drillopt simulate | mc | verify | optimize | report``.

Weights on bit are given in kN and speeds in RPM, as in the paper. Every subcommand that
computes takes the configuration flags (``--preset``, ``--config FILE``,
``--set section.key=value`` and a few shortcuts such as ``--model full``). Errors are one line
that names the offending field; the exit statuses are :data:`EXIT_STATUSES`.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from drillopt._json import dumps as _dump_json
from drillopt.config import PRESETS, Config
from drillopt.errors import ConvergenceError, DrillError, NumericalError
from drillopt.units import METRIC_UNITS

__all__ = ["EXIT_STATUSES", "METRIC_UNITS", "build_config", "build_parser", "main"]

_PROG = "drillopt"

#: Exit statuses of the ``drillopt`` command.
EXIT_STATUSES: dict[int, str] = {
    0: "success",
    1: "verify outside its 1 % tolerance, an I/O error, or no compiled engine",
    2: "bad input (usage, configuration, operating point) or a missing optional extra",
    3: "a time step did not converge (drillopt.ConvergenceError)",
    4: "a factorisation or an eigen decomposition failed (drillopt.NumericalError)",
    130: "interrupted (Ctrl-C)",
}


class _UsageError(ValueError):
    """Bad command line value (reported like any ValueError: exit status 2)."""


# --------------------------------------------------------------------------------------------
# Parser
# --------------------------------------------------------------------------------------------


class _VersionAction(argparse.Action):
    """``--version``: argparse's ``action="version"``, with the version read only when asked
    (:func:`drillopt._version.version`)."""

    def __init__(
        self,
        option_strings: Sequence[str],
        dest: str = argparse.SUPPRESS,
        default: Any = argparse.SUPPRESS,
        help: str | None = None,
    ) -> None:
        help = "show program's version number and exit" if help is None else help
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: Any,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        from drillopt._version import version

        print(f"{parser.prog} {version()}")
        parser.exit()


def _add_config_flags(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("configuration")
    g.add_argument(
        "--preset",
        choices=PRESETS,
        default=None,
        help="base preset (default: 'default', or the file's 'preset' key with --config)",
    )
    g.add_argument("--config", metavar="FILE", help="TOML file; its keys override the preset")
    g.add_argument("--model", choices=["reduced", "full"], help="model.kind")
    g.add_argument("--basis", choices=["free-free", "clamped-top"], help="model.basis")
    g.add_argument("--axial-modes", type=int, metavar="N", help="model.axial_modes")
    g.add_argument("--torsional-modes", type=int, metavar="N", help="model.torsional_modes")
    g.add_argument("--dt", type=float, metavar="S", help="integration.time_step (s)")
    g.add_argument(
        "--cycles", choices=["crossings", "revolutions", "rainflow"], help="fatigue.cycles"
    )
    g.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override any key (VALUE is a TOML value, e.g. integration.duration=10 or "
        "study.rpm=[90,100]); repeatable",
    )


def _add_point_flags(parser: argparse.ArgumentParser, *, required: bool) -> None:
    kw: dict[str, Any] = {"required": True} if required else {"default": 100.0}
    parser.add_argument("--rpm", type=float, help="top speed omega_RPM (RPM)", **kw)
    parser.add_argument("--wob", type=float, help="weight on bit f_c (kN)", **kw)


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``drillopt`` command."""
    epilog = "exit statuses:\n" + "\n".join(
        f"  {code:<4} {text}" for code, text in EXIT_STATUSES.items()
    )
    parser = argparse.ArgumentParser(
        prog=_PROG,
        description="Drill-string dynamics and robust optimisation of the rate of penetration "
        "(Ritto, Soize, Sampaio 2010).",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("simulate", help="one deterministic simulation")
    _add_point_flags(p, required=True)
    _add_config_flags(p)
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--plot", metavar="DIR", help="write Figs 3-6 (PNG) to DIR")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("mc", help="Monte Carlo simulation of the stochastic model at one point")
    _add_point_flags(p, required=True)
    p.add_argument("--samples", type=int, metavar="N", help="realizations (default: study.samples)")
    p.add_argument("--seed", type=int, metavar="S", help="seed (default: study.seed)")
    p.add_argument("--threads", type=int, metavar="T", help="worker threads (default: all cores)")
    p.add_argument(
        "--max-samples",
        type=int,
        metavar="M",
        help="while a quantile interval straddles a limit, run more realizations (doubling) up "
        "to M in all (default: off)",
    )
    _add_config_flags(p)
    p.add_argument("--json", action="store_true", help="print samples, metrics and summary")
    p.add_argument("--plot", metavar="DIR", help="write Figs 11-12 and histograms to DIR")
    p.set_defaults(func=_cmd_mc)

    p = sub.add_parser("verify", help="compare the engine with the check values of the spec")
    _add_point_flags(p, required=False)
    _add_config_flags(p)
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser("optimize", help="deterministic and robust optimisation over the grid")
    _add_config_flags(p)
    p.add_argument("--samples", type=int, metavar="N", help="realizations per design point")
    p.add_argument(
        "--max-samples",
        type=int,
        metavar="M",
        help="undecided points get more realizations, doubling, up to M (default: "
        "study.max_samples; 0: off)",
    )
    p.add_argument("--seed", type=int, metavar="S", help="study seed")
    p.add_argument("--out", metavar="DIR", default="drillopt-out", help="output directory")
    p.add_argument("--refine", type=int, metavar="K", help="grid refinements (default: study)")
    p.add_argument(
        "--deterministic-only", action="store_true", help="skip the robust (stochastic) problem"
    )
    p.add_argument("--threads", type=int, metavar="T", help="worker threads per process")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask.distributed scheduler address")
    p.add_argument(
        "--chunk-size",
        type=int,
        metavar="N",
        help="realizations per Dask task (default: min(samples, 25)); see docs/dask.md",
    )
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser(
        "envelope",
        help="the operating envelope: the largest safe weight on bit at each speed",
    )
    _add_config_flags(p)
    p.add_argument("--out", metavar="DIR", default="drillopt-envelope", help="output directory")
    p.add_argument(
        "--samples", type=int, metavar="N", help="first round at every point (envelope.samples)"
    )
    p.add_argument(
        "--max-samples", type=int, metavar="M", help="most realizations of a point "
        "(envelope.max_samples)"
    )  # fmt: skip
    p.add_argument(
        "--refine", type=int, metavar="K", help="bisection levels along the weight on bit"
    )
    p.add_argument(
        "--deterministic-only", action="store_true", help="skip the robust (stochastic) envelope"
    )
    p.add_argument("--threads", type=int, metavar="T", help="worker threads per process")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask.distributed scheduler address")
    p.add_argument("--chunk-size", type=int, metavar="N", help="realizations per Dask task")
    p.add_argument(
        "--study", metavar="DIR", help="check the envelope against a study's decisions (DIR)"
    )
    p.set_defaults(func=_cmd_envelope)

    p = sub.add_parser(
        "report",
        help="re-render report.md and the figures of a stored study (no engine needed)",
    )
    p.add_argument("dir", metavar="DIR", help="a study directory (study.nc, summary.json)")
    p.set_defaults(func=_cmd_report)
    return parser


# --------------------------------------------------------------------------------------------
# Configuration from the flags
# --------------------------------------------------------------------------------------------


def _parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value if it parses as one, else the bare string."""
    from drillopt.config import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def build_config(args: argparse.Namespace) -> Config:
    """The :class:`Config` given by the configuration flags of ``args``."""
    if args.config:
        cfg = Config.from_toml(args.config, preset=args.preset)
    else:
        cfg = Config.preset(args.preset or "default")
    updates: dict[str, Any] = {}
    for item in args.overrides:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or "." not in key:
            raise _UsageError(f"--set expects SECTION.KEY=VALUE, got {item!r}")
        updates[key] = _parse_value(value.strip())
    shortcuts = {
        "model.kind": args.model,
        "model.basis": args.basis,
        "model.axial_modes": args.axial_modes,
        "model.torsional_modes": args.torsional_modes,
        "integration.time_step": args.dt,
        "fatigue.cycles": args.cycles,
    }
    updates.update({k: v for k, v in shortcuts.items() if v is not None})
    return cfg.replace(updates) if updates else cfg


def _positive(name: str, value: float | int | None, *, unit: str = "") -> None:
    if value is None:
        return
    if not (math.isfinite(value) and value > 0):
        suffix = f" ({unit})" if unit else ""
        raise _UsageError(f"{name} must be a finite number > 0{suffix}, got {value!r}")


def _check_point(args: argparse.Namespace) -> None:
    from drillopt.api import check_operating_point

    check_operating_point(args.rpm, args.wob)


# --------------------------------------------------------------------------------------------
# Output helpers
# --------------------------------------------------------------------------------------------


def _ordered_keys(keys: Sequence[str] | Any) -> list[str]:
    keys = list(keys)
    known = [k for k in METRIC_UNITS if k in keys]
    return known + sorted(k for k in keys if k not in METRIC_UNITS)


def _fmt(value: Any) -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    return "nan" if math.isnan(v) else f"{v:.6g}"


def _describe_config(cfg: Config) -> str:
    m, i = cfg.model, cfg.integration
    modes = "" if m.kind == "full" else f", {m.axial_modes} axial + {m.torsional_modes} torsional"
    return (
        f"model {m.kind} ({m.basis}{modes}), dt {i.time_step:g} s, "
        f"T {i.duration:g} s, window ({i.window_start:g}, {i.window_end:g}) s"
    )


def _metrics_table(metrics: Mapping[str, Any]) -> str:
    keys = _ordered_keys(metrics.keys())
    width = max((len(k) for k in keys), default=10)
    lines = []
    for k in keys:
        unit = METRIC_UNITS.get(k, "")
        lines.append(f"  {k:<{width}}  {_fmt(metrics[k]):>12}  {unit}")
    return "\n".join(lines)


def _note(msg: str) -> None:
    print(msg, file=sys.stderr)


# --------------------------------------------------------------------------------------------
# Subcommands
# --------------------------------------------------------------------------------------------


def _window(cfg: Config) -> tuple[float, float]:
    return (cfg.integration.window_start, cfg.integration.window_end)


def _cmd_simulate(args: argparse.Namespace) -> int:
    _check_point(args)
    cfg = build_config(args)
    from drillopt.api import simulate

    result = simulate(rpm=args.rpm, wob=args.wob, config=cfg)
    if args.plot:
        from drillopt.plot.point import plot_simulation

        paths = plot_simulation(result, args.plot, rpm=args.rpm, wob=args.wob, window=_window(cfg))
        _note(f"wrote {len(paths)} figure(s) to {args.plot}")
    if args.json:
        print(_dump_json(result.metrics))
    else:
        print(f"simulate: {args.rpm:g} RPM, {args.wob:g} kN; {_describe_config(cfg)}")
        print(_metrics_table(result.metrics))
    return 0


def _cmd_mc(args: argparse.Namespace) -> int:
    _check_point(args)
    cfg = build_config(args)
    samples = args.samples if args.samples is not None else cfg.study.samples
    seed = args.seed if args.seed is not None else cfg.study.seed
    max_samples = _max_samples(args, samples, 0)
    from tqdm import tqdm

    from drillopt.api import monte_carlo

    bar = tqdm(
        total=max(samples, max_samples),
        desc="realizations",
        unit="run",
        file=sys.stderr,
        disable=args.json or not sys.stderr.isatty(),
    )

    def progress(done: int) -> None:
        bar.update(max(0, int(done) - bar.n))

    kwargs: dict[str, Any] = {}
    if args.plot:
        kwargs["keep_bit_speed"] = min(samples, 10)
    try:
        result = monte_carlo(
            rpm=args.rpm,
            wob=args.wob,
            samples=samples,
            seed=seed,
            config=cfg,
            threads=args.threads,
            progress=progress,
            max_samples=max_samples,
            **kwargs,
        )
    finally:
        bar.close()
    for failure in list(getattr(result, "failures", []) or [])[:10]:
        _note(f"warning: realization failed: {failure}")
    if args.plot:
        from drillopt.plot.montecarlo import plot_monte_carlo

        paths = plot_monte_carlo(
            result, args.plot, risk=cfg.limits.risk, confidence=cfg.limits.confidence
        )
        _note(f"wrote {len(paths)} figure(s) to {args.plot}")
    if args.json:
        out = {
            "samples": int(result.samples),
            "seed": int(result.seed),
            "metrics": dict(result.metrics),
            "summary": _stable_summary(result.summary),
        }
        if max_samples:
            out["decision"] = _decision(result.summary)
        print(_dump_json(out))
    else:
        print(
            f"mc: {args.rpm:g} RPM, {args.wob:g} kN, {result.samples} realizations, seed {seed}; "
            f"{_describe_config(cfg)}"
        )
        print(_summary_text(result.summary))
        print(_mc_table(result))
    return 0


def _stable_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The summary as ``mc --json`` has always printed it (a stable format): the sample
    counts, J and each quantile's ``level, value, low, high``."""
    keys = ("level", "value", "low", "high")
    return {
        "samples": summary["samples"],
        "failed": summary["failed"],
        "risk": summary["risk"],
        "confidence": summary["confidence"],
        "J": dict(summary["J"]),
        "quantiles": {c: {k: q[k] for k in keys} for c, q in summary["quantiles"].items()},
    }


def _decision(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The robust decision of a point judged against the configured limits (``--max-samples``):
    ``feasible`` (true, false or "undecided") and each constraint's status and limit."""
    from drillopt.study.results import status_json

    return {
        "feasible": status_json(summary["feasible"]),
        "constraints": {
            c: {"limit": q["limit"], "status": status_json(q["status"])}
            for c, q in summary["quantiles"].items()
        },
    }


def _summary_text(summary: Mapping[str, Any]) -> str:
    lines = [f"  failed realizations: {summary.get('failed', 0)} of {summary.get('samples', '?')}"]
    conf = summary.get("confidence")
    ci = f"{_fmt(float(conf) * 100)} % CI" if conf is not None else "CI"
    j = summary.get("J")
    if isinstance(j, Mapping):
        lines.append(
            f"  J = E[rate_of_penetration] = {_fmt(j.get('value'))} m/s"
            f"  ({ci} {_fmt(j.get('low'))} .. {_fmt(j.get('high'))})"
        )
    for key, q in (summary.get("quantiles") or {}).items():
        if not isinstance(q, Mapping):
            continue
        unit = METRIC_UNITS.get(key, "")
        unit = "" if unit == "-" else f" {unit}"
        lines.append(
            f"  {_fmt(q.get('level'))} quantile of {key} = {_fmt(q.get('value'))}{unit}"
            f"  ({ci} {_fmt(q.get('low'))} .. {_fmt(q.get('high'))})"
        )
    return "\n".join(lines)


def _mc_table(result: Any) -> str:
    import numpy as np

    keys = _ordered_keys(result.metrics.keys())
    width = max((len(k) for k in keys), default=10)
    head = f"  {'metric':<{width}}  {'mean':>12}  {'std':>12}  {'min':>12}  {'max':>12}  unit"
    lines = [head]
    for k in keys:
        x = np.asarray(result.metrics[k], dtype=float)
        x = x[np.isfinite(x)]
        if x.size:
            stats = (x.mean(), x.std(ddof=1) if x.size > 1 else 0.0, x.min(), x.max())
        else:
            stats = (math.nan,) * 4
        cells = "  ".join(f"{_fmt(s):>12}" for s in stats)
        lines.append(f"  {k:<{width}}  {cells}  {METRIC_UNITS.get(k, '')}")
    return "\n".join(lines)


def _cmd_verify(args: argparse.Namespace) -> int:
    _check_point(args)
    cfg = build_config(args)
    from drillopt.verify import format_verify, verify

    report = verify(rpm=args.rpm, wob=args.wob, config=cfg)
    print(format_verify(report))
    # A report that says it failed (``ok`` false) gives exit status 1.
    ok = report.get("ok") if isinstance(report, Mapping) else getattr(report, "ok", None)
    return 1 if ok is not None and not bool(ok) else 0


def _max_samples(args: argparse.Namespace, samples: int, default: int) -> int:
    """``--max-samples`` checked against ``--samples`` (a usage error names both); without the
    flag, ``default``, raised to ``samples`` when a larger ``--samples`` is asked for."""
    m = args.max_samples
    if m is None:
        if default and samples > default:
            _note(f"note: study.max_samples ({default}) raised to --samples ({samples})")
            return samples
        return default
    if m < 0 or (m and m < samples):
        raise _UsageError(f"--max-samples ({m}) must be 0 (off) or >= --samples ({samples})")
    return m


def _cmd_optimize(args: argparse.Namespace) -> int:
    _positive("--threads", args.threads)
    _positive("--chunk-size", args.chunk_size)
    cfg = build_config(args)
    samples = args.samples if args.samples is not None else cfg.study.samples
    max_samples = _max_samples(args, samples, cfg.study.max_samples)
    study_updates = {
        "study.samples": args.samples,
        "study.max_samples": max_samples,
        "study.seed": args.seed,
        "study.refine": args.refine,
    }
    study_updates = {k: v for k, v in study_updates.items() if v is not None}
    cfg = cfg.replace(study_updates)
    from drillopt.study import format_summary, run_study

    result = run_study(
        config=cfg,
        out=Path(args.out),
        deterministic_only=args.deterministic_only,
        threads=args.threads,
        scheduler=args.scheduler,
        chunk_size=args.chunk_size,
        progress=True,
    )
    print(format_summary(result))
    from drillopt.report import write_report

    report = write_report(result, Path(args.out))
    print(f"report: {report} (figures in {report.parent / 'figures'})")
    return 0


def _cmd_envelope(args: argparse.Namespace) -> int:
    _positive("--threads", args.threads)
    _positive("--chunk-size", args.chunk_size)
    cfg = build_config(args)
    env = cfg.envelope
    samples = args.samples if args.samples is not None else env.samples
    updates = {
        "envelope.samples": args.samples,
        "envelope.max_samples": _max_samples(args, samples, env.max_samples),
        "envelope.refine": args.refine,
    }
    cfg = cfg.replace({k: v for k, v in updates.items() if v is not None})
    from drillopt.study.envelope import format_envelope, run_envelope, write_envelope_report

    result = run_envelope(
        cfg,
        Path(args.out),
        deterministic_only=args.deterministic_only,
        threads=args.threads,
        scheduler=args.scheduler,
        chunk_size=args.chunk_size,
        progress=True,
    )
    print(format_envelope(result))
    if args.study:
        import json

        from drillopt.study.envelope_text import consistency

        summary = json.loads((Path(args.study) / "summary.json").read_text(encoding="utf-8"))
        c = consistency(result.to_json(), summary)
        print(
            f"consistency with {args.study}: {c['checked']} decided points checked, "
            f"{len(c['violations'])} contradictions" + "".join(f"\n  {v}" for v in c["violations"])
        )
    report = write_envelope_report(result, Path(args.out), study=args.study)
    print(f"report: {report} (figures in {report.parent / 'figures'})")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    out = Path(args.dir)
    missing = [name for name in ("study.nc", "summary.json") if not (out / name).is_file()]
    if missing:
        raise _UsageError(
            f"{out} is not a stored study: no {' or '.join(missing)} (run drillopt optimize)"
        )
    from drillopt.report import write_report

    report = write_report(out, out)
    print(f"report: {report} (figures in {report.parent / 'figures'})")
    return 0


# --------------------------------------------------------------------------------------------
# Entry point
# --------------------------------------------------------------------------------------------

_OWN_MODULES = {"drillopt._core"}
#: modules of the optional extras (``pip install drillopt[dask]``).
_OPTIONAL_MODULES = {"dask", "distributed"}


def _status(exc: Exception) -> int | None:
    """The exit status of an expected error (:data:`EXIT_STATUSES`), None for a bug."""
    if isinstance(exc, ConvergenceError):
        return 3
    if isinstance(exc, NumericalError):
        return 4
    if isinstance(exc, (ValueError, DrillError)):
        return 2
    if isinstance(exc, ImportError) and getattr(exc, "name", None) in _OWN_MODULES:
        return 1
    if isinstance(exc, ImportError) and getattr(exc, "name", None) in _OPTIONAL_MODULES:
        return 2  # an optional extra (e.g. dask for --scheduler): the message says what
    if isinstance(exc, OSError):
        return 1
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``drillopt`` command; returns the exit status.

    Run as the program (``argv`` None: the console script or ``python -m drillopt``), a
    ``report`` freezes the objects left when it has ended (:func:`gc.freeze`): the
    interpreter's exit then does not search them for reference cycles (0.2 s of the 0.25 s it
    took). Every file of the report is written and closed by then.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors (argparse exits with 2)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 2)
    try:
        status = int(args.func(args))
        if argv is None and args.command == "report":
            import gc

            gc.freeze()
        return status
    except KeyboardInterrupt:
        _note(f"{_PROG}: interrupted")
        return 130
    except Exception as exc:
        status = _status(exc)
        if status is None:
            raise
        _note(f"{_PROG} {args.command}: error: {exc}")
        return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
