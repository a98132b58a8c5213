"""Deprecated: the study figures moved to :mod:`drillopt.plot.study`; this alias re-exports
them for existing scripts and will be removed in a later release."""

from __future__ import annotations

import warnings

from drillopt.plot.study import (
    FIGURES,
    as_dataset,
    constraint,
    convergence,
    feasibility,
    line_plot,
    objective,
    plot_study,
)

__all__ = [
    "FIGURES",
    "as_dataset",
    "constraint",
    "convergence",
    "feasibility",
    "line_plot",
    "objective",
    "plot_study",
]

warnings.warn(
    "drillopt.study_plots is deprecated: use drillopt.plot.study",
    DeprecationWarning,
    stacklevel=2,
)
