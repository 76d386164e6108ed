"""Helpers of the fmpy-driven FMU tests: the top-level build_fmus.py as a module, and
``run_in_child``, which runs a function in a fresh spawned Python process so that a
crash of the FMU (or of the interpreter it runs in) shows as a crash, not as a hang or
a corrupted test process."""
from __future__ import annotations

import importlib.util
import multiprocessing
import sys
import traceback
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


#: The two kinds of FMU a model has: pythonfmu (tunable parameters, Python host) and
#: native (compiled C, trackcore.export; parameters fixed at export).
KINDS = ("pythonfmu", "native")


def load_build_fmus():
    """The top-level build_fmus.py as a module."""
    if "build_fmus" not in sys.modules:
        spec = importlib.util.spec_from_file_location("build_fmus", ROOT / "build_fmus.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["build_fmus"] = module
        spec.loader.exec_module(module)
    return sys.modules["build_fmus"]


def _child(queue, func, args, kwargs):
    try:
        queue.put(("ok", func(*args, **kwargs)))
    except BaseException as exc:  # report, do not crash: a crash is a real crash
        queue.put(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))


def run_in_child(func, *args, timeout: float = 120.0, **kwargs):
    """Run ``func(*args, **kwargs)`` in a spawned child process and return its result.

    The child exiting abnormally (signal, non-zero code), before its result or after it
    while its interpreter shut down, or hanging, fails the test with that fact; an
    exception in the child is re-raised here as AssertionError.  (A crash at exit is a
    crash of the host: pythonfmu 0.7.0's double release at exit, see README, FMUs, is
    prevented inside the slave, so no such crash is excused.)"""
    import queue as queue_module
    import time

    ctx = multiprocessing.get_context("spawn")
    results = ctx.Queue()
    proc = ctx.Process(target=_child, args=(results, func, args, kwargs))
    proc.start()
    deadline = time.monotonic() + timeout
    outcome = None
    while outcome is None:
        try:
            outcome = results.get(timeout=0.2)
        except queue_module.Empty:
            if not proc.is_alive():
                try:
                    outcome = results.get(timeout=1.0)
                except queue_module.Empty:
                    proc.join()
                    pytest.fail(f"child process crashed without a result: exit code {proc.exitcode}")
            elif time.monotonic() > deadline:
                proc.kill()
                proc.join()
                pytest.fail(f"child process gave no result within {timeout} s")
    proc.join(timeout=30)
    status, value = outcome
    if status == "error":
        raise AssertionError(f"exception in child process: {value}")
    if proc.exitcode != 0:
        pytest.fail(f"child process crashed after reporting: exit code {proc.exitcode} "
                    f"({getattr(func, '__name__', func)})")
    return value


def assert_fmutool_check_passes(fmu_path: str) -> None:
    """fmu-manipulation-toolbox's ``fmutool -input X.fmu -check``: exit 0, "compliant
    with FMI-2.0", "No semantic error", no ERROR or WARNING line (skips the test if
    fmutool is not installed)."""
    import subprocess

    from trackcore.fmu_validation import fmutool_executable

    tool = fmutool_executable()
    if tool is None:
        pytest.skip("fmutool (fmu-manipulation-toolbox) is not installed")
    run = subprocess.run([tool, "-input", fmu_path, "-check"], capture_output=True, text=True, timeout=120)
    text = run.stdout + run.stderr
    assert run.returncode == 0, text
    assert "compliant with FMI-2.0" in text and "No semantic error" in text, text
    assert not [line for line in text.splitlines() if line.lstrip().startswith(("ERROR", "WARNING"))], text


def assert_parameter_as_in_library(variable, name: str) -> None:
    """An FMU parameter variable (fmpy ModelVariable) carries the library's unit for
    TrackParameters field ``name`` and its Table 1 default as start value (the damping
    of the railpad / ballast layer for the viscous coefficients left None there)."""
    from trackcore.parameters import TrackParameters, parameter_info

    unit = parameter_info()[name][1]
    assert variable.unit == (None if unit == "1" else unit.replace(" ", ".")), name
    defaults = TrackParameters()
    default = getattr(defaults, name)
    if default is None:
        default = (defaults.railpad if name == "railpad_damping" else defaults.ballast).damping
    assert float(variable.start) == default, name
