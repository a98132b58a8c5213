"""Type stubs of the compiled engine ``drillopt._core`` (crates/drill-py).

Weight on bit is in newtons at this level and every quantity is SI (stresses in Pa).
The public API in :mod:`drillopt.engine` converts to the documented public units.
"""

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

__version__: str

class DrillError(Exception):
    """Base class of every error raised by the engine."""

class InvalidParameterError(DrillError, ValueError):
    """A parameter is outside its allowed range; the message names the field."""

class ConvergenceError(DrillError, ArithmeticError):
    """A time step did not converge (Newton on the bit velocities) or produced NaN."""

class NumericalError(DrillError, ArithmeticError):
    """A factorisation or eigen decomposition failed."""

def default_parameters() -> str:
    """The engine parameters of the paper (Appendix D, 4 + 7 + 2 modes) as a JSON object."""

def validate(params_json: str) -> None:
    """Parse and validate engine parameters; raise InvalidParameterError naming the field."""

def simulate(
    params_json: str, rpm: float, wob: float
) -> tuple[dict[str, float], dict[str, npt.NDArray[np.float64]]]:
    """One deterministic run at ``rpm`` (rev/min) and ``wob`` (N).

    Returns ``(metrics, history)``. Metrics are SI (stresses in Pa). History keys:
    ``time`` (s), ``bit_displacement`` (m, total), ``rate_of_penetration`` (m/s),
    ``bit_speed`` (rad/s), ``weight_on_bit`` (N, the bit force f_bit, negative in compression),
    ``torque_on_bit`` (N m), ``von_mises_stress`` (Pa).
    """

def monte_carlo(
    params_json: str,
    rpm: float,
    wob: float,
    first: int,
    count: int,
    seed: int,
    threads: int | None = None,
    progress: Callable[[int], None] | None = None,
    keep_bit_speed: int = 0,
) -> dict[str, object]:
    """Realizations ``first .. first + count`` of the stochastic model (rayon, GIL released).

    Returns ``{"metrics": {key: float64 array (count,)}, "ok": bool array (count,),
    "failed": [(index, message), ...], "time": array (nt,), "bit_speed": array (k, nt)}``
    where ``bit_speed`` holds the decimated bit speed of the first ``keep_bit_speed``
    realizations of the chunk. ``progress(done)`` is called from the calling thread about
    every 0.1 s. Ctrl-C cancels within a second and raises KeyboardInterrupt.
    """

def se_plus(dim: int, dispersion: float, size: int, seed: int) -> npt.NDArray[np.float64]:
    """``size`` samples (size, dim, dim) of the SE+ germ of Soize (Appendix A)."""

def modes(params_json: str, wob: float) -> dict[str, npt.NDArray[np.float64]]:
    """Natural frequencies (Hz) of the prestressed string at ``wob`` (N).

    Keys: ``free_free_axial``, ``free_free_torsional``, ``clamped_top_torsional`` (rigid modes
    included, first), each for all the DOFs of that field.
    """

def static_displacement(params_json: str, wob: float) -> npt.NDArray[np.float64]:
    """The prestressed state u_S (Eq. 22) as an array (nodes, 2) of (u in m, theta in rad)."""

def rainflow_cycles(
    series: npt.ArrayLike,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Rainflow cycles (ASTM E1049-85) of ``series``: ``(ranges, means, counts)``.

    Counts are 1 (full cycle) or 0.5 (half cycle of the residue).
    """
