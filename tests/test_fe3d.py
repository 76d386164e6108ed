"""Models 3 and 4 (3D FE full track, rigid and flexible sleepers; paper Section 2.2.2).

Independent references used here:
* Model 2 (one rail, point-mass sleeper).  A symmetric track under equal wheel forces
  keeps its sleepers from rolling, so Model 3 must equal Model 2 (half the sleeper mass,
  k_b per rail) to round-off; under opposite forces the sleeper only rolls, so Model 3
  must equal Model 2 with the half-sleeper mass replaced by I_s / (2 a^2) (roll inertia
  I_s = M_s L_sl^2 / 12 about the centre, rail seats at +-a = +-g/2).  These two
  identities are derived by hand, not by the code under test.
* The exact discrete-support analytical receptance (Floquet), Fig. 6(a).
* The exact continuous Timoshenko beam (4x4 transfer matrices, written out here) and the
  Euler-Bernoulli free-free closed form, for the sleeper's modes.
* Reciprocity (H_LR = H_RL) and the left-right mirror symmetry of the track.
Round-off tolerances (1e-9 relative) are far above the ~1e-13 measured and far below
any modelling error (a wrong mass, spring or arm changes the response by > 1e-3).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq
from scipy.signal import find_peaks

from trackcore import analytical, registry
from trackcore.models import fe2d, fe3d
from trackcore.parameters import ParameterError, TrackParameters
from trackcore.system import log_frequencies

P0 = TrackParameters()
F_LOG = log_frequencies(10.0, 2000.0, 400)
F_FEW = log_frequencies(10.0, 2000.0, 41)
ROUND_OFF = 1e-9


def sym(h):
    """Rail displacement under equal unit forces on both rails [m/N]: H_LL + H_LR."""
    return h[:, 0, 0] + h[:, 0, 1]


def anti(h):
    """Left rail displacement under +1 N left, -1 N right [m/N]: H_LL - H_LR."""
    return h[:, 0, 0] - h[:, 0, 1]


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


# ----------------------------------------------------------------------------- structure
@pytest.mark.parametrize("rail_element,n_one_rail", [("iie", 2 * (66 * 8 + 1)), ("p2", 2 * (66 * 8 + 1) + 3 * 66 * 8)])
def test_dofs_inputs_outputs_and_matrix_symmetry(rail_element, n_one_rail):
    """Both rails 529 nodes x (w, theta) (p2: + 3 interior dofs per element); Model 3: 67
    sleepers x (w_c, roll); Model 4: 67 sleepers x 14 nodes x (w, phi).  The size
    estimates count the same.  Loads and outputs at the middle sleeper of each rail;
    M, C, K symmetric (a linear passive structure)."""
    s3 = fe3d.build_rigid_sleeper(P0, rail_element=rail_element)
    s4 = fe3d.build_flexible_sleeper(P0, rail_element=rail_element)
    n_rail = 2 * n_one_rail
    assert s3.n_dofs == n_rail + 67 * 2 == fe3d.dof_count(P0, flexible=False, rail_element=rail_element)[0]
    assert s4.n_dofs == n_rail + 67 * 28 == fe3d.dof_count(P0, flexible=True, rail_element=rail_element)[0]
    if rail_element == "iie":
        assert (s3.n_dofs, s4.n_dofs) == (2250, 3992)
    for s in (s3, s4):
        assert s.input_names == ("wheel_force_left", "wheel_force_right")
        assert s.output_names == ("rail_displacement_left", "rail_displacement_right")
        assert s.info["load_x"] == pytest.approx(33 * 0.65)
        np.testing.assert_array_equal(s.output_matrix, s.input_matrix.T)
        for a in (s.mass, s.damping, s.stiffness):
            assert abs(a - a.T).max() <= 1e-12 * abs(a).max()
        c = s.static_compliance()
        assert np.all(np.linalg.eigvalsh(0.5 * (c + c.T)) > 0)


def test_sleeper_nodes_at_rail_seats():
    """Paper: 0.2 m sleeper elements, nodes at the rail seats, n_s = 14 nodes.  2.6 m
    with seats at +-0.75 m cannot be meshed uniformly in 0.2 m with seat nodes, so the
    layout keeps 13 elements, 3 per 0.55 m overhang and 7 between the seats."""
    y = fe3d.sleeper_node_positions(P0)
    assert y.size == 14
    assert y[0] == pytest.approx(-1.3) and y[-1] == pytest.approx(1.3)
    assert np.any(np.isclose(y, -0.75, atol=1e-12)) and np.any(np.isclose(y, 0.75, atol=1e-12))
    np.testing.assert_allclose(y, -y[::-1], atol=1e-12)
    le = np.diff(y)
    assert np.all(np.abs(le / 0.2 - 1) < 0.1)
    s4 = fe3d.build_flexible_sleeper(P0)
    kb_each = s4.info["ballast_each"][0]
    assert kb_each == pytest.approx(2 * P0.ballast_stiffness / 14)     # Table 2: 2 k_b / n_s


def test_roll_inertia_of_uniform_bar():
    """I_s = M_s L_sl^2 / 12 = 325 * 2.6^2 / 12 = 183.08 kg m^2."""
    assert fe3d.sleeper_roll_inertia(P0) == pytest.approx(325 * 2.6**2 / 12)
    assert fe3d.rigid_sleeper_matrices(P0).mass[1, 1] == pytest.approx(183.0833, rel=1e-6)


# ----------------------------------------------------------------------------- Model 3 vs Model 2
@pytest.mark.parametrize("options, changes", [
    ({}, {}),
    ({"ends": "absorbing", "load_position": "midspan"}, {}),
    ({"n_sleepers": 21, "elements_per_span": 4},
     dict(railpad_loss_factor=0.2, ballast_loss_factor=1.0, rail_loss_factor=0.02)),
])
def test_symmetric_load_rigid_sleeper_equals_model2(options, changes):
    """Equal loads on a left-right symmetric track: no roll, each rail is Model 2 with
    half the sleeper mass (M_s/2) and its own k_b (ballast under the rail seat).
    Reference: Model 2 (trackcore.models.fe2d).  Tolerance: round-off."""
    p = P0.replace(**changes)
    h3 = fe3d.build_rigid_sleeper(p, **options).receptance(F_FEW)
    h2 = fe2d.build(p, **options).receptance(F_FEW)[:, 0, 0]
    assert rel(sym(h3), h2) < ROUND_OFF


@pytest.mark.parametrize("options", [{}, {"ends": "absorbing"}])
def test_antisymmetric_load_rigid_sleeper_is_roll_only(options):
    """Opposite loads: w_c = 0, the sleeper rolls; per rail the seat moves u = a phi, the
    kinetic energy I_s phi'^2 / 2 splits into I_s / (2 a^2) per rail and the ballast
    springs under the seats give k_b per rail.  Reference: Model 2 with sleeper_mass =
    I_s / a^2 (its half-sleeper mass is then I_s / (2 a^2)).  Tolerance: round-off."""
    a = 0.5 * P0.rail_gauge_spacing
    h3 = fe3d.build_rigid_sleeper(P0, **options).receptance(F_FEW)
    m_equiv = fe3d.sleeper_roll_inertia(P0) / a**2
    h2 = fe2d.build(P0.replace(sleeper_mass=m_equiv), **options).receptance(F_FEW)[:, 0, 0]
    assert rel(anti(h3), h2) < ROUND_OFF


def test_rails_decouple_when_seats_are_conjugate_points():
    """A rigid bar on springs under the seats, pushed at one seat, leaves the other seat
    still (statically always; dynamically when the radius of gyration equals the seat
    arm, L_sl^2 / 12 = a^2, i.e. L_sl = sqrt(3) g).  Then H_LR = 0 at every frequency.
    At the nominal 2.6 m (L_sl^2/12 = 0.5633 vs a^2 = 0.5625 m^2) the transfer is small
    but not zero."""
    p = P0.replace(sleeper_length=math.sqrt(3.0) * P0.rail_gauge_spacing)
    h = fe3d.build_rigid_sleeper(p).receptance(F_FEW)
    assert np.max(np.abs(h[:, 1, 0])) < ROUND_OFF * np.max(np.abs(h[:, 0, 0]))
    h_nom = fe3d.build_rigid_sleeper(P0).receptance(F_FEW)
    ratio = np.abs(h_nom[:, 1, 0]) / np.abs(h_nom[:, 0, 0])
    assert 1e-6 < ratio.max() < 1e-2
    c = fe3d.build_rigid_sleeper(P0).static_compliance()          # static: exactly 0 at any length
    assert abs(c[1, 0]) < ROUND_OFF * abs(c[0, 0])


@pytest.mark.parametrize("build", [fe3d.build_rigid_sleeper, fe3d.build_flexible_sleeper])
def test_reciprocity_and_mirror_symmetry(build):
    """Maxwell-Betti reciprocity H_LR = H_RL and the mirror symmetry of the track
    H_LL = H_RR (independent physical laws).  Tolerance: round-off."""
    h = build(P0).receptance(F_FEW)
    scale = np.max(np.abs(h[:, 0, 0]))
    assert np.max(np.abs(h[:, 0, 1] - h[:, 1, 0])) < ROUND_OFF * scale
    assert np.max(np.abs(h[:, 0, 0] - h[:, 1, 1])) < ROUND_OFF * scale


def test_registry_load_cases():
    """'symmetric' = H_LL + H_LR (default), 'left' = H_LL, through trackcore.registry."""
    for name, build in (("fe3d_rigid_sleeper", fe3d.build_rigid_sleeper),
                        ("fe3d_flexible_sleeper", fe3d.build_flexible_sleeper)):
        spec = registry.get_model(name)
        assert list(spec.load_cases) == ["symmetric", "left"]
        f = F_FEW[::8]
        h = build(P0, n_sleepers=21).receptance(f)
        np.testing.assert_allclose(registry.receptance(name, P0, f, n_sleepers=21), sym(h), rtol=1e-12)
        np.testing.assert_allclose(registry.receptance(name, P0, f, load_case="left", n_sleepers="21"),
                                   h[:, 0, 0], rtol=1e-12)
        with pytest.raises(ParameterError, match="load case"):
            registry.receptance(name, P0, f, load_case="right")


def test_figure6a_rigid_sleeper_vs_analytical():
    """Fig. 6(a): Model 3, equal loads, 67 sleepers, n = 8, free ends, against the exact
    discrete-support analytical solution (Floquet).  Tolerance: the paper's 5 % on |H|
    (Tables 3, 4), outside the pinned-pinned band 890-1030 Hz where the free-ended
    finite rail does not converge to the infinite one (as for Model 2, docs/results.md).  Below
    500 Hz the agreement is 0.5 % (the brief's 0.2 % for Model 2, plus margin)."""
    h = sym(fe3d.build_rigid_sleeper(P0).receptance(F_LOG))
    ha = analytical.discrete_receptance(P0, F_LOG)
    err = np.abs(np.abs(h) / np.abs(ha) - 1)
    outside = (F_LOG < 890) | (F_LOG > 1030)
    assert err[outside].max() < 0.05
    assert err[F_LOG < 500].max() < 0.005          # measured 0.19 % (Model 2: 0.2 %)


def test_rigid_sleeper_seat_dynamic_stiffness_closed_form():
    """Rigid sleeper seen from a seat: symmetric seat forces k_b(1 + i eta_b) + i w c_b -
    w^2 M_s/2; opposite forces (roll, u = a phi, moment 2 F a) the same with I_s/(2 a^2)."""
    p = P0.replace(ballast_damping=None, ballast_loss_factor=0.3)
    f = np.array([0.0, 55.0, 333.0, 1500.0])
    w = 2 * np.pi * f
    kb = p.ballast.dynamic_stiffness(w)
    s = fe3d.rigid_sleeper_matrices(p)
    a = 0.5 * p.rail_gauge_spacing
    np.testing.assert_allclose(fe3d.seat_dynamic_stiffness(s, f), kb - w**2 * p.sleeper_mass / 2, rtol=1e-12)
    np.testing.assert_allclose(fe3d.seat_dynamic_stiffness(s, f, "antisymmetric"),
                               kb - w**2 * fe3d.sleeper_roll_inertia(p) / (2 * a**2), rtol=1e-12)


# ----------------------------------------------------------------------------- Model 4
def _sleeper_constants(p):
    b, h, L = p.sleeper_width, p.sleeper_height, p.sleeper_length
    area, inertia = b * h, b * h**3 / 12
    e = p.sleeper_youngs_modulus
    g = e / (2 * (1 + p.sleeper_poisson_ratio))
    m = p.sleeper_mass / L
    return e * inertia, p.sleeper_shear_coefficient * g * area, m, m * inertia / area, L


def exact_timoshenko_modes(p, spring_positions=None, spring_stiffness=0.0, f_max=1300.0):
    """Natural frequencies [Hz] (above 20 Hz) of the continuous free-free Timoshenko
    sleeper, optionally with point springs [N/m] at ``spring_positions`` [m from the
    centre], from its exact 4x4 transfer matrices: state (w, psi, M, Q), w' = psi +
    Q/kGA, psi' = M/EI, M' = -Q - rho I w^2 psi, Q' = -m w^2 w, a spring makes Q jump by
    k w; free ends M = Q = 0.  Written here independently of trackcore.elements."""
    ei, gs, m, rho_i, L = _sleeper_constants(p)
    ys = np.array([-L / 2, L / 2]) if spring_positions is None else np.asarray(spring_positions)
    scale = np.array([1.0, L, L**2 / ei, L**3 / ei])

    def det(w):
        a = np.array([[0, 1, 0, 1 / gs], [0, 0, 1 / ei, 0], [0, -rho_i * w**2, 0, -1], [-m * w**2, 0, 0, 0]])
        a = scale[:, None] * a / scale[None, :]
        jump = np.eye(4)
        jump[3, 0] = spring_stiffness * scale[3]
        t = jump.copy()
        for dy in np.diff(ys):
            t = jump @ sla.expm(a * dy) @ t
        return np.linalg.det(t[2:4, 0:2])

    w = 2 * np.pi * np.linspace(20.0, f_max, 2500)
    d = np.array([det(x) for x in w])
    roots = [brentq(det, w[i], w[i + 1], xtol=1e-10) for i in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))]
    return np.array(roots) / (2 * np.pi)


def test_sleeper_free_free_modes_vs_exact_timoshenko():
    """Free-free bending modes of Model 4's sleeper against the exact continuous
    Timoshenko beam.  On the nominal 0.2 m mesh the first three bending modes are
    within 0.5 % (measured 0.02, 0.12, 0.40 %).  The IIE element's consistent mass
    converges as l_e^2 once Phi = 12 EI / (kappa G A l_e^2) is not small (Phi = 2.7 for
    0.2 m elements of this deep sleeper; measured, and l_e^4 when shear is removed), so
    the check that the FE converges to the exact beam is: on 0.05 and 0.025 m meshes
    the errors of the first five modes fall by more than 3x per halving (l_e^2: 4x) and
    are below 0.05 % on the finer one.  Two rigid-body modes at 0 Hz."""
    exact = exact_timoshenko_modes(P0)
    assert exact[:3] == pytest.approx([103.28, 275.27, 516.20], abs=0.05)
    f, _, _, symmetry = fe3d.sleeper_modes(P0, "free")
    assert np.all(np.abs(f[:2]) < 1e-3)
    np.testing.assert_allclose(f[2:5], exact[:3], rtol=5e-3)
    assert symmetry[2:5] == ("symmetric", "antisymmetric", "symmetric")
    err = [np.abs(fe3d.sleeper_modes(P0, "free", element_length=le)[0][2:7] / exact[:5] - 1)
           for le in (0.05, 0.025)]
    assert np.all(err[1] < err[0] / 3)
    assert np.all(err[1] < 5e-4)


def test_sleeper_supported_modes_vs_exact_timoshenko():
    """Sleeper on its 14 ballast springs 2 k_b / 14 at the FE nodes: reference the exact
    Timoshenko beam with the same point springs (bounce, roll, then bending);
    tolerance 0.5 % on the first five modes (discretisation, as above)."""
    y = fe3d.sleeper_node_positions(P0)
    exact = exact_timoshenko_modes(P0, y, 2 * P0.ballast_stiffness / y.size)
    f, _, _, _ = fe3d.sleeper_modes(P0, "ballast")
    np.testing.assert_allclose(f[:5], exact[:5], rtol=5e-3)


def test_slender_sleeper_vs_euler_bernoulli_closed_form():
    """With h_s = 0.02 m shear and rotary inertia are negligible ((h/L)^2 ~ 6e-5): the
    free-free modes must approach f_n = (beta_n L)^2 sqrt(EI / m') / (2 pi L^2),
    beta_n L = 4.7300, 7.8532, 10.9956, 14.1372 (cos cosh = 1).  Tolerance 0.2 %."""
    p = P0.replace(sleeper_height=0.02)
    ei, _, m, _, L = _sleeper_constants(p)
    beta_l = np.array([4.730040745, 7.853204624, 10.99560784, 14.13716549])
    f_eb = beta_l**2 / L**2 * np.sqrt(ei / m) / (2 * np.pi)
    f, _, _, _ = fe3d.sleeper_modes(p, "free")
    np.testing.assert_allclose(f[2:6], f_eb, rtol=2e-3)


def test_flexible_sleeper_rigid_limit_symmetric_equals_model3():
    """A 1e4 x stiffer flexible sleeper (first bending mode ~10 kHz) under equal loads
    moves as a rigid body in bounce: total mass M_s on 14 springs summing to 2 k_b, i.e.
    exactly Model 3's bounce.  Reference: Model 3 (itself equal to Model 2).  Tolerance
    1e-3: the residual flexibility at the seats (measured 6e-5); any error in mass,
    ballast sharing or pad coupling gives several %."""
    h4 = fe3d.build_flexible_sleeper(P0.replace(sleeper_youngs_modulus=3e14)).receptance(F_FEW)
    h3 = fe3d.build_rigid_sleeper(P0).receptance(F_FEW)
    assert rel(sym(h4), sym(h3)) < 1e-3


def test_flexible_sleeper_rigid_limit_antisymmetric_roll():
    """The stiff flexible sleeper under opposite loads rolls as a rigid body: roll
    inertia M_s (L_sl^2 + h_s^2) / 12 (consistent translational mass plus the rotary
    inertia (M_s/L_sl) h_s^2/12 per metre) and roll stiffness sum_i (2 k_b/14) y_i^2.
    Reference: Model 2 with the per-rail equivalents (mass I/(2a^2), ballast
    K_roll/(2a^2), damping likewise).  Tolerance 1e-3 as above."""
    p = P0.replace(sleeper_youngs_modulus=3e14)
    a = 0.5 * p.rail_gauge_spacing
    y = fe3d.sleeper_node_positions(p)
    share = (2.0 / y.size) * np.sum(y**2) / (2 * a**2)     # per-rail ballast factor
    inertia = p.sleeper_mass * (p.sleeper_length**2 + p.sleeper_height**2) / 12
    p2 = p.replace(sleeper_mass=inertia / a**2, ballast_stiffness=share * p.ballast_stiffness,
                   ballast_damping=share * p.ballast.damping)
    h4 = fe3d.build_flexible_sleeper(p).receptance(F_FEW)
    h2 = fe2d.build(p2).receptance(F_FEW)[:, 0, 0]
    assert rel(anti(h4), h2) < 1e-3


def _peaks(f, h):
    i, _ = find_peaks(np.abs(h))
    return f[i]


@pytest.mark.slow
def test_figure6b_second_resonance_drops_with_flexible_sleeper():
    """Fig. 6(b): the second resonance of the analytical (rigid sleeper) track and of
    Model 3 is at ~381 Hz [paper: 385 Hz]; the flexible sleeper lowers it [paper: to
    320 Hz, -17 %].  Reference: the analytical peak, found on a 1 Hz grid.  Asserted:
    Model 3 within 1 % of it, Model 4 at least 8 % below (measured -13 %) and within
    10 % of the paper's 320 Hz (its sleeper mesh and seat positions differ, see
    sleeper_node_positions).  With a 10 x stiffer sleeper (E_s = 3e11) the peak comes
    back within 3 % of the analytical one (measured -1.6 %)."""
    f = np.arange(250.0, 501.0, 1.0)
    second = lambda h: _peaks(f, h)[np.argmax(np.abs(h)[np.isin(f, _peaks(f, h))])]  # noqa: E731
    f_an = second(analytical.discrete_receptance(P0, f))
    f3 = second(sym(fe3d.build_rigid_sleeper(P0).receptance(f)))
    f4 = second(sym(fe3d.build_flexible_sleeper(P0).receptance(f)))
    f4_stiff = second(sym(fe3d.build_flexible_sleeper(P0.replace(sleeper_youngs_modulus=3e11)).receptance(f)))
    assert 370 < f_an < 395
    assert abs(f3 / f_an - 1) < 0.01
    assert f4 < 0.92 * f3
    assert abs(f4 / 320.0 - 1) < 0.10
    assert abs(f4_stiff / f_an - 1) < 0.03


def test_figure6b_stiffer_sleeper_is_closer_to_analytical():
    """The 10 x stiffer sleeper's receptance is closer to the analytical one than the
    nominal sleeper's: mean |ln(|H_4| / |H_an|)| over 50-800 Hz at most half as large
    (measured ratio ~0.2).  Reference: analytical discrete-support receptance."""
    f = F_LOG[(F_LOG >= 50) & (F_LOG <= 800)]
    ha = np.abs(analytical.discrete_receptance(P0, f))
    dev = {}
    for e in (3e10, 3e11):
        h = sym(fe3d.build_flexible_sleeper(P0.replace(sleeper_youngs_modulus=e)).receptance(f))
        dev[e] = np.mean(np.abs(np.log(np.abs(h) / ha)))
    assert dev[3e11] < 0.5 * dev[3e10]


@pytest.mark.slow
def test_figure7_sleeper_flexibility_matters_with_stiff_pads():
    """Fig. 7 (paper 3.2.2): rigid and flexible sleepers differ little with soft pads
    (65 MN/m) and much with stiff pads (585 MN/m), same damping ratio.  Measure: mean
    |ln(|H_4| / |H_3|)| over 50-1000 Hz; asserted stiff > 3 x soft (measured ~7 x)."""
    f = F_LOG[(F_LOG >= 50) & (F_LOG <= 1000)]
    dev = []
    for kp in (65e6, 585e6):
        p = P0.with_same_damping_ratio(railpad_stiffness=kp)
        h3 = sym(fe3d.build_rigid_sleeper(p).receptance(f))
        h4 = sym(fe3d.build_flexible_sleeper(p).receptance(f))
        dev.append(np.mean(np.abs(np.log(np.abs(h4) / np.abs(h3)))))
    assert dev[1] > 3 * dev[0]


def test_same_damping_ratio_scaling():
    """zeta = c / (2 sqrt(k m)) with the mass unchanged: c scales with sqrt(k_new/k_old)."""
    p = P0.with_same_damping_ratio(railpad_stiffness=585e6, ballast_stiffness=32.5e6)
    assert p.railpad.damping == pytest.approx(17.44e3 * math.sqrt(3.0))
    assert p.ballast.damping == pytest.approx(114.5e3 / math.sqrt(2.0))


@pytest.mark.parametrize("changes", [{}, dict(railpad_damping=0.0, ballast_damping=0.0),
                                     dict(railpad_loss_factor=0.25, rail_loss_factor=0.01)])
@pytest.mark.slow
def test_sparse_receptance_matches_dense_solve(changes):
    """SecondOrderSystem.receptance (sparse LU, RCM order, threshold pivoting) against
    a dense LAPACK solve (partial pivoting) of Z = K + i K_h + i w C - w^2 M on a
    632-dof Model 4 (11 sleepers), also undamped and with loss factors, at 60
    frequencies 1 Hz - 3 kHz.  Tolerance 1e-10 relative: round-off of both solvers."""
    s = fe3d.build_flexible_sleeper(P0.replace(**changes), n_sleepers=11)
    f = np.geomspace(1.0, 3000.0, 60) * (1 + 1e-3 * np.sin(np.arange(60)))
    h = s.receptance(f)
    K, M, C = (a.toarray() for a in (s.stiffness, s.mass, s.damping))
    if s.hysteretic_stiffness is not None:
        K = K + 1j * s.hysteretic_stiffness.toarray()
    for i, w in enumerate(2 * np.pi * f):
        ref = s.output_matrix @ np.linalg.solve(K - w**2 * M + 1j * w * C, s.input_matrix)
        np.testing.assert_allclose(h[i], ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


def test_study_peak_finder_on_single_dof_receptance():
    """figure6.refined_peak on a 2 Hz grid against the closed-form peak of a 1-dof
    receptance 1/(k - m w^2 + i c w): w_peak = w_n sqrt(1 - 2 zeta^2).  Tolerance 0.1 Hz
    (the parabola's error on a 2 Hz grid for this damping)."""
    from trackcore.studies.figure6 import RESONANCE_GRID_HZ, refined_peak
    m, fn, zeta = 60.0, 381.3, 0.12
    wn = 2 * np.pi * fn
    k, c = m * wn**2, 2 * zeta * m * wn
    w = 2 * np.pi * RESONANCE_GRID_HZ
    h = 1 / (k - m * w**2 + 1j * c * w)
    expected = fn * np.sqrt(1 - 2 * zeta**2)
    assert refined_peak(RESONANCE_GRID_HZ, np.abs(h), 150, 800) == pytest.approx(expected, abs=0.1)


# ----------------------------------------------------------------------------- input checks
@pytest.mark.parametrize("build, kwargs, name", [
    (fe3d.build_rigid_sleeper, {"n_sleepers": 10}, "n_sleepers"),
    (fe3d.build_rigid_sleeper, {"ends": "clamped"}, "ends"),
    (fe3d.build_flexible_sleeper, {"sleeper_element_length": 0.0}, "sleeper_element_length"),
    (fe3d.build_flexible_sleeper, {"sleeper_element_length": float("nan")}, "sleeper_element_length"),
    (fe3d.build_flexible_sleeper, {"load_position": "midspan", "elements_per_span": 5}, "elements_per_span"),
])
def test_bad_options_raise_parameter_error(build, kwargs, name):
    with pytest.raises(ParameterError, match=name):
        build(P0, **kwargs)


def test_bad_sleeper_geometry_and_support_raise():
    with pytest.raises(ParameterError, match="sleeper_length"):
        TrackParameters(sleeper_length=1.4)
    with pytest.raises(ParameterError, match="support"):
        fe3d.sleeper_modes(P0, "clamped")
