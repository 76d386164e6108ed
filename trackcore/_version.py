"""The package version, read from the installed package's metadata (pyproject.toml
holds the one copy).  A copy of the package bundled into an FMU carries a ``VERSION``
file written at build time instead, which takes precedence: the host may have another
trackcore installed, or none."""
from __future__ import annotations

from importlib import metadata
from pathlib import Path

__all__ = ["__version__"]


def _read_version() -> str:
    bundled = Path(__file__).with_name("VERSION")
    if bundled.is_file():
        return bundled.read_text().strip()
    try:
        return metadata.version("trackcore")
    except metadata.PackageNotFoundError:
        return "0+unknown"


__version__ = _read_version()
