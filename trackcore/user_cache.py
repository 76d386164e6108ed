"""The user's cache folder, shared by the disk caches (reduced models, fitted end networks)."""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_directory"]


def cache_directory() -> Path | None:
    """``$TRACKCORE_CACHE`` or ~/.cache/trackcore (created if missing; None if it cannot
    be created, e.g. a read-only home in a simulation host: nothing is then written)."""
    d = Path(os.environ.get("TRACKCORE_CACHE") or Path.home() / ".cache" / "trackcore")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return d
