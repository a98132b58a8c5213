"""The scripts of ``benches/``: the A/B script runs against the installed engine (the numbers are
never asserted: only that each build is timed and the pairs are reported); the callgrind
script's table parsing and arithmetic on a table of the form ``callgrind_annotate`` prints."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

import drillopt

BENCHES = Path(__file__).resolve().parent.parent / "benches"


def _bench(name: str):
    """The script ``benches/<name>.py`` as a module."""
    spec = importlib.util.spec_from_file_location(f"drillopt_bench_{name}", BENCHES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _ab():
    return _bench("ab")


def test_ab_times_both_builds_in_pairs(core, tmp_path):
    ab = _ab()
    build = Path(drillopt.__file__).resolve().parent.parent
    out = tmp_path / "ab.json"
    assert ab.main([str(build), str(build), "--rounds", "2", "--samples", "2",
                    "--json", str(out)]) == 0  # fmt: skip
    res = json.loads(out.read_text())
    assert res["rounds"] == 2 and len(res["rows"]) == 2
    for row in res["rows"]:
        assert row["A"] > 0 and row["B"] > 0
        assert math.isclose(row["ratio"], row["A"] / row["B"])
    lo, hi = res["paired_ratio_quartiles"]
    assert lo <= res["paired_ratio_median"] <= hi


def test_ab_rejects_a_directory_without_the_package(tmp_path):
    ab = _ab()
    with pytest.raises(SystemExit, match="no drillopt package there"):
        ab.main([str(tmp_path), str(tmp_path)])
    with pytest.raises(SystemExit):
        ab.main([str(tmp_path), str(tmp_path), "--rounds", "0"])


def test_ab_runs_the_pairs_one_after_the_other_when_asked_or_on_one_core(core, monkeypatch):
    ab = _ab()
    build = Path(drillopt.__file__).resolve().parent.parent
    res = ab.compare(build, build, "19", 1, 1, 100.0, 100.0, 5, sequential=True)
    assert res["side_by_side"] is False and len(res["rows"]) == 1
    monkeypatch.setattr(ab, "_cores", lambda: [0])
    res = ab.compare(build, build, "19", 2, 1, 100.0, 100.0, 5)
    assert res["side_by_side"] is False
    assert [r["A"] > 0 and r["B"] > 0 for r in res["rows"]] == [True, True]


def _callgrind():
    return _bench("callgrind")


# two runs' function tables as callgrind_annotate --auto=no prints them (abridged): the
# engine's function inlines code from two files, one entry has no symbol.
_ANNOTATE = """\
--------------------------------------------------------------------------------
Ir
--------------------------------------------------------------------------------
{total} (100.0%)  PROGRAM TOTALS

--------------------------------------------------------------------------------
Ir                   file:function
--------------------------------------------------------------------------------
{a} ( 6.45%)  /build/Python/ceval.c:_PyEval_EvalFrameDefault'2 [/usr/lib/libpython3.11.so]
{b} ( 5.68%)  ???:0x000000000053fec0 [/x/drillopt/_core.abi3.so]
{c} ( 2.35%)  /rustc/abc/library/core/src/../../stdarch/crates/core_arch/src/x86/fma.rs:drill_core::kernels::blocks::advance_avx2 [/x/drillopt/_core.abi3.so]
{d} ( 1.00%)  /work/crates/drill-core/src/kernels/blocks.rs:drill_core::kernels::blocks::advance_avx2 [/x/drillopt/_core.abi3.so]
{e} ( 0.50%)  /work/src/spectral.rs:<alloc::vec::Vec<T> as core::iter::FromIterator<T>>::from_iter [/x/a.so]
"""  # noqa: E501


def test_callgrind_parses_the_table_and_sums_a_function_over_its_files():
    cg = _callgrind()
    text = _ANNOTATE.format(total="1,225,364,938", a="79,020,912", b="69,567,326",
                            c="28,740,196", d="1,000", e="7")  # fmt: skip
    total, per = cg.parse_annotate(text)
    assert total == 1_225_364_938
    assert per == {
        "_PyEval_EvalFrameDefault'2": 79_020_912,
        "???:0x000000000053fec0 [/x/drillopt/_core.abi3.so]": 69_567_326,
        "drill_core::kernels::blocks::advance_avx2": 28_741_196,
        "<alloc::vec::Vec<T> as core::iter::FromIterator<T>>::from_iter": 7,
    }
    with pytest.raises(ValueError, match="PROGRAM TOTALS"):
        cg.parse_annotate("Ir file:function\n12 ( 1.00%)  a.c:f\n")


def test_callgrind_takes_one_realization_as_the_difference_of_two_runs():
    cg = _callgrind()
    small = cg.parse_annotate(_ANNOTATE.format(total="1,000", a="500", b="100", c="50",
                                               d="0", e="9"))  # fmt: skip
    large = cg.parse_annotate(_ANNOTATE.format(total="1,900", a="520", b="380", c="550",
                                               d="100", e="9"))  # fmt: skip
    res = cg.per_realization(small, large, 2)
    assert res["total"] == 450.0
    # the functions whose cost grows with the realizations, the largest first; the
    # unchanged one is left out
    assert list(res["functions"].items()) == [
        ("drill_core::kernels::blocks::advance_avx2", 300.0),
        ("???:0x000000000053fec0 [/x/drillopt/_core.abi3.so]", 140.0),
        ("_PyEval_EvalFrameDefault'2", 10.0),
    ]
    with pytest.raises(ValueError, match="at least one realization"):
        cg.per_realization(small, large, 0)


def test_callgrind_rejects_bad_arguments_and_a_missing_valgrind(tmp_path, monkeypatch):
    cg = _callgrind()
    build = str(Path(drillopt.__file__).resolve().parent.parent)
    with pytest.raises(SystemExit, match="no drillopt package there"):
        cg.main([str(tmp_path)])
    with pytest.raises(SystemExit):
        cg.main([build, "--counts", "3", "3"])
    with pytest.raises(SystemExit):
        cg.main([build, "--counts", "0", "2"])
    monkeypatch.setattr(cg.shutil, "which", lambda name: None)
    with pytest.raises(SystemExit, match="valgrind and callgrind_annotate not found"):
        cg.main([build])
    # without addr2line an unnamed entry keeps its address
    entry = "???:0x10 [/x/a.so]"
    assert cg.name_addresses({entry: 1.0}) == {entry: 1.0}


def test_the_timed_children_get_one_blas_thread_and_the_build(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "8")
    monkeypatch.delenv("RAYON_NUM_THREADS", raising=False)
    ab = _ab()
    env = ab.child_env(tmp_path, ("RAYON_NUM_THREADS",))
    assert env["PYTHONPATH"] == str(tmp_path)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
        assert env[var] == "1", var
    # the engine's own threads are left alone unless asked
    assert "RAYON_NUM_THREADS" not in ab.child_env(tmp_path)


def test_the_report_bench_draws_the_figures_both_ways(small_study, tmp_path):
    import shutil

    study = _bench("study")
    d = tmp_path / "s"
    shutil.copytree(small_study, d)
    figures, plain = study._report_runs(d, 1, baseline=True)
    assert len(figures) == len(plain) == 1 and min(figures + plain) > 0
    assert (d / "report.md").exists() and len(list((d / "figures").glob("*.png"))) >= 10
    assert study._report_runs(d, 2, baseline=False)[1] == []
