"""The ``drillopt`` command line: flags to config, JSON output, errors, plots.

The first part replaces the functions of ``drillopt.api`` / ``drillopt.verify`` and the module
``drillopt.study`` by fakes (no extension needed) to check the plumbing; the second part runs
the real engine on a 3 s simulation; the last re-renders a stored study with the engine's
import blocked.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import drillopt
from drillopt.cli import EXIT_STATUSES, METRIC_UNITS, main
from drillopt.config import Config

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: The metric keys of docs/architecture.md (the output may hold more).
DOCUMENTED_METRICS = {
    "rate_of_penetration",
    "stick_slip_factor",
    "von_mises_max",
    "stress_amplitude",
    "stress_mean",
    "fatigue_cycles",
    "fatigue_damage",
    "bit_speed_min",
    "bit_speed_max",
    "weight_on_bit_mean",
    "bounce_fraction",
    "stick_fraction",
    "drilled_length",
    "displacement_norm_integral",
    "wall_time_s",
}


def strict_json(text: str):
    """Parse exactly one JSON document; NaN / Infinity tokens are an error."""

    def no_constants(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=no_constants)


def test_documented_units_cover_metrics():
    assert DOCUMENTED_METRICS <= set(METRIC_UNITS)
    assert METRIC_UNITS["von_mises_max"] == "MPa"
    assert METRIC_UNITS["rate_of_penetration"] == "m/s"


# --------------------------------------------------------------------------------------------
# Fakes
# --------------------------------------------------------------------------------------------


def fake_metrics() -> dict[str, float]:
    m = {k: 1.0 for k in DOCUMENTED_METRICS}
    m["fatigue_damage"] = math.nan
    return m


@pytest.fixture
def fake_engine(monkeypatch):
    calls: dict[str, dict] = {}
    behaviour: dict[str, BaseException | None] = {"raise": None}

    def maybe_raise():
        if behaviour["raise"] is not None:
            raise behaviour["raise"]

    def simulate(rpm, wob, config=None):
        calls["simulate"] = {"rpm": rpm, "wob": wob, "config": config}
        maybe_raise()
        return types.SimpleNamespace(metrics=fake_metrics(), history={})

    def monte_carlo(rpm, wob, samples, seed, config=None, threads=None, progress=None, **kwargs):
        calls["monte_carlo"] = {
            "rpm": rpm,
            "wob": wob,
            "samples": samples,
            "seed": seed,
            "config": config,
            "threads": threads,
            **kwargs,
        }
        maybe_raise()
        if progress is not None:
            progress(1)
            progress(samples)
        metrics = {k: np.arange(samples, dtype=float) for k in DOCUMENTED_METRICS}
        metrics["fatigue_damage"][0] = np.nan
        ok = np.ones(samples, dtype=bool)
        ok[0] = False
        summary = {
            "samples": samples,
            "failed": 1,
            "risk": 0.1,
            "confidence": 0.95,
            "J": {"value": np.float64(3.2e-3), "low": 3.1e-3, "high": np.nan},
            "quantiles": {"von_mises_max": {"level": 0.9, "value": 190.0, "low": 1, "high": 2}},
        }
        return types.SimpleNamespace(
            metrics=metrics,
            ok=ok,
            failures=[(0, seed, "diverged")],
            summary=summary,
            seed=np.uint64(seed),
            samples=samples,
            first=0,
        )

    def verify(rpm, wob, config=None):
        calls["verify"] = {"rpm": rpm, "wob": wob, "config": config}
        maybe_raise()
        return types.SimpleNamespace(ok=behaviour.get("verify_ok", True), rows=[])

    def format_verify(report):
        return "VERIFY REPORT ok=" + str(report.ok)

    api = importlib.import_module("drillopt.api")
    verify_module = importlib.import_module("drillopt.verify")  # drillopt.verify is the function
    monkeypatch.setattr(api, "simulate", simulate)
    monkeypatch.setattr(api, "monte_carlo", monte_carlo)
    monkeypatch.setattr(verify_module, "verify", verify)
    monkeypatch.setattr(verify_module, "format_verify", format_verify)
    return types.SimpleNamespace(calls=calls, behaviour=behaviour)


@pytest.fixture
def fake_study(monkeypatch):
    calls: dict[str, dict] = {}
    mod = types.ModuleType("drillopt.study")

    def run_study(**kwargs):
        calls["run_study"] = kwargs
        return "RESULT"

    def format_summary(result):
        return f"SUMMARY OF {result}"

    mod.run_study, mod.format_summary = run_study, format_summary
    monkeypatch.setitem(sys.modules, "drillopt.study", mod)
    report = types.ModuleType("drillopt.report")

    def write_report(result, out):
        calls["write_report"] = {"result": result, "out": out}
        return Path(out) / "report.md"

    report.write_report = write_report
    monkeypatch.setitem(sys.modules, "drillopt.report", report)
    return calls


# --------------------------------------------------------------------------------------------
# Plumbing (fakes, no extension needed)
# --------------------------------------------------------------------------------------------


def test_simulate_flags_reach_engine(fake_engine, capsys):
    argv = [
        "simulate", "--rpm", "90", "--wob", "105", "--preset", "paper",
        "--model", "full", "--basis", "clamped-top", "--axial-modes", "3",
        "--torsional-modes", "5", "--dt", "5e-4", "--cycles", "rainflow",
        "--set", "integration.duration=3", "--set", "limits.risk=0.05", "--json",
    ]  # fmt: skip
    assert main(argv) == 0
    call = fake_engine.calls["simulate"]
    assert call["rpm"] == 90.0 and call["wob"] == 105.0  # kN passed through
    cfg: Config = call["config"]
    assert cfg.model.kind == "full" and cfg.model.basis == "clamped-top"
    assert (cfg.model.axial_modes, cfg.model.torsional_modes) == (3, 5)
    assert cfg.integration.time_step == 5e-4
    assert cfg.integration.duration == 3.0
    assert cfg.fatigue.cycles == "rainflow"
    assert cfg.limits.risk == 0.05
    assert cfg.string == Config.paper().string
    out = strict_json(capsys.readouterr().out)
    assert set(out) == DOCUMENTED_METRICS
    assert out["fatigue_damage"] is None  # NaN -> null


def test_simulate_default_preset(fake_engine, capsys):
    assert main(["simulate", "--rpm", "100", "--wob", "100"]) == 0
    assert fake_engine.calls["simulate"]["config"] == Config.default()
    out = capsys.readouterr().out
    assert "rate_of_penetration" in out and "m/s" in out and "MPa" in out


def test_simulate_config_file_and_preset_flag(fake_engine, short_toml):
    assert main(["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml)]) == 0
    cfg = fake_engine.calls["simulate"]["config"]
    assert cfg.integration.duration == 3.0 and cfg.model == Config.default().model
    argv = ["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml)]
    assert main([*argv, "--preset", "paper"]) == 0
    cfg = fake_engine.calls["simulate"]["config"]
    assert cfg.integration.duration == 3.0 and cfg.model == Config.paper().model


def test_mc_json_shape(fake_engine, capsys):
    argv = ["mc", "--rpm", "100", "--wob", "95", "--samples", "4", "--seed", "7"]
    assert main([*argv, "--threads", "2", "--json"]) == 0
    call = fake_engine.calls["monte_carlo"]
    assert (call["samples"], call["seed"], call["threads"], call["wob"]) == (4, 7, 2, 95.0)
    captured = capsys.readouterr()
    out = strict_json(captured.out)
    assert set(out) == {"samples", "seed", "metrics", "summary"}
    assert out["samples"] == 4 and out["seed"] == 7
    assert set(out["metrics"]) == DOCUMENTED_METRICS
    assert out["metrics"]["fatigue_damage"] == [None, 1.0, 2.0, 3.0]
    assert out["summary"]["J"] == {"value": 3.2e-3, "low": 3.1e-3, "high": None}
    assert "realization failed" in captured.err


def test_mc_defaults_from_config(fake_engine, capsys):
    assert main(["mc", "--rpm", "100", "--wob", "100", "--set", "study.samples=3"]) == 0
    call = fake_engine.calls["monte_carlo"]
    assert call["samples"] == 3 and call["seed"] == Config.default().study.seed
    assert call["threads"] is None
    out = capsys.readouterr().out
    assert "J = E[rate_of_penetration]" in out and "0.9 quantile of von_mises_max" in out


def test_verify_prints_report(fake_engine, capsys):
    assert main(["verify"]) == 0
    assert fake_engine.calls["verify"]["rpm"] == 100.0
    assert fake_engine.calls["verify"]["wob"] == 100.0
    assert "VERIFY REPORT" in capsys.readouterr().out
    fake_engine.behaviour["verify_ok"] = False
    assert main(["verify", "--rpm", "80", "--wob", "90", "--model", "full"]) == 1
    assert fake_engine.calls["verify"]["config"].model.kind == "full"


def test_optimize_passes_arguments(fake_study, capsys, tmp_path):
    argv = [
        "optimize", "--preset", "paper", "--samples", "20", "--seed", "5",
        "--out", str(tmp_path / "o"), "--refine", "2", "--deterministic-only",
        "--threads", "2", "--scheduler", "tcp://127.0.0.1:8786",
    ]  # fmt: skip
    assert main(argv) == 0
    kw = fake_study["run_study"]
    assert Path(kw["out"]) == tmp_path / "o"
    assert kw["deterministic_only"] is True and kw["progress"] is True
    assert kw["threads"] == 2 and kw["scheduler"] == "tcp://127.0.0.1:8786"
    cfg = kw["config"]
    assert cfg.study.samples == 20 and cfg.study.seed == 5 and cfg.study.refine == 2
    assert cfg.model == Config.paper().model
    out = capsys.readouterr().out
    assert "SUMMARY OF RESULT" in out and "report.md" in out
    assert fake_study["write_report"] == {"result": "RESULT", "out": tmp_path / "o"}


def test_max_samples_flags(fake_study, capsys):
    # below --samples: a usage error (status 2) naming both flags, before anything runs
    assert main(["optimize", "--samples", "100", "--max-samples", "50"]) == 2
    err = capsys.readouterr().err
    assert "--max-samples" in err and "--samples" in err
    assert "run_study" not in fake_study
    assert main(["optimize", "--samples", "40", "--max-samples", "320"]) == 0
    st = fake_study["run_study"]["config"].study
    assert (st.samples, st.max_samples) == (40, 320)
    assert main(["optimize", "--max-samples", "0"]) == 0
    assert fake_study["run_study"]["config"].study.max_samples == 0
    # a --samples above the preset's maximum raises the maximum (and says so)
    assert main(["optimize", "--samples", "1000"]) == 0
    assert fake_study["run_study"]["config"].study.max_samples == 1000
    assert "raised to --samples" in capsys.readouterr().err
    assert main(["mc", "--rpm", "100", "--wob", "100", "--samples", "8", "--max-samples",
                 "4"]) == 2  # fmt: skip
    assert "--max-samples" in capsys.readouterr().err


def test_envelope_flags(monkeypatch, capsys, tmp_path):
    calls = {}
    mod = types.ModuleType("drillopt.study.envelope")

    def run_envelope(cfg, out, **kw):
        calls["run"] = (cfg, out, kw)
        return "ENV"

    mod.run_envelope = run_envelope
    mod.format_envelope = lambda r: f"TABLE OF {r}"
    mod.write_envelope_report = lambda r, out, study=None: Path(out) / "report.md"
    monkeypatch.setitem(sys.modules, "drillopt.study.envelope", mod)
    argv = ["envelope", "--out", str(tmp_path / "e"), "--samples", "20", "--max-samples", "80",
            "--refine", "1", "--set", "envelope.rpm=[100, 110]"]  # fmt: skip
    assert main(argv) == 0
    cfg, out, kw = calls["run"]
    assert (cfg.envelope.samples, cfg.envelope.max_samples, cfg.envelope.refine) == (20, 80, 1)
    assert cfg.envelope.rpm == (100.0, 110.0) and Path(out) == tmp_path / "e"
    assert "TABLE OF ENV" in capsys.readouterr().out
    assert main(["envelope", "--samples", "100", "--max-samples", "10"]) == 2


def test_optimize_chunk_size(fake_study, capsys):
    assert main(["optimize", "--scheduler", "tcp://h:8786", "--chunk-size", "10"]) == 0
    assert fake_study["run_study"]["chunk_size"] == 10
    assert main(["optimize"]) == 0
    assert fake_study["run_study"]["chunk_size"] is None
    assert main(["optimize", "--chunk-size", "0"]) == 2
    assert "--chunk-size" in capsys.readouterr().err


def test_optimize_defaults(fake_study):
    assert main(["optimize"]) == 0
    kw = fake_study["run_study"]
    assert str(kw["out"]) == "drillopt-out"
    assert kw["config"].study.samples == Config.default().study.samples
    assert kw["config"].study.max_samples == Config.default().study.max_samples
    assert kw["deterministic_only"] is False and kw["scheduler"] is None


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (ValueError("integration.time_step must be > 0"), 2),
        (drillopt.InvalidParameterError("integration.time_step: must be > 0"), 2),
        (drillopt.ConvergenceError("Newton did not converge at t = 1.2 s"), 3),
        (drillopt.NumericalError("eigen decomposition failed"), 4),
        (ImportError("no engine", name="drillopt._core"), 1),
        (KeyboardInterrupt(), 130),
    ],
)
def test_engine_errors_exit_codes(fake_engine, capsys, error, code):
    fake_engine.behaviour["raise"] = error
    assert main(["simulate", "--rpm", "100", "--wob", "100"]) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code in EXIT_STATUSES
    if code != 130:
        assert str(error) in err


def test_help_documents_exit_statuses(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "exit statuses" in out
    for code in EXIT_STATUSES:
        assert f"  {code} " in out


def test_unexpected_errors_propagate(fake_engine):
    fake_engine.behaviour["raise"] = RuntimeError("bug")
    with pytest.raises(RuntimeError):
        main(["simulate", "--rpm", "100", "--wob", "100"])


# --------------------------------------------------------------------------------------------
# Bad input (no extension needed: rejected before the engine runs)
# --------------------------------------------------------------------------------------------


def run_bad(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    return err


def test_unknown_key_in_config_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[integration]\ndurration = 3.0\n")
    err = run_bad(["simulate", "--rpm", "100", "--wob", "100", "--config", str(path)], capsys)
    assert "integration.durration" in err and "window_start" in err


def test_wrong_type_in_set(capsys):
    err = run_bad(
        ["simulate", "--rpm", "100", "--wob", "100", "--set", "integration.duration=long"], capsys
    )
    assert "integration.duration" in err and "number" in err


def test_unknown_key_in_set(capsys):
    err = run_bad(["mc", "--rpm", "100", "--wob", "100", "--set", "model.modes=3"], capsys)
    assert "model.modes" in err


def test_malformed_set(capsys):
    err = run_bad(["simulate", "--rpm", "100", "--wob", "100", "--set", "duration"], capsys)
    assert "--set" in err


def test_python_side_range_error(capsys):
    err = run_bad(["optimize", "--set", "limits.risk=1.5"], capsys)
    assert "limits.risk" in err and "< 1.0" in err


@pytest.mark.parametrize(
    ("flag", "value", "expected"),
    [
        ("--rpm", "-5", "rpm: must be in (0, 1000] rev/min"),
        ("--wob", "-1", "wob: must be in [0, 10000] kN"),
        ("--wob", "1e6", "wob: must be in [0, 10000] kN"),  # a weight in N by mistake
        ("--rpm", "nan", "rpm: must be in"),
    ],
)
def test_bad_operating_point(capsys, flag, value, expected):
    """The CLI's operating-point check is the API's (drillopt.check_operating_point)."""
    argv = {"--rpm": "100", "--wob": "100"}
    argv[flag] = value
    for cmd in ("simulate", "mc", "verify"):
        err = run_bad([cmd, "--rpm", argv["--rpm"], "--wob", argv["--wob"]], capsys)
        assert expected in err
    with pytest.raises(drillopt.InvalidParameterError) as info:
        drillopt.check_operating_point(float(argv["--rpm"]), float(argv["--wob"]))
    assert expected in str(info.value)


def test_negative_axial_modes_message(capsys):
    err = run_bad(["simulate", "--rpm", "100", "--wob", "100", "--axial-modes", "-3"], capsys)
    assert "model.axial_modes: must be an integer >= 0, got -3" in err
    assert "line" not in err and "column" not in err


def test_bad_samples(capsys):
    err = run_bad(["mc", "--rpm", "100", "--wob", "100", "--samples", "0"], capsys)
    assert "samples: must be an integer >= 1" in err


def test_missing_config_file(tmp_path, capsys):
    missing = str(tmp_path / "nope.toml")
    err = run_bad(["simulate", "--rpm", "100", "--wob", "100", "--config", missing], capsys)
    assert "nope.toml" in err


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--rpm", "100"],  # missing --wob
        ["simulate", "--rpm", "100", "--wob", "100", "--preset", "fast"],
        ["simulate", "--rpm", "100", "--wob", "100", "--model", "half"],
        ["frobnicate"],
    ],
)
def test_usage_errors(capsys, argv):
    assert main(argv) == 2
    assert "usage" in capsys.readouterr().err


def test_help_exits_zero(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for cmd in ("simulate", "mc", "verify", "optimize"):
        assert cmd in out


def test_python_dash_m():
    proc = subprocess.run(
        [sys.executable, "-m", "drillopt", "simulate", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert "--rpm" in proc.stdout and "--json" in proc.stdout


# --------------------------------------------------------------------------------------------
# Real engine, 3 s simulations
# --------------------------------------------------------------------------------------------


def test_simulate_json_real(core, short_toml, capsys):
    argv = ["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml), "--json"]
    assert main(argv) == 0
    out = strict_json(capsys.readouterr().out)
    assert isinstance(out, dict)
    assert DOCUMENTED_METRICS <= set(out), DOCUMENTED_METRICS - set(out)
    for key, value in out.items():
        assert value is None or isinstance(value, (int, float)), key
    assert out["rate_of_penetration"] > 0
    assert out["wall_time_s"] > 0
    assert out["bit_speed_min"] <= out["bit_speed_max"]


def test_simulate_table_real(core, short_toml, capsys):
    argv = ["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    for key in ("rate_of_penetration", "von_mises_max", "fatigue_damage"):
        assert key in out
    assert "m/s" in out and "MPa" in out and "rad/s" in out


def test_simulate_plot_real(core, short_toml, tmp_path, capsys):
    out_dir = tmp_path / "figs"
    argv = ["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml)]
    assert main([*argv, "--plot", str(out_dir), "--json"]) == 0
    strict_json(capsys.readouterr().out)  # --plot does not pollute the JSON on stdout
    names = sorted(p.name for p in out_dir.glob("*.png"))
    assert names == [
        "fig03_bit_displacement.png",
        "fig04_bit_speed.png",
        "fig05_force_on_bit.png",
        "fig06_von_mises.png",
    ]
    for p in out_dir.glob("*.png"):
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000, p.name


def test_mc_json_real(core, short_toml, capsys):
    argv = ["mc", "--rpm", "100", "--wob", "100", "--samples", "3", "--seed", "11"]
    assert main([*argv, "--threads", "2", "--config", str(short_toml), "--json"]) == 0
    out = strict_json(capsys.readouterr().out)
    assert set(out) == {"samples", "seed", "metrics", "summary"}
    assert out["samples"] == 3 and out["seed"] == 11
    assert DOCUMENTED_METRICS <= set(out["metrics"])
    for key, values in out["metrics"].items():
        assert len(values) == 3, key
    assert "J" in out["summary"] and "quantiles" in out["summary"]


def test_mc_plot_real(core, short_toml, tmp_path, capsys):
    out_dir = tmp_path / "mc"
    argv = ["mc", "--rpm", "100", "--wob", "100", "--samples", "4", "--seed", "1"]
    assert main([*argv, "--config", str(short_toml), "--plot", str(out_dir)]) == 0
    names = {p.name for p in out_dir.glob("*.png")}
    assert {"fig11_convergence.png", "fig12_bit_speed_realizations.png"} <= names
    assert "mc_histograms.png" in names
    assert all(p.stat().st_size > 5000 for p in out_dir.glob("*.png"))


def test_engine_rejects_bad_value_real(core, short_toml, capsys):
    argv = ["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml)]
    err = run_bad([*argv, "--dt=-1e-3"], capsys)
    assert "time_step" in err


def test_engine_rejects_window_real(core, short_toml, capsys):
    argv = ["simulate", "--rpm", "100", "--wob", "100", "--config", str(short_toml)]
    err = run_bad([*argv, "--set", "integration.window_end=5"], capsys)
    assert "window_end" in err or "duration" in err


def test_real_metrics_have_documented_units(core, short_config):
    result = drillopt.simulate(100, 100, short_config)
    assert set(result.metrics) == set(METRIC_UNITS)


# --------------------------------------------------------------------------------------------
# drillopt report: a stored study re-rendered without the engine
# --------------------------------------------------------------------------------------------

#: The program (``main()`` reads sys.argv, as the console script does) without the engine.
_BLOCKED = (
    "import sys; sys.modules['drillopt._core'] = None; "
    "from drillopt.cli import main; sys.exit(main())"
)


def test_report_without_engine(small_study, tmp_path):
    out = tmp_path / "study"
    shutil.copytree(small_study, out)
    (out / "report.md").unlink()
    shutil.rmtree(out / "figures")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, "-c", _BLOCKED, "report", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert "report.md" in proc.stdout
    text = (out / "report.md").read_text()
    assert text.startswith("# drillopt study report")
    for name in ("fig07_J_deterministic.png", "fig16_feasibility_robust.png"):
        assert (out / "figures" / name).read_bytes().startswith(PNG_MAGIC), name
    # everything written before the program's exit (which skips the cycle search): the
    # stamp, written last, says the figures are those of this summary
    assert json.loads((out / "figures" / ".stamp.json").read_text())["summary"]
    # the compiled engine really was blocked: a command that computes says so, with status 1
    proc = subprocess.run(
        [sys.executable, "-c", _BLOCKED, "simulate", "--rpm", "100", "--wob", "100"],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert proc.returncode == 1, proc.stderr
    assert "drillopt._core" in proc.stderr and "Traceback" not in proc.stderr


def test_report_redraws_a_deleted_figure(small_study, tmp_path, capsys):
    out = tmp_path / "study"
    shutil.copytree(small_study, out)
    assert main(["report", str(out)]) == 0  # up to date: nothing redrawn
    fig = out / "figures" / "fig07_J_deterministic.png"
    fig.unlink()
    assert main(["report", str(out)]) == 0
    assert fig.read_bytes().startswith(PNG_MAGIC)


def test_report_of_a_directory_without_study(tmp_path, capsys):
    err = run_bad(["report", str(tmp_path)], capsys)
    assert "study.nc" in err
