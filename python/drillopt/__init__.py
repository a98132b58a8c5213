"""drillopt: robust optimisation of the rate of penetration of a drill string.

The method of Ritto, Soize & Sampaio (2010): an axial-torsional finite-element model of the
string with its nonlinear bit-rock law, the nonparametric probabilistic model of uncertainties
(SE+ random matrices), and the deterministic and robust (chance-constrained) choice of the top
speed and weight on bit. The engine is written in Rust (:mod:`drillopt._core`); it is imported
only by the functions that compute, so the configuration, the statistics, the units, the
report and the study figures work without it.

Public API (speeds in rev/min, weights on bit in kN)::

    import drillopt
    r = drillopt.simulate(rpm=100, wob=100)            # one deterministic run
    rs = drillopt.simulate_speeds([80, 100, 120], wob=100)   # several speeds, one wob
    mc = drillopt.monte_carlo(rpm=100, wob=100, samples=100, seed=1)
    g = drillopt.se_plus(dim=5, dispersion=0.3, size=1000, seed=0)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from drillopt.api import (
    METRIC_UNITS,
    MonteCarloResult,
    SimulationResult,
    check_operating_point,
    monte_carlo,
    simulate,
    simulate_speeds,
)
from drillopt.config import Config
from drillopt.errors import ConvergenceError, DrillError, InvalidParameterError, NumericalError
from drillopt.verify import format_verify, verify

__all__ = [
    "METRIC_UNITS",
    "Config",
    "ConvergenceError",
    "DrillError",
    "InvalidParameterError",
    "MonteCarloResult",
    "NumericalError",
    "SimulationResult",
    "__version__",
    "check_operating_point",
    "format_verify",
    "monte_carlo",
    "se_plus",
    "simulate",
    "simulate_speeds",
    "verify",
]


def __getattr__(name: str) -> Any:
    if name == "__version__":  # read on first use (drillopt._version)
        from drillopt._version import version

        return version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def se_plus(dim: int, dispersion: float, size: int = 1, seed: int = 0) -> np.ndarray:
    """Samples of Soize's SE+ ensemble of random matrices (Appendix A of the paper).

    Parameters
    ----------
    dim : int
        Matrix size, >= 1.
    dispersion : float
        delta of Eq. 29, in ``[0, sqrt((dim+1)/(dim+5)))``.
    size : int
        Number of samples.
    seed : int
        Sample ``s`` comes from stream ``s`` of ``seed`` (ChaCha8), so the first ``k`` samples
        do not depend on ``size``.

    Returns
    -------
    ndarray, shape (size, dim, dim)
        Symmetric positive-definite matrices ``G = L^T L`` with ``E[G] = I``.
    """
    for name, value, lo in (("dim", dim, 1), ("size", size, 0), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise InvalidParameterError(f"{name}: must be an integer >= {lo}, got {value!r}")
    from drillopt.api import core

    return core().se_plus(dim, float(dispersion), size, seed)
