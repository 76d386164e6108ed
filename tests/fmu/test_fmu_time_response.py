"""Static and transient responses of the FMUs through fmpy.

References: the static compliance of the full FE model (sparse LU of K), the exact
discrete-support solution at 0.01 Hz, eq. (2)'s K_st, and the independent Newmark
(average acceleration) integration of the full, unreduced models
(trackcore.timestepping), Richardson-extrapolated from 10 and 20 substeps per
communication step."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore import registry, timestepping
from trackcore.fmu_host import FmuSession, simulate_fmu_held_input
from trackcore.parameters import TrackParameters

F = 1.0e5  # N, a heavy wheel load


def _one_long_step(path, seconds=1.0, start_values=None):
    """Held force F over a single communication step of ``seconds``: the exact
    zero-order hold then lands on the static deflection (exp(lambda h) ~ 0 for every
    pole; the slowest is ~ -41 1/s for Model 2, -280 1/s for Model 1)."""
    with FmuSession(path) as s:
        s.initialise(start_values)
        return s.run([F], seconds)[-1]


def test_two_dof_static_deflection_is_f_over_k_st(fmus):
    """Model 1 is calibrated to K_st = 2 sqrt(2) (EI)^(1/4) k_s^(3/4) (eq. 2): the static
    deflection is F / K_st (to 1e-9: round-off of the modal solve), velocity zero.
    Against the exact discrete-support track above a sleeper (0.01 Hz), the deflection
    is 4.3 % smaller: K_st describes an Euler-Bernoulli rail on a continuous support,
    and the discrete Timoshenko track is softer; asserted within 5 %."""
    p = TrackParameters()
    w, v = _one_long_step(fmus["TwoDofTrack"])
    assert abs(w * p.static_track_stiffness / F - 1) < 1e-9
    assert abs(v) < 1e-12
    discrete = registry.receptance("analytical_discrete", p, [0.01])[0].real * F
    assert 0.95 < w / discrete < 0.97


def test_fe2d_static_deflection_is_the_analytical_one(fmus):
    """FE2DTrack's static deflection equals the full FE static compliance L K^-1 B to
    1e-6 (the reduction basis contains K^-1 B: exact statics) and the exact infinite
    discrete-support solution at 0.01 Hz to 1e-4 (measured 1e-9: 42.9 m of track and
    0.01 Hz are static enough); it is 4.5 % softer than F / K_st (see the 2-dof test)."""
    p = TrackParameters()
    w, v = _one_long_step(fmus["FE2DTrack"])
    full = registry.build_system("fe2d", p).static_compliance()[0, 0] * F
    discrete = registry.receptance("analytical_discrete", p, [0.01])[0].real * F
    assert abs(w / full - 1) < 1e-6
    assert abs(w / discrete - 1) < 1e-4
    assert abs(v) < 1e-9


def test_constant_force_settles_to_the_static_deflection(fmus):
    """Held F for 0.3 s at the default step 5e-5 s: both FMUs settle to the deflection
    of the single long step (slowest decay e^-12 after 0.3 s: within 1e-4)."""
    for name in ("TwoDofTrack", "FE2DTrack"):
        y = simulate_fmu_held_input(fmus[name], np.full(6000, F), 5e-5)
        static = _one_long_step(fmus[name])[0]
        assert abs(y[-1, 0] / static - 1) < 1e-4


def _inputs(h, n, rise):
    t = np.arange(n) * h
    ramp = np.where(t < rise, 0.5 * F * (1 - np.cos(np.pi * t / rise)), F)   # load applied over `rise`
    pulse = np.where(t < rise, 0.5 * F * (1 - np.cos(2 * np.pi * t / rise)), 0.0)  # Hann impact
    return {"step (2 ms rise)": ramp, "impulse (2 ms Hann)": pulse}


def _newmark(system, force, h):
    coarse = timestepping.newmark_response(system, force, h, substeps=10, interpolation="hold")
    fine = timestepping.newmark_response(system, force, h, substeps=20, interpolation="hold")
    w, w_err = timestepping.richardson(coarse.displacement[1:, 0], fine.displacement[1:, 0])
    v, v_err = timestepping.richardson(coarse.velocity[1:, 0], fine.velocity[1:, 0])
    return w, v, w_err, v_err


@pytest.mark.parametrize("name,model,w_tol,v_tol", [
    ("TwoDofTrack", "two_dof", 1e-6, 1e-6),
    pytest.param("FE2DTrack", "fe2d", 0.01, 0.03, marks=pytest.mark.slow),
])
def test_step_and_impulse_responses_match_newmark_on_the_full_model(fmus, name, model, w_tol, v_tol):
    """FMU (h = 5e-5 s, 30 ms) vs Newmark on the full model with the same held force.
    Errors are relative to the peak of the reference.  Model 1 is not reduced: the FMU
    is exact and agrees to 1e-6 (Newmark's own error estimate is below 1e-4, and the
    extrapolated value is far better).  Model 2 is reduced to 1 % in receptance up to
    2 kHz: displacement within 1 % (measured ~1-3e-4); velocity within 3 % (measured
    ~1 %, at the start, where the steps of the held staircase excite the rail above
    2 kHz, outside the reduced model's band).  Newmark's error estimate must be below
    a fifth of each tolerance for the comparison to mean something."""
    h, n = 5e-5, 600
    system = registry.build_system(model, TrackParameters())
    for label, force in _inputs(h, n, 2e-3).items():
        y = simulate_fmu_held_input(fmus[name], force, h)
        w, v, w_err, v_err = _newmark(system, force, h)
        w_scale, v_scale = np.abs(w).max(), np.abs(v).max()
        if model == "fe2d":
            assert np.abs(w_err).max() < w_tol * w_scale / 5, label
            assert np.abs(v_err).max() < v_tol * v_scale / 5, label
        assert np.abs(y[:, 0] - w).max() < w_tol * w_scale, label
        assert np.abs(y[:, 1] - v).max() < v_tol * v_scale, label
