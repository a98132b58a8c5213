"""Units and names of the public quantities (pure Python: importable without the engine).

Units are written as in the metric tables (``"-"`` for dimensionless); :func:`cf_units` gives
the CF-convention spelling used in the labelled datasets (``"1"`` for dimensionless).
"""

from __future__ import annotations

__all__ = ["HISTORY_LONG_NAMES", "HISTORY_UNITS", "METRIC_LONG_NAMES", "METRIC_UNITS", "cf_units"]

#: Public metric keys and their units.
METRIC_UNITS: dict[str, str] = {
    "rate_of_penetration": "m/s",
    "stick_slip_factor": "-",
    "von_mises_max": "MPa",
    "stress_amplitude": "MPa",
    "stress_mean": "MPa",
    "fatigue_cycles": "-",
    "fatigue_damage": "-",
    "bit_speed_min": "rad/s",
    "bit_speed_max": "rad/s",
    "weight_on_bit_mean": "N",
    "bounce_fraction": "-",
    "stick_fraction": "-",
    "drilled_length": "m",
    # the paper's conv(n_s) integrand ‖Ū‖² mixes m² (axial) and rad² (torsional DOFs)
    "displacement_norm_integral": "m^2 s + rad^2 s",
    "newton_iterations_max": "-",
    "wall_time_s": "s",
}

#: What each metric is (the paper's equation where there is one), for labels and datasets.
METRIC_LONG_NAMES: dict[str, str] = {
    "rate_of_penetration": "mean rate of penetration R over the metric window (Eq. 38)",
    "stick_slip_factor": "stick-slip factor of the bit speed (Eq. 45)",
    "von_mises_max": "maximum von Mises stress at x = 1400 m (Appendix B)",
    "stress_amplitude": "stress amplitude sigma_a (Appendix C)",
    "stress_mean": "mean stress sigma_m (Appendix C)",
    "fatigue_cycles": "number of stress cycles n of the Miner sum",
    "fatigue_damage": "fatigue damage extrapolated to p_r (Eq. 42)",
    "bit_speed_min": "minimum bit speed over the window",
    "bit_speed_max": "maximum bit speed over the window",
    "weight_on_bit_mean": "mean weight on bit over the window (compression > 0)",
    "bounce_fraction": "fraction of the window with the bit bouncing",
    "stick_fraction": "fraction of the window with the bit stuck (|omega_bit| < 0.1 rad/s)",
    "drilled_length": "drilled length p_d over the window",
    "displacement_norm_integral": "integral of the squared displacement norm (conv(n_s))",
    "newton_iterations_max": "largest number of Newton iterations in one time step",
    "wall_time_s": "wall-clock time of the run",
}

#: Units of the history arrays of :class:`drillopt.SimulationResult`.
HISTORY_UNITS: dict[str, str] = {
    "time": "s",
    "bit_displacement": "m",
    "rate_of_penetration": "m/s",
    "bit_speed": "rad/s",
    "weight_on_bit": "N",
    "torque_on_bit": "N m",
    "von_mises_stress": "Pa",
}

#: What each history array is.
HISTORY_LONG_NAMES: dict[str, str] = {
    "time": "time",
    "bit_displacement": "total axial displacement of the bit (downward > 0)",
    "rate_of_penetration": "axial velocity of the bit (instantaneous rate of penetration)",
    "bit_speed": "rotational speed of the bit omega_bit",
    "weight_on_bit": "bit force f_bit (negative in compression)",
    "torque_on_bit": "torque on bit t_bit",
    "von_mises_stress": "von Mises stress at x = 1400 m",
}


def cf_units(unit: str) -> str:
    """The CF (UDUNITS) spelling of a unit of this module: ``"1"`` for dimensionless, ``m2 s``
    for the displacement-norm integral (its torsional part is in rad2 s, rad being 1), else
    unchanged."""
    return {"-": "1", "": "1", "m^2 s + rad^2 s": "m2 s"}.get(unit, unit)
