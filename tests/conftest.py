"""Shared fixtures: the compiled engine (skip if absent) and a short simulation config."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# the shared check values (tests/checks.py) import as `checks` (pytest runs in importlib mode)
sys.path.insert(0, str(Path(__file__).parent))

from drillopt.config import Config

#: A 3 s simulation with its metric window on (1, 3) s: fast enough for CLI and plot tests.
SHORT_INTEGRATION = {"duration": 3.0, "window_start": 1.0, "window_end": 3.0}

SHORT_TOML = """\
# short run for the tests: only these keys override the default preset
preset = "default"

[integration]
duration = 3.0
window_start = 1.0
window_end = 3.0
"""


@pytest.fixture(scope="session")
def core():
    """The compiled extension ``drillopt._core``; skips the test if it cannot be imported.

    Under CI (``CI=true``) a missing extension is an error, not a skip.
    """
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        try:
            import drillopt._core as core_module
        except ImportError as exc:
            pytest.fail(f"drillopt._core cannot be imported under CI: {exc}")
        return core_module
    return pytest.importorskip(
        "drillopt._core",
        reason="drillopt._core (the compiled engine) cannot be imported: build it with "
        "`maturin develop --release` or `pip install .`",
        exc_type=ImportError,
    )


@pytest.fixture
def short_config() -> Config:
    """The default preset with a 3 s simulation (window 1..3 s)."""
    return Config.default().replace({f"integration.{k}": v for k, v in SHORT_INTEGRATION.items()})


@pytest.fixture
def short_toml(tmp_path: Path) -> Path:
    """A partial TOML file giving the short simulation (keys override the default preset)."""
    path = tmp_path / "short.toml"
    path.write_text(SHORT_TOML, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def small_study(core, tmp_path_factory) -> Path:
    """A stored study made by the engine: a 2 x 2 grid, 4 realizations per point, 3 s runs,
    with its report (``drillopt optimize``'s output directory)."""
    from drillopt.report import write_report
    from drillopt.study import run_study

    out = tmp_path_factory.mktemp("small_study")
    cfg = Config.default().replace(
        {f"integration.{k}": v for k, v in SHORT_INTEGRATION.items()},
        study={"rpm": [90.0, 110.0], "wob": [95.0, 105.0], "samples": 4, "max_samples": 0},
    )
    result = run_study(config=cfg, out=out, samples=4, seed=1, progress=False)
    write_report(result, out)
    return out
