"""Verification of the impact solver against independent references (SI units):
the linear limit against the analytical discrete-support receptance, the reduced model
against the full FE model (Newmark), time-step convergence, static equilibrium, a free
flight in closed form and the wheelset against the half track."""
from __future__ import annotations

import math

import numpy as np
import pytest

from trackcore import analytical
from trackcore.interaction import (HertzContact, InteractionStepper, RigidTrack, Sine, TabulatedProfile, Vehicle,
                                   WheelFlat, build_track, integrate, linearised_stiffness, simulate_impact)
from trackcore.parameters import TrackParameters
from trackcore.studies.common import PINNED_PINNED_BAND_HZ

#: Model 2 for the linear limit: 67 sleepers, 16 elements per span, absorbing ends, load
#: above a sleeper -- the FE model closest to the infinite track (its own receptance is
#: within 0.94 % of the analytical one outside the pinned-pinned band, 3.3 % inside).
LINEAR_OPTIONS = dict(elements_per_span=16, ends="absorbing")
#: A steady single-frequency response below 2 kHz needs the reduced receptance only up to
#: 2 kHz: the linear runs reduce to 2.5 kHz.
LINEAR_F_MAX = 2500.0
SMALL_MESH = dict(n_sleepers=9, elements_per_span=4)


@pytest.fixture(scope="module")
def linear_track():
    return build_track("fe2d", TrackParameters(), LINEAR_OPTIONS, f_max=LINEAR_F_MAX)


def _steady_amplitude(res, frequency, periods):
    """Amplitude [N] of the contact force at ``frequency`` [Hz], least-squares fit of
    a cos + b sin + c over the last ``periods`` periods."""
    t, f = res.time, res.contact_force[:, 0]
    w = 2 * np.pi * frequency
    m = t >= t[-1] - periods / frequency
    x = np.column_stack([np.cos(w * t[m]), np.sin(w * t[m]), np.ones(m.sum())])
    c, *_ = np.linalg.lstsq(x, f[m], rcond=None)
    return math.hypot(c[0], c[1])


def _linear_limit_errors(track, frequencies, reference):
    veh, contact = Vehicle(), HertzContact()
    k_h = linearised_stiffness(veh.static_wheel_load, contact.constant(veh.wheel_radius))
    speed, amplitude = 20.0, 1e-7
    errors = {}
    for f in frequencies:
        w = 2 * np.pi * f
        # run until the start transient has decayed: 0.1 s plus 6 periods (0.25 s at 20 Hz,
        # 0.35 s in the pinned-pinned band, whose modes are the least damped)
        duration = 0.1 + 6 / f
        if f < 50:
            duration = 0.25 + 4 / f
        if PINNED_PINNED_BAND_HZ[0] <= f <= PINNED_PINNED_BAND_HZ[1]:
            duration = 0.35
        res = simulate_impact("fe2d", track.params, track.options, irregularity=Sine(speed / f, amplitude),
                              speed=speed, duration=duration, track=track)
        alpha = reference(f)
        expected = amplitude / abs(-1 / (veh.wheel_mass * w**2) + 1 / k_h + alpha)
        errors[f] = _steady_amplitude(res, f, 4) / expected - 1
    return errors


def _analytical(f):
    return analytical.discrete_receptance(TrackParameters(), [f], "sleeper")[0]


def test_linear_limit_against_the_analytical_receptance(linear_track):
    """A tiny sinusoidal roughness r (0.1 um) gives a steady contact-force amplitude
    r / |alpha_wheel + 1/k_H + alpha_rail| (free wheel alpha_wheel = -1/(m w^2), k_H the
    Hertz stiffness linearised at the static load, alpha_rail the exact receptance of the
    infinite discretely supported track, :func:`trackcore.analytical.discrete_receptance`).
    Tolerance 2 %: the FE model itself is within 0.94 % of the analytical receptance's
    force prediction at these frequencies (outside the pinned-pinned band)."""
    errors = _linear_limit_errors(linear_track, (50.0, 400.0, 1200.0, 2000.0), _analytical)
    for f, e in errors.items():
        assert abs(e) < 0.02, f"{f} Hz: {100 * e:+.2f} %"


@pytest.mark.slow
def test_linear_limit_from_20_hz_to_2_khz(linear_track):
    """The linear limit on a grid from 20 Hz to 2 kHz: against the analytical receptance
    outside the pinned-pinned band (890-1030 Hz, where the finite FE track is 3.3 % off
    the infinite one), and inside it against the full FE model's own frequency-domain
    receptance (sparse solve, independent of the reduction and the time stepping).
    Tolerance 2 %."""
    grid = (20.0, 50.0, 100.0, 200.0, 400.0, 700.0, 850.0, 1200.0, 1600.0, 2000.0)
    errors = _linear_limit_errors(linear_track, grid, _analytical)
    errors.update(_linear_limit_errors(linear_track, (950.0,),
                                       lambda f: linear_track.system.receptance([f])[0, 0, 0]))
    for f, e in errors.items():
        assert abs(e) < 0.02, f"{f} Hz: {100 * e:+.2f} %"


@pytest.fixture(scope="module")
def fe2d_track():
    return build_track("fe2d")


@pytest.mark.parametrize("speed_kmh", [50.0, 100.0])
def test_reduced_model_matches_the_full_fe_model(fe2d_track, speed_kmh):
    """50 mm wheel flat on Model 2 (default mesh): the reduced state space (default band
    and step) against the full FE model integrated by Newmark at h = 2e-6 s (no
    reduction, no modal stepping; its own step error is ~1e-5 of the peak).  Peak force
    within 1 %, force history within 2 % of the peak, time without contact within 2 %."""
    kw = dict(irregularity=WheelFlat(0.05), speed=speed_kmh / 3.6, track=fe2d_track)
    red = simulate_impact("fe2d", **kw)
    full = simulate_impact("fe2d", method="full", time_step=2e-6, **kw)
    ratio = int(round(red.meta["time_step_s"] / 2e-6))
    f_full = full.contact_force[::ratio, 0][: red.time.size]
    np.testing.assert_allclose(full.time[::ratio][: red.time.size], red.time, rtol=0, atol=1e-12)
    peak = full.peak_force()
    assert red.peak_force() == pytest.approx(peak, rel=0.01)
    assert np.max(np.abs(red.contact_force[:, 0] - f_full)) < 0.02 * peak
    assert red.summary()["loss_of_contact_s"] == pytest.approx(full.summary()["loss_of_contact_s"], rel=0.02)
    assert peak > 2e5                                    # a real impact, with loss of contact
    assert full.summary()["loss_of_contact_s"] > 1e-4


def test_peak_force_converges_with_the_time_step(fe2d_track):
    """Flat at 100 and 200 km/h on Model 2: the peak force at the default step (1e-5 s)
    is within 0.1 % of the run at 1/8 of it, and the coarser steps err more."""
    for kmh in (100.0, 200.0):
        peaks = {}
        for h in (4e-5, 1e-5, 1.25e-6):
            peaks[h] = simulate_impact("fe2d", irregularity=WheelFlat(0.05), speed=kmh / 3.6, time_step=h,
                                       track=fe2d_track).peak_force()
        fine = peaks[1.25e-6]
        assert abs(peaks[1e-5] / fine - 1) < 1e-3
        assert abs(peaks[4e-5] - fine) > abs(peaks[1e-5] - fine)


def test_second_order_convergence_on_a_smooth_case():
    """Model 1 under a 20 um, 0.1 m sinusoidal roughness at 20 m/s (no loss of contact,
    smooth force): the change of the force at t = 0.02 s falls by ~4 when the step halves
    (second order, like the trapezoidal rule the contact force's linear interpolation
    amounts to; the ratio is 6.5, 4.8, 4.2 from h = 8e-5 s down, approaching 4)."""
    track = build_track("two_dof")
    out = []
    for h in (2e-5, 1e-5, 5e-6):
        res = simulate_impact("two_dof", irregularity=Sine(0.1, 2e-5), speed=20.0, time_step=h, duration=0.02,
                              track=track)
        out.append(res.contact_force[-1, 0])
    ratio = (out[0] - out[1]) / (out[1] - out[2])
    assert 3.5 < ratio < 4.5


def test_linear_limit_of_a_suspended_wheel_on_a_rigid_rail():
    """Wheel (600 kg) on a primary suspension (1.2 MN/m, 20 kN s/m) to a 3000 kg sprung
    mass, on a rigid rail, under a tiny roughness (0.1 um, faded in smoothly): steady
    force amplitude r / |alpha_w + 1/k_H| with the suspended wheel's receptance in closed
    form, 1/alpha_w = -w^2 m_w + k* - k*^2 / (k* - w^2 m_s), k* = k_1 + i w c_1.
    Tolerance 0.1 %: what is left of the start transient (measured <= 2e-4)."""
    veh = Vehicle(primary_stiffness=1.2e6, primary_damping=2e4, sprung_mass=3000.0)
    c_h = HertzContact().constant(veh.wheel_radius)
    k_h = linearised_stiffness(veh.static_wheel_load, c_h)
    speed, amplitude = 20.0, 1e-7
    for f in (20.0, 200.0, 1000.0):
        w = 2 * np.pi * f
        fade = max(0.1, 10 / f)

        def roughness(s, wavelength=speed / f, fade=fade):
            x = np.clip(np.asarray(s) / speed / fade, 0.0, 1.0)
            return amplitude * np.sin(2 * np.pi * np.asarray(s) / wavelength) * x * x * (3 - 2 * x)

        st = InteractionStepper(RigidTrack(1), veh, c_h, [roughness], speed=speed, max_step=1e-5)
        res = integrate(st, fade + max(0.1, 5 / f))
        k_star = veh.primary_stiffness + 1j * w * veh.primary_damping
        inv_alpha = -w**2 * veh.wheel_mass + k_star - k_star**2 / (k_star - w**2 * veh.sprung_mass)
        expected = amplitude / abs(1 / inv_alpha + 1 / k_h)
        assert _steady_amplitude(res, f, 4) == pytest.approx(expected, rel=1e-3)


def test_static_equilibrium_is_exact_at_the_start(fe2d_track):
    """Without an irregularity nothing moves: over 2000 steps the contact force stays at
    the static load to round-off (1e-12 relative), and the initial rail deflection is the
    full FE model's static deflection W L K^-1 B (sparse solve of the full model; the
    reduced basis contains that static vector), to 1e-9."""
    res = simulate_impact("fe2d", irregularity=None, speed=20.0, duration=0.02, track=fe2d_track)
    w = 1e5
    assert np.max(np.abs(res.contact_force[:, 0] / w - 1)) < 1e-12
    static = w * fe2d_track.system.static_compliance()[0, 0]
    assert res.rail_displacement[0, 0] == pytest.approx(static, rel=1e-9)
    assert np.max(np.abs(res.rail_displacement[:, 0] - res.rail_displacement[0, 0])) < 1e-12 * static
    c_h = HertzContact().constant(0.46)
    assert res.wheel_displacement[0, 0] - res.rail_displacement[0, 0] == pytest.approx((w / c_h) ** (2 / 3),
                                                                                       rel=1e-12)


def test_free_flight_after_a_step_down_on_a_rigid_rail():
    """A wheel (600 kg, W = 100 kN) on a rigid rail that drops by d = 1 mm in a step: the
    contact opens at once (d > delta_0 = (W/C_H)^(2/3)) and the wheel falls freely under
    W, so the compression delta_0 - d + W t^2 / (2 m) closes after
    t_f = sqrt(2 m (d - delta_0) / W) (closed form), when it lands at W t_f / m.
    The force jumps at the step, which the linear interpolation of the contact force over
    a step resolves to O(h): tolerance 3 h on t_f, at h = 1e-6 s and 4e-6 s."""
    veh = Vehicle()
    c_h = HertzContact().constant(veh.wheel_radius)
    d, speed, at = 1e-3, 10.0, 0.0500003
    step = TabulatedProfile([0.0, at, at + 1e-9, 1.0], [0.0, 0.0, -d, -d])
    delta0 = (veh.static_wheel_load / c_h) ** (2 / 3)
    t_f = math.sqrt(2 * veh.wheel_mass * (d - delta0) / veh.static_wheel_load)
    for h in (1e-6, 4e-6):
        st = InteractionStepper(RigidTrack(1), veh, c_h, [step], speed=speed, max_step=h)
        res = integrate(st, at / speed + 1.3 * t_f)     # the first flight and landing, not the bounce
        assert res.summary()["loss_of_contact_s"] == pytest.approx(t_f, abs=3 * h)
        flying = (res.time > at / speed + 0.1 * t_f) & (res.time < at / speed + 0.9 * t_f)
        assert np.all(res.contact_force[flying, 0] == 0.0)
        # mid-flight the wheel follows the free-fall parabola (to the same O(h))
        i = np.argmin(np.abs(res.time - (at / speed + 0.5 * t_f)))
        fall = res.wheel_displacement[i, 0] - res.wheel_displacement[0, 0]
        tau = res.time[i] - at / speed
        assert fall == pytest.approx(veh.static_wheel_load * tau**2 / (2 * veh.wheel_mass), abs=3 * h * 1e5 / 600 * tau)


def test_wheelset_on_symmetric_track_equals_the_half_track():
    """Model 3 (rigid sleepers) loaded symmetrically is Model 2 with the same mesh (its
    receptance agrees to 1e-14), so a wheelset with the same flat on both wheels (roll
    inertia 300 kg m^2, not the decoupling value) must give Model 2's single-wheel contact
    force: full FE models (Newmark) both, to 1e-9 of the peak."""
    veh = Vehicle(wheelset_roll_inertia=300.0)
    kw = dict(irregularity=WheelFlat(0.05), speed=25.0, method="full", vehicle=veh)
    three = simulate_impact("fe3d_rigid_sleeper", options=SMALL_MESH, **kw)
    two = simulate_impact("fe2d", options=SMALL_MESH, **kw)
    peak = two.peak_force()
    for side in (0, 1):
        assert np.max(np.abs(three.contact_force[:, side] - two.contact_force[:, 0])) < 1e-9 * peak


def test_flexible_sleeper_wheelset_runs():
    """Model 4 carries a wheelset too (small mesh): finite, starts at the static load and
    gives an impact above it."""
    res = simulate_impact("fe3d_flexible_sleeper", options=SMALL_MESH, irregularity=WheelFlat(0.05),
                          speed=25.0, f_max=3000)
    assert res.n_contacts == 2
    assert res.contact_force[0] == pytest.approx([1e5, 1e5], rel=1e-12)
    assert res.peak_force() > 1.5e5


@pytest.mark.slow
def test_ballast_model_runs():
    """Model 5 (half track, brick-element ballast; 9-sleeper mesh to keep the reduction
    short): finite, starts at the static load and gives an impact above it."""
    res = simulate_impact("fe3d_ballast", options=dict(n_sleepers=9), irregularity=WheelFlat(0.05),
                          speed=25.0, f_max=2000)
    assert res.contact_force[0, 0] == pytest.approx(1e5, rel=1e-12)
    assert res.peak_force() > 1.5e5
