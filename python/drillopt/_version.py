"""The version of the installed distribution (pure Python: no engine needed).

There is one version number, ``[workspace.package] version`` in Cargo.toml: maturin writes it
into the package metadata, which :func:`importlib.metadata.version` reads. It is read on first
use (:func:`version`, or the ``VERSION`` attribute): importing :mod:`importlib.metadata` and
searching the installed distributions costs about 0.1 s, which a command that does not print
or store the version (``drillopt report``) does not pay.
"""

from __future__ import annotations

import functools

__all__ = ["version"]  # and VERSION, the same string (read on first use)


@functools.cache
def version() -> str:
    """The version of the installed ``drillopt`` distribution (``"0+unknown"`` in a source tree
    on sys.path without one)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as distribution_version

    try:
        return distribution_version("drillopt")
    except PackageNotFoundError:
        return "0+unknown"


def __getattr__(name: str) -> str:
    if name == "VERSION":  # the version, read on first use
        return version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
