"""study.nc: the labelled dataset of a study (xarray, netCDF4 through h5netcdf, CF-1.8 units).

Every data variable has CF ``units`` (``"1"`` for dimensionless values) and a ``long_name``;
no variable mixes units (each constraint has its own variables). Dimensions: ``point`` (every
design point, in study order), ``det_model`` (the deterministic models, ``full`` and
``reduced``), ``model`` (the Monte Carlo models run anywhere in the study) and
``realization``. The grid view: ``ds.set_index(point=["rpm", "wob"]).unstack("point")``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from drillopt.robust import CONSTRAINTS, FEASIBLE, INFEASIBLE, NOT_AVAILABLE, UNDECIDED
from drillopt.units import METRIC_UNITS, cf_units

from .models import DET_MODELS

__all__ = ["FLAG_ATTRS", "build_dataset"]

#: CF flag attributes of the status variables.
FLAG_ATTRS = {
    "flag_values": np.array([NOT_AVAILABLE, INFEASIBLE, FEASIBLE, UNDECIDED], dtype=np.int8),
    "flag_meanings": "not_available infeasible feasible undecided",
    "units": "1",
}


def _metric_attrs(key: str, what: str) -> dict[str, str]:
    attrs = {"units": cf_units(METRIC_UNITS.get(key, "1")), "long_name": f"{what} {key}"}
    if key == "displacement_norm_integral":
        attrs["comment"] = "axial DOFs in m, torsional DOFs in rad (the paper's conv(n_s))"
    return attrs


def build_dataset(result: Any):
    """The Dataset of a :class:`~drillopt.study.results.StudyResult`."""
    import xarray as xr

    pts = result.points
    P = len(pts)
    coords: dict[str, Any] = {
        "point": ("point", np.arange(P, dtype=np.int64), {"long_name": "design point"}),
        "rpm": (
            "point",
            np.array([p.rpm for p in pts], float),
            {"units": "rpm", "long_name": "top rotational speed omega_RPM"},
        ),
        "wob": (
            "point",
            np.array([p.wob for p in pts], float),
            {"units": "kN", "long_name": "initial reaction at the bit f_c (weight on bit)"},
        ),
        "level": (
            "point",
            np.array([p.level for p in pts], np.int64),
            {"units": "1", "long_name": "refinement level (0 = initial grid)"},
        ),
        "det_model": (
            "det_model",
            np.array(DET_MODELS, dtype=object),
            {"long_name": "deterministic model"},
        ),
    }
    dv: dict[str, Any] = {}
    dv["seed"] = (
        "point",
        np.array([p.seed for p in pts], np.uint64),
        {"units": "1", "long_name": "Monte Carlo seed of the point"},
    )
    for c in CONSTRAINTS:
        dv[f"limit_{c.metric}"] = (
            (),
            float(getattr(result.config.limits, c.limit_key)),
            {"units": cf_units(c.unit), "long_name": f"limit of the {c.label} ({c.equation})"},
        )

    # deterministic runs
    det_keys = sorted(
        {k for p in pts for run in p.det.values() if run.metrics for k in run.metrics}
    )
    for k in det_keys:
        arr = np.full((len(DET_MODELS), P), math.nan)
        for i, p in enumerate(pts):
            for m, tag in enumerate(DET_MODELS):
                run = p.det.get(tag)
                if run is not None and run.metrics is not None:
                    arr[m, i] = run.metrics.get(k, math.nan)
        dv[f"det_{k}"] = (("det_model", "point"), arr, _metric_attrs(k, "deterministic"))
    dv["J_deterministic"] = (
        "point",
        np.array([p.J_deterministic for p in pts], float),
        {
            "units": "m/s",
            "long_name": "J_det = R of the deciding deterministic run (Eq. 49-50)",
            "model": str(result.config.study.deterministic_model),
        },
    )
    dv["feasible_deterministic"] = (
        "point",
        np.array([p.feasible_deterministic for p in pts], np.int8),
        {**FLAG_ATTRS, "long_name": "deterministic feasibility (Eq. 49)"},
    )
    for tag in DET_MODELS:
        dv[f"feasible_deterministic_{tag}"] = (
            "point",
            np.array([p.feasible_deterministic_of(tag) for p in pts], np.int8),
            {**FLAG_ATTRS, "long_name": f"deterministic feasibility with the {tag} model"},
        )
    for c in CONSTRAINTS:
        dv[f"status_deterministic_{c.metric}"] = (
            "point",
            np.array([p.status_deterministic.get(c.metric, NOT_AVAILABLE) for p in pts], np.int8),
            {**FLAG_ATTRS, "long_name": f"deterministic status of the {c.label} constraint"},
        )
    rom_keys = sorted({k for p in pts for k in p.rom_error})
    for k in rom_keys:
        dv[f"rom_error_{k}"] = (
            "point",
            np.array([p.rom_error[k] for p in pts], float),
            {
                "units": "1",
                "long_name": f"relative error of the reduced model's {k} against "
                "the full-order model (mean model)",
            },
        )

    attrs: dict[str, Any] = {
        "title": "drillopt study (Ritto, Soize, Sampaio 2010, Eq. 48-49)",
        "Conventions": "CF-1.8",
        "config_toml": result.config.to_toml_str(),
        "fingerprint": result.fingerprint,
        "seed": str(result.seed),
        "samples": int(result.samples),
        "max_samples": int(result.config.study.max_samples),
        "version": result.version,
        "kernel": ",".join(result.kernels) or "unknown",
        "risk": float(result.config.limits.risk),
        "quantile_level": 1.0 - float(result.config.limits.risk),
        "confidence": float(result.config.limits.confidence),
        "common_random_numbers": int(result.config.study.common_random_numbers),
        "deterministic_only": int(result.deterministic_only),
        "deterministic_model": str(result.config.study.deterministic_model),
        "escalate": str(result.config.study.escalate),
    }
    robust = any(p.decision is not None and p.decision.summary is not None for p in pts)
    if robust:
        _robust_variables(result, coords, dv)
    for prefix, p, j in (
        ("optimum_deterministic", result.optimum_deterministic, None),
        ("optimum_robust", None if not robust else result.optimum_robust, "robust"),
    ):
        if prefix == "optimum_robust" and (not robust or result.deterministic_only):
            continue
        if p is None:
            attrs[prefix] = "none"
            continue
        attrs[prefix] = f"rpm={p.rpm:g} wob={p.wob:g}"
        attrs[f"{prefix}_rpm"] = float(p.rpm)
        attrs[f"{prefix}_wob"] = float(p.wob)
        attrs[f"{prefix}_J"] = float(p.J_robust if j else p.J_deterministic)
    return xr.Dataset(dv, coords=coords, attrs=attrs)


def _robust_variables(result: Any, coords: dict[str, Any], dv: dict[str, Any]) -> None:
    pts = result.points
    P = len(pts)
    models: list[str] = []
    for p in pts:
        d = p.decision
        for tag in (["reduced"] if d and d.screen is not None else []) + (
            [d.model] if d and d.summary is not None else []
        ):
            if tag not in models:
                models.append(tag)
        if d and d.probe is not None and "reduced-bit" not in models:
            models.append("reduced-bit")
    samples = {(i, m): 0 for i in range(P) for m in models}
    data: dict[tuple[int, str], Any] = {}
    for i, p in enumerate(pts):
        d = p.decision
        if d is None:
            continue
        want = {"reduced": d.screen_n if d.screen is not None else 0}
        if d.summary is not None:
            want[d.model] = max(want.get(d.model, 0), d.n)
        if d.probe is not None:
            want["reduced-bit"] = d.probe_n
        for m, n in want.items():
            if n and m in models:
                data[(i, m)] = result_sample(result, p, m, n)
                samples[(i, m)] = n
    S = max([n for n in samples.values()] + [0])
    coords["model"] = (
        "model",
        np.array(models, dtype=object),
        {"long_name": "Monte Carlo model (summary.json 'models')"},
    )
    coords["realization"] = (
        "realization",
        np.arange(S, dtype=np.int64),
        {"long_name": "realization index (its own random stream of the seed)"},
    )
    keys = sorted({k for v in data.values() for k in v[0]})
    for k in keys:
        arr = np.full((len(models), P, S), math.nan)
        for (i, m), (metrics, _) in data.items():
            arr[models.index(m), i, : metrics[k].size] = metrics[k]
        dv[f"mc_{k}"] = (("model", "point", "realization"), arr, _metric_attrs(k, "robust"))
    ok = np.full((len(models), P, S), -1, dtype=np.int8)
    for (i, m), (_, okv) in data.items():
        ok[models.index(m), i, : okv.size] = okv
    dv["ok"] = (
        ("model", "point", "realization"),
        ok,
        {
            "units": "1",
            "long_name": "realization succeeded",
            "flag_values": np.array([-1, 0, 1], dtype=np.int8),
            "flag_meanings": "not_computed failed succeeded",
        },
    )
    dv["decided_by"] = (
        "point",
        np.array([models.index(p.model) if p.model in models else -1 for p in pts], np.int8),
        {
            "units": "1",
            "long_name": "Monte Carlo model that decided the robust problem at the point "
            "(an index of the model coordinate)",
            "flag_values": np.arange(-1, len(models), dtype=np.int8),
            "flag_meanings": " ".join(
                ["none"] + [m.replace(":", "_").replace("+", "_") for m in models]
            ),
        },
    )
    dv["samples"] = (
        "point",
        np.array([p.samples for p in pts], np.int64),
        {"units": "1", "long_name": "realizations used by the deciding model"},
    )
    dv["screen_samples"] = (
        "point",
        np.array([p.decision.screen_n if p.decision else 0 for p in pts], np.int64),
        {"units": "1", "long_name": "realizations used by the screening model"},
    )
    dv["escalated"] = (
        "point",
        np.array([int(bool(p.decision and p.decision.escalated)) for p in pts], np.int8),
        {"units": "1", "long_name": "decided by a converged model (1) or by screening (0)"},
    )
    dv["n_failed"] = (
        "point",
        np.array([p.n_failed for p in pts], np.int64),
        {"units": "1", "long_name": "failed realizations of the deciding model"},
    )
    for prefix, pick, what in (
        ("", lambda p: p.robust, "deciding model"),
        ("screen_", lambda p: p.decision.screen if p.decision else None, "screening model"),
    ):
        rows = [pick(p) for p in pts]
        for name, field in (
            ("J_robust", "value"),
            ("J_robust_low", "low"),
            ("J_robust_high", "high"),
        ):
            dv[f"{prefix}{name}"] = (
                "point",
                np.array([s["J"][field] if s else math.nan for s in rows], float),
                {"units": "m/s", "long_name": f"J = E[R] (Eq. 37), {field}, {what}"},
            )
        for c in CONSTRAINTS:
            for suffix, field in (("", "value"), ("_low", "low"), ("_high", "high")):
                dv[f"{prefix}q_{c.metric}{suffix}"] = (
                    "point",
                    np.array(
                        [s["quantiles"][c.metric][field] if s else math.nan for s in rows], float
                    ),
                    {
                        "units": cf_units(c.unit),
                        "long_name": f"(1 - risk) quantile of the "
                        f"{c.label}, {field} ({c.equation}), {what}",
                    },
                )
            dv[f"{prefix}status_robust_{c.metric}"] = (
                "point",
                np.array(
                    [s["quantiles"][c.metric]["status"] if s else NOT_AVAILABLE for s in rows],
                    np.int8,
                ),
                {**FLAG_ATTRS, "long_name": f"status of the {c.label} chance constraint, {what}"},
            )
        dv[f"{prefix}feasible_robust"] = (
            "point",
            np.array([s["feasible"] if s else NOT_AVAILABLE for s in rows], np.int8),
            {**FLAG_ATTRS, "long_name": f"robust feasibility (Eq. 48), {what}"},
        )


def result_sample(result: Any, point: Any, model: str, n: int):
    """``(metrics, ok)`` of the first ``n`` realizations of ``model`` at ``point``, read back
    from the study's store (the runner leaves them in ``result.samples_of``)."""
    return result.samples_of(point.rpm, point.wob, model, n)
