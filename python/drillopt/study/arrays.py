"""study.nc read with h5py alone: every variable as a numpy array, without xarray.

``drillopt report DIR`` redraws the figures of a stored study, and ``drillopt envelope`` those
of its envelope.nc (the same layout). Importing xarray (with pandas) and opening the file
through its netCDF backend and CF decoding takes most of a second; the figures need only the
arrays. study.nc is netCDF-4 (HDF5) written by
:mod:`drillopt.study.dataset` through xarray with plain encodings (NaN fill values, UTF-8
strings, no packing, no dates), which this module decodes itself, to the same values, dims and
attributes as ``xarray.load_dataset(path, engine="h5netcdf")``. A file with any other encoding
raises :class:`UnsupportedEncoding` (the caller then opens it with xarray).

:class:`StudyArrays` offers the part of the :class:`xarray.Dataset` interface that the figures
use: ``"name" in ds``, ``ds["name"]`` and ``ds.name`` (a :class:`Variable` with ``.values``,
``.dims``, ``.attrs``, indexing and ``.sel(dim=label)``) and ``ds.attrs``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

__all__ = ["StudyArrays", "UnsupportedEncoding", "Variable", "load_arrays", "read_study_arrays"]

#: Attributes of the netCDF-4 / HDF5 dimension machinery, not user attributes (xarray hides
#: them too); ``_FillValue``, ``missing_value`` and ``coordinates`` are encodings in xarray.
_HIDDEN = frozenset(
    {
        "CLASS",
        "DIMENSION_LIST",
        "NAME",
        "REFERENCE_LIST",
        "_NCProperties",
        "_Netcdf4Coordinates",
        "_Netcdf4Dimid",
        "_nc3_strict",
        "_FillValue",
        "missing_value",
        "coordinates",
    }
)
#: Encodings that xarray would decode into other values (packing, dates, booleans).
_DECODED_BY_XARRAY = frozenset(
    {"scale_factor", "add_offset", "calendar", "dtype", "_Unsigned", "_Encoding"}
)
#: NAME of a netCDF dimension without a coordinate variable.
_PHONY_DIM = "This is a netCDF dimension but not a netCDF variable"


class UnsupportedEncoding(ValueError):
    """study.nc uses an encoding that only xarray decodes (open it with xarray)."""


class Variable:
    """One variable: ``values`` (numpy array), ``dims`` and ``attrs``, as in xarray."""

    __slots__ = ("_coords", "attrs", "dims", "values")

    def __init__(
        self,
        dims: tuple[str, ...],
        values: np.ndarray,
        attrs: dict[str, Any],
        coords: Mapping[str, np.ndarray],
    ) -> None:
        self.dims = dims
        self.values = values
        self.attrs = attrs
        self._coords = coords

    @property
    def shape(self) -> tuple[int, ...]:
        return self.values.shape

    def __len__(self) -> int:
        return len(self.values)

    def __getitem__(self, key: Any) -> Any:
        return self.values[key]

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        return np.asarray(self.values, dtype=dtype)

    def __float__(self) -> float:
        return float(self.values)

    def __int__(self) -> int:
        return int(self.values)

    def sel(self, **indexers: Any) -> Variable:
        """The values at one label of each dimension given (``v.sel(det_model="full")``)."""
        index: list[Any] = []
        dims: list[str] = []
        for dim in self.dims:
            if dim not in indexers:
                index.append(slice(None))
                dims.append(dim)
                continue
            labels = self._coords.get(dim)
            hits: list[int] = (
                [] if labels is None else np.flatnonzero(labels == indexers[dim]).tolist()
            )
            if len(hits) != 1:
                raise KeyError(f"{indexers[dim]!r} is not a label of dimension {dim!r}")
            index.append(int(hits[0]))
        unknown = set(indexers) - set(self.dims)
        if unknown:
            raise ValueError(f"dimensions {sorted(unknown)} do not exist (dims: {self.dims})")
        values = np.asarray(self.values[tuple(index)])
        return Variable(tuple(dims), values, self.attrs, self._coords)


class StudyArrays(Mapping[str, Variable]):
    """The variables of a study.nc by name (coordinates included) and its global ``attrs``."""

    def __init__(self, variables: dict[str, Variable], attrs: dict[str, Any]) -> None:
        self._variables = variables
        self.attrs = attrs

    def __getitem__(self, name: str) -> Variable:
        return self._variables[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._variables)

    def __len__(self) -> int:
        return len(self._variables)

    def __getattr__(self, name: str) -> Variable:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._variables[name]
        except KeyError:
            raise AttributeError(f"study.nc has no variable {name!r}") from None

    def __repr__(self) -> str:
        return f"<StudyArrays: {len(self)} variables, dims {self.dims}>"

    @property
    def dims(self) -> dict[str, int]:
        """``{dimension: size}``."""
        out: dict[str, int] = {}
        for v in self._variables.values():
            out.update(zip(v.dims, v.values.shape, strict=True))
        return out


def _attr_value(value: Any) -> Any:
    """An HDF5 attribute as xarray shows it: text as str, one-element arrays as scalars."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "SO":
            value = np.array([_attr_value(v) for v in value.ravel()]).reshape(value.shape)
        if value.ndim == 1 and value.size == 1:
            return value[0]
    return value


def _decode(name: str, raw: np.ndarray, fill: Any) -> np.ndarray:
    """The values of a variable after CF masking, as xarray decodes them."""
    kind = raw.dtype.kind
    if kind == "S":  # netCDF characters: xarray joins them along their last dimension
        raise UnsupportedEncoding(f"{name}: fixed-length characters")
    if kind == "O":  # variable-length UTF-8 strings
        if fill is not None:
            raise UnsupportedEncoding(f"{name}: a string variable with a fill value")
        flat = [v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in raw.ravel()]
        return np.array(flat, dtype=str).reshape(raw.shape)
    if fill is None:
        return raw
    fill = np.asarray(fill).ravel()
    if kind != "f" or fill.size != 1:
        raise UnsupportedEncoding(f"{name}: fill value {fill!r} on {raw.dtype} values")
    if np.isnan(fill[0]):
        return raw
    return np.where(raw == fill[0], np.nan, raw)


def read_study_arrays(path: str | os.PathLike[str]) -> StudyArrays:
    """Every variable of the study.nc at ``path`` (a file, or a study directory), in memory.

    Raises :class:`UnsupportedEncoding` if the file uses an encoding that only xarray
    decodes (packed or date values, booleans, groups, unlabelled dimensions).
    """
    import h5py

    with h5py.File(_file(path), "r") as f:
        dim_names: dict[int, str] = {}
        entries: list[tuple[str, Any, dict[str, Any], np.ndarray]] = []
        for name, obj in f.items():
            if not isinstance(obj, h5py.Dataset):
                raise UnsupportedEncoding(f"{name}: netCDF groups are not read without xarray")
            h5attrs = obj.attrs
            keys = set(h5attrs)
            if "_Netcdf4Dimid" in keys:
                dim_names[int(h5attrs["_Netcdf4Dimid"])] = name
                if "NAME" in keys and str(_attr_value(h5attrs["NAME"])).startswith(_PHONY_DIM):
                    continue  # a dimension without a coordinate variable
            if keys & _DECODED_BY_XARRAY:
                raise UnsupportedEncoding(f"{name}: {sorted(keys & _DECODED_BY_XARRAY)}")
            attrs = {k: _attr_value(h5attrs[k]) for k in h5attrs if k not in _HIDDEN}
            units = attrs.get("units")
            if isinstance(units, str) and " since " in units:
                raise UnsupportedEncoding(f"{name}: dates ({units!r})")
            ids = h5attrs["_Netcdf4Coordinates"] if "_Netcdf4Coordinates" in keys else None
            fills = [h5attrs[k] for k in ("_FillValue", "missing_value") if k in keys]
            if len(fills) > 1:
                raise UnsupportedEncoding(f"{name}: both _FillValue and missing_value")
            fill = fills[0] if fills else None
            entries.append((name, ids, attrs, _decode(name, np.asarray(obj[()]), fill)))
        coords: dict[str, np.ndarray] = {}
        variables: dict[str, Variable] = {}
        for name, ids, attrs, values in entries:
            if values.ndim == 0:
                dims: tuple[str, ...] = ()
            elif (
                ids is not None
                and len(ids) == values.ndim
                and all(int(i) in dim_names for i in ids)
            ):
                dims = tuple(dim_names[int(i)] for i in ids)
            elif values.ndim == 1 and name in dim_names.values():
                dims = (name,)
            else:
                raise UnsupportedEncoding(f"{name}: dimensions not labelled for netCDF-4")
            if dims == (name,):
                coords[name] = values
            variables[name] = Variable(dims, values, attrs, coords)
        attrs = {k: _attr_value(f.attrs[k]) for k in f.attrs if k not in _HIDDEN}
    return StudyArrays(variables, attrs)


def load_arrays(path: str | os.PathLike[str]) -> Any:
    """The variables of the netCDF file at ``path`` (a file, or a study directory): the
    :class:`StudyArrays` of :func:`read_study_arrays`, or, for a file with an encoding that
    only xarray decodes, the :class:`xarray.Dataset` of ``xarray.load_dataset`` (the figures
    draw from either)."""
    try:
        return read_study_arrays(path)
    except UnsupportedEncoding:
        import xarray as xr

        return xr.load_dataset(_file(path), engine="h5netcdf")


def _file(path: str | os.PathLike[str]) -> str:
    """``path``, or the study.nc inside it when it is a directory."""
    path = os.fspath(path)
    return os.path.join(path, "study.nc") if os.path.isdir(path) else path
