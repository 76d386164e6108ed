"""The slave's guard against pythonfmu 0.7.0 releasing its interpreter state twice at
process exit (README, FMUs): it must take only binaries the process has loaded, once
each, and call their ``finalizePythonInterpreter`` from Python's exit.  (That the exits
are then clean is what every FMU test child checks: any abnormal exit fails it.)"""
from __future__ import annotations

import ctypes
import shutil
import sys
from pathlib import Path

import pytest

from trackcore.fmi import slave

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the guard acts on Linux only")


def _fmu_folder_with_binary(tmp_path: Path) -> Path:
    """An extracted-FMU-like folder holding a copy of pythonfmu's binary (never loaded yet)."""
    import pythonfmu

    source = next((Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64").glob("*.so"))
    folder = tmp_path / "binaries" / "linux64"
    folder.mkdir(parents=True)
    shutil.copy(source, folder / "Track.so")
    return tmp_path


def test_a_binary_the_process_has_not_loaded_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setattr(slave, "_PYTHONFMU_RELEASES", {})
    fmu = _fmu_folder_with_binary(tmp_path)
    slave._release_interpreter_state_before_exit(fmu)
    slave._release_interpreter_state_before_exit(tmp_path / "no-such-fmu")
    assert slave._PYTHONFMU_RELEASES == {}
    assert str(fmu / "binaries") not in Path("/proc/self/maps").read_text()


def test_a_loaded_binary_is_released_once_from_python_exit(tmp_path, monkeypatch):
    monkeypatch.setattr(slave, "_PYTHONFMU_RELEASES", {})
    registered = []
    monkeypatch.setattr(slave.atexit, "register", registered.append)
    fmu = _fmu_folder_with_binary(tmp_path)
    library = ctypes.CDLL(str(fmu / "binaries" / "linux64" / "Track.so"))   # as a host loads it
    for _ in range(2):                                                        # two instances
        slave._release_interpreter_state_before_exit(fmu)
    assert list(slave._PYTHONFMU_RELEASES) == [str(fmu / "binaries" / "linux64" / "Track.so")]
    assert registered == [slave._release_all]
    slave._release_all()           # with no instance ever created: nothing to release, no crash
    assert slave._PYTHONFMU_RELEASES == {}
    del library
