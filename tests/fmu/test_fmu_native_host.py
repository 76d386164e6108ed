"""The FMUs in a non-Python host: a minimal C FMI 2.0 master (native_host/fmi2_host.c,
dlopen + fmi2* calls) runs them with libpython preloaded and PYTHONHOME / PYTHONPATH
pointing at a Python with numpy and scipy -- the recipe README gives for hosts that do
not embed Python.  Reference: the same FMU driven by fmpy (identical code and
arithmetic: the outputs must agree to round-off)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from trackcore.fmu_host import simulate_fmu_held_input

#: Every test here runs FMUs in child processes (seconds to minutes each): not in the quick run.
pytestmark = pytest.mark.slow

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    libpython = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("INSTSONAME") or "")
    if cc is None or not libpython.is_file():
        pytest.skip(f"needs a C compiler and a shared libpython (found cc={cc}, libpython={libpython})")
    exe = tmp_path_factory.mktemp("native") / "fmi2_host"
    subprocess.run([cc, "-O1", "-o", str(exe), str(HERE / "native_host" / "fmi2_host.c"), "-ldl"], check=True)
    return exe, libpython


@pytest.mark.parametrize("name", ["TwoDofTrack", "FE2DTrack"])
def test_fmu_runs_in_a_c_host_with_preloaded_libpython(fmus, host, name, tmp_path):
    exe, libpython = host
    path = fmus[name]
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path)
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    import numpy
    site = str(Path(numpy.__file__).resolve().parents[1])
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LD_PRELOAD": str(libpython),
           "PYTHONHOME": sys.base_prefix, "PYTHONPATH": site, "OMP_NUM_THREADS": "1"}
    h, force, steps = 1e-4, 1e5, 200
    run = subprocess.run([str(exe), str(tmp_path / "binaries" / "linux64" / f"{name}.so"), name, md.guid,
                          (tmp_path / "resources").as_uri(), str(vr["wheel_force"]), str(vr["rail_displacement"]),
                          str(vr["rail_velocity"]), repr(h), repr(force), str(steps)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "built model" in run.stderr  # the FMU's log reached the C logger
    got = np.array([[float(x) for x in line.split()[1:]] for line in run.stdout.splitlines()])
    ref = simulate_fmu_held_input(path, np.full(steps, force), h)
    assert got.shape == ref.shape
    assert np.all(np.abs(got - ref) <= 1e-12 * np.abs(ref).max(axis=0))
