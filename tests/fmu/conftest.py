"""Fixtures of the fmpy-driven FMU tests: the FMUs are built once per test session (with
``build_fmus.build``, exactly as ``python build_fmus.py`` does) into a temporary folder."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from fmu_helpers import load_build_fmus, run_in_child  # noqa: E402,F401


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """name -> BuiltFmu of every FMU script in fmus/, built once per session.  Unless
    $TRACKCORE_CACHE is set, the reduced-model cache (FE3DBallastTrack ships the reduced
    model of its defaults, made at build time) is a fresh folder of the session, so the
    build reduces it from scratch and nothing is written to ~/.cache."""
    import os

    build_fmus = load_build_fmus()
    dest = tmp_path_factory.mktemp("fmus")
    if not os.environ.get("TRACKCORE_CACHE"):
        os.environ["TRACKCORE_CACHE"] = str(tmp_path_factory.mktemp("reduced-model-cache"))
    return {b.name: b for b in build_fmus.build(dest)}


@pytest.fixture(scope="session")
def fmus(built_fmus):
    """name -> path of each built FMU (TwoDofTrack, FE2DTrack, ...)."""
    return {name: str(b.path) for name, b in built_fmus.items()}
