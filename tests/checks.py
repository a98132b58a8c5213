"""Check values and helpers shared by the test modules (imported as ``checks``)."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest

import drillopt
from drillopt.config import Config

RPM, WOB_KN = 100.0, 100.0
FC = WOB_KN * 1e3  # N

# SPEC section 7 check values (full-order model, 100 RPM, 100 kN), computed independently
SPEC_METRICS = {
    "rate_of_penetration": 3.236e-3,  # m/s
    "stick_slip_factor": 0.921,
    "von_mises_max": 187.1,  # MPa
    "stress_amplitude": 57.4,  # MPa
    "stress_mean": 129.7,  # MPa
    "bit_speed_min": 0.954,  # rad/s
    "bit_speed_max": 23.11,  # rad/s
    "fatigue_cycles": 15.0,
    "fatigue_damage": 0.206,
    "weight_on_bit_mean": 99.98e3,  # N, positive in compression
}
SPEC_FREE_FREE_TORSIONAL = [0.838, 1.845, 2.926, 4.029, 5.132, 6.215, 7.225]  # Hz, elastic
SPEC_FREE_FREE_AXIAL = [0.0, 1.417, 3.018, 4.726, 6.471]  # Hz, rigid first
SPEC_CLAMPED_TOP_TORSIONAL = [0.398, 1.326, 2.381, 3.476, 4.581, 5.678, 6.735]  # Hz
SPEC_STATIC_BIT_DISPLACEMENT = 0.4572  # m


def full_config() -> Config:
    return Config.default().replace(**{"model.kind": "full"})


def analytic_static(cfg: Config, fc: float, x: np.ndarray) -> np.ndarray:
    """u_S(x) of the bar clamped at the top under its weight and the bit reaction f_c
    (K u_S = f_g + f_c; linear elements give the exact nodal values)."""
    s = cfg.string
    a_dp = math.pi / 4 * (s.pipe_outer_diameter**2 - s.inner_diameter**2)
    a_dc = math.pi / 4 * (s.collar_outer_diameter**2 - s.inner_diameter**2)
    rg, e = s.density * s.gravity, s.young_modulus
    l_dp, length = s.drill_pipe_length, s.drill_pipe_length + s.drill_collar_length
    n0 = rg * (a_dp * l_dp + a_dc * s.drill_collar_length) - fc  # tension at the top

    def pipe(y):
        return (n0 * y - rg * a_dp * y**2 / 2) / (e * a_dp)

    def collar(y):
        return pipe(l_dp) + (
            (rg * a_dc * length - fc) * (y - l_dp) - rg * a_dc * (y**2 - l_dp**2) / 2
        ) / (e * a_dc)

    return np.where(x <= l_dp, pipe(x), collar(x))


BAD_CONFIG = [
    ("string.drill_pipe_length", -1400.0),
    ("string.inner_diameter", 0.12),  # == pipe_outer_diameter
    ("string.inner_diameter", 0.13),
    ("string.elements", 0),
    ("model.torsional_modes", 121),  # > 120 elements
    ("integration.time_step", 0.0),
    ("integration.time_step", -1e-3),
    ("integration.window_end", 100.5),  # > duration
    ("uncertainty.bit_rock", 0.9),
]


#: Realizations asked for by the validation tests: far more than could run before a timeout.
HOURS_OF_WORK = 1_000_000


def raises_fast(fn, *names):
    """``fn()`` raises InvalidParameterError naming ``names`` before any computation.

    No timer decides this: the Monte Carlo calls below ask for 10^6 realizations (hours of
    work), so raising at all shows that the check came first. The bound is only a guard
    against a hang and is generous enough for a machine that is busy with something else.
    """
    t0 = time.perf_counter()
    with pytest.raises(drillopt.InvalidParameterError) as info:
        fn()
    elapsed = time.perf_counter() - t0
    assert elapsed < 60.0, f"validation after {elapsed:.2f} s"
    for name in names:
        assert name in str(info.value), (name, str(info.value))
    return info.value


def runs_without_xarray(statements: str) -> None:
    """Run ``statements`` in a fresh interpreter: they succeed and never import xarray."""
    code = f"import sys\n{statements}\nassert 'xarray' not in sys.modules, 'xarray imported'\n"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
