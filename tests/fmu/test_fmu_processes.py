"""Several FMUs in one host process, and a second, independent co-simulation master.

pythonfmu runs every FMU in the host's one interpreter with one ``sys.modules``; the
FMUs must not see each other's code.  Each case runs in a spawned child
process.  References: each FMU run alone (same process, after the others were freed),
and fmpy's FMU2Slave loop for libcosimpy (OSP libcosim, its own FMI loader: FMI
Library)."""
from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest
from fmu_helpers import load_build_fmus, run_in_child
from fmu_children import fmus_in_one_process, libcosim_run

from trackcore.fmu_host import simulate_fmu_held_input

#: Every test here runs FMUs in child processes (seconds to minutes each): not in the quick run.
pytestmark = pytest.mark.slow


def test_both_fmus_and_two_instances_in_one_process(fmus):
    """TwoDofTrack, FE2DTrack and a second TwoDofTrack with other parameters,
    instantiated together and stepped interleaved, give exactly the outputs each gives
    alone; both FMUs of one build share one bundled trackcore, loaded from an FMU's
    resources (not the development tree)."""
    paths = {"a": fmus["TwoDofTrack"], "b": fmus["FE2DTrack"], "c": fmus["TwoDofTrack"]}
    r = run_in_child(fmus_in_one_process, paths, {"c": {"railpad_stiffness": 4e8}})
    for k in paths:
        np.testing.assert_array_equal(np.array(r["together"][k]), np.array(r["alone"][k]))
    assert not np.allclose(r["alone"]["a"], r["alone"]["c"])
    assert len(r["bundles"]) == 1
    (where,) = r["bundles"].values()
    assert "/resources/trackcore_" in where


def test_fmus_from_two_different_builds_coexist(fmus, tmp_path):
    """A TwoDofTrack built from a modified copy of trackcore (one docstring changed, so
    another content hash) runs beside the session's build in one process: each FMU
    uses its own bundled package and script module (no silent sharing of classes)."""
    package = tmp_path / "src" / "trackcore"
    shutil.copytree(load_build_fmus().PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    init = package / "__init__.py"
    init.write_text(init.read_text() + "\n# modified copy for the two-builds test\n")
    (other,) = load_build_fmus().build(tmp_path / "other", only=["TwoDofTrack"], package=package)
    with zipfile.ZipFile(fmus["TwoDofTrack"]) as a, zipfile.ZipFile(other.path) as b:
        assert a.read("resources/slavemodule.txt") != b.read("resources/slavemodule.txt")
    paths = {"session": fmus["TwoDofTrack"], "other": str(other.path)}
    r = run_in_child(fmus_in_one_process, paths)
    assert len(r["bundles"]) == 2
    for k in paths:
        np.testing.assert_array_equal(np.array(r["together"][k]), np.array(r["alone"][k]))
    np.testing.assert_array_equal(np.array(r["alone"]["session"]), np.array(r["alone"]["other"]))


def test_libcosim_runs_the_fmus_like_fmpy(fmus):
    """libcosimpy (fixed-step OSP libcosim master, input overridden before every step)
    and fmpy's FMU2Slave loop give the same outputs: to 1e-12 of the largest value
    (libcosim counts time in integer nanoseconds, so its step is 1e-4 s to round-off),
    for default parameters and for a start value set through libcosim."""
    rng = np.random.default_rng(3)
    force = 1e5 * rng.standard_normal(300)
    for name in ("TwoDofTrack", "FE2DTrack"):
        for start in (None, {"sleeper_mass": 400.0}):
            r = run_in_child(libcosim_run, fmus[name], force, 1e-4, start)
            got = np.array(r["outputs"])
            ref = simulate_fmu_held_input(fmus[name], force, 1e-4, start_values=start)
            assert got.shape == ref.shape
            assert np.all(np.abs(got - ref) <= 1e-12 * np.abs(ref).max(axis=0)), name
        assert "ERROR" not in r["status"]
