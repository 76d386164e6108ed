"""Cross-built native FMUs (Zig's C compiler from the ziglang package): Windows and
macOS binaries cannot run here, so check what can be checked -- each file exists under
the FMI platform folder, is a PE32+ / 64-bit Mach-O file for the right machine, exports
exactly the FMI functions of the header and loads only the system C runtime -- and that
the FMU still validates.  Slow: a first Zig build per target compiles that target's C
library into Zig's cache (about 90 s here); later builds take seconds."""
from __future__ import annotations

import importlib.util
import zipfile

import pytest
from fmpy.validation import validate_fmu

from export_helpers import units
from test_export_native import _header_functions
from trackcore.export.binaries import inspect_binary

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(importlib.util.find_spec("ziglang") is None,
                       reason="cross-compiling needs the ziglang package (pip install \"trackcore[cross]\")"),
]

EXPECTED = {
    2: {"linux64": ("ELF", "x86_64", ".so"), "win64": ("PE", "x86_64", ".dll"),
        "darwin64": ("Mach-O", "x86_64", ".dylib")},
    3: {"x86_64-linux": ("ELF", "x86_64", ".so"), "x86_64-windows": ("PE", "x86_64", ".dll"),
        "x86_64-darwin": ("Mach-O", "x86_64", ".dylib"), "aarch64-darwin": ("Mach-O", "aarch64", ".dylib")},
}
#: symbols every Mach-O dylib gets from the linker
MACHO_LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}


@pytest.fixture(scope="module")
def cross_fmus(exported_models, tmp_path_factory):
    from trackcore.export import export_fmu

    m = exported_models["two_dof"]
    folder = tmp_path_factory.mktemp("cross")
    return {version: export_fmu(m.state_space, m.variables, model_identifier="TwoDofTrack", description="",
                                provenance=m.provenance, parameter_values=m.parameter_values, units=units(),
                                fmi_version=version, platforms=("linux64", "win64", "darwin64"),
                                out=folder / f"cross{version}.fmu")
            for version in (2, 3)}


@pytest.mark.parametrize("version", [2, 3])
def test_cross_built_binaries_have_the_right_format_and_exports(cross_fmus, tmp_path, version):
    path = cross_fmus[version]
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
        z.extractall(tmp_path)
    assert binaries == sorted(f"binaries/{p}/TwoDofTrack{s}" for p, (_, _, s) in EXPECTED[version].items())
    functions = _header_functions(version)
    for name in binaries:
        platform = name.split("/")[1]
        fmt, machine, _ = EXPECTED[version][platform]
        info = inspect_binary(tmp_path / name)
        assert (info.format, info.machine) == (fmt, machine), name
        exports = info.exports - MACHO_LINKER_SYMBOLS if fmt == "Mach-O" else info.exports
        assert exports == functions, (name, exports ^ functions)
        if fmt == "PE":  # the Windows C runtime (UCRT) and KERNEL32, nothing else
            assert all(d == "KERNEL32.dll" or d.startswith("api-ms-win-crt-") for d in info.needed), info.needed
        elif fmt == "Mach-O":
            assert info.needed == ["/usr/lib/libSystem.B.dylib"]
        else:
            assert set(info.needed) <= {"libc.so.6", "libm.so.6"}


@pytest.mark.parametrize("version", [2, 3])
def test_cross_built_wheel_on_track_binaries(tmp_path, version):
    """The native wheel-on-track FMU (its C core's wheel stepper) cross-builds for every
    platform with the same format, exports and dependencies."""
    from trackcore.export import export_model

    path, _ = export_model("two_dof", out=tmp_path / f"wheel{version}.fmu", fmi_version=version,
                           interface="wheel_on_track", model_identifier="WheelOnTwoDofTrack",
                           platforms=tuple(EXPECTED[version]))
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
        z.extractall(tmp_path)
    assert binaries == sorted(f"binaries/{p}/WheelOnTwoDofTrack{s}" for p, (_, _, s) in EXPECTED[version].items())
    functions = _header_functions(version)
    for name in binaries:
        fmt, machine, _ = EXPECTED[version][name.split("/")[1]]
        info = inspect_binary(tmp_path / name)
        assert (info.format, info.machine) == (fmt, machine), name
        exports = info.exports - MACHO_LINKER_SYMBOLS if fmt == "Mach-O" else info.exports
        assert exports == functions, (name, exports ^ functions)
        if fmt == "PE":
            assert all(d == "KERNEL32.dll" or d.startswith("api-ms-win-crt-") for d in info.needed), info.needed
        elif fmt == "Mach-O":
            assert info.needed == ["/usr/lib/libSystem.B.dylib"]
        else:
            assert set(info.needed) <= {"libc.so.6", "libm.so.6"}
