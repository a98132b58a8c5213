"""The engine's timing cases, shared by ``numba_baseline.py`` (its timing table) and ``ab.py``:
``key: (label, preset, Config overrides)``. Plain data, so that a child process can build
the case with the ``drillopt`` it imports."""

from __future__ import annotations

from typing import Any

CASES: dict[str, tuple[str, str, dict[str, Any]]] = {
    "13": ("paper 13 modes (free-free 4+7+2)", "paper", {}),
    "19": ("default 19 modes (clamped-top 6+12+1)", "default", {}),
    "91": (
        "91 modes (clamped-top 30+60+1)",
        "default",
        {"model.axial_modes": 30, "model.torsional_modes": 60},
    ),
    "full": (
        "full order (241 DOFs), random law only",
        "default",
        {
            "model.kind": "full",
            "uncertainty.mass": 0.0,
            "uncertainty.damping": 0.0,
            "uncertainty.stiffness": 0.0,
        },
    ),
}


def config(key: str) -> Any:
    """The ``drillopt.Config`` of case ``key``."""
    from drillopt import Config

    _, preset, over = CASES[key]
    return (Config.paper() if preset == "paper" else Config.default()).replace(**over)
