"""Deprecated: the old home of the simulation API, kept as an alias for existing scripts.

Use ``drillopt.simulate`` / ``drillopt.monte_carlo`` (or :mod:`drillopt.api`) and
``drillopt.verify`` / ``drillopt.format_verify`` (or :mod:`drillopt.verify`). This alias will
be removed in a later release.
"""

from __future__ import annotations

import warnings

from drillopt.api import (
    HISTORY_UNITS,
    METRIC_UNITS,
    MonteCarloResult,
    SimulationResult,
    monte_carlo,
    simulate,
)
from drillopt.verify import DECISIVE_KEYS, VERIFY_KEYS, format_verify, verify

__all__ = [
    "DECISIVE_KEYS",
    "HISTORY_UNITS",
    "METRIC_UNITS",
    "VERIFY_KEYS",
    "MonteCarloResult",
    "SimulationResult",
    "format_verify",
    "monte_carlo",
    "simulate",
    "verify",
]

warnings.warn(
    "drillopt.engine is deprecated: use drillopt.simulate / drillopt.monte_carlo "
    "(drillopt.api) and drillopt.verify",
    DeprecationWarning,
    stacklevel=2,
)
