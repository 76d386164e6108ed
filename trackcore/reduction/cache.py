"""Disk cache of reduced models, for any model whose reduction is slow.

A reduced model is stored as one ``.npz`` file named ``<model>-<hash>.npz``, the hash
of everything that determines it: the model name, the track parameters (with the
damping defaults resolved), the model options, the reduction strategy, its settings and
:data:`CACHE_VERSION`.  Files are written to :func:`cache_directory`
(``$TRACKCORE_CACHE`` or ``~/.cache/trackcore``) and read from it and from read-only
folders added with :func:`add_cache_directory` (an FMU adds the reduced models it ships).

    red = cached_reduction("fe3d_ballast", key, compute)   # compute() -> ReducedSystem on a miss
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..user_cache import cache_directory
from .basis import ReducedSystem

__all__ = ["CACHE_VERSION", "cache_directory", "add_cache_directory", "cache_file_name", "find", "load", "store",
           "cached_reduction"]

#: Version of the cached content; part of every key (bump it when a reduction changes).
CACHE_VERSION = "reduced-model-2"

#: Read-only folders searched after :func:`cache_directory`, in the order added.
_READ_ONLY_DIRECTORIES: list[Path] = []


def add_cache_directory(path) -> None:
    """Also look for cached reduced models in ``path`` (read-only; searched after
    :func:`cache_directory`, in the order added)."""
    p = Path(path)
    if p not in _READ_ONLY_DIRECTORIES:
        _READ_ONLY_DIRECTORIES.append(p)


def cache_file_name(model: str, key: dict) -> str:
    """``<model>-<hash>.npz`` for the JSON-able ``key`` (parameters, options, settings)."""
    text = json.dumps(dict(version=CACHE_VERSION, model=model, key=key), sort_keys=True, default=str)
    return f"{model}-{hashlib.sha256(text.encode()).hexdigest()[:24]}.npz"


def _find(name: str) -> Path | None:
    home = cache_directory()
    for d in ([home] if home is not None else []) + _READ_ONLY_DIRECTORIES:
        if (d / name).is_file():
            return d / name
    return None


def find(model: str, key: dict) -> Path | None:
    """The cached file of ``model``'s reduced model for ``key``, or None (nothing read)."""
    return _find(cache_file_name(model, key))


def load(name: str) -> ReducedSystem | None:
    """The cached reduced model ``name`` (``info["cache"] = "hit"``, ``cache_path``), or
    None when no folder holds it."""
    found = _find(name)
    if found is None:
        return None
    d = np.load(found, allow_pickle=False)
    info = json.loads(str(d["info"]))
    info.update(cache="hit", cache_path=str(found))
    kh = d["hysteretic"] if d["hysteretic"].size else None
    return ReducedSystem(mass=d["mass"], damping=d["damping"], stiffness=d["stiffness"], input_matrix=d["input"],
                         output_matrix=d["output"], hysteretic_stiffness=kh,
                         input_names=tuple(str(n) for n in d["input_names"]),
                         output_names=tuple(str(n) for n in d["output_names"]), info=info)


def store(name: str, reduced: ReducedSystem) -> Path | None:
    """Write ``reduced`` as ``name`` into :func:`cache_directory` (atomically: a
    temporary file renamed); returns the path, or None when the folder is unwritable."""
    home = cache_directory()
    if home is None:
        return None
    path = home / name
    kh = reduced.hysteretic_stiffness.toarray() if reduced.hysteretic_stiffness is not None else np.zeros(0)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    try:
        np.savez(tmp, mass=reduced.mass.toarray(), damping=reduced.damping.toarray(),
                 stiffness=reduced.stiffness.toarray(), hysteretic=kh, input=reduced.input_matrix,
                 output=reduced.output_matrix, input_names=np.array(reduced.input_names),
                 output_names=np.array(reduced.output_names), info=json.dumps(reduced.info, default=str))
        tmp.replace(path)
    except OSError:                                            # unwritable cache: just not cached
        tmp.unlink(missing_ok=True)
        return None
    return path


def cached_reduction(model: str, key: dict, compute: Callable[[], ReducedSystem]) -> ReducedSystem:
    """The reduced model of ``model`` for ``key`` from the cache, or ``compute()`` stored
    there; ``info["cache"]`` says 'hit' or 'miss', ``info["cache_path"]`` names the file
    (absent when nothing could be written)."""
    name = cache_file_name(model, key)
    found = load(name)
    if found is not None:
        return found
    reduced = compute()
    reduced.info["cache"] = "miss"
    path = store(name, reduced)
    if path is not None:
        reduced.info["cache_path"] = str(path)
    return reduced
