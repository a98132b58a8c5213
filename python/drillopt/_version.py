"""The version of the installed distribution (pure Python: no engine needed).

There is one version number, ``[workspace.package] version`` in Cargo.toml: maturin writes it
into the package metadata, which :func:`importlib.metadata.version` reads.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["VERSION"]

try:
    VERSION: str = version("drillopt")
except PackageNotFoundError:  # a source tree on sys.path without an installed distribution
    VERSION = "0+unknown"
