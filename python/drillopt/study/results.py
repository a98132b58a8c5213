"""The results of a study: one :class:`PointResult` per design point and the
:class:`StudyResult` with the optima and the certificates (what summary.json holds)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drillopt.config import Config
from drillopt.robust import (
    CONSTRAINT_NAMES,
    CONSTRAINTS,
    FEASIBLE,
    INFEASIBLE,
    NOT_AVAILABLE,
    UNDECIDED,
    evaluate_deterministic,
)

from .decide import PointDecision
from .state import DetRun

__all__ = ["PAPER_DETERMINISTIC", "PAPER_ROBUST", "PointResult", "StudyResult", "status_json"]

#: The optima of the paper (Sections 5.2 and 5.3).
PAPER_DETERMINISTIC = {"rpm": 120.0, "wob": 110.0, "J": 3.92e-3}
PAPER_ROBUST = {"rpm": 110.0, "wob": 105.0, "J": 3.54e-3}


def status_json(code: int) -> bool | str | None:
    """A status code as summary.json writes it: true, false, "undecided" or null."""
    return {FEASIBLE: True, INFEASIBLE: False, UNDECIDED: "undecided"}.get(code)


def _num(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _quantiles_json(s: dict[str, Any]) -> dict[str, Any]:
    return {
        c: {
            "value": _num(q["value"]),
            "low": _num(q["low"]),
            "high": _num(q["high"]),
            "status": status_json(q["status"]),
        }
        for c, q in s["quantiles"].items()
    }


def _robust_json(s: dict[str, Any] | None, model: str, n: int) -> dict[str, Any] | None:
    if s is None:
        return None
    return {
        "model": model,
        "samples": n,
        "J": _num(s["J"]["value"]),
        "J_ci": [_num(s["J"]["low"]), _num(s["J"]["high"])],
        "quantiles": _quantiles_json(s),
        "feasible": status_json(s["feasible"]),
    }


@dataclass
class PointResult:
    """Everything decided at one design point (``wob`` in kN, J in m/s, stresses in MPa)."""

    rpm: float
    wob: float
    index: int
    level: int
    seed: int
    deterministic_model: str
    det: dict[str, DetRun]
    rom_error: dict[str, float]
    decision: PointDecision | None = None
    failures: list[tuple[int, int, str]] = field(default_factory=list)
    limits: Any = None

    # -- deterministic problem -------------------------------------------------------------

    def _det(self, model: str) -> dict[str, Any]:
        run = self.det.get(model)
        return evaluate_deterministic(run.metrics if run else None, self.limits)

    @property
    def deterministic(self) -> dict[str, float] | None:
        """The metrics of the run that decides the deterministic problem."""
        run = self.det.get(self.deterministic_model)
        return None if run is None else run.metrics

    @property
    def deterministic_error(self) -> str | None:
        run = self.det.get(self.deterministic_model)
        return "not computed" if run is None else run.error

    @property
    def J_deterministic(self) -> float:
        return self._det(self.deterministic_model)["J"]

    @property
    def status_deterministic(self) -> dict[str, int]:
        return self._det(self.deterministic_model)["status"]

    @property
    def feasible_deterministic(self) -> int:
        return self._det(self.deterministic_model)["feasible"] if self.det else NOT_AVAILABLE

    def feasible_deterministic_of(self, model: str) -> int:
        """The deterministic decision of ``model`` ("full" or "reduced")."""
        return self._det(model)["feasible"] if model in self.det else NOT_AVAILABLE

    # -- robust problem --------------------------------------------------------------------

    @property
    def has_robust(self) -> bool:
        return self.decision is not None and self.decision.summary is not None

    @property
    def robust(self) -> dict[str, Any] | None:
        return self.decision.summary if self.has_robust else None

    @property
    def model(self) -> str | None:
        return self.decision.model if self.has_robust else None

    @property
    def samples(self) -> int:
        return self.decision.n if self.has_robust else 0

    @property
    def J_robust(self) -> float:
        return self.robust["J"]["value"] if self.has_robust else math.nan

    @property
    def J_robust_low(self) -> float:
        return self.robust["J"]["low"] if self.has_robust else math.nan

    @property
    def J_robust_high(self) -> float:
        return self.robust["J"]["high"] if self.has_robust else math.nan

    @property
    def quantiles(self) -> dict[str, tuple[float, float, float]]:
        if not self.has_robust:
            return {}
        q = self.robust["quantiles"]
        return {c: (q[c]["value"], q[c]["low"], q[c]["high"]) for c in CONSTRAINT_NAMES}

    @property
    def status_robust(self) -> dict[str, int]:
        if not self.has_robust:
            return {}
        return {c: q["status"] for c, q in self.robust["quantiles"].items()}

    @property
    def feasible_robust(self) -> int:
        return self.robust["feasible"] if self.has_robust else NOT_AVAILABLE

    @property
    def n_failed(self) -> int:
        return int(self.robust["failed"]) if self.has_robust else 0

    def summary_dict(self) -> dict[str, Any]:
        """The point's entry of summary.json (non-finite numbers are written as null)."""
        d = self.deterministic
        out: dict[str, Any] = {
            "rpm": self.rpm,
            "wob": self.wob,
            "level": self.level,
            "index": self.index,
            "seed": self.seed,
            "deterministic_model": self.deterministic_model,
            "J_deterministic": _num(self.J_deterministic),
            "feasible_deterministic": status_json(self.feasible_deterministic),
            "deterministic": (
                None if d is None else {c: _num(d.get(c, math.nan)) for c in CONSTRAINT_NAMES}
            ),
            "deterministic_error": self.deterministic_error,
            "feasible_deterministic_by_model": {
                m: status_json(self.feasible_deterministic_of(m)) for m in sorted(self.det)
            },
            "rom_error": {k: _num(v) for k, v in self.rom_error.items()},
            "J_robust": _num(self.J_robust) if self.has_robust else None,
            "J_robust_ci": (
                [_num(self.J_robust_low), _num(self.J_robust_high)] if self.has_robust else None
            ),
            "feasible_robust": status_json(self.feasible_robust),
            "quantiles": _quantiles_json(self.robust) if self.has_robust else None,
            "model": self.model,
            "samples": self.samples,
            "n_failed": self.n_failed,
            "failures": [list(f) for f in self.failures],
        }
        dec = self.decision
        if dec is not None and dec.screen is not None:
            out["screening"] = {
                **(_robust_json(dec.screen, "reduced", dec.screen_n) or {}),
                "final": dec.final,
                "reason": dec.reason,
            }
            out["escalated"] = dec.escalated
        return out


@dataclass
class StudyResult:
    """What :func:`drillopt.study.run_study` returns. ``points`` are in study order; the
    optima are None when no point is feasible (never a fallback)."""

    config: Config
    out: Path
    fingerprint: str
    version: str
    deterministic_only: bool
    points: list[PointResult]
    models: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    kernels: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    journal_size: int = 0
    #: ``(key, model, n) -> (metrics, ok)``: the stored realizations (set by the runner)
    take: Any = None

    def samples_of(self, rpm: float, wob: float, model: str, n: int):
        """``(metrics, ok)`` of the first ``n`` realizations of ``model`` at ``(rpm, wob)``."""
        if self.take is None:
            raise ValueError("this result holds no realizations (open study.nc instead)")
        from .state import point_key

        return self.take(point_key(rpm, wob), model, n)

    @property
    def samples(self) -> int:
        return int(self.config.study.samples)

    @property
    def seed(self) -> int:
        return int(self.config.study.seed)

    @property
    def optimum_deterministic(self) -> PointResult | None:
        return best_feasible(self.points, robust=False)

    @property
    def optimum_robust(self) -> PointResult | None:
        return None if self.deterministic_only else best_feasible(self.points, robust=True)

    @property
    def undecided(self) -> list[PointResult]:
        return [p for p in self.points if p.feasible_robust == UNDECIDED]

    @property
    def certificate(self) -> list[dict[str, Any]]:
        """The statistical certificate: one entry per escalated point, the screening model's
        decision against the deciding model's, with the structural probe."""
        out = []
        for p in self.points:
            d = p.decision
            if d is None or not d.escalated or d.summary is None:
                continue
            screen = _robust_json(d.screen, "reduced", d.screen_n)
            decide = _robust_json(d.summary, d.model, d.n)
            agree = d.screen["feasible"] == d.summary["feasible"]
            out.append(
                {
                    "rpm": p.rpm,
                    "wob": p.wob,
                    "samples": d.n,
                    "agree": bool(agree),
                    "reason": d.reason,
                    "screening": screen,
                    "decision": decide,
                    "structural": None
                    if d.probe is None
                    else {
                        "samples": d.probe_n,
                        "negligible": bool(d.probe["negligible"]),
                        "relative_change": {
                            k: _num(v) for k, v in d.probe["relative_change"].items()
                        },
                    },
                    "ladder": [
                        {
                            "from": r["from"],
                            "to": r["to"],
                            "agree": r["agree"],
                            "overlap": r["overlap"],
                            "within_ci": r["within_ci"],
                        }
                        for r in d.ladder
                    ],  # fmt: skip
                }
            )
        return out

    @property
    def rom_flips(self) -> list[PointResult]:
        """The points whose deterministic feasibility differs between the reduced and the
        full-order model."""
        return [
            p
            for p in self.points
            if {"full", "reduced"} <= set(p.det)
            and p.feasible_deterministic_of("full") != p.feasible_deterministic_of("reduced")
        ]

    def summary(self) -> dict[str, Any]:
        """The content of summary.json."""

        def opt(p: PointResult | None, robust: bool) -> dict[str, Any] | None:
            if p is None:
                return None
            j = p.J_robust if robust else p.J_deterministic
            model = p.model if robust else p.deterministic_model
            return {"rpm": p.rpm, "wob": p.wob, "J": _num(j), "model": model}

        lim = self.config.limits
        st = self.config.study
        return {
            "fingerprint": self.fingerprint,
            "version": self.version,
            "kernels": self.kernels,
            "seed": self.seed,
            "samples": self.samples,
            "max_samples": int(st.max_samples),
            "escalate": str(st.escalate),
            "deterministic_model": st.deterministic_model,
            "deterministic_only": self.deterministic_only,
            "risk": lim.risk,
            "confidence": lim.confidence,
            "limits": {c.metric: float(getattr(lim, c.limit_key)) for c in CONSTRAINTS},
            "units": {"rpm": "RPM", "wob": "kN", "J": "m/s", "von_mises_max": "MPa"},
            "models": self.models,
            "deterministic": opt(self.optimum_deterministic, False),
            "robust": None if self.deterministic_only else opt(self.optimum_robust, True),
            "undecided": [[p.rpm, p.wob] for p in self.undecided],
            "rom_flips": [[p.rpm, p.wob] for p in self.rom_flips],
            "certificate": self.certificate,
            "notes": list(self.notes),
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()},
            "journal_size": self.journal_size,
            "points": [p.summary_dict() for p in self.points],
        }

    def dataset(self):
        """The combined labelled xarray Dataset (what study.nc holds)."""
        from .dataset import build_dataset

        return build_dataset(self)


def best_feasible(points: list[PointResult], robust: bool) -> PointResult | None:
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
