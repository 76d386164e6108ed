"""Helpers of the native-FMU tests: the FMU variable declarations of a model (the ones
its pythonfmu FMU uses), a synthetic two-input model, and the stepper reference."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def model_variables(model: str) -> list:
    """The variables of ``model``'s FMUs (:func:`trackcore.fmi.variables.model_variables`,
    the declarations the pythonfmu slave registers), in value-reference order."""
    from trackcore.fmi.variables import model_variables as declared

    return list(declared(model))


def fmutool_executable() -> str | None:
    """fmu-manipulation-toolbox's ``fmutool`` (beside this Python, or on PATH)."""
    import shutil

    beside = Path(sys.executable).parent / "fmutool"
    return str(beside) if beside.exists() else shutil.which("fmutool")


def units():
    """Unit definitions (unit -> SI base-unit exponents) of the FMU variables."""
    from trackcore.fmi.variables import UNITS

    return UNITS


def synthetic_state_space():
    """A small two-rail model with every feature the general C path has: two inputs
    (wheel_force_left/right), four outputs, oscillating pairs and real (overdamped)
    modes.  Three masses [kg] on springs [N/m] and dashpots [N s/m]; the third dof is
    overdamped.  Returns (state space, variable records) with an Integer, a String and a
    Boolean parameter besides a Real one."""
    import numpy as np

    from trackcore.fmi.variables import Variable
    from trackcore.statespace import state_space_from_second_order

    M = np.diag([30.0, 150.0, 5.0])
    K = np.array([[6e8, -4e8, 0.0], [-4e8, 5e8, -1e8], [0.0, -1e8, 1.2e8]])
    C = np.array([[3e4, -1e4, 0.0], [-1e4, 2e4, 0.0], [0.0, 0.0, 4e5]])
    Bf = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    L = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    ss = state_space_from_second_order(M, C, K, Bf, L, input_names=("wheel_force_left", "wheel_force_right"),
                                       output_names=("rail_displacement_left", "rail_displacement_right"))
    def real(name, causality, unit, *, start=None, initial=None, description=""):
        return Variable(name=name, type="Real", causality=causality, variability="continuous", initial=initial,
                        start=start, description=description, unit=unit)

    variables = [
        real("wheel_force_left", "input", "N", start=0.0, description="left wheel force [N]"),
        real("wheel_force_right", "input", "N", start=0.0, description="right wheel force [N]"),
        real("rail_displacement_left", "output", "m", initial="calculated"),
        real("rail_displacement_right", "output", "m", initial="calculated"),
        real("rail_velocity_left", "output", "m/s", initial="calculated"),
        real("rail_velocity_right", "output", "m/s", initial="calculated"),
        Variable(name="railpad_stiffness", type="Real", causality="parameter", variability="fixed", initial="exact",
                 start=6e8, description="", unit="N/m", min=0.0),
        Variable(name="n_sleepers", type="Integer", causality="parameter", variability="fixed", initial="exact",
                 start=3, description="", min=1),
        Variable(name="ends", type="String", causality="parameter", variability="fixed", initial="exact",
                 start="free", description=""),
        Variable(name="symmetric", type="Boolean", causality="parameter", variability="fixed", initial="exact",
                 start=True, description=""),
        Variable(name="n_states", type="Integer", causality="calculatedParameter", variability="fixed",
                 initial="calculated", start=None, description="", min=0),
    ]
    return ss, variables


def zoh_reference(ss, forces, steps):
    """Outputs of trackcore.statespace.ZohStepper for the held ``forces`` (rows) and
    step sizes, and the round-off bound of a second modal implementation, per output:
    eps * cond(V) * max over time of sum_k |(C V)_k z_k|.  cond(V) enters because the
    modal input rows of a conjugate pair, from one solve with V, are conjugate only to
    a backward error of that order, and the C stepper keeps one row of each pair.  The
    stepper's eigen-decomposition runs with the BLAS thread setting of the export
    (trackcore.linalg.single_blas_thread), so that both start from the same modal
    data: another thread count changes V by round-off (well inside the bound, but not
    bit for bit)."""
    import numpy as np

    from trackcore.linalg import single_blas_thread
    from trackcore.statespace import ZohStepper

    stepper = single_blas_thread(ZohStepper)(ss)
    _, V = single_blas_thread(np.linalg.eig)(ss.A)  # the stepper's own decomposition (same call, same data)
    Cm = np.asarray(ss.C) @ V
    y, sums = [], []
    for f, h in zip(np.asarray(forces, dtype=float).reshape(len(steps), -1), steps):
        y.append(stepper.step(f, float(h)))
        sums.append(np.abs(Cm * stepper.z[None, :]).sum(axis=1))
    return np.array(y), np.finfo(float).eps * np.linalg.cond(V) * np.array(sums).max(axis=0)


def run_abuse_sequence(args: list, timeout: float = 300.0):
    """Run a C host's 'abuse' sequence (tests/fmu/native_host: every status checked by the
    host itself) with an empty environment, under valgrind where it is installed (any
    definite, indirect or possible leak or invalid access fails); assert that every
    check passed and the rollback was identical; return the completed process."""
    import shutil
    import subprocess

    if shutil.which("valgrind"):
        args = ["valgrind", "--quiet", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
                "--error-exitcode=99"] + list(args)
    run = subprocess.run(args, capture_output=True, text=True, env={}, timeout=timeout)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "UNEXPECTED" not in run.stdout and "failures 0" in run.stdout
    assert "rollback_identical 1" in run.stdout
    return run


def unpack_fmu(path, folder: Path) -> tuple[Path, str, dict]:
    """Unzip the native FMU at ``path`` into ``folder``: (its Linux binary, its
    instantiation token / GUID, value reference by variable name)."""
    import zipfile

    from fmpy import read_model_description

    with zipfile.ZipFile(path) as z:
        z.extractall(folder)
    (binary,) = Path(folder).glob("binaries/*/*.so")
    md = read_model_description(str(path))
    return binary, md.guid, {v.name: v.valueReference for v in md.modelVariables}
