"""Time stepping: the exact zero-order-hold stepper of the reduced model
(trackcore.statespace.ZohStepper) and the Newmark reference for the full model
(trackcore.timestepping).

Independent references: closed-form responses of a damped single-dof oscillator (to
verify the Newmark reference itself), scipy.signal.cont2discrete / scipy.linalg.expm of
the block matrix [[A, B], [0, 0]] h (exact ZOH discretisation by another route), the
full-model Newmark response with a Richardson error estimate (for the reduced stepper),
the full model's static compliance L K^{-1} B, and the Poisson (alias) sum of the
continuous receptance for the ZOH-identified response.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig

from trackcore.models import fe2d, two_dof
from trackcore.parameters import ParameterError, TrackParameters
from trackcore.statespace import state_space_model
from trackcore.statespace import ZohStepper
from trackcore.system import SecondOrderSystem
from trackcore.timestepping import NewmarkIntegrator, newmark_response, richardson, zoh_response

F0 = 1.0e4                                            # force amplitude [N]


@pytest.fixture(scope="module")
def fe2d_models():
    """Model 2 (Table 1, free ends, load above the middle sleeper): the full system and
    the state space of its reduction (1 % to 2 kHz)."""
    system = fe2d.build(TrackParameters())
    return system, state_space_model(system)


@pytest.fixture(scope="module")
def two_dof_ss():
    return state_space_model(two_dof.build(TrackParameters()))


def sdof(m=10.0, c=400.0, k=4.0e6) -> SecondOrderSystem:
    """Single-dof oscillator [kg, N s/m, N/m]: f_n = 100.7 Hz, zeta = 0.032."""
    return SecondOrderSystem(np.array([[m]]), np.array([[c]]), np.array([[k]]), np.array([[1.0]]),
                             np.array([[1.0]]))


def zoh_reference(ss, u, steps):
    """Outputs after each step by x_{k+1} = Ad x_k + Bd u_k with (Ad, Bd) from
    scipy.signal.cont2discrete(method='zoh') for each step size in ``steps``."""
    cache = {}
    x = np.zeros(ss.n_states)
    out = []
    for uk, h in zip(u, steps):
        if h not in cache:
            cache[h] = sig.cont2discrete((ss.A, ss.B, ss.C, ss.D), h, method="zoh")[:2]
        ad, bd = cache[h]
        x = ad @ x + bd @ np.atleast_1d(uk)
        out.append(ss.C @ x)
    return np.array(out)


# ----------------------------------------------------------------------------- Newmark itself
def test_newmark_step_sdof_second_order():
    """Reference: closed-form step response of a damped oscillator,
    x = F/k [1 - e^{-zeta w t} (cos w_d t + zeta w / w_d sin w_d t)].  Newmark (average
    acceleration) is second order: halving h divides the error by 4 (3.6 ... 4.4).  Its
    error is a period error (w h)^2 / 12 = 3.3e-4 at w_n h = 0.063, i.e. a phase lag
    2 pi f_n t 3.3e-4 on an oscillation of amplitude e^{-zeta w_n t} F/k; the product
    peaks at t = 1 / (zeta w_n) = 0.05 s at 0.38 % of F/k: bound 0.5 %."""
    m, c, k = 10.0, 400.0, 4.0e6
    wn, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - zeta**2)
    h = 1.0e-4
    n = int(round(0.1 / h))
    t = h * np.arange(n + 1)
    exact = F0 / k * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    errs = []
    for sub in (1, 2):
        r = newmark_response(sdof(m, c, k), np.full(n, F0), h, substeps=sub)
        errs.append(np.abs(r.displacement[:, 0] - exact).max() / (F0 / k))
    assert errs[0] < 5e-3
    assert 3.6 < errs[0] / errs[1] < 4.4


def test_newmark_linear_ramp_sdof():
    """Reference: closed-form response to a ramp force f = a t from rest,
    x = a/k (t - c/k) + e^{-sigma t}(A cos w_d t + B sin w_d t), A = a c / k^2,
    B = (sigma A - a/k) / w_d.  ``interpolation='linear'`` applies the mid-step mean of the
    linear force; second order again (error ratio 3.6 ... 4.4 when h is halved)."""
    m, c, k, a = 10.0, 400.0, 4.0e6, 1.0e5
    wn, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    sigma, wd = zeta * wn, wn * np.sqrt(1 - zeta**2)
    A = a * c / k**2
    B = (sigma * A - a / k) / wd
    h = 1.0e-4
    t = h * np.arange(1001)
    exact = a / k * (t - c / k) + np.exp(-sigma * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))
    errs = []
    for sub in (1, 2):
        r = newmark_response(sdof(m, c, k), a * t, h, substeps=sub, interpolation="linear")
        errs.append(np.abs(r.displacement[:, 0] - exact).max() / np.abs(exact).max())
    assert errs[0] < 1e-3
    assert 3.6 < errs[0] / errs[1] < 4.4


def test_newmark_rejects_hysteretic_and_bad_step():
    """Time integration needs viscous damping; h must be positive (ParameterError)."""
    with pytest.raises(ParameterError, match="hysteretic"):
        NewmarkIntegrator(fe2d.build(TrackParameters(railpad_loss_factor=0.2), n_sleepers=5))
    with pytest.raises(ParameterError, match="time step"):
        newmark_response(sdof(), np.ones(3), -1e-4)
    with pytest.raises(ParameterError, match="NaN"):
        newmark_response(sdof(), np.array([1.0, np.nan]), 1e-4)


# ----------------------------------------------------------------------------- ZOH exactness
@pytest.mark.parametrize("h", [1e-5, 1e-4, 1e-3])
@pytest.mark.slow
def test_zoh_stepper_exact_vs_cont2discrete(two_dof_ss, fe2d_models, h):
    """Reference: scipy.signal.cont2discrete(method='zoh') (matrix exponential of the
    block matrix), recursion in the physical state.  ZohStepper (modal coordinates)
    agrees to round-off: 1e-10 of the largest output over 300 random held inputs, for
    Model 1 (4 states) and reduced Model 2 (~120 states, cond(V) ~ 4e4)."""
    rng = np.random.default_rng(7)
    u = F0 * rng.standard_normal(300)
    for ss in (two_dof_ss, fe2d_models[1]):
        y = zoh_response(ss, u, h)
        ref = zoh_reference(ss, u, [h] * u.size)
        got = np.hstack([y.displacement[1:], y.velocity[1:]])
        assert np.abs(got - ref).max(axis=0) == pytest.approx(0, abs=1e-10 * np.abs(ref).max())
        assert np.all(np.abs(got - ref).max(axis=0) <= 1e-10 * np.abs(ref).max(axis=0))


def test_zoh_block_expm_matches_cont2discrete(two_dof_ss):
    """Reference for the reference: expm([[A, B], [0, 0]] h) gives (Ad, Bd) as in
    cont2discrete (1e-12)."""
    ss = two_dof_ss
    h = 2.0e-5
    n, m = ss.n_states, ss.B.shape[1]
    e = sla.expm(np.block([[ss.A, ss.B], [np.zeros((m, n + m))]]) * h)
    ad, bd = sig.cont2discrete((ss.A, ss.B, ss.C, ss.D), h, method="zoh")[:2]
    np.testing.assert_allclose(e[:n, :n], ad, rtol=0, atol=1e-12 * np.abs(ad).max())
    np.testing.assert_allclose(e[:n, n:], bd, rtol=0, atol=1e-12 * np.abs(bd).max())


@pytest.mark.slow
def test_variable_step_size(fe2d_models):
    """Reference: the ZOH recursion with the exact (Ad, Bd) of each step size.  Changing
    h mid-run (1e-5 -> 3e-5 -> 1e-5 -> 2.5e-4 s) gives the reference at every step
    (1e-10 of the largest output): the coefficients are recomputed when h changes."""
    ss = fe2d_models[1]
    steps = [1e-5] * 60 + [3e-5] * 60 + [1e-5] * 30 + [2.5e-4] * 20
    u = F0 * np.sin(np.arange(len(steps)) / 7.0)
    st = ZohStepper(ss)
    got = np.array([st.step(uk, h) for uk, h in zip(u, steps)])
    ref = zoh_reference(ss, u, steps)
    assert np.all(np.abs(got - ref).max(axis=0) <= 1e-10 * np.abs(ref).max(axis=0))


@pytest.mark.slow
def test_state_roundtrip_restores_exact_trajectory(fe2d_models):
    """get_state / set_state (through JSON, as an FMU serialises it) restore the exact
    trajectory: the outputs after restoring are bit-identical, in the same stepper and
    in a fresh one; reset() returns to rest."""
    ss = fe2d_models[1]
    rng = np.random.default_rng(3)
    u = F0 * rng.standard_normal(120)
    st = ZohStepper(ss)
    for uk in u[:50]:
        st.step(uk, 1e-5)
    saved = json.loads(json.dumps(st.get_state()))
    first = np.array([st.step(uk, 1e-5) for uk in u[50:]])
    st.set_state(saved)
    again = np.array([st.step(uk, 1e-5) for uk in u[50:]])
    np.testing.assert_array_equal(first, again)
    other = ZohStepper(ss)
    other.set_state(saved)
    np.testing.assert_array_equal(np.array([other.step(uk, 1e-5) for uk in u[50:]]), first)
    st.reset()
    assert np.all(st.outputs() == 0)
    with pytest.raises(ValueError):
        st.set_state(saved[:-1])


# ----------------------------------------------------------------------------- reduced vs full
def _newmark_converged(system, u, h):
    """Newmark with steps h and h/2 over each held interval, Richardson-extrapolated:
    (displacement, velocity, error estimate of the displacement, of the velocity)."""
    a = newmark_response(system, u, h, substeps=1)
    b = newmark_response(system, u, h, substeps=2)
    d, ed = richardson(a.displacement, b.displacement)
    v, ev = richardson(a.velocity, b.velocity)
    return d, v, ed, ev


def _hann_pulse(duration, h, n):
    t = h * (np.arange(n) + 0.5)                        # held value: the mid-step value
    return np.where(t < duration, F0 * np.sin(np.pi * t / duration) ** 2, 0.0)


@pytest.mark.slow
def test_pulse_response_reduced_vs_full_newmark(fe2d_models):
    """Reference: Newmark on the full FE model (no reduction; 2709 dofs), steps 1e-5 and
    5e-6 s, Richardson-extrapolated (its own error estimate is asserted below 0.1 % of
    the peak).  Input: a 1 ms sin^2 (Hann) pulse of 10 kN, held per 1e-5 s step for both
    models, over 25 ms (the free-end reflections, 21 m away, arrive inside the window;
    both models contain them).  The pulse has 0.05 % of its energy above 2 kHz, where the
    reduced model has no accuracy claim, so the rail displacement is expected within the
    reduction tolerance: 1 % of its peak (measured 0.12 %)."""
    system, ss = fe2d_models
    h, n = 1e-5, 2500
    u = _hann_pulse(1e-3, h, n)
    d_ref, _, d_err, _ = _newmark_converged(system, u, h)
    y = zoh_response(ss, u, h)
    peak = np.abs(d_ref).max()
    assert np.abs(d_err).max() < 1e-3 * peak
    assert np.abs(y.displacement - d_ref).max() <= 0.01 * peak


@pytest.mark.slow
def test_pulse_velocity_reduced_vs_full_newmark(fe2d_models):
    """Reference: as above (full-model Newmark, Richardson).  The rail velocity weights
    high frequencies by w, so the pulse is 2 ms (1.4e-5 of its energy above 2 kHz); the
    velocity is expected within 1 % of its peak (measured 0.4 %; with the 1 ms pulse it is
    1.9 %, the out-of-band share)."""
    system, ss = fe2d_models
    h, n = 1e-5, 2500
    u = _hann_pulse(2e-3, h, n)
    _, v_ref, _, v_err = _newmark_converged(system, u, h)
    y = zoh_response(ss, u, h)
    peak = np.abs(v_ref).max()
    assert np.abs(v_err).max() < 2e-3 * peak
    assert np.abs(y.velocity - v_ref).max() <= 0.01 * peak


@pytest.mark.slow
def test_step_response_reduced_vs_full_newmark(fe2d_models):
    """Reference: full-model Newmark (Richardson) for a 10 kN step held from t = 0, over
    25 ms.  A step's spectrum falls only as 1/f, so the first wavefront (t < 1 ms) carries
    content far above 2 kHz that the reduced model does not claim (there the difference
    is 1.1 % of the static displacement); from 1 ms on the response is in-band and the
    displacement is expected within 1 % of the static displacement (measured 0.46 %;
    0.07 % after 5 ms)."""
    system, ss = fe2d_models
    h, n = 1e-5, 2500
    u = np.full(n, F0)
    d_ref, _, d_err, _ = _newmark_converged(system, u, h)
    y = zoh_response(ss, u, h)
    static = F0 * system.static_compliance()[0, 0]
    assert np.abs(d_err).max() < 1e-3 * static
    late = slice(int(round(1e-3 / h)), None)
    assert np.abs(y.displacement[late] - d_ref[late]).max() <= 0.01 * static


def test_step_response_approaches_static(fe2d_models):
    """Reference: static displacement F L K^{-1} B of the full model (sparse solve).
    After 0.3 s of a held 10 kN step the transient has decayed (the least-damped mode of
    the reduced model decays at >= 41 1/s: e^{-12} ~ 6e-6) and the reduced stepper (exact
    at any h: here 1e-4 s) gives the static displacement to 1e-5 and zero velocity.  The
    full-model Newmark (h = 1e-4 s) approaches it too (1e-5; the trapezoidal rule is exact
    in statics)."""
    system, ss = fe2d_models
    static = F0 * system.static_compliance()[0, 0]
    y = zoh_response(ss, np.full(3000, F0), 1e-4)
    assert abs(y.displacement[-1, 0] - static) <= 1e-5 * static
    assert abs(y.velocity[-1, 0]) <= 1e-5 * static / 1e-2
    r = newmark_response(system, np.full(3000, F0), 1e-4)
    assert abs(r.displacement[-1, 0] - static) <= 1e-5 * static


# ----------------------------------------------------------------------------- hold effect
@pytest.mark.parametrize("h", [2e-5, 1e-4])
@pytest.mark.slow
def test_zoh_identified_response_is_alias_sum(fe2d_models, h):
    """Reference: the Poisson (alias) sum of the continuous receptance of the same state
    space, H_id(f) = sum_n H(f + n/h) sinc((f + n/h) h) exp(-i pi (f + n/h) h), |n| <= 200,
    against the DTFT of the stepper's own response to a unit force held over the first
    step (sampled at t_k; 1 s long: decayed to e^{-41}).  Agreement 1e-4 of |H| (sum and
    record truncation); this is the documented hold effect, including the aliases: at
    2 kHz the n != 0 terms are < 0.05 % of H for h = 2e-5 s, and several % for 1e-4 s."""
    ss = fe2d_models[1]
    n_steps = int(round(1.0 / h))
    u = np.zeros(n_steps)
    u[0] = 1.0
    y = zoh_response(ss, u, h).displacement[:, 0]           # y[k] at t_k
    f = np.array([200.0, 1000.0, 2000.0])
    k = np.arange(y.size)
    measured = np.exp(-2j * np.pi * f[:, None] * k[None, :] * h) @ y
    nn = np.arange(-200, 201)
    fn = f[:, None] + nn[None, :] / h
    hn = ss.frequency_response(np.abs(fn).ravel())[:, 0, 0].reshape(fn.shape)
    hn = np.where(fn < 0, np.conj(hn), hn)                  # H(-f) = conj H(f)
    alias_sum = (hn * np.sinc(fn * h) * np.exp(-1j * np.pi * fn * h)).sum(axis=1)
    h0 = ss.frequency_response(f)[:, 0, 0]
    np.testing.assert_allclose(measured, alias_sum, rtol=0, atol=1e-4 * np.abs(h0).min())
    main = h0 * np.sinc(f * h) * np.exp(-1j * np.pi * f * h)
    alias_share = abs(measured[-1] - main[-1]) / abs(main[-1])
    if h == 2e-5:
        assert alias_share < 5e-4
    else:
        assert 0.01 < alias_share < 0.2


@pytest.mark.slow
def test_two_input_pulses_reduced_vs_full_newmark():
    """Reference: full-model Newmark (Richardson) with two wheel forces 1.3 m apart (Model 2
    with a second input; collocated outputs): overlapping 2 ms sin^2 pulses of 10 kN and
    5 kN.  Both rail displacements from the reduced MIMO stepper within 1 % of their peaks
    (the reduction tolerance; measured 0.02 %)."""
    s = fe2d.build(TrackParameters())
    b = np.zeros((s.n_dofs, 2))
    b[2 * s.info["load_node"], 0] = 1.0
    b[2 * (s.info["load_node"] + 2 * s.info["elements_per_span"]), 1] = 1.0
    system = SecondOrderSystem(s.mass, s.damping, s.stiffness, b, b.T, input_names=("f1", "f2"),
                               output_names=("rail_displacement_1", "rail_displacement_2"))
    h, n = 1e-5, 1500
    u = np.column_stack([_hann_pulse(2e-3, h, n), 0.5 * np.roll(_hann_pulse(2e-3, h, n), 100)])
    d_ref, _, d_err, _ = _newmark_converged(system, u, h)
    y = zoh_response(state_space_model(system), u, h)
    peak = np.abs(d_ref).max(axis=0)
    assert y.displacement.shape == (n + 1, 2)
    assert np.all(np.abs(d_err).max(axis=0) < 1e-3 * peak)
    assert np.all(np.abs(y.displacement - d_ref).max(axis=0) <= 0.01 * peak)
