"""drillopt: robust optimisation of the rate of penetration of a drill-string.

The method of Ritto, Soize & Sampaio (2010): an axial-torsional finite-element model of the
string with its nonlinear bit-rock law, the nonparametric probabilistic model of uncertainties
(SE+ random matrices), and the deterministic and robust (chance-constrained) choice of the top
speed and weight on bit. The engine is written in Rust (:mod:`drillopt._core`).

Public API (speeds in rev/min, weights on bit in kN)::

    import drillopt
    r = drillopt.simulate(rpm=100, wob=100)            # one deterministic run
    mc = drillopt.monte_carlo(rpm=100, wob=100, samples=100, seed=1)
    g = drillopt.se_plus(dim=5, dispersion=0.3, size=1000, seed=0)
"""

from __future__ import annotations

from . import _core
from ._core import ConvergenceError, DrillError, InvalidParameterError, NumericalError
from .config import Config
from .engine import (
    METRIC_UNITS,
    MonteCarloResult,
    SimulationResult,
    format_verify,
    monte_carlo,
    simulate,
    verify,
)

__version__: str = _core.__version__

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
    "format_verify",
    "monte_carlo",
    "se_plus",
    "simulate",
    "verify",
]


def se_plus(dim: int, dispersion: float, size: int = 1, seed: int = 0):
    """Samples of Soize's SE+ ensemble of random matrices (Appendix A of the paper).

    Returns a float64 array ``(size, dim, dim)`` of symmetric positive-definite matrices
    ``G = Lᵀ L`` with ``E[G] = I`` and dispersion ``δ = sqrt(E‖G - I‖²_F / dim)``
    (Eq. 29) equal to ``dispersion``, which must lie in ``[0, sqrt((dim+1)/(dim+5)))``.
    Sample ``s`` comes from stream ``s`` of ``seed`` (ChaCha8), so the first ``k`` samples do
    not depend on ``size``.
    """
    for name, value, lo in (("dim", dim, 1), ("size", size, 0), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise InvalidParameterError(f"{name}: must be an integer >= {lo}, got {value!r}")
    return _core.se_plus(dim, float(dispersion), size, seed)
