"""Shared fixtures for the trackcore tests (SI units throughout)."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore.parameters import TrackParameters
from trackcore.system import log_frequencies


@pytest.fixture(scope="session", autouse=True)
def session_reduced_model_cache(tmp_path_factory):
    """Every test of the session reads and writes reduced models in a fresh folder (unless
    $TRACKCORE_CACHE is set): never the user's ~/.cache/trackcore, whose models may come
    from another version of the code and differ from a fresh reduction within its
    tolerance, so a comparison between a fresh and a cached reduction would test the
    cache's history."""
    import os

    if not os.environ.get("TRACKCORE_CACHE"):
        os.environ["TRACKCORE_CACHE"] = str(tmp_path_factory.mktemp("reduced-model-cache"))
    yield


@pytest.fixture
def table1() -> TrackParameters:
    """The paper's Table 1 track (all defaults)."""
    return TrackParameters()


@pytest.fixture(scope="session")
def paper_grid() -> np.ndarray:
    """The paper's frequency grid for Table 4: 400 log-spaced points, 10 Hz - 2 kHz [Hz]."""
    return log_frequencies(10.0, 2000.0, 400)
