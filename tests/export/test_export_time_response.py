"""Time response of the native FMUs through fmpy against the library's stepper.

Reference: trackcore.statespace.ZohStepper on the same StateSpace, force history and
step sizes (including a change of step size, so that Phi and Gamma are recomputed in
C).  Tolerance: the round-off bound of a second modal implementation (see
export_helpers.zoh_reference: eps * cond(V) * max sum_k |(C V)_k z_k|), which for FE2D
is ~1e-11 of the peak output; a wrong coefficient or a missed recomputation at the step
change gives differences many orders of magnitude larger."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from export_helpers import zoh_reference
from native_session import NativeSession

CASES = [(m, v) for m in ("two_dof", "fe2d", "synthetic") for v in (2, 3)]


def _history(n_inputs: int, n: int = 600):
    rng = np.random.default_rng(7)
    forces = 1e5 * rng.standard_normal((n, n_inputs))
    steps = np.where(np.arange(n) < n // 3, 1e-5, np.where(np.arange(n) < 2 * n // 3, 4.7e-5, 1e-5))
    return forces, steps


@pytest.mark.parametrize("model,version", CASES)
def test_native_fmu_equals_zoh_stepper(native_fmus, model, version):
    fmu = native_fmus[model, version]
    ss = fmu.source.state_space
    forces, steps = _history(len(ss.input_names))
    y_ref, bound = zoh_reference(ss, forces, steps)
    with NativeSession(str(fmu.path)) as s:
        s.initialise()
        y = s.run(forces, steps, inputs=ss.input_names, outputs=ss.output_names)
    err = np.abs(y - y_ref).max(axis=0)
    assert np.all(err <= bound), (err, bound, np.abs(y_ref).max(axis=0))
    # the bound is round-off: far below the response itself
    assert np.all(bound <= 1e-9 * np.abs(y_ref).max(axis=0))


@pytest.mark.parametrize("version", [2, 3])
def test_modal_state_equals_zoh_stepper_state(native_fmus, version):
    """The serialised FMU state holds the C stepper's modal coordinates (a, b) of each
    oscillating pair; they equal Re, Im of ZohStepper's modal coordinate of the same
    eigenvalue (the two recursions do the same floating-point operations on the same
    modal data -- the stepper's eigen-decomposition run with the export's BLAS thread
    setting; the bound allows a few ulps for the libm functions)."""
    from trackcore.linalg import single_blas_thread
    from trackcore.statespace import ZohStepper

    fmu = native_fmus["fe2d", version]
    ss = fmu.source.state_space
    forces, steps = _history(1, 300)
    stepper = single_blas_thread(ZohStepper)(ss)
    for f, h in zip(forces, steps):
        stepper.step(f, float(h))
    with NativeSession(str(fmu.path)) as s:
        s.initialise()
        s.run(forces, steps)
        state = s.get_state()
        data = s.serialize(state)
        s.free_state(state)
    n = ss.n_states
    values = struct.unpack_from(f"<{1 + 1 + 2 + n}d", data, 40)
    x = np.array(values[4:])
    z = stepper.z
    lam = stepper.eigenvalues
    upper = np.flatnonzero(lam.imag > 0)
    assert len(upper) == n // 2
    zc = x[0::2] + 1j * x[1::2]
    err = np.abs(zc - z[upper])
    assert np.all(err <= 64 * np.finfo(float).eps * np.abs(z).max()), err.max() / np.abs(z).max()


def test_fmi2_and_fmi3_agree_exactly(native_fmus):
    """Same C core, same data: the FMI 2 and FMI 3 FMUs give identical outputs."""
    forces, steps = _history(1, 200)
    runs = []
    for version in (2, 3):
        with NativeSession(str(native_fmus["fe2d", version].path)) as s:
            s.initialise()
            runs.append(s.run(forces, steps))
    assert np.array_equal(runs[0], runs[1])


def test_simulate_fmu_runs_the_native_fmu(native_fmus):
    """fmpy.simulate_fmu (its own master loop, held input) gives the stepper's response
    to a constant force (reference: ZohStepper, same tolerance as above)."""
    from fmpy import simulate_fmu

    fmu = native_fmus["two_dof", 2]
    h, n = 1e-4, 100
    signal = np.array([(0.0, 1e5), (1.0, 1e5)], dtype=[("time", float), ("wheel_force", float)])
    result = simulate_fmu(str(fmu.path), stop_time=n * h, output_interval=h, input=signal,
                          output=["rail_displacement", "rail_velocity"])
    y = np.column_stack([result["rail_displacement"], result["rail_velocity"]])[1:]
    y_ref, bound = zoh_reference(fmu.source.state_space, np.full((n, 1), 1e5), np.full(n, h))
    assert y.shape == y_ref.shape
    assert np.all(np.abs(y - y_ref).max(axis=0) <= bound)


def test_libcosimpy_run_equals_the_stepper_and_fmpy(native_fmus):
    """A second, independent master: OSP libcosim (libcosimpy) runs the native FMI 2
    FE2D FMU, force overridden before every step; equal to the fmpy run (fixed step: libcosim's step size is an
    integer number of ns).  Reference and tolerance as above.  Run in a child process,
    which must exit normally."""
    pytest.importorskip("libcosimpy")
    import fmu_children
    from fmu_helpers import run_in_child

    fmu = native_fmus["fe2d", 2]
    forces, _ = _history(1, 200)
    h = 2e-5
    r = run_in_child(fmu_children.libcosim_run, str(fmu.path), forces[:, 0].tolist(), h)
    y = np.array(r["outputs"])
    y_ref, bound = zoh_reference(fmu.source.state_space, forces, np.full(len(forces), h))
    assert y.shape == y_ref.shape
    assert np.all(np.abs(y - y_ref).max(axis=0) <= bound)
    # and the fmpy run of the same FMU (FMU2Slave loop, same forces and step), to the same
    # round-off bound: not bit for bit, because libcosim passes each step size as the
    # difference of two time points (ulps off h, so the FMU recomputes its coefficients)
    with NativeSession(str(fmu.path)) as s:
        s.initialise()
        y_fmpy = s.run(forces, np.full(len(forces), h))
    diff = np.abs(y - y_fmpy).max(axis=0)
    assert np.all(diff <= bound)
