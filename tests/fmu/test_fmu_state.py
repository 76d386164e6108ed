"""FMU state (get/set/serialize), reset and variable step size, through fmpy.

References: the FMU's own uninterrupted trajectory (rollback must reproduce it bit for
bit: the stepper is deterministic and its whole state is saved), an independent ODE
integration of the 2-dof model (scipy DOP853) for variable steps, and the semigroup
property of the exact zero-order hold (one step of 2h = two steps of h for a held
input)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from trackcore.fmu_host import FmuSession
from trackcore.models import two_dof
from trackcore.parameters import TrackParameters

H = 1e-4
NAMES = ["TwoDofTrack", "FE2DTrack"]


def _force(n, seed):
    return 1e5 * np.random.default_rng(seed).standard_normal(n)


@pytest.mark.parametrize("name", NAMES)
def test_rollback_restores_the_exact_trajectory(fmus, name):
    """Save the state, step with one force, restore, step with another, restore, step
    with the first again: identical outputs, time and inputs as at the save."""
    with FmuSession(fmus[name]) as s:
        s.initialise()
        s.run(_force(100, 1), H)
        s.set({"wheel_force": 12345.0})
        saved_out = s.get(["rail_displacement", "rail_velocity", "wheel_force"])
        t_saved = s.time
        state = s.fmu.getFMUstate()
        a = s.run(_force(150, 2), H)
        s.fmu.setFMUstate(state)
        s.time = t_saved
        assert s.get(["rail_displacement", "rail_velocity", "wheel_force"]) == saved_out
        s.run(_force(150, 3), H)
        s.fmu.setFMUstate(state)
        s.time = t_saved
        b = s.run(_force(150, 2), H)
        s.fmu.freeFMUstate(state)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a).max() > 0


@pytest.mark.parametrize("name", NAMES)
def test_serialized_state_continues_in_fresh_instances(fmus, name):
    """A serialised state restored into another instance -- initialised with the same
    parameters, or only instantiated -- continues exactly like the original."""
    with FmuSession(fmus[name], instance_name="original") as s:
        s.initialise()
        s.run(_force(80, 4), H)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        s.fmu.freeFMUstate(state)
        t0 = s.time
        expected = s.run(_force(120, 5), H)
    assert isinstance(blob, bytes) and len(blob) > 0
    for initialise in (True, False):
        with FmuSession(fmus[name], instance_name="restored") as r:
            if initialise:
                r.initialise()
            else:
                r.fmu.setupExperiment(startTime=0.0)
            state = r.fmu.deSerializeFMUstate(blob)
            r.fmu.setFMUstate(state)
            r.fmu.freeFMUstate(state)
            r.time = t0
            got = r.run(_force(120, 5), H)
        np.testing.assert_array_equal(got, expected)


def test_state_carries_its_parameters(fmus):
    """Restoring a state saved with other parameter values (sleeper_mass=400 kg) into a
    default instance rebuilds the model for them: parameter and trajectory follow."""
    path = fmus["TwoDofTrack"]
    with FmuSession(path) as s:
        s.initialise({"sleeper_mass": 400.0})
        s.run(_force(50, 6), H)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        s.fmu.freeFMUstate(state)
        expected = s.run(_force(60, 7), H)
    with FmuSession(path) as d:
        d.initialise()
        default = d.run(_force(60, 7), H)
        state = d.fmu.deSerializeFMUstate(blob)
        d.fmu.setFMUstate(state)
        assert d.get(["sleeper_mass"]) == [400.0]
        got = d.run(_force(60, 7), H)
    np.testing.assert_array_equal(got, expected)
    assert not np.allclose(default, expected)


@pytest.mark.parametrize("name", NAMES)
def test_reset_returns_to_the_instantiated_state(fmus, name):
    """fmi2Reset: parameters back to their start values, model at rest; re-initialised
    it reproduces a fresh instance's trajectory."""
    force = _force(100, 8)
    with FmuSession(fmus[name]) as fresh:
        fresh.initialise()
        expected = fresh.run(force, H)
    with FmuSession(fmus[name]) as s:
        s.initialise({"railpad_stiffness": 3.0e8})
        s.run(force, H)
        s.fmu.reset()
        assert s.get(["railpad_stiffness", "rail_displacement"]) == [195e6, 0.0]
        s.initialise()
        got = s.run(force, H)
    np.testing.assert_array_equal(got, expected)


def _two_dof_reference(steps, forces):
    """Rail displacement and velocity of Model 1 after each held-force interval, by
    DOP853 (rtol 1e-12) on M q'' + C q' + K q = b f -- independent of the FMU's
    state-space / modal / matrix-exponential path."""
    system = two_dof.build(TrackParameters())
    M, C, K = (a.toarray() for a in (system.mass, system.damping, system.stiffness))
    b = system.input_matrix[:, 0]
    Minv = np.linalg.inv(M)
    x = np.zeros(4)
    out = []
    for h, f in zip(steps, forces):
        sol = solve_ivp(lambda t, x: np.concatenate([x[2:], Minv @ (b * f - C @ x[2:] - K @ x[:2])]),
                        (0.0, h), x, method="DOP853", rtol=1e-12, atol=1e-20)
        x = sol.y[:, -1]
        out.append([x[0], x[2]])
    return np.array(out)


def test_variable_step_size_matches_an_independent_integration(fmus):
    """Communication steps from 1e-5 s to 1e-3 s in random order with a held force: the
    FMU's outputs after each step match DOP853 to 1e-7 of the largest value (the
    ODE solver's own accuracy is ~1e-10 here)."""
    rng = np.random.default_rng(9)
    steps = rng.choice([1e-5, 3e-5, 1e-4, 2.5e-4, 1e-3], size=120)
    forces = 1e5 * rng.standard_normal(120)
    with FmuSession(fmus["TwoDofTrack"]) as s:
        s.initialise()
        vr = [s.vr["rail_displacement"], s.vr["rail_velocity"]]
        got, t = [], 0.0
        for h, f in zip(steps, forces):
            s.fmu.setReal([s.vr["wheel_force"]], [f])
            s.fmu.doStep(t, h)
            t += h
            got.append(s.fmu.getReal(vr))
    ref = _two_dof_reference(steps, forces)
    got = np.array(got)
    for j in range(2):
        assert np.abs(got[:, j] - ref[:, j]).max() < 1e-7 * np.abs(ref[:, j]).max()


def test_one_long_step_equals_many_short_ones(fmus):
    """Exact zero-order hold (FE2D, reduced model): with the force held, 1 step of 2 ms,
    2 of 1 ms and 20 of 0.1 ms end in the same state (to round-off, 1e-9 relative)."""
    finals = []
    for n in (1, 2, 20):
        with FmuSession(fmus["FE2DTrack"]) as s:
            s.initialise()
            y = s.run(np.full(n, 1e5), 2e-3 / n)
            finals.append(y[-1])
    finals = np.array(finals)
    scale = np.abs(finals).max(axis=0)
    assert np.all(np.abs(finals - finals[0]) <= 1e-9 * scale)
