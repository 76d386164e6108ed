"""Wheel-rail interaction: contact, geometry, vehicle, stepping core, results and input
checks (SI units).  The physics verification against independent references is in
``test_interaction_verification.py``."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from trackcore.interaction import (CSV_COLUMNS, SUMMARY_KEYS, DippedJoint, HertzContact, InteractionStepper,
                                   RigidTrack, RoundedFlat, Sine, TabulatedProfile, Vehicle, WheelFlat, build_track,
                                   contact_ellipse, foh_coefficients, hertz_constant, integrate,
                                   linearised_stiffness, loss_of_contact_time, make_irregularity, make_stepper,
                                   rail_profile_trajectory, simulate_impact, solve_contact,
                                   wheel_centre_trajectory)
from trackcore.interaction.stepper import STEPS_PER_HERTZ_PERIOD
from trackcore.parameters import ParameterError

SMALL_MESH = dict(n_sleepers=9, elements_per_span=4)


# ---------------------------------------------------------------------- Hertz contact
def test_hertz_constant_circular_limit():
    """A wheel and a rail head of equal radii R are crossed cylinders: a circular contact,
    the same as a sphere of radius R on a plane, for which Hertz theory has the closed form
    F = (4/3) E* sqrt(R) delta^1.5 (Johnson, Contact Mechanics, Section 4.2).
    Tolerance: round-off."""
    e_star = 2.1e11 / (2 * (1 - 0.3**2))
    for r in (0.3, 0.5):
        assert hertz_constant(r, r) == pytest.approx(4 / 3 * e_star * math.sqrt(r), rel=1e-12)


def _boussinesq_displacement(x0, y0, a, b, p0, e_star):
    """Combined surface displacement [m] at (x0, y0) under the Hertz pressure
    p0 sqrt(1 - x^2/a^2 - y^2/b^2): (1/(pi E*)) integral p / r dA, in polar coordinates
    about the point (the radial integral of the square root in closed form)."""
    def ray(theta):
        c, s = math.cos(theta), math.sin(theta)
        al = (c / a) ** 2 + (s / b) ** 2
        be = x0 * c / a**2 + y0 * s / b**2
        ga = (x0 / a) ** 2 + (y0 / b) ** 2 - 1.0
        disc = math.sqrt(be * be - al * ga)
        r_hi, r_lo = (-be + disc) / al, (-be - disc) / al
        mid, rad = 0.5 * (r_hi + r_lo), 0.5 * (r_hi - r_lo)
        prim = lambda u: 0.5 * u * math.sqrt(max(rad * rad - u * u, 0.0)) + 0.5 * rad * rad * math.asin(
            max(-1.0, min(1.0, u / rad)))  # noqa: E731
        return p0 * math.sqrt(al) * (prim(rad) - prim(-mid))
    return quad(ray, 0.0, 2 * math.pi, epsabs=0, epsrel=1e-11, limit=200)[0] / (math.pi * e_star)


def test_hertz_ellipse_satisfies_the_contact_conditions():
    """The elliptical solution for a 0.46 m wheel on a 0.3 m rail head: its pressure
    carries the load (P = 2/3 pi a b p0) and its surface displacement, integrated
    numerically from the Boussinesq point-load solution (independent of the elliptic
    integrals used to solve it), equals delta - A x^2 - B y^2 inside the contact
    (A = 1/(2 R_w), B = 1/(2 R_r)).  Tolerance 1e-6: the quadrature's accuracy."""
    e_star = 2.1e11 / (2 * (1 - 0.3**2))
    force = 1.0e5
    c = contact_ellipse(0.46, 0.3, force)
    a, b, p0, delta = c["semi_axis_along"], c["semi_axis_across"], c["max_pressure"], c["compression"]
    assert 2 / 3 * math.pi * a * b * p0 == pytest.approx(force, rel=1e-12)
    assert a > b                                         # longer along the rail (R_w > R_r)
    A, B = 0.5 / 0.46, 0.5 / 0.3
    for x0, y0 in ((0.0, 0.0), (0.5 * a, 0.0), (0.0, 0.6 * b), (0.4 * a, -0.3 * b)):
        u = _boussinesq_displacement(x0, y0, a, b, p0, e_star)
        assert u == pytest.approx(delta - A * x0**2 - B * y0**2, rel=1e-6)
    assert c["hertz_constant"] == pytest.approx(force / delta**1.5, rel=1e-12)
    assert 9.0e10 < c["hertz_constant"] < 1.0e11            # the usual ~9.4e10 N/m^1.5 of this pair


def test_linearised_stiffness_is_the_derivative():
    """k_H = dF/d delta of F = C_H delta^1.5 at F: against a central difference
    (tolerance: the difference's truncation error, ~1e-8)."""
    ch, w = 9.4e10, 1.0e5
    d0 = (w / ch) ** (2 / 3)
    e = 1e-4 * d0
    fd = (ch * (d0 + e) ** 1.5 - ch * (d0 - e) ** 1.5) / (2 * e)
    assert linearised_stiffness(w, ch) == pytest.approx(fd, rel=1e-7)


# ---------------------------------------------------------------------- geometry
def test_chordal_flat_trajectory_from_rolling_geometry():
    """The closed-form wheel-centre path of a chordal flat (circular arcs about its
    edges) equals the general rolling-without-slip computation from the flat's profile
    (support function and x_c = integral of h d psi), an independent construction;
    depth = R - sqrt(R^2 - L^2/4) ~ L^2/(8R).  Tolerance: the grid, 1e-10 m."""
    flat = WheelFlat(0.05, wheel_radius=0.46, position=0.0)
    assert flat.depth == pytest.approx(0.05**2 / (8 * 0.46), rel=2e-3)
    assert flat(flat.centre) == pytest.approx(-flat.depth, rel=1e-14)
    xi, r = wheel_centre_trajectory(flat.profile_deviation, 0.46, 0.46 * flat.half_angle)
    assert xi[-1] - xi[0] == pytest.approx(0.05, abs=1e-10)   # the centre travels exactly L over the flat
    np.testing.assert_allclose(r, flat(xi + flat.centre), rtol=0, atol=1e-10)
    assert flat.extent == (0.0, 0.05)


def test_rounded_flat_is_bridged_and_shallower_than_its_profile():
    """A rolling rigid wheel touches a rounded flat only where the profile is convex, so
    its centre drops no more than the profile deviation anywhere (r_trajectory >= r_profile
    at the same contact point) and at most the depth d; the profile input reaches -d."""
    traj = RoundedFlat(0.1, 0.9e-3, position=0.0)
    prof = RoundedFlat(0.1, 0.9e-3, position=0.0, input="profile")
    s = np.linspace(-0.01, 0.11, 2001)
    assert np.min(prof(s)) == pytest.approx(-0.9e-3, rel=1e-6)
    assert -0.9e-3 <= np.min(traj(s)) < 0
    assert traj.extent[1] < 0.1                       # the centre travels less than the arc length
    assert np.all(traj(np.array([-0.001, 0.101, 0.2])) == 0.0)


def test_rail_profile_trajectory_on_a_constant_slope():
    """A wheel of radius R on a rail of constant slope s touches it ahead of its centre,
    R s / sqrt(1 + s^2), so its centre sits R (sqrt(1 + s^2) - 1) above the rail surface
    below it (closed form).  Tolerance: the grid, 1e-12 m."""
    R, s = 0.46, 0.01
    x = np.linspace(0.0, 2.0, 2001)
    grid, r = rail_profile_trajectory(x, -s * x, R, step=1e-4)
    inner = (grid > 0.1) & (grid < 1.9)
    np.testing.assert_allclose(r[inner] - (-s * grid[inner]), R * (math.sqrt(1 + s * s) - 1), atol=2e-9)


def test_dipped_joint_geometry():
    """Parabolic droops: depth angle L / 8 at the joint, slopes -/+ angle/2 either side
    of it (the total dip angle), zero and flat at both ends."""
    j = DippedJoint(0.02, 0.5, position=1.0)
    mid = 1.25
    assert j(mid) == pytest.approx(-0.02 * 0.5 / 8, rel=1e-12)
    e = 1e-7
    assert (j(mid + e) - j(mid)) / e == pytest.approx(0.01, rel=1e-5)
    assert (j(mid) - j(mid - e)) / e == pytest.approx(-0.01, rel=1e-5)
    assert j(1.0) == 0.0 and j(1.5) == 0.0 and j(0.9) == 0.0


def test_sine_and_csv_profiles(tmp_path):
    """Sine: amplitude sin(2 pi (s - start)/wavelength) from ``start``; CSV: linear
    interpolation, zero outside, extra columns ignored."""
    s = Sine(wavelength=0.1, amplitude=1e-5, start=0.2)
    assert s(0.1) == 0.0
    assert s(0.225) == pytest.approx(1e-5, rel=1e-12)
    p = tmp_path / "p.csv"
    p.write_text("note,distance_m,irregularity_m\na,0.0,0.0\nb,1.0,-2e-3\nc,2.0,0.0\n")
    prof = make_irregularity("csv", {"file": str(p)})
    assert prof(0.5) == pytest.approx(-1e-3)
    assert prof(2.5) == 0.0 and prof(-1.0) == 0.0


# ---------------------------------------------------------------------- numerics
def test_first_order_hold_coefficients_by_quadrature():
    """phi, g0, g1 of the modal first-order hold against direct numerical integration of
    int_0^h e^{lambda (h - t)} (1, t/h) dt (80-point Gauss-Legendre, exact to round-off
    for these smooth integrands), for small and large |lambda h| (the series branch and
    the closed form).  Tolerance 1e-12 relative."""
    h = 1e-5
    lam = np.array([-300 + 2500j, -1e-3 + 1.0j, -5e4 + 0j, -2e3 + 6e5j, -1.0 + 0j])
    phi, g0, g1 = foh_coefficients(lam, h)
    x, w = np.polynomial.legendre.leggauss(80)
    t = 0.5 * h * (x + 1)
    for k, l in enumerate(lam):
        kernel = 0.5 * h * w * np.exp(l * (h - t))
        assert phi[k] == pytest.approx(np.exp(l * h), rel=1e-14)
        assert g0[k] == pytest.approx(np.sum(kernel), rel=1e-12)
        assert g1[k] == pytest.approx(np.sum(kernel * t / h), rel=1e-12)


def test_contact_solve_satisfies_the_hertz_law():
    """F = C_H delta^1.5 and delta = d0 - G F at the solution, for one contact and a
    coupled pair; a separated contact (d0 <= 0) carries no force."""
    ch = 9.4e10
    f, d = solve_contact([2e-4], np.array([[3e-10]]), ch)
    assert f[0] == pytest.approx(ch * d[0] ** 1.5, rel=1e-13)
    assert d[0] == pytest.approx(2e-4 - 3e-10 * f[0], rel=1e-12)
    g = np.array([[3e-10, 2e-11], [2e-11, 4e-10]])
    f, d = solve_contact([2e-4, 1e-4], g, ch)
    np.testing.assert_allclose(f, ch * d**1.5, rtol=1e-12)
    np.testing.assert_allclose(d, np.array([2e-4, 1e-4]) - g @ f, rtol=1e-11)
    f, d = solve_contact([-1e-6], np.array([[3e-10]]), ch)
    assert f[0] == 0.0 and d[0] == -1e-6
    f, d = solve_contact([2e-4, -1e-3], g, ch)
    assert f[1] == 0.0 and f[0] > 0 and d[1] == pytest.approx(-1e-3 - 2e-11 * f[0])


def test_loss_of_contact_time_interpolates_crossings():
    """Compression 1 - t^2 on t in [0, 2] (negative for t > 1): 1 s without contact,
    the crossing located by linear interpolation between samples."""
    t = np.linspace(0, 2, 9)
    assert loss_of_contact_time(t, 1 - t) == pytest.approx(1.0, rel=1e-12)
    assert loss_of_contact_time(t, np.ones_like(t)) == 0.0


def test_state_get_set_restores_the_trajectory():
    """Saving the state, stepping, restoring and stepping again repeats the run exactly."""
    tr = build_track("two_dof")
    st = make_stepper(tr, Vehicle(), HertzContact(), WheelFlat(0.05, position=0.01), speed=20.0, time_step=1e-5)
    st.advance(1e-3)
    saved = st.get_state()
    a = st.advance(2e-3, record=True)["contact_force"]
    st.set_state(saved)
    b = st.advance(2e-3, record=True)["contact_force"]
    np.testing.assert_array_equal(a, b)
    assert json.loads(json.dumps(saved)) == saved


def test_communication_step_with_sub_steps_and_interpolated_force():
    """advance(h) with a held wheel force equal to the default repeats the fixed-step run
    (h = 5 internal steps); a linearly interpolated force input changes the result."""
    tr = build_track("two_dof")
    kw = dict(speed=20.0, time_step=1e-5)
    a = make_stepper(tr, Vehicle(), HertzContact(), WheelFlat(0.05, position=0.01), **kw)
    b = make_stepper(tr, Vehicle(), HertzContact(), WheelFlat(0.05, position=0.01), **kw)
    a.steps(500)
    for _ in range(100):
        b.advance(5e-5, wheel_force=1e5)
    assert b.time == pytest.approx(a.time, rel=1e-12)
    np.testing.assert_allclose(b.outputs()["contact_force"], a.outputs()["contact_force"], rtol=1e-9)
    b.advance(1e-3, wheel_force=1e5, wheel_force_end=1.2e5)
    a.advance(1e-3)
    assert b.outputs()["wheel_displacement"][0] > a.outputs()["wheel_displacement"][0]


def test_suspension_static_state_and_load_path():
    """With a primary suspension the static load acts on the sprung mass: at rest the
    suspension is compressed by W / k_1 and nothing moves without an irregularity."""
    veh = Vehicle(primary_stiffness=1e6, primary_damping=1e4, sprung_mass=4000.0)
    st = InteractionStepper(RigidTrack(1), veh, 9.4e10, speed=10.0, max_step=1e-5)
    x0 = np.array(st._vehicle.x)
    assert x0[1] - x0[0] == pytest.approx(1e5 / 1e6, rel=1e-14)
    st.steps(1000)
    # round-off of 0.1 m displacements over 1000 steps (eps 0.1 m ~ 1e-17 m a step)
    np.testing.assert_allclose(st._vehicle.x, x0, rtol=0, atol=1e-13)
    assert st.outputs()["contact_force"][0] == pytest.approx(1e5, rel=1e-12)


# ---------------------------------------------------------------------- results
def test_result_csv_summary_and_plot(tmp_path):
    """The CSV has exactly the documented columns, the summary exactly its keys; the plot
    is written; the static load is where the run starts."""
    res = simulate_impact("two_dof", irregularity=WheelFlat(0.05), speed=100 / 3.6)
    header = res.csv_text().splitlines()[0].split(",")
    assert header == list(CSV_COLUMNS)
    summary = res.summary()
    assert tuple(summary) == SUMMARY_KEYS
    assert summary["static_load_n"] == 1e5 and summary["reduction_f_max_hz"] is None
    assert summary["track_states"] == 4 and summary["peak_contact_force_n"] > 1e5
    assert res.contact_force[0, 0] == pytest.approx(1e5, rel=1e-14)
    res.write_csv(tmp_path / "impact.csv")
    assert (tmp_path / "impact.csv").read_text().count("\n") == res.time.size + 1
    res.plot(tmp_path / "impact.png")
    assert (tmp_path / "impact.png").stat().st_size > 1000
    json.loads(res.summary_json())


def test_wheelset_csv_columns_and_symmetry():
    """A two-rail model carries a wheelset: per-side CSV columns; with the same flat on
    both wheels both contacts see the same force on the full (symmetric) FE model, to
    round-off; a flat on the left wheel loads the left rail most."""
    res = simulate_impact("fe3d_rigid_sleeper", options=SMALL_MESH, irregularity=WheelFlat(0.05),
                          speed=20.0, f_max=3000, method="full")
    header = res.csv_text().splitlines()[0].split(",")
    assert header == ["time_s"] + [f"{c}_{s}" for s in ("left", "right") for c in CSV_COLUMNS[1:]]
    np.testing.assert_allclose(res.contact_force[:, 0], res.contact_force[:, 1], rtol=1e-9, atol=1e-6)
    one = simulate_impact("fe3d_rigid_sleeper", options=SMALL_MESH, irregularity=(WheelFlat(0.05), None),
                          speed=20.0, f_max=3000)
    assert one.contact_force[:, 0].max() > 1.5 * one.contact_force[:, 1].max()


# ---------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("make, culprit", [
    (lambda: Vehicle(wheel_mass=-1.0), "wheel_mass"),
    (lambda: Vehicle(static_wheel_load=0.0), "static_wheel_load"),
    (lambda: Vehicle(wheel_radius=float("nan")), "wheel_radius"),
    (lambda: Vehicle(sprung_mass=4000.0), "sprung_mass"),
    (lambda: Vehicle(primary_stiffness=1e6, sprung_mass=4e3, primary_damping=-1.0), "primary_damping"),
    (lambda: HertzContact(rail_head_radius=0.0), "rail_head_radius"),
    (lambda: HertzContact(hertz_constant="big"), "hertz_constant"),
    (lambda: HertzContact(contact_poisson_ratio=0.5), "contact_poisson_ratio"),
    (lambda: WheelFlat(0.92, wheel_radius=0.46), "length"),
    (lambda: WheelFlat(0.05, input="offset"), "input"),
    (lambda: RoundedFlat(0.1, 0.0), "depth"),
    (lambda: DippedJoint(-0.01, 0.5), "angle"),
    (lambda: Sine(wavelength=0.0, amplitude=1e-5), "wavelength"),
    (lambda: make_irregularity("bump", {}), "bump"),
    (lambda: make_irregularity("flat", {"length": "0.05", "width": "1"}), "width"),
    (lambda: make_irregularity("joint", {"angle": "0.01"}), "length"),
    (lambda: make_irregularity("sine", {"wavelength": "x", "amplitude": "1e-5"}), "wavelength"),
    (lambda: simulate_impact("two_dof", speed=0.0), "speed"),
    (lambda: simulate_impact("two_dof", speed=-3.0), "speed"),
    (lambda: simulate_impact("two_dof", speed=10.0, duration=-1.0), "duration"),
    (lambda: simulate_impact("two_dof", speed=10.0, method="exact"), "method"),
    (lambda: simulate_impact("analytical_discrete", speed=10.0), "analytical"),
    (lambda: simulate_impact("fe2d", speed=10.0, f_max=1e6), "f_max"),
    (lambda: simulate_impact("two_dof", speed=10.0, time_step=1e-3), "time_step"),
])
def test_bad_inputs_name_the_culprit(make, culprit):
    with pytest.raises(ParameterError, match=culprit):
        make()


def test_csv_errors_name_the_column(tmp_path):
    """Missing columns, non-numeric cells, non-increasing distances and missing files."""
    cases = {
        "distance_m,height_m\n0,0\n1,0\n": "irregularity_m",
        "distance_m,irregularity_m\n0,0\n1,abc\n": "irregularity_m",
        "distance_m,irregularity_m\n0,0\nx,1e-3\n": "distance_m",
        "distance_m,irregularity_m\n0,0\n0,1e-3\n": "increase",
        "distance_m,irregularity_m\n0,0\n": "at least 2",
    }
    for i, (text, culprit) in enumerate(cases.items()):
        p = tmp_path / f"bad{i}.csv"
        p.write_text(text)
        with pytest.raises(ParameterError, match=culprit):
            TabulatedProfile.from_csv(p)
    with pytest.raises(ParameterError, match="file"):
        make_irregularity("csv", {"file": str(tmp_path / "missing.csv")})


def test_time_step_limit_follows_the_hertz_period():
    """The largest step accepted is T_H / STEPS_PER_HERTZ_PERIOD with T_H = 2 pi
    sqrt(m / k_H); just above it is refused, naming time_step."""
    veh = Vehicle()
    k = linearised_stiffness(veh.static_wheel_load, hertz_constant(0.46, 0.3))
    limit = 2 * math.pi * math.sqrt(veh.wheel_mass / k) / STEPS_PER_HERTZ_PERIOD
    InteractionStepper(RigidTrack(1), veh, hertz_constant(0.46, 0.3), speed=10.0, max_step=limit * 0.999)
    with pytest.raises(ParameterError, match="time_step"):
        InteractionStepper(RigidTrack(1), veh, hertz_constant(0.46, 0.3), speed=10.0, max_step=limit * 1.01)


def test_integrate_rejects_non_finite_inputs():
    st = InteractionStepper(RigidTrack(1), Vehicle(), 9.4e10, speed=10.0, max_step=1e-5)
    with pytest.raises(ParameterError, match="finite"):
        st.advance(1e-4, wheel_force=float("nan"))
    with pytest.raises(ParameterError, match="duration"):
        integrate(st, float("inf"))


def test_split_parameters_routes_each_name():
    """One NAME=VALUE set (strings, as a command line gives them) split into track,
    vehicle and contact parameters; unknown names and non-numbers are refused by name."""
    from trackcore.interaction import split_parameters

    track, veh, contact = split_parameters({"railpad_stiffness": "585e6", "wheel_mass": "800",
                                            "hertz_constant": "1e11", "sprung_mass": "none"})
    assert track.railpad_stiffness == 585e6 and veh.wheel_mass == 800.0 and contact.hertz_constant == 1e11
    assert veh.sprung_mass is None
    with pytest.raises(ParameterError, match="wheel_masss"):
        split_parameters({"wheel_masss": "1"})
    with pytest.raises(ParameterError, match="static_wheel_load"):
        split_parameters({"static_wheel_load": "heavy"})


def test_reduced_track_disk_cache_round_trip(tmp_path, monkeypatch):
    """A reduced two-rail track written to the cache directory is read back (a 'hit')
    with the same matrices and input names; another model option is another file."""
    from trackcore.interaction.track import clear_cache

    monkeypatch.setenv("TRACKCORE_CACHE", str(tmp_path))
    clear_cache()
    first = build_track("fe3d_rigid_sleeper", options=SMALL_MESH, f_max=3000)
    assert first.info["cache"] == "miss" and len(list(tmp_path.glob("fe3d_rigid_sleeper-*.npz"))) == 1
    clear_cache()
    again = build_track("fe3d_rigid_sleeper", options=SMALL_MESH, f_max=3000)
    assert again.info["cache"] == "hit"
    assert again.state_space.input_names == ("wheel_force_left", "wheel_force_right")
    np.testing.assert_array_equal(again.state_space.A, first.state_space.A)
    build_track("fe3d_rigid_sleeper", options=dict(SMALL_MESH, load_position="midspan"), f_max=3000)
    assert len(list(tmp_path.glob("fe3d_rigid_sleeper-*.npz"))) == 2
    clear_cache()


@pytest.mark.parametrize("model, options", [("two_dof", {}), ("fe3d_rigid_sleeper", SMALL_MESH)])
def test_fast_loops_repeat_the_generic_loop(model, options):
    """The unrolled BLAS loops of a modal track give the generic loop's results to
    round-off: a suspended wheel (wheelset), a flat, a force input varying over the
    communication step and an extra irregularity input."""
    track = build_track(model, options=options, f_max=3000)
    veh = Vehicle(primary_stiffness=1e6, primary_damping=1e4, sprung_mass=4000.0)
    out = []
    for fast in (True, False):
        st = make_stepper(track, veh, HertzContact(), WheelFlat(0.05, position=0.02), speed=25.0, time_step=1e-5)
        st.fast = fast
        rec = [st.advance(1e-3, wheel_force=0.0, wheel_force_end=2e3 * (k % 3), irregularity=1e-6 * k,
                          irregularity_end=1e-6 * (k + 1), record=True) for k in range(5)]
        out.append((np.vstack([r["contact_force"] for r in rec]), np.vstack([r["rail_displacement"] for r in rec]),
                    np.vstack([r["wheel_displacement"] for r in rec]), st.get_state()))
    for a, b in zip(out[0][:3], out[1][:3]):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.max(np.abs(b)))
    np.testing.assert_allclose(out[0][3], out[1][3], rtol=1e-8, atol=1e-12)
    assert np.max(out[0][0]) > 1.2e5
