"""The exception hierarchy of drillopt (pure Python: importable without the compiled engine).

Every error that drillopt raises on purpose is a :class:`DrillError`. The compiled engine
(:mod:`drillopt._core`) raises these same classes.

- :class:`InvalidParameterError` (also a ``ValueError``): a parameter or an argument is outside
  its allowed range or has the wrong type; the message names the field (``section.key``) and
  the allowed range. Raised before any long computation.
- :class:`ConvergenceError` (also an ``ArithmeticError``): a time step did not converge (the
  Newton iteration on the bit velocities) or the response became NaN or infinite.
- :class:`NumericalError` (also an ``ArithmeticError``): a factorisation or an eigen
  decomposition failed.
"""

from __future__ import annotations

__all__ = ["ConvergenceError", "DrillError", "InvalidParameterError", "NumericalError"]


class DrillError(Exception):
    """Base class of every error raised by drillopt."""


class InvalidParameterError(DrillError, ValueError):
    """A parameter is outside its allowed range; the message names the field."""


class ConvergenceError(DrillError, ArithmeticError):
    """A time step did not converge (Newton on the bit velocities) or produced NaN."""


class NumericalError(DrillError, ArithmeticError):
    """A factorisation or eigen decomposition failed."""
