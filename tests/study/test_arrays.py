"""study.nc read without xarray (drillopt.study.arrays): the same values, dims and attributes
as xarray's, the same figures and report, and xarray for what it does not decode."""

from __future__ import annotations

import numpy as np
import pytest

from checks import runs_without_xarray
from drillopt.study import run_study
from drillopt.study.arrays import StudyArrays, UnsupportedEncoding, read_study_arrays


def _xr(out):
    import xarray as xr

    return xr.load_dataset(out / "study.nc", engine="h5netcdf")


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))


def _assert_like_xarray(arrays: StudyArrays, ds) -> None:
    assert set(arrays) == set(ds.variables)
    assert arrays.dims == dict(ds.sizes)
    for name in ds.variables:
        var, mine = ds[name], arrays[name]
        assert mine.dims == var.dims, name
        assert _same(mine.values, var.values), name
        assert mine.attrs.keys() == var.attrs.keys(), name
        for key, value in var.attrs.items():
            assert type(mine.attrs[key]) is type(value) and _same(mine.attrs[key], value)
    assert arrays.attrs.keys() == ds.attrs.keys()
    for key, value in ds.attrs.items():
        assert type(arrays.attrs[key]) is type(value) and arrays.attrs[key] == value, key


@pytest.fixture
def robust_study(tmp_path, fake_engine, small):
    out = tmp_path / "s"
    run_study(small(**{"limits.damage_max": 0.15}), out, progress=False)
    return out


def test_the_same_as_xarray(robust_study):
    arrays = read_study_arrays(robust_study)
    _assert_like_xarray(arrays, _xr(robust_study))
    assert read_study_arrays(robust_study / "study.nc").keys() == arrays.keys()


def test_the_same_as_xarray_deterministic_only(tmp_path, fake_engine, small):
    out = tmp_path / "d"
    run_study(small(), out, deterministic_only=True, progress=False)
    _assert_like_xarray(read_study_arrays(out), _xr(out))


def test_dataset_interface(robust_study):
    from drillopt.plot import study as plots

    arrays, ds = read_study_arrays(robust_study), _xr(robust_study)
    assert "J_robust" in arrays and "nothing" not in arrays
    assert plots.as_dataset(arrays) is arrays
    assert arrays.rpm is arrays["rpm"] and float(arrays.rpm[1]) == float(ds.rpm[1])
    assert float(arrays["limit_fatigue_damage"]) == float(ds["limit_fatigue_damage"])
    for model in ("full", "reduced"):
        mine = arrays["det_fatigue_damage"].sel(det_model=model)
        theirs = ds["det_fatigue_damage"].sel(det_model=model)
        assert mine.dims == theirs.dims and _same(mine.values, theirs.values)
    with pytest.raises(KeyError):
        arrays["det_fatigue_damage"].sel(det_model="banana")
    with pytest.raises(AttributeError):
        arrays.nothing  # noqa: B018


def test_unsupported_encodings_are_left_to_xarray(tmp_path, robust_study):
    import xarray as xr

    from drillopt.report import _dataset_of

    ds = _xr(robust_study)
    packed = ds.copy()
    packed["J_robust"].encoding.update(scale_factor=0.5, dtype="int16", _FillValue=-1)
    for name, other in (
        ("packed", packed),
        ("dates", ds.assign(when=("point", np.arange(ds.sizes["point"]).astype("M8[D]")))),
        ("flags", ds.assign(flag=("point", np.ones(ds.sizes["point"], bool)))),
    ):
        out = tmp_path / name
        out.mkdir()
        other.to_netcdf(out / "study.nc", engine="h5netcdf")
        with pytest.raises(UnsupportedEncoding):
            read_study_arrays(out)
        assert isinstance(_dataset_of(out), xr.Dataset), name


def test_the_same_report_as_from_xarray_without_importing_it(tmp_path, robust_study, monkeypatch):
    import shutil

    from drillopt import report

    other = tmp_path / "other"
    shutil.copytree(robust_study, other)
    runs_without_xarray(
        f"from drillopt.report import write_report\nwrite_report({str(robust_study)!r})"
    )
    monkeypatch.setattr(report, "_dataset_of", lambda result: _xr(result))
    report.write_report(other)
    text = (robust_study / "report.md").read_text()
    assert text.startswith("# drillopt study report")
    assert text == (other / "report.md").read_text()
    figures = sorted(p.name for p in (robust_study / "figures").iterdir())
    assert figures == sorted(p.name for p in (other / "figures").iterdir())
    assert len(figures) >= 13
    for name in figures:
        mine, theirs = (d / "figures" / name for d in (robust_study, other))
        assert mine.read_bytes() == theirs.read_bytes(), name
