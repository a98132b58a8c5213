"""Fixtures of the study tests: a fake engine that knows the study's models.

The fake engine follows the API of ``drillopt.api`` (``simulate``, ``monte_carlo``) and makes
every model of a study distinguishable, so that the decision rule can be tested without the
compiled extension:

- the full-order model is the truth; the reduced model overestimates the damage by
  ``REDUCED_BIAS(wob)`` (large at high weight on bit, as the real one);
- realization ``j`` draws its bit-rock noise from ``default_rng([seed, j, 0])`` and its
  structural noise from ``default_rng([seed, j, 1])`` (the same ``j`` gives the same bit-rock
  noise in every model: paired realizations, like the engine's substreams).
"""

from __future__ import annotations

import math
import sys
import types
from dataclasses import dataclass

import numpy as np
import pytest

from drillopt.config import Config

KEYS = (
    "rate_of_penetration",
    "stick_slip_factor",
    "von_mises_max",
    "stress_amplitude",
    "fatigue_damage",
    "fatigue_cycles",
    "bit_speed_min",
    "bit_speed_max",
    "wall_time_s",
)


def reduced_bias(wob: float) -> float:
    """Relative damage error of the fake reduced model."""
    return 0.6 if wob >= 110.0 else 0.02


def base_metrics(rpm: float, wob: float, cfg: Config) -> dict[str, float]:
    ss = 0.5 + (rpm - 80.0) / 100.0 + (wob - 90.0) / 100.0
    damage = 0.1 * ss**3 * (1.0 + (reduced_bias(wob) if cfg.model.kind == "reduced" else 0.0))
    return {
        "rate_of_penetration": 1e-3 * (1.0 + rpm / 100.0 + wob / 100.0),
        "stick_slip_factor": ss,
        "von_mises_max": 150.0 + wob / 2.0,
        "stress_amplitude": 50.0 + wob / 4.0,
        "fatigue_damage": damage,
        "fatigue_cycles": 15.0,
        "bit_speed_min": 1.0,
        "bit_speed_max": 20.0,
        "wall_time_s": 0.0,
    }


@dataclass
class Sim:
    metrics: dict
    history: dict


@dataclass
class MC:
    metrics: dict
    ok: np.ndarray
    failures: list
    summary: dict
    seed: int
    samples: int
    first: int


def make_fake_engine(fail_at=None, spread=0.02, structural=1.0):
    """The fake engine module; ``fail_at``: {(rpm, wob): [indices]} realizations that fail;
    ``structural``: scale of the structural noise and of the damage shift (per unit
    dispersion)."""
    mod = types.ModuleType("drillopt.api")
    calls = {"simulate": [], "monte_carlo": []}
    norm_calls: list[bool] = []  # the displacement_norm of each monte_carlo call
    fail_at = fail_at or {}

    def simulate(rpm, wob, config=None):
        cfg = config or Config.default()
        calls["simulate"].append((rpm, wob, cfg.model.kind))
        return Sim(base_metrics(rpm, wob, cfg), {})

    def monte_carlo(rpm, wob, samples, seed, config=None, threads=None, progress=None, first=0,
                    keep_bit_speed=0, displacement_norm=True):  # fmt: skip
        cfg = config or Config.default()
        u = cfg.uncertainty
        delta = u.mass + u.damping + u.stiffness
        calls["monte_carlo"].append((rpm, wob, cfg.model.kind, delta > 0, samples, seed, first))
        norm_calls.append(displacement_norm)
        base = base_metrics(rpm, wob, cfg)
        out = {k: np.empty(samples) for k in KEYS}
        ok = np.ones(samples, bool)
        failures = []
        bad = set(fail_at.get((rpm, wob), []))
        for i in range(samples):
            j = first + i
            g = np.random.default_rng([seed, j, 0]).normal(size=3)
            h = np.random.default_rng([seed, j, 1]).normal(size=3) * structural * delta
            if j in bad:
                ok[i] = False
                for k in KEYS:
                    out[k][i] = math.nan
                failures.append((j, seed, "ConvergenceError: Newton did not converge"))
                continue
            for k in KEYS:
                out[k][i] = base[k]
            out["rate_of_penetration"][i] *= 1 + spread * (g[0] + h[0])
            out["stick_slip_factor"][i] *= 1 + spread * (g[1] + h[1])
            out["von_mises_max"][i] *= 1 + spread * (g[2] + h[2])
            # the structural germs also move the damage's level (by `structural` x delta)
            out["fatigue_damage"][i] *= (1 + spread * (g[1] + h[1])) ** 3 * (1 + structural * delta)
        if callable(progress):
            progress(samples)
        return MC(out, ok, failures, {}, seed, samples, first)

    mod.simulate = simulate
    mod.monte_carlo = monte_carlo
    mod.calls = calls
    mod.norm_calls = norm_calls
    return mod


@pytest.fixture
def fake_engine(monkeypatch):
    mod = make_fake_engine()
    monkeypatch.setitem(sys.modules, "drillopt.api", mod)
    return mod


@pytest.fixture
def make_engine(monkeypatch):
    def install(**kw):
        mod = make_fake_engine(**kw)
        monkeypatch.setitem(sys.modules, "drillopt.api", mod)
        return mod

    return install


def small_config(**updates) -> Config:
    """A 2 x 2 study of the default preset: 40 samples (the 90 % quantile's CI then has both
    bounds), up to 160."""
    base = {
        "study.rpm": [100.0, 120.0],
        "study.wob": [100.0, 110.0],
        "study.samples": 40,
        "study.max_samples": 160,
        "study.seed": 7,
        "integration.duration": 4.0,
        "integration.window_start": 2.0,
        "integration.window_end": 4.0,
    }
    base.update(updates)
    return Config.default().replace(**base)


@pytest.fixture
def small():
    return small_config
