"""A study's store on disk: its identity, its journal of results, and the files made from them.

::

    out/
      study.json     identity: format, fingerprint of the configuration, seed, the config
      journal.drj    every finished run and chunk of realizations (append-only, crash-safe,
                     drillopt.study.journal)
      config.toml    the complete configuration of the last run
      summary.json   optima, per-point results, certificates (strict JSON)
      study.nc       the labelled dataset of every point (xarray/netCDF, CF units)
      report.md, figures/    written by drillopt.report

The identity leaves out ``study.samples``, ``study.max_samples`` and ``study.refine``: a study
may grow (more realizations, more refinement levels) and reuses what it holds, since
realization ``j`` depends only on the seed and ``j``. Any other change of the configuration is
refused: results are never mixed.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from drillopt.config import Config
from drillopt.errors import InvalidParameterError

from .journal import Journal
from .state import DetRun, McSample, point_key

__all__ = [
    "FORMAT_VERSION",
    "Store",
    "StoreError",
    "atomic_write_text",
    "drillopt_version",
    "identity_fingerprint",
    "strict_json",
]

#: Store format version (study.json ``format_version``); version 1 kept one netCDF per point.
FORMAT_VERSION = 2

STUDY_JSON = "study.json"
JOURNAL = "journal.drj"
CONFIG_TOML = "config.toml"
SUMMARY_JSON = "summary.json"
STUDY_NC = "study.nc"
_LOCK = ".lock"

#: Keys of the configuration a study may change between runs of the same store.
GROWABLE = ("study.samples", "study.max_samples", "study.refine")
#: Sections that do not enter a store's identity: ``[envelope]`` only chooses which points and
#: realizations are computed (an envelope copies its grid and sample sizes into ``[study]``).
UNSTORED_SECTIONS = ("envelope",)


class StoreError(InvalidParameterError):
    """The output directory holds something else than this study (never overwritten)."""


def drillopt_version() -> str:
    """The installed drillopt version ("unknown" in a bare source tree)."""
    try:
        from importlib.metadata import version

        return version("drillopt")
    except Exception:
        return "unknown"


def identity_fingerprint(config: Config) -> str:
    """sha256 of the configuration without the keys a study may grow (:data:`GROWABLE`) and
    the sections that choose what is computed, not what a realization gives
    (:data:`UNSTORED_SECTIONS`)."""
    base = Config.preset("paper")
    keys = {k: getattr(base.study, k.split(".")[1]) for k in GROWABLE}
    for sec in UNSTORED_SECTIONS:
        section = getattr(base, sec)
        keys.update({f"{sec}.{f.name}": getattr(section, f.name) for f in fields(section)})
    return config.replace(**keys).fingerprint()


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def strict_json(obj: Any) -> Any:
    """Plain JSON data: numpy scalars and arrays to Python, NaN and infinities to None."""
    if isinstance(obj, Mapping):
        return {str(k): strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (str, bool)) or obj is None:
        return obj
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist())
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return str(obj)


class Store:
    """An opened study directory: identity checked, journal read, ``out/.lock`` held."""

    def __init__(self, out: Path, config: Config, version: str):
        self.out = out
        self.config = config
        self.version = version
        self.fingerprint = identity_fingerprint(config)
        self.journal = Journal(out / JOURNAL)
        self.det: dict[tuple[float, float], dict[str, DetRun]] = {}
        self.mc: dict[tuple[float, float], dict[str, McSample]] = {}
        self.kernels: set[str] = set()
        self.appended = 0
        # (key, kind, model) -> (model fingerprint, seed) of the stored results
        self._made_by: dict[tuple[Any, str, str], tuple[str, str]] = {}
        self._lock_fh = None

    # -- opening ---------------------------------------------------------------------------

    @classmethod
    def open(cls, out: str | os.PathLike[str], config: Config, version: str) -> Store:
        """Open (or create) the store of ``config`` at ``out``; StoreError if ``out`` holds
        another study or something that is not a drillopt study."""
        store = cls(Path(out), config, version)
        store._check_or_create()
        store._lock()
        try:
            store._load()
        except BaseException:
            store.close()
            raise
        return store

    def _check_or_create(self) -> None:
        out = self.out
        out.mkdir(parents=True, exist_ok=True)
        sj = out / STUDY_JSON
        old: dict[str, Any] = {}
        if sj.exists():
            try:
                old = json.loads(sj.read_text(encoding="utf-8"))
            except ValueError as exc:
                raise StoreError(f"{sj}: not a readable drillopt study file ({exc})") from None
            if old.get("format_version") != FORMAT_VERSION:
                raise StoreError(
                    f"{out} holds a study in format {old.get('format_version')} (an older "
                    f"drillopt); this drillopt writes format {FORMAT_VERSION}. Use another "
                    "output directory, or delete it to start again."
                )
            if old.get("fingerprint") != self.fingerprint and not self._same_identity(old):
                raise StoreError(
                    f"{out} holds a different study: the configuration differs (fingerprint "
                    f"{str(old.get('fingerprint'))[:12]}... stored, {self.fingerprint[:12]}... "
                    "now; only study.samples, study.max_samples, study.refine and the "
                    "[envelope] section may change between runs). Results are never mixed: use "
                    "another output directory, or "
                    f"delete {out} to start again (its config is in {out / CONFIG_TOML})."
                )
            if old.get("version") != self.version:
                warnings.warn(
                    f"{out} was started with drillopt {old.get('version')}, this is "
                    f"{self.version}; finished results are reused",
                    stacklevel=4,
                )
        elif any(out.iterdir()):
            raise StoreError(
                f"{out} is not empty and holds no drillopt study ({STUDY_JSON} missing): "
                "use another output directory"
            )
        atomic_write_text(out / CONFIG_TOML, self.config.to_toml_str())
        content = {
            "format": "drillopt-study",
            "format_version": FORMAT_VERSION,
            "fingerprint": self.fingerprint,
            "version": old.get("version", self.version),  # the version that started it
            "last_version": self.version,
            "seed": str(self.config.study.seed),
            "config": self.config.to_dict(),
        }
        atomic_write_text(out / STUDY_JSON, json.dumps(content, indent=2) + "\n")

    def _same_identity(self, old: Mapping[str, Any]) -> bool:
        """Whether the stored configuration has this study's identity under the current rule
        (a store written by a drillopt whose fingerprint left out fewer keys)."""
        try:
            return identity_fingerprint(Config.from_dict(old["config"])) == self.fingerprint
        except Exception:
            return False

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        fh = open(self.out / _LOCK, "a")  # noqa: SIM115 - held until close()
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise StoreError(
                f"another drillopt process is writing {self.out}: wait for it to finish"
            ) from None
        self._lock_fh = fh

    def _load(self) -> None:
        for rec in self.journal.read():
            self._take(rec.meta, rec.arrays)

    def _take(self, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
        key = point_key(meta["rpm"], meta["wob"])
        self.kernels.add(str(meta.get("kernel", "unknown")))
        if meta["kind"] == "det":
            self.det.setdefault(key, {})[meta["model"]] = DetRun(
                None if meta.get("metrics") is None else dict(meta["metrics"]),
                meta.get("error"),
            )
            self._fp(key, "det", meta)
        elif meta["kind"] == "mc":
            ok = np.asarray(arrays["ok"]).astype(bool)
            metrics = {k: v for k, v in arrays.items() if k != "ok"}
            sample = self.mc.setdefault(key, {}).setdefault(meta["model"], McSample())
            sample.add(int(meta["first"]), metrics, ok, [tuple(f) for f in meta["failures"]])
            self._fp(key, "mc", meta)

    def _fp(self, key, kind: str, meta: Mapping[str, Any]) -> None:
        self._made_by[(key, kind, meta["model"])] = (meta["config"], str(meta.get("seed")))

    def check(self, key, kind: str, model: str, fingerprint: str, seed: int | None) -> None:
        """Refuse stored results of ``model`` at ``key`` that another model configuration or
        seed produced (a store is never mixed)."""
        stored = self._made_by.get((key, kind, model))
        if stored is None:
            return
        want = (fingerprint, str(seed))
        if stored != want:
            raise StoreError(
                f"{self.out}: the stored {kind} results of model {model!r} at rpm={key[0]:g} "
                f"wob={key[1]:g} were made with another model configuration or seed; results "
                "are never mixed (use another output directory)"
            )

    # -- appending -------------------------------------------------------------------------

    def add_det(self, key, model: str, fingerprint: str, raw: Mapping[str, Any]) -> None:
        meta = {
            "kind": "det",
            "rpm": key[0],
            "wob": key[1],
            "model": model,
            "config": fingerprint,
            "seed": None,
            "metrics": raw["metrics"],
            "error": raw["error"],
            "kernel": raw.get("kernel", "unknown"),
            "version": self.version,
        }
        self.journal.append(meta)
        self.appended += 1
        self._take(meta, {})

    def add_mc(self, key, model: str, fingerprint: str, seed: int, first: int, raw) -> None:
        ok = np.asarray(raw["ok"], dtype=bool)
        meta = {
            "kind": "mc",
            "rpm": key[0],
            "wob": key[1],
            "model": model,
            "config": fingerprint,
            "seed": str(seed),
            "first": int(first),
            "count": int(ok.size),
            "failures": [list(f) for f in raw["failures"]],
            "kernel": raw.get("kernel", "unknown"),
            "version": self.version,
        }
        arrays = {k: np.asarray(v, dtype=np.float64) for k, v in raw["metrics"].items()}
        arrays["ok"] = ok.astype(np.int8)
        self.journal.append(meta, arrays)
        self.appended += 1
        self._take(meta, arrays)

    # -- outputs ---------------------------------------------------------------------------

    def write_text(self, name: str, text: str) -> Path:
        path = self.out / name
        atomic_write_text(path, text)
        return path

    def write_dataset(self, ds: Any, name: str = STUDY_NC) -> Path:
        path = self.out / name
        tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
        try:
            ds.to_netcdf(tmp, engine="h5netcdf")
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        return path

    def close(self) -> None:
        if self._lock_fh is not None:
            self._lock_fh.close()
            self._lock_fh = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def iter_points(store: Store) -> Iterator[tuple[float, float]]:
    """Every design point the store holds results for."""
    yield from sorted(set(store.det) | set(store.mc))
