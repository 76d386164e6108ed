"""IIE and hierarchical Timoshenko beam elements and sparse assembly.

Independent references: closed-form Timoshenko statics (cantilever), the exact frequency
equation of a simply supported Timoshenko beam, the textbook Euler-Bernoulli matrices
(Przemieniecki / Petyt), and the element matrices re-derived here by Gauss quadrature of
the IIE shape functions (the exact static solutions of the homogeneous Timoshenko
equations, built from scratch in this file).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from trackcore.elements import (_hierarchical_quadrature, assemble, beam_dof_map, timoshenko_beam_mass,
                                timoshenko_beam_stiffness, timoshenko_hierarchical_element)
from trackcore.parameters import ParameterError, TrackParameters

P = TrackParameters()
EI = P.rail_bending_stiffness            # 6.4155e6 N m^2
GA = P.rail_shear_stiffness              # kappa G A [N]
RA = P.rail_mass_per_length              # rho A [kg/m]
RI = P.rail_density * P.rail_second_moment   # rho I [kg m]


def beam(n_el, length, ei=EI, ga=GA, ra=RA, ri=RI):
    """Assembled (K, M) dense for a uniform beam of n_el equal IIE elements."""
    le = np.full(n_el, length / n_el)
    dm = beam_dof_map(np.arange(n_el))
    n = 2 * (n_el + 1)
    k = assemble(timoshenko_beam_stiffness(le, ei, ga), dm, n).toarray()
    m = assemble(timoshenko_beam_mass(le, ra, ri, ei, ga), dm, n).toarray()
    return k, m


# ----------------------------------------------------------------------------- statics

@pytest.mark.parametrize("length", [0.08, 0.65, 3.0])
@pytest.mark.parametrize("n_el", [1, 4])
def test_cantilever_tip_load_exact(length, n_el):
    """Reference: Timoshenko cantilever, tip force P:  w(x) = P (L x^2/2 - x^3/6)/EI + P x/(kappa G A),
    tip rotation psi(L) = P L^2 / (2 EI).  The IIE element is exact in statics, so one
    element already gives these to round-off (1e-10 relative), for slender (3 m) and deep
    (0.08 m, shear-dominated) beams alike."""
    k, _ = beam(n_el, length)
    free = np.arange(2, k.shape[0])
    f = np.zeros(k.shape[0])
    f[-2] = 1.0e4                                    # tip force [N]
    u = np.zeros(k.shape[0])
    u[free] = np.linalg.solve(k[np.ix_(free, free)], f[free])
    x = np.linspace(0, length, n_el + 1)
    w_exact = 1.0e4 * (length * x**2 / 2 - x**3 / 6) / EI + 1.0e4 * x / GA
    np.testing.assert_allclose(u[0::2], w_exact, rtol=1e-10, atol=1e-14 * w_exact[-1])
    assert u[-1] == pytest.approx(1.0e4 * length**2 / (2 * EI), rel=1e-10)
    # shear is not negligible for the deep beam: the test can tell Timoshenko from Euler-Bernoulli
    if length == 0.08:
        assert (1.0e4 * length / GA) / w_exact[-1] > 0.5


def test_cantilever_tip_moment_exact():
    """Reference: tip moment M on a cantilever: w = M L^2 / (2 EI), psi = M L / EI (no shear
    force, so no shear deflection).  One element, relative 1e-10."""
    L, Mo = 0.65, 2.0e3
    k, _ = beam(1, L)
    u = np.linalg.solve(k[2:, 2:], np.array([0.0, Mo]))
    assert u[0] == pytest.approx(Mo * L**2 / (2 * EI), rel=1e-10)
    assert u[1] == pytest.approx(Mo * L / EI, rel=1e-10)


# ----------------------------------------------------------------------------- element matrices

def _iie_by_quadrature(l, ei, ga, ra, ri):
    """Element K and M from the IIE fields by 8-point Gauss quadrature.

    The fields solve the static homogeneous Timoshenko equations (Q = -EI psi'' constant):
    psi = b0 + b1 x + b2 x^2,  w = c + b0 x + b1 x^2/2 + b2 (x^3/3 - 2 EI x/(kappa G A));
    the 4 coefficients follow from the nodal values (w1, psi1, w2, psi2).
    K = int EI psi'^2 + kappa G A (w' - psi)^2,  M = int rho A w^2 + rho I psi^2."""
    s = ei / ga
    wrow = lambda x: np.array([1, x, x**2 / 2, x**3 / 3 - 2 * s * x])  # noqa: E731
    prow = lambda x: np.array([0, 1, x, x**2])  # noqa: E731
    coef = np.linalg.inv(np.array([wrow(0), prow(0), wrow(l), prow(l)]))
    xg, wg = np.polynomial.legendre.leggauss(8)
    xg, wg = (xg + 1) * l / 2, wg * l / 2
    K = np.zeros((4, 4))
    M = np.zeros((4, 4))
    for x, wt in zip(xg, wg):
        N, Ps = wrow(x) @ coef, prow(x) @ coef
        dN = np.array([0, 1, x, x**2 - 2 * s]) @ coef
        dP = np.array([0, 0, 1, 2 * x]) @ coef
        K += wt * (ei * np.outer(dP, dP) + ga * np.outer(dN - Ps, dN - Ps))
        M += wt * (ra * np.outer(N, N) + ri * np.outer(Ps, Ps))
    return K, M


@pytest.mark.parametrize("l", [0.01, 0.08125, 0.65, 5.0])
def test_matrices_equal_quadrature_of_iie_shape_functions(l):
    """Reference: K and M integrated numerically from independently built IIE fields
    (Phi from 0.0003 to 300 over these lengths).  Gauss quadrature is exact for these
    polynomials: relative 1e-12 of the largest entry."""
    K, M = _iie_by_quadrature(l, EI, GA, RA, RI)
    k = timoshenko_beam_stiffness(l, EI, GA)
    m = timoshenko_beam_mass(l, RA, RI, EI, GA)
    assert np.abs(k - K).max() <= 1e-12 * np.abs(K).max()
    assert np.abs(m - M).max() <= 1e-12 * np.abs(M).max()


def test_phi_zero_gives_euler_bernoulli_matrices():
    """Reference: the textbook Euler-Bernoulli beam element (Przemieniecki 1968; Petyt 2010):
    K = EI/l^3 [[12, 6l, -12, 6l], ...], consistent translational mass rho A l/420 [[156, 22l,
    54, -13l], ...] and rotary inertia rho I/(30 l) [[36, 3l, -36, 3l], ...].  Phi = 0 (infinite
    shear stiffness) must reproduce them to round-off (1e-14 relative)."""
    l = 0.4
    kb = EI / l**3 * np.array([[12, 6 * l, -12, 6 * l], [6 * l, 4 * l**2, -6 * l, 2 * l**2],
                               [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l**2, -6 * l, 4 * l**2]])
    mt = RA * l / 420 * np.array([[156, 22 * l, 54, -13 * l], [22 * l, 4 * l**2, 13 * l, -3 * l**2],
                                  [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l**2, -22 * l, 4 * l**2]])
    mr = RI / (30 * l) * np.array([[36, 3 * l, -36, 3 * l], [3 * l, 4 * l**2, -3 * l, -l**2],
                                   [-36, -3 * l, 36, -3 * l], [3 * l, -l**2, -3 * l, 4 * l**2]])
    k = timoshenko_beam_stiffness(l, EI, np.inf)
    m = timoshenko_beam_mass(l, RA, RI, EI, np.inf)
    np.testing.assert_allclose(k, kb, rtol=1e-14, atol=1e-14 * np.abs(kb).max())
    np.testing.assert_allclose(m, mt + mr, rtol=1e-14, atol=1e-14 * np.abs(mt).max())
    # and a large but finite shear stiffness tends to it, to first order in Phi = 12 EI/(kGA l^2)
    phi = 12 * EI / (GA * 1e6 * l**2)                     # ~2e-6
    k_big = timoshenko_beam_stiffness(l, EI, GA * 1e6)
    assert np.abs(k_big - kb).max() <= 2 * phi * np.abs(kb).max()


@pytest.mark.parametrize("l", [0.02, 0.08125, 0.65])
def test_rigid_body_modes_have_zero_strain_energy(l):
    """Rigid translation (1, 0, 1, 0) and rigid rotation about node 1 (0, 1, l, 1) (theta ~
    dw/dx) strain nothing: K v = 0 to round-off (1e-12 of ||K|| ||v||); the other two
    eigenvalues are positive (bending, shear)."""
    k = timoshenko_beam_stiffness(l, EI, GA)
    for v in (np.array([1.0, 0, 1.0, 0]), np.array([0, 1.0, l, 1.0])):
        assert np.linalg.norm(k @ v) <= 1e-12 * np.linalg.norm(k, 2) * np.linalg.norm(v)
        assert abs(v @ k @ v) <= 1e-12 * np.linalg.norm(k, 2) * (v @ v)
    ev = np.linalg.eigvalsh(k)
    assert np.sum(ev > 1e-9 * ev.max()) == 2


@pytest.mark.parametrize("l", [0.005, 0.08125, 0.65, 5.0])
def test_symmetry_and_definiteness(l):
    """K symmetric positive semi-definite (2 rigid modes); M symmetric positive definite
    (consistent mass, kinetic energy of any nodal motion > 0).  Symmetry to 1e-14."""
    k = timoshenko_beam_stiffness(l, EI, GA)
    m = timoshenko_beam_mass(l, RA, RI, EI, GA)
    assert np.abs(k - k.T).max() <= 1e-14 * np.abs(k).max()
    assert np.abs(m - m.T).max() <= 1e-14 * np.abs(m).max()
    assert np.linalg.eigvalsh(m).min() > 0
    assert np.linalg.eigvalsh(k).min() > -1e-12 * np.abs(k).max()
    # total translational mass: rigid translation kinetic energy = rho A l (+ 0 rotary)
    t = np.array([1.0, 0, 1.0, 0])
    assert t @ m @ t == pytest.approx(RA * l, rel=1e-13)


def test_vectorised_and_complex_stiffness():
    """Array lengths give the stack of scalar results; a loss factor on E and G scales K by
    (1 + i eta) exactly (Phi is unchanged)."""
    le = np.array([0.1, 0.2, 0.65])
    ks = timoshenko_beam_stiffness(le, EI, GA)
    ms = timoshenko_beam_mass(le, RA, RI, EI, GA)
    for i, l in enumerate(le):
        np.testing.assert_array_equal(ks[i], timoshenko_beam_stiffness(l, EI, GA))
        np.testing.assert_array_equal(ms[i], timoshenko_beam_mass(l, RA, RI, EI, GA))
    kc = timoshenko_beam_stiffness(0.1, EI * (1 + 0.05j), GA * (1 + 0.05j))
    np.testing.assert_allclose(kc, (1 + 0.05j) * ks[0], rtol=1e-14)


def test_assemble_sums_shared_nodes():
    """Two elements sharing node 1: the global matrix holds the sum there; dof map is
    (2i, 2i+1, 2i+2, 2i+3)."""
    dm = beam_dof_map(np.arange(2))
    np.testing.assert_array_equal(dm, [[0, 1, 2, 3], [2, 3, 4, 5]])
    ke = timoshenko_beam_stiffness(np.array([0.3, 0.3]), EI, GA)
    g = assemble(ke, dm, 6).toarray()
    expect = np.zeros((6, 6))
    expect[:4, :4] += ke[0]
    expect[2:, 2:] += ke[1]
    np.testing.assert_allclose(g, expect, rtol=1e-15)
    np.testing.assert_array_equal(beam_dof_map(np.array([3]), dofs_per_node=6, offset=10, node_dof=(2, 4)),
                                  [[30, 32, 36, 38]])


# ----------------------------------------------------------------------------- dynamics

def _ss_timoshenko_exact(n, length, ei=EI, ga=GA, ra=RA, ri=RI):
    """Exact n-th bending frequency [Hz] of a simply supported Timoshenko beam.

    w = W sin(k x), psi = Psi cos(k x), k = n pi / L, in
    rho A w'' = kappa G A (w'' - psi')  and  rho I psi'' = EI psi'' + kappa G A (w' - psi) (dots
    in time) gives  (kGA k^2 - rA W2)(EI k^2 + kGA - rI W2) - (kGA k)^2 = 0,  W2 = omega^2;
    the smaller root is the bending branch."""
    k = n * np.pi / length
    coeffs = [ra * ri, -(ra * (ei * k**2 + ga) + ri * ga * k**2), ga * k**2 * ei * k**2]
    w2 = np.sort(np.roots(coeffs).real)[0]
    return np.sqrt(w2) / (2 * np.pi)


def _ss_fe_frequencies(n_el, length, n_modes, **kw):
    k, m = beam(n_el, length, **kw)
    keep = [i for i in range(k.shape[0]) if i not in (0, 2 * n_el)]   # w = 0 at both ends
    ev = sla.eigh(k[np.ix_(keep, keep)], m[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(ev[:n_modes]) / (2 * np.pi)


def test_simply_supported_timoshenko_frequencies_converge():
    """Reference: exact frequency equation of the simply supported Timoshenko beam (with
    rotary inertia), first 3 modes of a 0.65 m span (mode 1 = the pinned-pinned frequency,
    942.3 Hz).  The FE frequencies lie above the exact ones (Rayleigh-Ritz with consistent
    mass), the error falls like h^2 (the IIE shear strain is constant per element, so the
    shear-energy part converges at second order; measured ratio ~4 per halving).  With 64
    elements the error is below 0.005 % for mode 1 and 0.1 % for mode 3 (measured 3.5e-5 and
    7.3e-4)."""
    L = P.sleeper_spacing
    exact = np.array([_ss_timoshenko_exact(n, L) for n in (1, 2, 3)])
    assert exact[0] == pytest.approx(942.3088, abs=1e-3)
    errs = []
    for n_el in (8, 16, 32, 64):
        fe = _ss_fe_frequencies(n_el, L, 3)
        assert np.all(fe > exact)
        errs.append((fe - exact) / exact)
    errs = np.array(errs)
    ratio = errs[:-1] / errs[1:]
    assert np.all(ratio > 3.5) and np.all(ratio < 4.6), ratio
    assert errs[-1][0] < 5e-5 and errs[-1].max() < 1e-3


def test_simply_supported_euler_bernoulli_limit_converges_fourth_order():
    """Reference: f_n = (n pi / L)^2 sqrt(EI / (rho A)) / (2 pi) (Euler-Bernoulli, no rotary
    inertia).  With Phi = 0 the element is the cubic Hermite element, whose consistent-mass
    frequencies converge like h^4 (ratio ~16 per halving); with 32 elements the first three
    are within 1e-5 (measured 6.4e-8, 1.0e-6, 5.2e-6)."""
    L = 2.0
    exact = np.array([(n * np.pi / L) ** 2 * np.sqrt(EI / RA) / (2 * np.pi) for n in (1, 2, 3)])
    errs = np.array([(_ss_fe_frequencies(n, L, 3, ga=np.inf, ri=0.0) - exact) / exact for n in (8, 16, 32)])
    assert np.all(errs > 0)
    ratio = errs[:-1] / errs[1:]
    assert np.all(ratio > 14) and np.all(ratio < 17), ratio
    assert errs[-1].max() < 1e-5


# ----------------------------------------------------------------------------- hierarchical element

def hbeam(n_el, length, order, ei=EI, ga=GA, ra=RA, ri=RI):
    """Assembled (K, M) dense of a uniform beam of n_el hierarchical elements of ``order``:
    nodal dofs (w_i, theta_i) at 2i, 2i+1, then each element's interior dofs in turn."""
    le = np.full(n_el, length / n_el)
    ke, me = timoshenko_hierarchical_element(le, ei, ga, ra, ri, order)
    ni = ke.shape[1] - 4
    nn = 2 * (n_el + 1)
    dm = np.concatenate([beam_dof_map(np.arange(n_el)), nn + np.arange(n_el * ni).reshape(n_el, ni)], axis=1)
    n = nn + n_el * ni
    return assemble(ke, dm, n).toarray(), assemble(me, dm, n).toarray()


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("l", [0.01, 0.08125, 0.65, 5.0])
def test_hierarchical_nodal_block_is_the_iie(order, l):
    """Reference: the closed-form IIE matrices (Reddy 1997).  The hierarchical element's
    nodal block equals them (1e-12 of the largest entry), and its bubbles do not couple
    to the nodal dofs in K (the IIE fields are static solutions, energy-orthogonal to
    fields that vanish at the nodes), which keeps nodal statics exact: the quadrature
    gives that coupling at round-off (1e-12), and the element stores it as exact zeros
    (so no round-off entries enter the sparsity pattern of K); the rest equals the
    quadrature."""
    k, m = timoshenko_hierarchical_element(l, EI, GA, RA, RI, order)
    kq, mq = _hierarchical_quadrature(l, EI, GA, RA, RI, order)
    assert k.shape == m.shape == (1, 2 * order + 3, 2 * order + 3)
    k0, m0 = timoshenko_beam_stiffness(l, EI, GA), timoshenko_beam_mass(l, RA, RI, EI, GA)
    assert np.abs(k[0, :4, :4] - k0).max() <= 1e-12 * np.abs(k0).max()
    assert np.abs(m[0, :4, :4] - m0).max() <= 1e-12 * np.abs(m0).max()
    assert np.abs(kq[0, :4, 4:]).max() <= 1e-12 * np.abs(k0).max()
    assert not k[0, :4, 4:].any() and not k[0, 4:, :4].any()
    np.testing.assert_array_equal(k[0, 4:, 4:], kq[0, 4:, 4:])
    np.testing.assert_array_equal(m, mq)
    assert np.abs(m[0, :4, 4:]).max() > 1e-3 * np.abs(m0).max()     # but they do in M (dynamics)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_hierarchical_symmetry_definiteness_and_mass(order):
    """K symmetric positive semi-definite with exactly the two rigid modes; M symmetric
    positive definite; the rigid translation (1, 0, 1, 0, bubbles 0) carries the mass
    rho A l (relative 1e-13)."""
    l = 0.08125
    k, m = (a[0] for a in timoshenko_hierarchical_element(l, EI, GA, RA, RI, order))
    assert np.abs(k - k.T).max() <= 1e-14 * np.abs(k).max()
    assert np.abs(m - m.T).max() <= 1e-14 * np.abs(m).max()
    ev = np.linalg.eigvalsh(k)
    assert ev.min() > -1e-12 * ev.max() and np.sum(ev > 1e-10 * ev.max()) == k.shape[0] - 2
    assert np.linalg.eigvalsh(m).min() > 0
    t = np.zeros(k.shape[0])
    t[[0, 2]] = 1.0
    assert t @ m @ t == pytest.approx(RA * l, rel=1e-13)
    np.testing.assert_allclose(k @ t, 0.0, atol=1e-12 * np.abs(k).max())


def _uniform_load_cantilever(n_el, length, order, q, ga=GA):
    """Nodal-then-interior displacements of a cantilever (clamped at x = 0) under a
    uniform load q [N/m], and the work u.f [J]; consistent load f = int q N_w dx, formed
    as M(rho A = 1, rho I = 0) times the rigid translation (whose field is w = 1)."""
    k, _ = hbeam(n_el, length, order, ga=ga)
    _, mq = hbeam(n_el, length, order, ga=ga, ra=1.0, ri=0.0)
    t = np.zeros(k.shape[0])
    t[0:2 * (n_el + 1):2] = 1.0
    f = q * (mq @ t)
    free = np.arange(2, k.shape[0])
    u = np.zeros(k.shape[0])
    u[free] = np.linalg.solve(k[np.ix_(free, free)], f[free])
    return u, u @ f


@pytest.mark.parametrize("order", [1, 2, 3])
def test_hierarchical_uniform_load_cantilever(order):
    """Reference: Timoshenko cantilever under a uniform load q,
    w(x) = q x^2 (6 L^2 - 4 L x + x^2) / (24 EI) + q (L x - x^2/2) / (kappa G A),
    psi(L) = q L^3 / (6 EI), work q int w dx = q^2 (L^5 / (20 EI) + L^3 / (3 kappa G A)).
    Nodal values are exact for every order (1e-10); the field (w quartic, psi cubic)
    lies in the order-3 space, so order 3 also gets the work exact (1e-10), while the
    lower orders, Ritz approximations from below, fall short of it by a measurable amount."""
    L, q, n_el = 0.65, 2.0e4, 2
    u, work = _uniform_load_cantilever(n_el, L, order, q)
    x = np.linspace(0, L, n_el + 1)
    w = q * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * EI) + q * (L * x - x**2 / 2) / GA
    np.testing.assert_allclose(u[0:2 * (n_el + 1):2], w, rtol=1e-10, atol=1e-14 * w[-1])
    assert u[2 * n_el + 1] == pytest.approx(q * L**3 / (6 * EI), rel=1e-10)
    exact = q**2 * (L**5 / (20 * EI) + L**3 / (3 * GA))
    if order >= 3:
        assert work == pytest.approx(exact, rel=1e-10)
    else:
        assert 1e-6 < (exact - work) / exact < 1e-2


@pytest.mark.parametrize("order", [1, 2, 3])
def test_hierarchical_thin_beam_limit_does_not_lock(order):
    """Reference: the uniform-load cantilever closed form above, which tends to
    Euler-Bernoulli's (tip w = q L^4 / (8 EI), work q^2 L^5 / (20 EI)) as kappa G A grows.
    A 6.5 m rail cantilever in 4 elements with the shear stiffness raised 1e4 and 1e8
    times (Phi = 12 EI / (kappa G A l^2) ~ 1e-8 and 1e-12 per element): the tip deflection
    is Euler-Bernoulli's to 1e-6; order 3 gets the work exact to 1e-9 at both; the
    shortfall of the work of orders 1-2 (measured 1.085e-4) does not grow with the
    slenderness (within 1 %), where a locking element's would tend to 1."""
    L, q = 6.5, 1.0e3
    short = []
    for scale in (1e4, 1e8):
        u, work = _uniform_load_cantilever(4, L, order, q, ga=GA * scale)
        assert u[8] == pytest.approx(q * L**4 / (8 * EI), rel=1e-6)
        exact = q**2 * (L**5 / (20 * EI) + L**3 / (3 * GA * scale))
        short.append((exact - work) / exact)
    if order >= 3:
        assert max(abs(v) for v in short) < 1e-9
    else:
        assert 1e-5 < short[0] < 1e-3 and short[1] == pytest.approx(short[0], rel=1e-2)


def _ss_hierarchical_frequencies(n_el, length, order, n_modes):
    k, m = hbeam(n_el, length, order)
    keep = [i for i in range(k.shape[0]) if i not in (0, 2 * n_el)]   # w = 0 at both ends
    ev = sla.eigh(k[np.ix_(keep, keep)], m[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(ev[:n_modes]) / (2 * np.pi), k.shape[0]


@pytest.mark.parametrize("order,lo,hi", [(2, 14.0, 17.0), (3, 55.0, 68.0)])
def test_hierarchical_simply_supported_frequencies_converge_h2p(order, lo, hi):
    """Reference: exact frequency equation of the simply supported Timoshenko beam (with
    rotary inertia), first 3 modes of a 0.65 m span.  The order-p element converges like
    h^(2p), from above (Rayleigh-Ritz): ratio 2^4 = 16 per halving for p = 2 (4, 8, 16
    elements; measured 15.3-15.8) and 2^6 = 64 for p = 3 (4 to 8 elements; measured
    61-63); the IIE's is 4 (h^2, above)."""
    L = P.sleeper_spacing
    exact = np.array([_ss_timoshenko_exact(n, L) for n in (1, 2, 3)])
    meshes = (2, 4, 8) if order == 3 else (4, 8, 16)
    errs = []
    for n_el in meshes:
        fe, _ = _ss_hierarchical_frequencies(n_el, L, order, 3)
        assert np.all(fe > exact)
        errs.append((fe - exact) / exact)
    errs = np.array(errs)
    ratio = errs[:-1] / errs[1:]
    if order == 3:
        ratio = ratio[1:]                       # 2 -> 4 elements is pre-asymptotic for modes 2-3
    assert np.all(ratio > lo) and np.all(ratio < hi), ratio


def test_hierarchical_beats_iie_per_dof():
    """Reference: the exact simply supported Timoshenko frequencies (as above).  Order 2
    on 4 elements (22 dofs) is more accurate in all of the first 3 modes than the IIE on
    16 elements (34 dofs): measured 1.7e-4, 1.4e-3, 4.0e-3 against 5.7e-4, 4.3e-3, 1.2e-2."""
    L = P.sleeper_spacing
    exact = np.array([_ss_timoshenko_exact(n, L) for n in (1, 2, 3)])
    fe_h, n_h = _ss_hierarchical_frequencies(4, L, 2, 3)
    fe_i = _ss_fe_frequencies(16, L, 3)
    assert n_h == 22
    assert np.all((fe_h - exact) / exact < 0.5 * (fe_i - exact) / exact)


@pytest.mark.parametrize("bad", [dict(order=0), dict(order=9), dict(order=2.5), dict(order=True),
                                 dict(shear_stiffness=np.inf), dict(shear_stiffness=-1.0),
                                 dict(bending_stiffness=EI * (1 + 0.1j))])
def test_hierarchical_rejects_bad_arguments(bad):
    """ParameterError naming the argument for an order outside 1 .. 8 and a stiffness
    that is not positive, finite and real."""
    kw = dict(bending_stiffness=EI, shear_stiffness=GA, order=2) | bad
    with pytest.raises(ParameterError, match=next(iter(bad))):
        timoshenko_hierarchical_element(0.1, kw["bending_stiffness"], kw["shear_stiffness"], RA, RI, kw["order"])
