"""The paper's optimisation study (Sections 4-5, SPEC section 6): deterministic (Eq. 49) and
robust (Eq. 48) problems on a grid of design points ``(rpm, wob)``, with refinement, written
to a resumable store.

Usage::

    from drillopt.config import Config
    from drillopt.study import run_study, format_summary

    result = run_study(Config.default(), out="drillopt-out", samples=100)
    print(format_summary(result))

See ``docs/study.md`` for the method (common random numbers, confidence-interval rule,
storage layout, resume).
"""

from __future__ import annotations

import importlib
import json
import math
import os
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.config import Config
from drillopt.robust import (  # the one definition of the constraints, re-exported here
    CONSTRAINT_NAMES,
    CONSTRAINTS,
    FEASIBLE,
    INFEASIBLE,
    NOT_AVAILABLE,
    OBJECTIVE,
    UNDECIDED,
    classify_constraint,
    classify_deterministic,
    classify_point,
    evaluate_deterministic,
    summarize,
)

__all__ = [
    "CONSTRAINTS",
    "CONSTRAINT_NAMES",
    "OBJECTIVE",
    "classify_deterministic",
    "FEASIBLE",
    "INFEASIBLE",
    "NOT_AVAILABLE",
    "UNDECIDED",
    "PointRecord",
    "StudyResult",
    "classify_constraint",
    "classify_point",
    "format_summary",
    "load_study",
    "point_filename",
    "run_study",
]

#: Study store format version (study.json ``format_version``).
FORMAT_VERSION = 1

_FLAG_ATTRS = {
    "flag_values": np.array([NOT_AVAILABLE, INFEASIBLE, FEASIBLE, UNDECIDED], dtype=np.int8),
    "flag_meanings": "not_available infeasible feasible undecided",
}

# The values of the paper (Section 5.2 and 5.3), used by format_summary and the report.
PAPER_DETERMINISTIC = {"rpm": 120.0, "wob": 110.0, "J": 3.92e-3}
PAPER_ROBUST = {"rpm": 110.0, "wob": 105.0, "J": 3.54e-3}

_STUDY_JSON = "study.json"
_CONFIG_TOML = "config.toml"
_POINTS_DIR = "points"
_STUDY_NC = "study.nc"
_SUMMARY_JSON = "summary.json"
_NC_ENGINE = "h5netcdf"


# --------------------------------------------------------------------------------------------
# feasibility rules (pure functions, unit-tested on synthetic data)


def _status_json(code: int) -> bool | str | None:
    return {FEASIBLE: True, INFEASIBLE: False, UNDECIDED: "undecided"}.get(code)


def _status_text(code: int) -> str:
    return {FEASIBLE: "yes", INFEASIBLE: "no", UNDECIDED: "undecided"}.get(code, "-")


# --------------------------------------------------------------------------------------------
# records


def _fmt_coord(x: float) -> str:
    s = f"{x:g}"
    return s if float(s) == x else f"{x:.12g}"


def point_filename(rpm: float, wob: float) -> str:
    """``rpm{rpm:g}_wob{wob:g}.nc`` (more digits only if ``:g`` would round the value)."""
    return f"rpm{_fmt_coord(rpm)}_wob{_fmt_coord(wob)}.nc"


def _key(rpm: float, wob: float) -> tuple[float, float]:
    return (round(float(rpm), 9), round(float(wob), 9))


@dataclass
class PointRecord:
    """Everything computed at one design point, and what the study derives from it.

    ``wob`` is in kN; metrics are in the public units of ``docs/architecture.md``.
    """

    rpm: float
    wob: float
    index: int  # position in the study order (grid row-major rpm, wob; then refinements)
    level: int  # 0 = initial grid, L = L-th refinement
    seed: int
    deterministic: dict[str, float] | None = None
    deterministic_error: str | None = None
    metrics: dict[str, np.ndarray] | None = None  # per realization, NaN where failed
    ok: np.ndarray | None = None
    first: int = 0
    failures: list[tuple[int, int, str]] = field(default_factory=list)
    # derived (see evaluate())
    J_deterministic: float = math.nan
    status_deterministic: dict[str, int] = field(default_factory=dict)
    feasible_deterministic: int = NOT_AVAILABLE
    J_robust: float = math.nan
    J_robust_low: float = math.nan
    J_robust_high: float = math.nan
    quantiles: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    status_robust: dict[str, int] = field(default_factory=dict)
    feasible_robust: int = NOT_AVAILABLE

    @property
    def has_robust(self) -> bool:
        return self.metrics is not None

    @property
    def n_failed(self) -> int:
        if self.ok is None:
            return 0
        return int(np.count_nonzero(~self.ok))

    @property
    def samples(self) -> int:
        return 0 if self.ok is None else int(self.ok.size)

    def evaluate(self, limits: Any) -> PointRecord:
        """Fill the derived fields from the raw data and ``limits`` (a LimitsConfig)."""
        if self.deterministic is not None:
            det = evaluate_deterministic(self.deterministic, limits)
            self.J_deterministic = det["J"]
            self.status_deterministic = det["status"]
            self.feasible_deterministic = det["feasible"]
        if self.metrics is not None:
            s = summarize(self.metrics, self.ok, limits)
            self.J_robust, self.J_robust_low, self.J_robust_high = (
                s["J"]["value"],
                s["J"]["low"],
                s["J"]["high"],
            )
            q = s["quantiles"]
            self.quantiles = {c: (q[c]["value"], q[c]["low"], q[c]["high"]) for c in q}
            self.status_robust = {c: q[c]["status"] for c in q}
            self.feasible_robust = s["feasible"]
        return self

    def summary_dict(self) -> dict[str, Any]:
        """The point's entry of summary.json (non-finite numbers are written as null)."""
        out: dict[str, Any] = {
            "rpm": self.rpm,
            "wob": self.wob,
            "level": self.level,
            "index": self.index,
            "seed": self.seed,
            "J_deterministic": _num(self.J_deterministic),
            "feasible_deterministic": _status_json(self.feasible_deterministic),
            "deterministic": (
                None
                if self.deterministic is None
                else {c: _num(self.deterministic.get(c, math.nan)) for c in CONSTRAINT_NAMES}
            ),
            "deterministic_error": self.deterministic_error,
            "J_robust": _num(self.J_robust) if self.has_robust else None,
            "J_robust_ci": (
                [_num(self.J_robust_low), _num(self.J_robust_high)] if self.has_robust else None
            ),
            "feasible_robust": _status_json(self.feasible_robust),
            "quantiles": (
                {
                    c: {
                        "value": _num(v),
                        "low": _num(lo),
                        "high": _num(hi),
                        "status": _status_json(self.status_robust[c]),
                    }
                    for c, (v, lo, hi) in self.quantiles.items()
                }
                if self.has_robust
                else None
            ),
            "samples": self.samples,
            "n_failed": self.n_failed,
            "failures": [list(f) for f in self.failures],
        }
        return out


def _num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass
class StudyResult:
    """What :func:`run_study` returns. ``points`` are in study order; the optima are
    ``None`` when no point is feasible (never a fallback)."""

    config: Config
    out: Path
    samples: int
    seed: int
    fingerprint: str
    version: str
    deterministic_only: bool
    points: list[PointRecord]
    optimum_deterministic: PointRecord | None
    optimum_robust: PointRecord | None
    notes: list[str] = field(default_factory=list)

    @property
    def undecided(self) -> list[PointRecord]:
        return [p for p in self.points if p.feasible_robust == UNDECIDED]

    @property
    def study_nc(self) -> Path:
        return self.out / _STUDY_NC

    @property
    def summary_json(self) -> Path:
        return self.out / _SUMMARY_JSON

    def summary(self) -> dict[str, Any]:
        """The content of summary.json."""

        def opt(p: PointRecord | None, robust: bool) -> dict[str, Any] | None:
            if p is None:
                return None
            return {
                "rpm": p.rpm,
                "wob": p.wob,
                "J": _num(p.J_robust if robust else p.J_deterministic),
            }

        lim = self.config.limits
        return {
            "fingerprint": self.fingerprint,
            "version": self.version,
            "seed": self.seed,
            "samples": self.samples,
            "deterministic_only": self.deterministic_only,
            "risk": lim.risk,
            "confidence": lim.confidence,
            "limits": {c.metric: float(getattr(lim, c.limit_key)) for c in CONSTRAINTS},
            "units": {"rpm": "RPM", "wob": "kN", "J": "m/s", "von_mises_max": "MPa"},
            "deterministic": opt(self.optimum_deterministic, False),
            "robust": None if self.deterministic_only else opt(self.optimum_robust, True),
            "undecided": [[p.rpm, p.wob] for p in self.undecided],
            "notes": list(self.notes),
            "points": [p.summary_dict() for p in self.points],
        }

    def dataset(self):
        """The combined labelled xarray Dataset (what study.nc holds)."""
        return _build_dataset(self)


# --------------------------------------------------------------------------------------------
# helpers


def _version() -> str:
    try:
        import drillopt

        v = getattr(drillopt, "__version__", None)
        if v:
            return str(v)
    except Exception:  # pragma: no cover
        pass
    try:
        from importlib.metadata import version

        return version("drillopt")
    except Exception:
        return "unknown"


def _engine():
    # looked up at call time (sys.modules) so that tests can substitute a fake engine
    return sys.modules.get("drillopt.engine") or importlib.import_module("drillopt.api")


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _atomic_write_nc(ds, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        ds.to_netcdf(tmp, engine=_NC_ENGINE)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _identity_config(config: Config) -> Config:
    # study.refine may grow between runs of the same study: not part of its identity
    return config.replace(**{"study.refine": 0})


def _study_fingerprint(config: Config) -> str:
    return _identity_config(config).fingerprint()


def _grid_steps(values: Sequence[float]) -> float:
    v = sorted(set(float(x) for x in values))
    if len(v) < 2:
        return 0.0
    return float(min(b - a for a, b in zip(v[:-1], v[1:], strict=True)))


# --------------------------------------------------------------------------------------------
# the per-point work (one call per design point; the Dask runner calls it per chunk)


def _as_config(config_json_or_config: Config | str | Mapping[str, Any]) -> Config:
    if isinstance(config_json_or_config, Config):
        return config_json_or_config
    if isinstance(config_json_or_config, str):
        return Config.from_dict(json.loads(config_json_or_config))
    return Config.from_dict(config_json_or_config)


def _run_point(
    config_json_or_config: Config | str | Mapping[str, Any],
    rpm: float,
    wob: float,
    samples: int,
    seed: int,
    first: int,
    count: int,
    threads: int | None,
    *,
    deterministic: bool = True,
    robust: bool = True,
    progress: Any = None,
) -> dict[str, Any]:
    """Compute one design point: the deterministic run (if ``deterministic``) and realizations
    ``first .. first + count`` of the ``samples`` of the robust run (if ``robust``).

    Returns a plain, picklable dict: ``deterministic`` (metrics dict or None),
    ``deterministic_error`` (str or None), ``metrics`` ({key: array (count,)} or None),
    ``ok`` (bool array or None), ``failures`` ([(index, seed, message)]), ``first``, ``count``.
    """
    config = _as_config(config_json_or_config)
    if first < 0 or count < 0 or first + count > samples:
        raise ValueError(f"realizations {first}..{first + count} outside 0..{samples}")
    eng = _engine()
    out: dict[str, Any] = {
        "deterministic": None,
        "deterministic_error": None,
        "metrics": None,
        "ok": None,
        "failures": [],
        "first": int(first),
        "count": int(count),
    }
    if deterministic:
        try:
            res = eng.simulate(rpm=float(rpm), wob=float(wob), config=config)
            out["deterministic"] = {k: float(v) for k, v in res.metrics.items()}
        except ArithmeticError as exc:  # ConvergenceError / NumericalError: record, go on
            out["deterministic_error"] = f"{type(exc).__name__}: {exc}"
    if robust:
        mc = eng.monte_carlo(
            rpm=float(rpm),
            wob=float(wob),
            samples=int(count),
            seed=int(seed),
            config=config,
            threads=threads,
            progress=progress,
            first=int(first),
        )
        out["metrics"] = {k: np.asarray(v, dtype=np.float64) for k, v in mc.metrics.items()}
        out["ok"] = np.asarray(mc.ok, dtype=bool)
        out["failures"] = [(int(i), int(s), str(m)) for i, s, m in mc.failures]
    return out


# --------------------------------------------------------------------------------------------
# point files


def _point_dataset(rec: PointRecord, meta: Mapping[str, Any]):
    import xarray as xr

    data_vars: dict[str, Any] = {}
    coords: dict[str, Any] = {}
    if rec.deterministic is not None:
        for k in sorted(rec.deterministic):
            data_vars[f"det_{k}"] = ((), float(rec.deterministic[k]))
    if rec.metrics is not None:
        n = rec.ok.size
        coords["realization"] = np.arange(rec.first, rec.first + n, dtype=np.int64)
        for k in sorted(rec.metrics):
            data_vars[f"mc_{k}"] = (("realization",), np.asarray(rec.metrics[k], np.float64))
        data_vars["ok"] = (("realization",), rec.ok.astype(np.int8), {"meaning": "1 = success"})
    attrs = {
        "rpm": float(rec.rpm),
        "wob": float(rec.wob),
        "wob_units": "kN",
        "index": int(rec.index),
        "level": int(rec.level),
        "seed": str(rec.seed),  # str: a u64 seed does not fit every netCDF integer type
        "samples": int(meta["samples"]),
        "fingerprint": str(meta["fingerprint"]),
        "version": str(meta["version"]),
        "has_robust": int(rec.metrics is not None),
        "deterministic_error": rec.deterministic_error or "",
        "failures_json": json.dumps([list(f) for f in rec.failures]),
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _load_point(path: Path) -> tuple[PointRecord, dict[str, Any]]:
    import xarray as xr

    ds = xr.load_dataset(path, engine=_NC_ENGINE)
    a = ds.attrs
    det = {k[4:]: float(ds[k].values) for k in ds.data_vars if k.startswith("det_")}
    rec = PointRecord(
        rpm=float(a["rpm"]),
        wob=float(a["wob"]),
        index=int(a["index"]),
        level=int(a["level"]),
        seed=int(a["seed"]),
        deterministic=det or None,
        deterministic_error=str(a.get("deterministic_error", "")) or None,
        failures=[(int(i), int(s), str(m)) for i, s, m in json.loads(a["failures_json"])],
    )
    if int(a["has_robust"]):
        rec.metrics = {
            k[3:]: np.asarray(ds[k].values, dtype=np.float64)
            for k in ds.data_vars
            if k.startswith("mc_")
        }
        rec.ok = np.asarray(ds["ok"].values).astype(bool)
        rec.first = int(ds["realization"].values[0]) if ds.sizes["realization"] else 0
    return rec, dict(a)


# --------------------------------------------------------------------------------------------
# combined dataset


def _build_dataset(result: StudyResult):
    import xarray as xr

    pts = result.points
    P = len(pts)
    cfg = result.config
    lim = cfg.limits
    det_keys = sorted({k for p in pts if p.deterministic for k in p.deterministic})
    mc_keys = sorted({k for p in pts if p.metrics for k in p.metrics})
    has_mc = any(p.metrics is not None for p in pts)
    S = result.samples
    C = len(CONSTRAINT_NAMES)

    coords: dict[str, Any] = {
        "point": np.arange(P, dtype=np.int64),
        "rpm": (("point",), np.array([p.rpm for p in pts], float), {"units": "RPM"}),
        "wob": (("point",), np.array([p.wob for p in pts], float), {"units": "kN"}),
        "level": (
            ("point",),
            np.array([p.level for p in pts], np.int64),
            {"long_name": "refinement level (0 = initial grid)"},
        ),
        "constraint": np.array(CONSTRAINT_NAMES, dtype=object),
    }
    dv: dict[str, Any] = {}
    dv["seed"] = (
        ("point",),
        np.array([p.seed for p in pts], np.uint64),
        {"long_name": "Monte Carlo seed of the point"},
    )
    dv["limit"] = (
        ("constraint",),
        np.array([float(getattr(lim, c.limit_key)) for c in CONSTRAINTS]),
        {"long_name": "constraint limits (von_mises_max in MPa)"},
    )
    for k in det_keys:
        dv[f"det_{k}"] = (
            ("point",),
            np.array([(p.deterministic or {}).get(k, math.nan) for p in pts], float),
            {"long_name": f"deterministic {k}"},
        )
    if has_mc:
        coords["realization"] = np.arange(S, dtype=np.int64)
        for k in mc_keys:
            arr = np.full((P, S), math.nan)
            for i, p in enumerate(pts):
                if p.metrics is not None and k in p.metrics:
                    arr[i, p.first : p.first + p.ok.size] = p.metrics[k]
            dv[f"mc_{k}"] = (("point", "realization"), arr, {"long_name": f"robust {k}"})
        ok = np.zeros((P, S), dtype=np.int8)
        for i, p in enumerate(pts):
            if p.ok is not None:
                ok[i, p.first : p.first + p.ok.size] = p.ok
        dv["ok"] = (("point", "realization"), ok, {"long_name": "realization succeeded (1)"})
    dv["n_failed"] = (("point",), np.array([p.n_failed for p in pts], np.int64))
    dv["J_deterministic"] = (
        ("point",),
        np.array([p.J_deterministic for p in pts], float),
        {"units": "m/s", "long_name": "J_det = R of the deterministic run (Eq. 49-50)"},
    )
    dv["det_constraint"] = (
        ("point", "constraint"),
        np.array(
            [[(p.deterministic or {}).get(c, math.nan) for c in CONSTRAINT_NAMES] for p in pts],
            float,
        ).reshape(P, C),
    )
    dv["status_deterministic"] = (
        ("point", "constraint"),
        np.array(
            [[p.status_deterministic.get(c, NOT_AVAILABLE) for c in CONSTRAINT_NAMES] for p in pts],
            np.int8,
        ).reshape(P, C),
        dict(_FLAG_ATTRS),
    )
    dv["feasible_deterministic"] = (
        ("point",),
        np.array([p.feasible_deterministic for p in pts], np.int8),
        dict(_FLAG_ATTRS),
    )
    if has_mc:
        for name in ("J_robust", "J_robust_low", "J_robust_high"):
            dv[name] = (
                ("point",),
                np.array([getattr(p, name) for p in pts], float),
                {"units": "m/s", "long_name": "J = E[R] (Eq. 37) and its CI"},
            )
        for j, suffix in enumerate(("value", "low", "high")):
            dv[f"q_{suffix}"] = (
                ("point", "constraint"),
                np.array(
                    [
                        [p.quantiles.get(c, (math.nan,) * 3)[j] for c in CONSTRAINT_NAMES]
                        for p in pts
                    ],
                    float,
                ).reshape(P, C),
                {"long_name": f"(1 - risk) quantile of the constraint, {suffix}"},
            )
        dv["status_robust"] = (
            ("point", "constraint"),
            np.array(
                [[p.status_robust.get(c, NOT_AVAILABLE) for c in CONSTRAINT_NAMES] for p in pts],
                np.int8,
            ).reshape(P, C),
            dict(_FLAG_ATTRS),
        )
        dv["feasible_robust"] = (
            ("point",),
            np.array([p.feasible_robust for p in pts], np.int8),
            dict(_FLAG_ATTRS),
        )

    def opt_attrs(prefix: str, p: PointRecord | None, j: float) -> dict[str, Any]:
        if p is None:
            return {prefix: "none"}
        return {
            prefix: f"rpm={p.rpm:g} wob={p.wob:g}",
            f"{prefix}_rpm": float(p.rpm),
            f"{prefix}_wob": float(p.wob),
            f"{prefix}_J": float(j),
        }

    attrs: dict[str, Any] = {
        "title": "drillopt study (Ritto, Soize, Sampaio 2010, Eq. 48-49)",
        "config_toml": cfg.to_toml_str(),
        "fingerprint": result.fingerprint,
        "seed": str(result.seed),
        "samples": int(result.samples),
        "version": result.version,
        "risk": float(lim.risk),
        "quantile_level": 1.0 - float(lim.risk),
        "confidence": float(lim.confidence),
        "common_random_numbers": int(cfg.study.common_random_numbers),
        "deterministic_only": int(result.deterministic_only),
        "units": "rpm RPM, wob kN, J and rate_of_penetration m/s, stresses MPa",
    }
    od = result.optimum_deterministic
    attrs.update(opt_attrs("optimum_deterministic", od, od.J_deterministic if od else math.nan))
    if has_mc and not result.deterministic_only:
        orb = result.optimum_robust
        attrs.update(opt_attrs("optimum_robust", orb, orb.J_robust if orb else math.nan))
    return xr.Dataset(dv, coords=coords, attrs=attrs)


# --------------------------------------------------------------------------------------------
# optima and refinement


def best_feasible(points: Sequence[PointRecord], robust: bool) -> PointRecord | None:
    """argmax J among the points with status FEASIBLE (the first in study order on ties);
    None if there is none. Undecided points are never chosen."""
    best = None
    for p in points:
        status = p.feasible_robust if robust else p.feasible_deterministic
        j = p.J_robust if robust else p.J_deterministic
        if status != FEASIBLE or not math.isfinite(j):
            continue
        if best is None or j > (best.J_robust if robust else best.J_deterministic):
            best = p
    return best


def _refinement_points(centre: PointRecord, level: int, step: tuple[float, float], box):
    (r0, r1), (w0, w1) = box
    dr, dw = step[0] / 2**level, step[1] / 2**level
    out = []
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            r = min(max(centre.rpm + i * dr, r0), r1)
            w = min(max(centre.wob + j * dw, w0), w1)
            out.append((round(r, 9), round(w, 9)))
    seen, uniq = set(), []
    for p in out:
        if p not in seen:
            seen.add(p)
            uniq.append(p)
    return uniq


# --------------------------------------------------------------------------------------------
# the study


def _check_or_create_store(out: Path, config: Config, meta: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    sj = out / _STUDY_JSON
    old: dict[str, Any] = {}
    if sj.exists():
        try:
            old = json.loads(sj.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise ValueError(f"{sj}: not a readable drillopt study file ({exc})") from None
        problems = []
        if old.get("fingerprint") != meta["fingerprint"]:
            problems.append(
                f"the configuration differs (fingerprint {str(old.get('fingerprint'))[:12]}... "
                f"stored, {meta['fingerprint'][:12]}... now)"
            )
        if old.get("samples") != meta["samples"]:
            problems.append(f"samples differ ({old.get('samples')} stored, {meta['samples']} now)")
        if str(old.get("seed")) != str(meta["seed"]):
            problems.append(f"seed differs ({old.get('seed')} stored, {meta['seed']} now)")
        if problems:
            raise ValueError(
                f"{out} holds a different study: "
                + "; ".join(problems)
                + f". Results are never mixed: use another output directory, or delete {out}"
                + " to start again (its config is in "
                + str(out / _CONFIG_TOML)
                + ")."
            )
        if old.get("version") != meta["version"]:
            warnings.warn(
                f"{out} was started with drillopt {old.get('version')}, this is "
                f"{meta['version']}; finished points are reused",
                stacklevel=3,
            )
    elif (out / _POINTS_DIR).exists() and any((out / _POINTS_DIR).iterdir()):
        raise ValueError(f"{out}/{_POINTS_DIR} exists but {sj} does not: not a drillopt study")
    # (re)write the config of this run (same identity; study.refine may have changed)
    _atomic_write_text(out / _CONFIG_TOML, config.to_toml_str())
    content = {
        "format": "drillopt-study",
        "format_version": FORMAT_VERSION,
        "fingerprint": meta["fingerprint"],
        "version": old.get("version", meta["version"]),  # the version that started it
        "last_version": meta["version"],
        "seed": meta["seed"],
        "samples": meta["samples"],
        "config": config.to_dict(),
    }
    _atomic_write_text(sj, json.dumps(content, indent=2) + "\n")


class _Progress:
    """A tqdm bar over the realizations of one design point; a callable ``(done) -> None``."""

    def __init__(self, enabled: bool, total: int, desc: str):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="real", leave=False)

    def __call__(self, done: int) -> None:
        if self.bar is not None:
            self.bar.update(max(0, int(done) - self.bar.n))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _log(enabled: bool, msg: str) -> None:
    if enabled:
        try:
            from tqdm.auto import tqdm

            tqdm.write(msg, file=sys.stderr)
        except Exception:  # pragma: no cover
            print(msg, file=sys.stderr)


def _default_chunk_size(chunk_size: int | None, samples: int) -> int:
    if chunk_size is None:
        return max(1, min(samples, DEFAULT_CHUNK_SIZE))
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)):
        raise ValueError(f"chunk_size: must be an integer >= 1 or None, got {chunk_size!r}")
    if chunk_size < 1:
        raise ValueError(f"chunk_size: must be an integer >= 1 or None, got {chunk_size!r}")
    return int(chunk_size)


@dataclass
class _Slot:
    """One design point of a refinement level, in study order: loaded or to be computed."""

    key: tuple[float, float]
    index: int
    level: int
    seed: int
    path: Path
    rec: PointRecord | None = None


def run_study(
    config: Config | None = None,
    out: str | os.PathLike[str] = "drillopt-out",
    *,
    samples: int | None = None,
    seed: int | None = None,
    refine: int | None = None,
    deterministic_only: bool = False,
    threads: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    chunk_size: int | None = None,
    progress: bool = True,
) -> StudyResult:
    """Run (or resume) the paper's study and write it to ``out``.

    The grid is ``config.study.rpm x config.study.wob`` (wob in kN). At each point the
    deterministic run gives J_det = R and the three constraint values (Eq. 49); unless
    ``deterministic_only``, a Monte Carlo of ``samples`` realizations gives J = E[R] with its
    CI and the (1 - risk) quantiles of the constraints with their CIs (Eq. 48). ``refine``
    levels of 3 x 3 grids with half the previous step follow around the best feasible point.
    ``samples``, ``seed`` and ``refine`` default to ``config.study``. Finished points are
    stored in ``out/points`` and reused when the same command is run again; a different
    configuration, seed or sample count in the same ``out`` raises ValueError.

    Distributed execution (``docs/dask.md``): with ``scheduler`` (a dask.distributed scheduler
    address such as ``"tcp://host:8786"``) or ``client`` (a ``distributed.Client``), the work
    is farmed out as tasks of one deterministic run and chunks of ``chunk_size`` realizations
    (default ``min(samples, 25)``) per point; the store is the same as a local run's and the
    results are identical to the last bit (except the ``wall_time_s`` timings). ``threads`` is
    then the number of engine threads of one task (default: the worker's cores divided by its
    number of Dask threads). A local run computes each point's realizations in one call over
    ``threads`` threads (default: all cores) and ignores ``chunk_size``.
    """
    if scheduler is not None and client is not None:
        raise ValueError("give either scheduler (an address) or client, not both")
    distributed = None
    if scheduler is not None or client is not None:
        distributed = _import_distributed()
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1
        ):
            raise ValueError(f"threads: must be an integer >= 1 or None, got {threads!r}")

    config = Config.default() if config is None else config
    updates: dict[str, Any] = {}
    if samples is not None:
        updates["study.samples"] = int(samples)
    if seed is not None:
        updates["study.seed"] = int(seed)
    if refine is not None:
        updates["study.refine"] = int(refine)
    if updates:
        config = config.replace(**updates)
    st = config.study
    samples, seed, refine = int(st.samples), int(st.seed), int(st.refine)
    chunk = _default_chunk_size(chunk_size, samples)
    out = Path(out)
    version = _version()
    fingerprint = _study_fingerprint(config)
    meta = {"fingerprint": fingerprint, "samples": samples, "seed": seed, "version": version}
    _check_or_create_store(out, config, meta)
    pdir = out / _POINTS_DIR
    pdir.mkdir(exist_ok=True)
    for stale in pdir.glob(".*.tmp*"):
        stale.unlink(missing_ok=True)

    show = bool(progress) and sys.stderr.isatty()
    robust = not deterministic_only
    cfg_json = json.dumps(config.to_dict())
    result = StudyResult(
        config=config,
        out=out,
        samples=samples,
        seed=seed,
        fingerprint=fingerprint,
        version=version,
        deterministic_only=deterministic_only,
        points=[],
        optimum_deterministic=None,
        optimum_robust=None,
    )
    done: dict[tuple[float, float], PointRecord] = {}

    def point_seed(index: int) -> int:
        return seed if st.common_random_numbers else (seed + index) % 2**64

    def load(slot: _Slot) -> PointRecord | None:
        """The stored record of the slot's point, or None if it must be computed."""
        if not slot.path.exists():
            return None
        rec, attrs = _load_point(slot.path)
        bad = []
        if attrs.get("fingerprint") != fingerprint:
            bad.append("configuration fingerprint")
        if int(attrs.get("samples", -1)) != samples:
            bad.append("samples")
        if rec.seed != slot.seed:
            bad.append(f"seed ({rec.seed} stored, {slot.seed} expected)")
        if _key(rec.rpm, rec.wob) != slot.key:
            bad.append("design point")
        if bad:
            raise ValueError(
                f"{slot.path} does not belong to this study ({', '.join(bad)} differ); "
                "results are never mixed"
            )
        if robust and not rec.has_robust:
            return None  # stored by a deterministic-only run: compute the robust part
        rec.index, rec.level = slot.index, slot.level
        if deterministic_only:
            rec.metrics, rec.ok, rec.failures = None, None, []
        return rec

    def store(slot: _Slot, raw: Mapping[str, Any]) -> None:
        """Write the computed point's file and fill the slot from it."""
        rec = PointRecord(
            rpm=slot.key[0],
            wob=slot.key[1],
            index=slot.index,
            level=slot.level,
            seed=slot.seed,
            deterministic=raw["deterministic"],
            deterministic_error=raw["deterministic_error"],
            metrics=raw["metrics"],
            ok=raw["ok"],
            first=raw["first"],
            failures=list(raw["failures"]),
        )
        _atomic_write_nc(_point_dataset(rec, meta), slot.path)
        rec, _ = _load_point(slot.path)  # identical whether computed now or resumed
        rec.index, rec.level = slot.index, slot.level
        if deterministic_only:
            rec.metrics, rec.ok, rec.failures = None, None, []
        slot.rec = rec
        report(slot, "computed")

    def report(slot: _Slot, status: str) -> None:
        rec = slot.rec
        rec.evaluate(config.limits)
        key = slot.key
        msg = f"[{slot.index + 1}] rpm={key[0]:g} wob={key[1]:g} kN {status}"
        msg += f": J_det={rec.J_deterministic:.4g} det={_status_text(rec.feasible_deterministic)}"
        if robust:
            msg += f" J={rec.J_robust:.4g} robust={_status_text(rec.feasible_robust)}"
            if rec.n_failed:
                msg += f" ({rec.n_failed} failed realizations)"
        _log(show, msg)

    def compute_local(slot: _Slot) -> None:
        bar = _Progress(show and robust, samples, f"rpm={slot.key[0]:g} wob={slot.key[1]:g}")
        try:
            raw = _run_point(
                cfg_json, slot.key[0], slot.key[1], samples, slot.seed, 0, samples, threads,
                deterministic=True, robust=robust, progress=bar if bar.bar else None,
            )  # fmt: skip
        finally:
            bar.close()
        store(slot, raw)

    def run_level(points: Sequence[tuple[float, float]], level: int) -> None:
        """Compute (or load) the points of one level, in study order."""
        slots: list[_Slot] = []
        for r, w in points:
            key = _key(r, w)
            if key in done or any(s.key == key for s in slots):
                continue
            index = len(result.points) + len(slots)
            slots.append(_Slot(key, index, level, point_seed(index), pdir / point_filename(*key)))
        if dask_client is None:
            for slot in slots:
                slot.rec = load(slot)
                if slot.rec is None:
                    compute_local(slot)
                else:
                    report(slot, "loaded")
        else:
            todo = []
            for slot in slots:
                slot.rec = load(slot)
                if slot.rec is None:
                    todo.append(slot)
                else:
                    report(slot, "loaded")
            if todo:
                _run_dask(
                    distributed, dask_client, todo, store,
                    cfg_json=cfg_json, samples=samples, chunk=chunk, threads=threads,
                    robust=robust, fingerprint=fingerprint, show=show,
                )  # fmt: skip
        for slot in slots:
            done[slot.key] = slot.rec
            result.points.append(slot.rec)

    dask_client, own_client = None, False
    if distributed is not None:
        if client is not None:
            dask_client = client
        else:
            dask_client = distributed.Client(scheduler, set_as_default=False)
            own_client = True
    try:
        if dask_client is not None:
            _check_workers(dask_client, version)
        run_level([(r, w) for r in st.rpm for w in st.wob], 0)
        _finish(result)

        box = ((min(st.rpm), max(st.rpm)), (min(st.wob), max(st.wob)))
        step = (_grid_steps(st.rpm), _grid_steps(st.wob))
        for level in range(1, refine + 1):
            centre = result.optimum_deterministic if deterministic_only else result.optimum_robust
            if centre is None:
                result.notes.append(
                    f"refinement level {level} skipped: no feasible point to refine around"
                )
                _finish(result)  # record the note
                break
            run_level(_refinement_points(centre, level, step, box), level)
            _finish(result)
    finally:
        if own_client:
            dask_client.close()
    return result


# --------------------------------------------------------------------------------------------
# Dask execution (docs/dask.md)

#: Default number of realizations of one Dask task.
DEFAULT_CHUNK_SIZE = 25
#: Retries of a Dask task that raised (a task whose worker died is rescheduled by Dask anyway).
DASK_RETRIES = 2

_DASK_MISSING = (
    "running a study on a Dask cluster needs dask.distributed: pip install 'drillopt[dask]'"
)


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
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    try:
        from distributed import get_worker

        nthreads = int(get_worker().state.nthreads)
    except Exception:  # not on a worker (e.g. called directly)
        nthreads = 1
    return max(1, cores // max(1, nthreads))


def _dask_task(
    cfg_json: str,
    rpm: float,
    wob: float,
    samples: int,
    seed: int,
    first: int,
    count: int,
    threads: int | None,
    deterministic: bool,
    robust: bool,
) -> dict[str, Any]:
    """One Dask task: ``_run_point`` on a worker (a pure function of its arguments)."""
    if threads is None:
        threads = _worker_threads()
    return _run_point(
        cfg_json, rpm, wob, samples, seed, first, count, threads,
        deterministic=deterministic, robust=robust,
    )  # fmt: skip


def _worker_version() -> str:
    return _version()


def _check_workers(client: Any, version: str) -> None:
    """Warn if a connected worker runs another drillopt version; fail if one has none."""
    try:
        found = client.run(_worker_version, on_error="return")
    except Exception as exc:  # pragma: no cover - scheduler trouble: let the tasks report it
        warnings.warn(f"could not query the Dask workers: {exc}", stacklevel=3)
        return
    broken = {w: v for w, v in found.items() if isinstance(v, BaseException)}
    if broken:
        w, exc = next(iter(broken.items()))
        raise RuntimeError(
            f"Dask worker {w} cannot run drillopt ({type(exc).__name__}: {exc}); install the "
            "same drillopt (with its compiled engine) in every worker's environment"
        )
    other = {w: v for w, v in found.items() if v != version}
    if other:
        warnings.warn(
            f"Dask workers run another drillopt version than this one ({version}): "
            + ", ".join(f"{w}: {v}" for w, v in sorted(other.items()))
            + "; results may differ from a local run",
            stacklevel=3,
        )


def _task_key(kind: str, fingerprint: str, slot: _Slot, first: int = 0, count: int = 0) -> str:
    # deterministic and unique per (study, point, chunk): a resubmitted or retried task keeps
    # its key, and two studies never share one unless they compute the same thing
    r, w = (_fmt_coord(x) for x in slot.key)
    key = f"drillopt-{kind}-{fingerprint[:16]}-{slot.seed}-rpm{r}-wob{w}"
    return key if kind == "det" else f"{key}-{first}-{count}"


def _merge_chunks(det: Mapping[str, Any], chunks: list[Mapping[str, Any]]) -> dict[str, Any]:
    """Assemble a point from its deterministic task and its chunks (in realization order)."""
    out = {
        "deterministic": det["deterministic"],
        "deterministic_error": det["deterministic_error"],
        "metrics": None,
        "ok": None,
        "failures": [],
        "first": 0,
        "count": 0,
    }
    if not chunks:
        return out
    chunks = sorted(chunks, key=lambda c: c["first"])
    nxt = chunks[0]["first"]
    for c in chunks:
        if c["first"] != nxt or c["ok"].size != c["count"]:
            raise RuntimeError(f"inconsistent chunk {c['first']}..{c['first'] + c['count']}")
        nxt += c["count"]
    keys = list(chunks[0]["metrics"])
    out["metrics"] = {k: np.concatenate([c["metrics"][k] for c in chunks]) for k in keys}
    out["ok"] = np.concatenate([c["ok"] for c in chunks])
    out["failures"] = [f for c in chunks for f in c["failures"]]
    out["first"] = int(chunks[0]["first"])
    out["count"] = int(out["ok"].size)
    return out


def _run_dask(
    distributed: Any,
    client: Any,
    slots: list[_Slot],
    store: Any,
    *,
    cfg_json: str,
    samples: int,
    chunk: int,
    threads: int | None,
    robust: bool,
    fingerprint: str,
    show: bool,
) -> None:
    """Compute ``slots`` on the cluster: per point one deterministic task and chunks of
    ``chunk`` realizations; ``store(slot, raw)`` is called as soon as a point is complete.
    Earlier points have a higher priority, so that points finish (and are written) in order."""
    futures: dict[Any, tuple[int, int | None]] = {}
    parts: list[dict[str, Any]] = []
    for n, slot in enumerate(slots):
        r, w = slot.key
        prio = len(slots) - n
        f = client.submit(
            _dask_task, cfg_json, r, w, samples, slot.seed, 0, 0, threads, True, False,
            key=_task_key("det", fingerprint, slot), retries=DASK_RETRIES, priority=prio,
        )  # fmt: skip
        futures[f] = (n, None)
        firsts = list(range(0, samples, chunk)) if robust else []
        for first in firsts:
            count = min(chunk, samples - first)
            f = client.submit(
                _dask_task, cfg_json, r, w, samples, slot.seed, first, count, threads,
                False, True, key=_task_key("mc", fingerprint, slot, first, count),
                retries=DASK_RETRIES, priority=prio,
            )  # fmt: skip
            futures[f] = (n, first)
        parts.append({"missing": 1 + len(firsts), "det": None, "chunks": []})
    bar = _Progress(show, len(futures), f"{len(slots)} points on Dask")
    finished = 0
    try:
        for fut in distributed.as_completed(list(futures), loop=client.loop):
            n, first = futures.pop(fut)
            try:
                raw = fut.result()  # raises the task's error (after its retries)
            finally:
                # forget the key even on error: a rerun must compute it again, not get the
                # erred task back (the traceback keeps this future alive)
                fut.release()
            part = parts[n]
            if first is None:
                part["det"] = raw
            else:
                part["chunks"].append(raw)
            part["missing"] -= 1
            finished += 1
            bar(finished)
            if part["missing"] == 0:
                store(slots[n], _merge_chunks(part["det"], part["chunks"]))
                parts[n] = {}  # free the chunks
    finally:
        bar.close()
        if futures:  # interrupted or failed: do not leave the cluster computing for nothing
            client.cancel(list(futures))


def _finish(result: StudyResult) -> None:
    """Update the optima and (re)write study.nc and summary.json."""
    result.optimum_deterministic = best_feasible(result.points, robust=False)
    result.optimum_robust = (
        None if result.deterministic_only else best_feasible(result.points, robust=True)
    )
    _atomic_write_nc(_build_dataset(result), result.out / _STUDY_NC)
    _atomic_write_text(
        result.out / _SUMMARY_JSON, json.dumps(result.summary(), indent=2, allow_nan=False) + "\n"
    )


def load_study(out: str | os.PathLike[str]):
    """Open ``out/study.nc`` (loaded into memory)."""
    import xarray as xr

    return xr.load_dataset(Path(out) / _STUDY_NC, engine=_NC_ENGINE)


# --------------------------------------------------------------------------------------------
# text summary


def _g(x: float, fmt: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return format(x, fmt)


def _ci(v: tuple[float, float, float] | None, fmt: str = ".3g") -> str:
    if v is None:
        return "-"
    return f"{_g(v[0], fmt)} [{_g(v[1], fmt)}, {_g(v[2], fmt)}]"


def format_summary(result: StudyResult) -> str:
    """A plain-text table of the points and the two optima (with the paper's values)."""
    lim = result.config.limits
    robust = not result.deterministic_only
    lines = []
    lines.append(
        f"drillopt study in {result.out}: {len(result.points)} points"
        + (
            f", {result.samples} realizations each, seed {result.seed}, "
            f"{'common random numbers' if result.config.study.common_random_numbers else 'seed + point index'}"  # noqa: E501
            if robust
            else " (deterministic only)"
        )
    )
    lines.append(
        f"limits: von Mises <= {lim.stress_max:g} MPa, damage <= {lim.damage_max:g}, "
        f"stick-slip <= {lim.stick_slip_max:g}"
        + (
            f"; robust: {100 * (1 - lim.risk):g}% quantiles, {100 * lim.confidence:g}% CIs"
            if robust
            else ""
        )
    )
    lines.append("")
    head = f"{'rpm':>7} {'wob':>7} {'lvl':>3} | {'J_det':>9} {'sigma':>7} {'damage':>9} "
    head += f"{'ss':>6} {'det':>4}"
    if robust:
        head += (
            f" | {'J=E[R] [CI]':>31} {'sigma_q [CI]':>26} {'D_q [CI]':>28} "
            f"{'S_q [CI]':>24} {'robust':>9} {'fail':>4}"
        )
    lines.append(head)
    lines.append("-" * len(head))
    for p in result.points:
        d = p.deterministic or {}
        row = (
            f"{p.rpm:7g} {p.wob:7g} {p.level:3d} | {_g(p.J_deterministic):>9} "
            f"{_g(d.get('von_mises_max', math.nan), '.4g'):>7} "
            f"{_g(d.get('fatigue_damage', math.nan), '.3g'):>9} "
            f"{_g(d.get('stick_slip_factor', math.nan), '.3f'):>6} "
            f"{_status_text(p.feasible_deterministic):>4}"
        )
        if robust:
            row += (
                f" | {_ci((p.J_robust, p.J_robust_low, p.J_robust_high), '.4g'):>31} "
                f"{_ci(p.quantiles.get('von_mises_max'), '.4g'):>26} "
                f"{_ci(p.quantiles.get('fatigue_damage')):>28} "
                f"{_ci(p.quantiles.get('stick_slip_factor')):>24} "
                f"{_status_text(p.feasible_robust):>9} {p.n_failed:>4}"
            )
        if p.deterministic_error:
            row += f"  (deterministic run failed: {p.deterministic_error})"
        lines.append(row)
    lines.append("")

    def opt_line(name: str, p: PointRecord | None, j: float, paper: dict[str, float]) -> str:
        ref = f"(paper: {paper['rpm']:g} RPM / {paper['wob']:g} kN, J = {paper['J']:.3g} m/s)"
        if p is None:
            return f"{name} optimum: none - no point satisfies all constraints {ref}"
        return (
            f"{name} optimum: {p.rpm:g} RPM / {p.wob:g} kN, J = {j:.4g} m/s "
            f"({j * 3600:.2f} m/h) {ref}"
        )

    od = result.optimum_deterministic
    lines.append(
        opt_line("deterministic", od, od.J_deterministic if od else 0, PAPER_DETERMINISTIC)
    )
    if robust:
        orb = result.optimum_robust
        lines.append(opt_line("robust", orb, orb.J_robust if orb else 0, PAPER_ROBUST))
        und = result.undecided
        if und:
            lines.append(
                "undecided (a quantile CI straddles a limit; not chosen, more samples would "
                "decide): " + ", ".join(f"{p.rpm:g}/{p.wob:g}" for p in und)
            )
    failed = [p for p in result.points if p.n_failed]
    if failed:
        lines.append(
            "points with failed realizations (dropped from the estimates): "
            + ", ".join(f"{p.rpm:g}/{p.wob:g} ({p.n_failed})" for p in failed)
        )
    for n in result.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)
