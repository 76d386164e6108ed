"""Native FMUs: the passive reduced state space of a track model, stepped exactly (zero-
order hold, real block-diagonal modal form) by compiled C, as FMI 2.0 or FMI 3.0
co-simulation FMUs that need no Python in the host.

* :func:`export_fmu` -- state space + FMU variables -> FMU (the core entry);
* :func:`export_model` -- registry model + parameters -> FMU (builds and reduces it; the
  ``trackcore export`` command); :func:`export_model_versions` -- the same for FMI 2
  and 3 from one reduction; :func:`check_target` -- output, platforms and compiler
  checked before any work; ``export_model(..., interface="wheel_on_track")`` -- the
  native wheel-on-track FMU (wheel, Hertz contact, built-in irregularity and track
  inside; :mod:`trackcore.export.wheel`);
* :mod:`trackcore.export.build` -- compilers (system ``cc``, Zig for cross-builds) and
  platforms; :mod:`trackcore.export.binaries` -- reading ELF / PE / Mach-O files.

The C sources are in ``trackcore/export/c`` (core, FMI 2 and FMI 3 wrappers); the FMI
headers in ``trackcore/export/c/fmi`` are a vendored copy of the standard's headers
(2-clause BSD licence, ``LICENSE.txt`` there), so an export needs no FMI package.
The variables are the pythonfmu FMUs' (:mod:`trackcore.fmi.variables`).
"""
from .build import BuildError, CompilerNotFoundError, find_c_compiler, resolve_platforms, zig_command
from .fmu import DEFAULT_EXPERIMENT, DEFAULT_INPUT_LIMIT, ExportError, check_target, export_fmu
from .model import INTERFACES, export_model, export_model_versions, reduced_state_space

__all__ = ["export_fmu", "export_model", "export_model_versions", "reduced_state_space", "check_target", "ExportError", "CompilerNotFoundError",
           "BuildError", "find_c_compiler", "zig_command", "resolve_platforms", "DEFAULT_EXPERIMENT",
           "DEFAULT_INPUT_LIMIT", "INTERFACES"]
