"""Units of the public quantities (pure Python: importable without the compiled engine)."""

from __future__ import annotations

__all__ = ["HISTORY_UNITS", "METRIC_UNITS"]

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

#: Units of the history arrays of :class:`SimulationResult`.
HISTORY_UNITS: dict[str, str] = {
    "time": "s",
    "bit_displacement": "m",
    "rate_of_penetration": "m/s",
    "bit_speed": "rad/s",
    "weight_on_bit": "N",
    "torque_on_bit": "N m",
    "von_mises_stress": "Pa",
}
