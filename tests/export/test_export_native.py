"""The native FMUs outside Python: the Linux binary needs libc and libm only and exports
the FMI functions and nothing else; a small C master (tests/fmu/native_host/) runs it
in a process with no Python (empty environment: no LD_PRELOAD, no PYTHONHOME), gives
the stepper's response, and survives a sequence of wrong calls with two instances and
FMU states left unfreed (under valgrind, where installed: no leak, no invalid access);
the sources in the FMU rebuild a working binary."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from export_helpers import run_abuse_sequence, unpack_fmu, zoh_reference
from trackcore.export.binaries import inspect_binary

C_DIR = Path(__file__).resolve().parents[2] / "trackcore" / "export" / "c"
PLATFORM = {2: "linux64", 3: "x86_64-linux"}


def _header_functions(version: int) -> set[str]:
    """Every function the FMI header of ``version`` declares (FMI2_Export / FMI3_Export)."""
    text = (C_DIR / "fmi" / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+);", text))


def _unpack(fmu, folder: Path) -> tuple[Path, str, dict]:
    binary, token, vr = unpack_fmu(fmu.path, folder)
    assert binary == folder / "binaries" / PLATFORM[fmu.fmi_version] / f"{fmu.identifier}.so"
    return binary, token, vr


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", ["two_dof", "fe2d"])
def test_linux_binary_needs_libc_and_libm_only(native_fmus, tmp_path, model, version):
    binary, _, _ = _unpack(native_fmus[model, version], tmp_path)
    info = inspect_binary(binary)
    assert (info.format, info.machine) == ("ELF", "x86_64")
    assert set(info.needed) <= {"libc.so.6", "libm.so.6"}, info.needed
    assert "libc.so.6" in info.needed
    # the FMI functions, every one the header declares, and no other symbol
    assert info.exports == _header_functions(version)
    if shutil.which("readelf"):  # second opinion from binutils
        text = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True, check=True).stdout
        assert sorted(re.findall(r"\(NEEDED\).*\[(.+)\]", text)) == sorted(info.needed)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", ["two_dof", "fe2d"])
def test_c_host_without_python_gives_the_stepper_response(native_fmus, hosts, tmp_path, model, version):
    """Reference: ZohStepper (tolerance: its round-off bound, export_helpers.zoh_reference);
    the host prints %.17g, which round-trips doubles."""
    fmu = native_fmus[model, version]
    binary, token, vr = _unpack(fmu, tmp_path)
    rng = np.random.default_rng(11)
    n = 300
    forces = 1e5 * rng.standard_normal(n)
    steps = np.where(np.arange(n) < 150, 2e-5, 5e-5)
    lines = "".join(f"{float(h)!r} {float(f)!r}\n" for h, f in zip(steps, forces))
    run = subprocess.run([str(hosts[version]), str(binary), token, str(vr["wheel_force"]),
                          f"{vr['rail_displacement']},{vr['rail_velocity']}", "run"],
                         input=lines, capture_output=True, text=True, env={}, timeout=120)
    assert run.returncode == 0, run.stderr
    y = np.array([[float(x) for x in line.split()] for line in run.stdout.splitlines()])
    y_ref, bound = zoh_reference(fmu.source.state_space, forces, steps)
    assert y.shape == y_ref.shape
    assert np.all(np.abs(y - y_ref).max(axis=0) <= bound)
    maps = subprocess.run(["ldd", str(binary)], capture_output=True, text=True).stdout if shutil.which("ldd") else ""
    assert "python" not in maps.lower()


@pytest.mark.parametrize("version", [2, 3])
def test_c_host_survives_wrong_calls_two_instances_unfreed_states(native_fmus, hosts, tmp_path, version):
    """The host's 'abuse' sequence checks every status itself (exit 0 = all as expected);
    under valgrind also no definite/indirect/possible leak (states left unfreed are freed
    with their instance) and no invalid memory access."""
    fmu = native_fmus["fe2d", version]
    binary, token, vr = _unpack(fmu, tmp_path)
    args = [str(hosts[version]), str(binary), token, str(vr["wheel_force"]),
            f"{vr['rail_displacement']},{vr['rail_velocity']}", "abuse", str(vr["rail_density"]), "7850"]
    run = run_abuse_sequence(args)
    assert "exceeds the physical bound" in run.stderr or version == 2
    assert "checksum mismatch" in run.stderr


@pytest.mark.parametrize("version", [2, 3])
def test_sources_in_the_fmu_rebuild_the_binary(native_fmus, hosts, tmp_path, version):
    """Compile sources/ as a user would (any C99 compiler; here cc with the flags the
    FMU documents and -Werror) and run the result: same outputs, bit for bit."""
    cc = shutil.which("cc") or shutil.which("gcc")
    fmu = native_fmus["two_dof", version]
    binary, token, vr = _unpack(fmu, tmp_path)
    sources = sorted((tmp_path / "sources").glob("*.c"))
    assert {s.name for s in sources} == {"trackcore_core.c", f"trackcore_fmi{version}.c", "trackcore_model.c"}
    rebuilt = tmp_path / "rebuilt.so"
    subprocess.run([cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-ffp-contract=off",
                    "-fPIC", "-shared", "-fvisibility=hidden", "-o", str(rebuilt), *map(str, sources),
                    f"-I{tmp_path / 'sources'}", "-lm"], check=True, capture_output=True, text=True)
    lines = "".join(f"1e-4 {float(f)!r}\n" for f in 1e5 * np.sin(np.arange(50)))
    outputs = []
    for lib in (binary, rebuilt):
        run = subprocess.run([str(hosts[version]), str(lib), token, str(vr["wheel_force"]),
                              f"{vr['rail_displacement']},{vr['rail_velocity']}", "run"],
                             input=lines, capture_output=True, text=True, env={}, timeout=60)
        assert run.returncode == 0, run.stderr
        outputs.append(run.stdout)
    assert outputs[0] == outputs[1] and len(outputs[0].splitlines()) == 50


def test_c_core_compiles_cleanly_in_strict_c99():
    """-std=c99 -pedantic -Wall -Wextra -Werror: no warning from the core and both
    wrappers (the generated model file is compiled with them in the rebuild test)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("needs a C compiler")
    for version in (2, 3):
        run = subprocess.run([cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-fsyntax-only",
                              f"-I{C_DIR}", f"-I{C_DIR / 'fmi'}", str(C_DIR / "trackcore_core.c"),
                              str(C_DIR / f"trackcore_fmi{version}.c")], capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
