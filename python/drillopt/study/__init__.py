"""The paper's optimisation study (Sections 4-5, SPEC section 6): deterministic (Eq. 49) and
robust (Eq. 48) problems on a grid of design points ``(rpm, wob)``, with refinement, written
to a resumable, growable store.

Usage::

    from drillopt.config import Config
    from drillopt.study import run_study, format_summary

    result = run_study(Config.default(), out="drillopt-out")
    print(format_summary(result))

Layout: :mod:`~drillopt.study.runner` (``run_study``), :mod:`~drillopt.study.decide` (the
decision rule), :mod:`~drillopt.study.fidelity` (the certificates), :mod:`~drillopt.study.models`
(the models run at a point), :mod:`~drillopt.study.executor` (local and Dask execution),
:mod:`~drillopt.study.store` and :mod:`~drillopt.study.journal` (the store on disk),
:mod:`~drillopt.study.dataset` (study.nc), :mod:`~drillopt.study.results` (summary.json),
:mod:`~drillopt.study.grid`. See ``docs/study.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drillopt.robust import (
    CONSTRAINT_NAMES,
    CONSTRAINTS,
    FEASIBLE,
    INFEASIBLE,
    NOT_AVAILABLE,
    OBJECTIVE,
    UNDECIDED,
)

from .results import PAPER_DETERMINISTIC, PAPER_ROBUST, PointResult, StudyResult, best_feasible
from .text import format_summary

#: Names imported on first use (PEP 562): the runner and the store bring the executor, the
#: journal and concurrent.futures, which a command that only reads a stored study
#: (``drillopt report``) does without.
_LAZY = {"run_study": ".runner", "STUDY_NC": ".store", "StoreError": ".store"}

__all__ = [
    "CONSTRAINTS",
    "CONSTRAINT_NAMES",
    "FEASIBLE",
    "INFEASIBLE",
    "NOT_AVAILABLE",
    "OBJECTIVE",
    "PAPER_DETERMINISTIC",
    "PAPER_ROBUST",
    "UNDECIDED",
    "PointResult",
    "StoreError",
    "StudyResult",
    "best_feasible",
    "format_summary",
    "load_study",
    "run_study",
]


def load_study(out):
    """Open ``out/study.nc`` (loaded into memory)."""
    import xarray as xr

    from .store import STUDY_NC

    return xr.load_dataset(Path(out) / STUDY_NC, engine="h5netcdf")


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    globals()[name] = value  # imported once
    return value
