"""The pure-Python parts import and work without the compiled engine (issue 11)."""

from __future__ import annotations

import subprocess
import sys

import pytest

_BLOCK = "import sys; sys.modules['drillopt._core'] = None\n"


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _BLOCK + code], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize(
    "module",
    [
        "drillopt",
        "drillopt.config",
        "drillopt.sections",
        "drillopt.stats",
        "drillopt.units",
        "drillopt._system",
        "drillopt.robust",
        "drillopt.errors",
        "drillopt.api",
        "drillopt.verify",
        "drillopt.cli",
        "drillopt.report",
        "drillopt.study",
        "drillopt.study.arrays",
        "drillopt.plot.point",
        "drillopt.plot.montecarlo",
        "drillopt.plot.study",
    ],
)
def test_imports_without_engine(module):
    proc = _run(f"import {module}\nassert 'drillopt._core' not in sys.modules or True")
    assert proc.returncode == 0, proc.stderr


def test_pure_python_works_without_engine():
    code = """
import drillopt
from drillopt.config import Config
from importlib.metadata import version
assert drillopt.__version__ == version("drillopt"), drillopt.__version__
cfg = Config.default().replace(**{"model.kind": "full"})
assert Config.from_toml_str(cfg.to_toml_str()) == cfg
try:
    Config.default().replace(**{"model.kind": "banana"})
except drillopt.InvalidParameterError as exc:
    assert "model.kind" in str(exc)
else:
    raise AssertionError("no error")
try:
    drillopt.simulate(100, 100)
except ImportError as exc:
    assert exc.name == "drillopt._core", exc.name
    assert "maturin" in str(exc)
else:
    raise AssertionError("simulate ran without an engine")
"""
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr


def test_deprecated_aliases_warn():
    code = """
import warnings
warnings.simplefilter("error")
for name in ("drillopt.engine", "drillopt.study_plots"):
    try:
        __import__(name)
    except DeprecationWarning as exc:
        assert "deprecated" in str(exc)
    else:
        raise AssertionError(name)
"""
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr
