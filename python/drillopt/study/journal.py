"""An append-only journal of computed results: one file, crash-safe, fast to reopen.

Every finished piece of work (a deterministic run, a chunk of Monte Carlo realizations) is
appended as one *record*: a small JSON header and the raw bytes of its numpy arrays, framed
by a magic number, the lengths and a CRC-32. A record is written with one ``write`` and
flushed to disk (``fsync``) before the work counts as done, so an interruption (Ctrl-C,
``kill -9``, a power cut) loses at most the record being written: on the next open, a torn
or corrupt tail is detected by its length or checksum and cut off, and every record before
it is read back. Reading the whole journal is one sequential read of one file, whatever the
number of design points.

Frame layout (little endian)::

    b"DRJ1" | u32 header length | u64 payload length | u32 crc32(header + payload)
    header: UTF-8 JSON {"meta": {...}, "arrays": [[name, dtype, length], ...]}
    payload: the arrays' bytes, one after the other, in the header's order
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Journal", "Record"]

_MAGIC = b"DRJ1"
_FRAME = struct.Struct("<4sIQI")
#: dtypes allowed in a record (their numpy string, stored in the header).
_DTYPES = {"<f8", "|i1", "<i8", "|b1"}


class Record(dict):
    """One journal entry: the ``meta`` mapping plus ``arrays`` (``{name: ndarray}``)."""

    @property
    def meta(self) -> dict[str, Any]:
        return self["meta"]

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        return self["arrays"]


def _encode(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> bytes:
    parts: list[bytes] = []
    spec: list[list[Any]] = []
    for name, arr in arrays.items():
        a = np.ascontiguousarray(arr)
        if a.dtype == np.bool_:
            a = a.astype(np.int8)
        dt = a.dtype.newbyteorder("<") if a.dtype.byteorder == ">" else a.dtype
        a = a.astype(dt, copy=False)
        if dt.str not in _DTYPES or a.ndim != 1:
            raise ValueError(f"journal array {name!r}: 1-D {sorted(_DTYPES)} only, got {a.dtype}")
        spec.append([name, dt.str, int(a.size)])
        parts.append(a.tobytes())
    header = json.dumps({"meta": meta, "arrays": spec}, separators=(",", ":")).encode()
    payload = b"".join(parts)
    crc = zlib.crc32(payload, zlib.crc32(header))
    return _FRAME.pack(_MAGIC, len(header), len(payload), crc) + header + payload


def _decode(header: bytes, payload: bytes) -> Record:
    h = json.loads(header.decode())
    arrays: dict[str, np.ndarray] = {}
    offset = 0
    for name, dtype, length in h["arrays"]:
        dt = np.dtype(dtype)
        n = dt.itemsize * int(length)
        arrays[name] = np.frombuffer(payload, dtype=dt, count=int(length), offset=offset).copy()
        offset += n
    return Record(meta=h["meta"], arrays=arrays)


class Journal:
    """The append-only record file at ``path`` (created on the first append)."""

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)

    def append(self, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray] | None = None):
        """Append one record and make it durable (flush + fsync) before returning."""
        frame = _encode(meta, arrays or {})
        with open(self.path, "ab") as fh:
            fh.write(frame)
            fh.flush()
            os.fsync(fh.fileno())

    def read(self, *, repair: bool = True) -> Iterator[Record]:
        """The records in the order they were appended.

        A torn or corrupt tail (an interrupted append) ends the iteration; with ``repair``
        the file is truncated there so that later appends follow the last good record.
        """
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        pos, good = 0, 0
        while pos < len(data):
            if len(data) - pos < _FRAME.size:
                break
            magic, hlen, plen, crc = _FRAME.unpack_from(data, pos)
            start = pos + _FRAME.size
            end = start + hlen + plen
            if magic != _MAGIC or end > len(data):
                break
            header = data[start : start + hlen]
            payload = data[start + hlen : end]
            if zlib.crc32(payload, zlib.crc32(header)) != crc:
                break
            yield _decode(header, payload)
            pos = good = end
        if good < len(data) and repair:
            with open(self.path, "r+b") as fh:
                fh.truncate(good)

    def size(self) -> int:
        """The file's size in bytes (0 if it does not exist): a cheap change marker."""
        try:
            return self.path.stat().st_size
        except FileNotFoundError:
            return 0
