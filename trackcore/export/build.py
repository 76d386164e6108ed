"""Compilers and platforms of the native FMUs.

The platform this machine runs (linux64 here) is built with the system C compiler
(``$CC``, else ``cc``, ``gcc`` or ``clang`` on PATH); other platforms are cross-compiled
with Zig's C compiler from the ``ziglang`` package (``pip install "trackcore[cross]"``):
``python -m ziglang cc -target x86_64-windows-gnu | x86_64-macos | aarch64-macos``.
Zig also builds the native platform when no system compiler is found.

Every build uses ``-std=c99 -O2 -ffp-contract=off``: no fused multiply-add contraction,
so each platform rounds exactly as the C source says (aarch64 would fuse by default).
"""
from __future__ import annotations

import importlib.util
import os
import platform as _platform
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Target", "CompilerNotFoundError", "BuildError", "FMI2_PLATFORMS", "FMI3_PLATFORMS",
           "resolve_platforms", "find_c_compiler", "compiler_for", "zig_command", "native_platform", "compile_shared_library",
           "compiler_version"]


class CompilerNotFoundError(RuntimeError):
    """No compiler can build the requested platform (the message says what is missing)."""


class BuildError(RuntimeError):
    """The compiler failed (the message carries its command line and output)."""


@dataclass(frozen=True)
class Target:
    """One binary of an FMU: its folder under ``binaries/`` (FMI 2 or FMI 3 name), the
    Zig target triple, the file suffix and the (system, machine) it runs on."""

    folder: str
    zig_target: str
    suffix: str
    system: str
    machine: str


FMI2_PLATFORMS: dict[str, Target] = {
    "linux64": Target("linux64", "x86_64-linux-gnu", ".so", "Linux", "x86_64"),
    "win64": Target("win64", "x86_64-windows-gnu", ".dll", "Windows", "x86_64"),
    "darwin64": Target("darwin64", "x86_64-macos", ".dylib", "Darwin", "x86_64"),
}
FMI3_PLATFORMS: dict[str, Target] = {
    "x86_64-linux": Target("x86_64-linux", "x86_64-linux-gnu", ".so", "Linux", "x86_64"),
    "x86_64-windows": Target("x86_64-windows", "x86_64-windows-gnu", ".dll", "Windows", "x86_64"),
    "x86_64-darwin": Target("x86_64-darwin", "x86_64-macos", ".dylib", "Darwin", "x86_64"),
    "aarch64-darwin": Target("aarch64-darwin", "aarch64-macos", ".dylib", "Darwin", "aarch64"),
}
#: FMI 2 platform names accepted for FMI 3 exports (darwin64: both Mac architectures).
_FMI3_ALIASES = {"linux64": ("x86_64-linux",), "win64": ("x86_64-windows",),
                 "darwin64": ("x86_64-darwin", "aarch64-darwin")}

_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fvisibility=hidden", "-shared"]
_WARNINGS = ["-Wall", "-Wextra"]


def resolve_platforms(platforms, fmi_version: int) -> list[Target]:
    """The targets for ``platforms`` (names of FMI 2: linux64, win64, darwin64; for FMI 3
    also x86_64-linux, x86_64-windows, x86_64-darwin, aarch64-darwin, where darwin64
    means both Mac targets).  Unknown names raise ValueError."""
    if isinstance(platforms, str):
        platforms = (platforms,)
    table = FMI2_PLATFORMS if fmi_version == 2 else FMI3_PLATFORMS
    targets: list[Target] = []
    for name in platforms:
        names = (name,) if name in table else _FMI3_ALIASES.get(name, ()) if fmi_version == 3 else ()
        if not names:
            known = list(table) + (list(_FMI3_ALIASES) if fmi_version == 3 else [])
            raise ValueError(f"unknown platform {name!r} for FMI {fmi_version}; known: {', '.join(known)}")
        targets.extend(table[n] for n in names if table[n] not in targets)
    if not targets:
        raise ValueError("no platform given")
    return targets


def native_platform(target: Target) -> bool:
    """True if ``target`` is the platform this Python runs on."""
    machine = _platform.machine().lower()
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    return _platform.system() == target.system and machine == target.machine


def find_c_compiler() -> list[str]:
    """Command of the system C compiler: ``$CC`` (split like a shell word list), else the
    first of ``cc``, ``gcc``, ``clang`` on PATH.  Raises CompilerNotFoundError naming what
    was looked for."""
    env = os.environ.get("CC", "").strip()
    if env:
        command = shlex.split(env)
        if shutil.which(command[0]):
            return command
        raise CompilerNotFoundError(f"$CC is {env!r}, but {command[0]!r} is not an executable on PATH")
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    raise CompilerNotFoundError("no C compiler found: $CC is not set and none of cc, gcc, clang is on PATH "
                                "(install one, e.g. 'apt-get install gcc', or pip install \"trackcore[cross]\" "
                                "for Zig's compiler)")


def zig_command() -> list[str] | None:
    """``[python, -m, ziglang, cc]`` if the ziglang package is installed, else None."""
    if importlib.util.find_spec("ziglang") is None:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def _command_for(target: Target, compiler: str) -> tuple[list[str], list[str]]:
    """(compiler command, platform flags) for ``target``.  compiler: 'auto' (system
    compiler for the native platform, Zig otherwise or as a fallback), 'system' or 'zig'."""
    if compiler not in ("auto", "system", "zig"):
        raise ValueError(f"compiler must be 'auto', 'system' or 'zig', got {compiler!r}")
    native = native_platform(target)
    if compiler in ("auto", "system") and native:
        try:
            command = find_c_compiler()
        except CompilerNotFoundError as exc:
            if compiler == "system" or zig_command() is None:
                raise CompilerNotFoundError(f"cannot build {target.folder}: {exc}") from None
        else:
            flags = ["-fPIC", "-lm"] + (["-Wl,-z,defs"] if target.system == "Linux" else [])
            return command, flags
    if compiler == "system":
        raise CompilerNotFoundError(f"cannot build {target.folder} with the system compiler on "
                                    f"{_platform.system()} {_platform.machine()}: it is another platform; "
                                    "use compiler='zig' (pip install \"trackcore[cross]\")")
    zig = zig_command()
    if zig is None:
        raise CompilerNotFoundError(f"cannot cross-compile for {target.folder}: the ziglang package is not "
                                    "installed (pip install \"trackcore[cross]\", or pip install ziglang)")
    flags = ["-target", target.zig_target, "-fno-sanitize=undefined"]
    if target.system != "Windows":
        flags += ["-fPIC", "-lm"]
    return zig, flags


def compiler_for(target: Target, compiler: str = "auto") -> list[str]:
    """The compiler command that would build ``target`` (see :func:`compile_shared_library`);
    raises CompilerNotFoundError naming what is missing, ValueError for a bad ``compiler``."""
    return _command_for(target, compiler)[0]


def compiler_version(command: list[str]) -> str:
    """First line of ``command --version`` (or of ``zig version`` for Zig), '' if it fails."""
    try:
        if command[-2:] == ["ziglang", "cc"]:
            run = subprocess.run(command[:-1] + ["version"], capture_output=True, text=True, timeout=60)
            return f"zig {run.stdout.strip()}" if run.returncode == 0 else ""
        run = subprocess.run(command + ["--version"], capture_output=True, text=True, timeout=60)
        return run.stdout.splitlines()[0].strip() if run.returncode == 0 and run.stdout else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def compile_shared_library(sources: list[Path], include_dirs: list[Path], target: Target, out: Path, *,
                           compiler: str = "auto", warnings_as_errors: bool = False,
                           timeout: float = 900.0) -> dict:
    """Compile C ``sources`` into the shared library ``out`` for ``target``.  Returns
    {"command": [...], "compiler": version string}.  Raises CompilerNotFoundError or
    BuildError.  A first Zig build for a target also builds that target's C library
    into Zig's cache (tens of seconds once)."""
    command, platform_flags = _command_for(target, compiler)
    out.parent.mkdir(parents=True, exist_ok=True)
    args = list(command) + _FLAGS + _WARNINGS + (["-Werror"] if warnings_as_errors else [])
    args += [f"-I{d}" for d in include_dirs]
    args += ["-o", str(out)] + [str(s) for s in sources]
    # platform flags last: -lm after the sources
    link = [f for f in platform_flags if f.startswith(("-l", "-Wl"))]
    args = args[:len(command)] + [f for f in platform_flags if f not in link] + args[len(command):] + link
    env = dict(os.environ)
    try:
        run = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env, cwd=str(out.parent))
    except subprocess.TimeoutExpired:
        raise BuildError(f"compiler for {target.folder} gave no result within {timeout:.0f} s: {shlex.join(args)}")
    except OSError as exc:
        raise CompilerNotFoundError(f"cannot run the compiler for {target.folder}: {exc}") from None
    if run.returncode != 0 or not out.is_file():
        raise BuildError(f"compiling {target.folder} failed (exit {run.returncode}): {shlex.join(args)}\n"
                         f"{run.stdout}{run.stderr}")
    return {"command": args, "compiler": compiler_version(command), "output": (run.stdout + run.stderr).strip()}
