"""What a study holds at each design point: the deterministic runs and the Monte Carlo
realizations of each model, assembled from the journal's records.

Realization ``j`` of a model at a point depends only on the seed and ``j`` (docs/study.md), so
the realizations are a cache: a study that asks for ``N`` of them reuses the stored ones and
computes only the missing indices, and its result is the one of a fresh study with ``N``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["DetRun", "McSample", "PointData", "point_key"]


def point_key(rpm: float, wob: float) -> tuple[float, float]:
    """The design point's key: ``(rpm, wob)`` rounded to 9 decimals (RPM, kN)."""
    return (round(float(rpm), 9), round(float(wob), 9))


@dataclass
class DetRun:
    """A deterministic run: its metrics (public units) or the error that stopped it."""

    metrics: dict[str, float] | None
    error: str | None = None


@dataclass
class _Chunk:
    first: int
    metrics: dict[str, np.ndarray]
    ok: np.ndarray
    failures: list[tuple[int, int, str]]

    @property
    def count(self) -> int:
        return int(self.ok.size)


@dataclass
class McSample:
    """The stored realizations of one model at one point (any chunks, any order)."""

    chunks: dict[int, _Chunk] = field(default_factory=dict)

    def add(self, first: int, metrics: dict[str, np.ndarray], ok: np.ndarray, failures) -> None:
        """Store realizations ``first .. first + ok.size``; a chunk already held (the same
        ``first``) is kept if it is at least as long."""
        old = self.chunks.get(first)
        if old is not None and old.count >= ok.size:
            return
        self.chunks[first] = _Chunk(
            int(first),
            {k: np.asarray(v, dtype=np.float64) for k, v in metrics.items()},
            np.asarray(ok, dtype=bool),
            [tuple(f) for f in failures],  # type: ignore[misc]
        )

    def available(self) -> int:
        """How many realizations ``0 .. n`` are stored without a gap."""
        n = 0
        while True:
            best = None
            for c in self.chunks.values():
                if c.first <= n < c.first + c.count and (best is None or c.first + c.count > best):
                    best = c.first + c.count
            if best is None:
                return n
            n = best

    def missing(self, n: int) -> list[tuple[int, int]]:
        """The ranges ``(first, count)`` still to compute to hold realizations ``0 .. n``."""
        covered = np.zeros(n, dtype=bool)
        for c in self.chunks.values():
            covered[c.first : min(n, c.first + c.count)] = True
        out: list[tuple[int, int]] = []
        i = 0
        while i < n:
            if covered[i]:
                i += 1
                continue
            j = i
            while j < n and not covered[j]:
                j += 1
            out.append((i, j - i))
            i = j
        return out

    def take(self, n: int) -> tuple[dict[str, np.ndarray], np.ndarray, list[tuple[int, int, str]]]:
        """Realizations ``0 .. n`` (all stored): ``(metrics, ok, failures)``."""
        if self.available() < n:
            raise ValueError(f"only {self.available()} realizations stored, {n} asked")
        keys: list[str] = sorted({k for c in self.chunks.values() for k in c.metrics})
        metrics = {k: np.full(n, math.nan) for k in keys}
        ok = np.zeros(n, dtype=bool)
        failures: dict[int, tuple[int, int, str]] = {}
        for c in sorted(self.chunks.values(), key=lambda c: c.first):
            lo, hi = c.first, min(n, c.first + c.count)
            if hi <= lo:
                continue
            for k in keys:
                metrics[k][lo:hi] = c.metrics[k][: hi - lo]
            ok[lo:hi] = c.ok[: hi - lo]
            for f in c.failures:
                if lo <= f[0] < hi:
                    failures[f[0]] = f
        return metrics, ok, [failures[i] for i in sorted(failures)]


@dataclass
class PointData:
    """Everything stored at one design point (``wob`` in kN)."""

    rpm: float
    wob: float
    index: int  # position in the study order (grid row-major rpm, wob; then refinements)
    level: int  # 0 = initial grid, L = L-th refinement
    seed: int
    det: dict[str, DetRun] = field(default_factory=dict)
    mc: dict[str, McSample] = field(default_factory=dict)

    @property
    def key(self) -> tuple[float, float]:
        return point_key(self.rpm, self.wob)

    def sample(self, model: str) -> McSample:
        return self.mc.setdefault(model, McSample())

    def describe(self) -> dict[str, Any]:
        return {"rpm": self.rpm, "wob": self.wob, "index": self.index, "level": self.level}
