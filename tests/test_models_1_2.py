"""Model 1 (2-dof co-running track) and Model 2 (2D FE track), plus the properties every
registered system model must have.

Independent references: eq. (2) K_st; the 2x2 dynamic-stiffness inverse written out here
from hand-computed Table 2 inputs; the exact discrete-support analytical solution (Floquet;
itself verified against the truncated support sum in test_analytical); the equivalence of
hysteretic and viscous damping at one frequency; positive-(semi)definiteness and symmetry
from energy arguments.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from trackcore import analytical as an
from trackcore import registry
from trackcore.models import fe2d, rail, two_dof
from trackcore.parameters import ParameterError, TrackParameters


def magnitude_error(h, ref):
    """The paper's measure: | |h| - |ref| | / |ref|."""
    return np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)


def rel(h, ref):
    return np.abs(np.asarray(h) - ref) / np.abs(ref)


# ============================================================================ Model 1

def test_model1_static_stiffness_is_K_st(table1):
    """Reference: eq. (2).  Pad and ballast scaled by L_eff/L_s in series give
    k'_p k'_b/(k'_p + k'_b) = k_s L_eff = K_st exactly (eq. 1); relative 1e-12."""
    s = two_dof.build(table1)
    assert 1.0 / s.static_compliance()[0, 0] == pytest.approx(table1.static_track_stiffness, rel=1e-12)
    assert 1.0 / s.static_compliance()[0, 0] == pytest.approx(114722490.997363, rel=1e-12)


@pytest.mark.parametrize("changes", [{}, dict(railpad_loss_factor=0.2, ballast_loss_factor=1.0),
                                     dict(railpad_stiffness=585e6, sleeper_mass=250.0)])
def test_model1_frf_equals_closed_form(changes):
    """Reference: the 2x2 dynamic stiffness of Fig. 1 inverted by hand, with the Table 2
    inputs computed here (m_r = rho A L_eff, m_s = (M_s/2) L_eff/L_s, k' = k L_eff/L_s,
    c' = c L_eff/L_s): H = (Z_p + Z_b - w^2 m_s) / ((Z_p - w^2 m_r)(Z_p + Z_b - w^2 m_s) - Z_p^2).
    The sparse second-order system, the module's closed form and this one agree to 1e-12."""
    p = TrackParameters(**changes)
    f = np.geomspace(1, 3000, 200)
    w = 2 * np.pi * f
    s = p.effective_length / p.sleeper_spacing
    zp = (p.railpad.stiffness * (1 + 1j * p.railpad.loss_factor) + 1j * w * p.railpad.damping) * s
    zb = (p.ballast.stiffness * (1 + 1j * p.ballast.loss_factor) + 1j * w * p.ballast.damping) * s
    mr = p.rail_density * p.rail_area * p.effective_length
    ms = 0.5 * p.sleeper_mass * s
    d = zp + zb - w**2 * ms
    ref = d / ((zp - w**2 * mr) * d - zp**2)
    sys_h = two_dof.build(p).receptance(f)[:, 0, 0]
    assert rel(sys_h, ref).max() < 1e-12
    assert rel(two_dof.receptance(p, f), ref).max() < 1e-12


def _peak(fr, h):
    return fr[np.argmax(np.abs(h))]


@pytest.mark.slow
def test_model1_first_resonance_half_sleeper_reading(table1):
    """Evidence for the half-sleeper reading of Table 2 (reference: the analytical discrete
    model, Model 2's own physics).  With (M_s/2) L_eff/L_s the 2-dof model's first
    resonance (peak of |H|, 0.05 Hz grid) is within 1 % of the analytical one (measured
    59.15 vs 59.30 Hz); with the printed total mass M_s L_eff/L_s it is ~10 % low (53.5 Hz)."""
    fr = np.arange(30.0, 120.0, 0.05)
    f_an = _peak(fr, an.discrete_receptance(table1, fr))
    f_half = _peak(fr, two_dof.receptance(table1, fr))
    f_total = _peak(fr, two_dof.receptance(table1.replace(sleeper_mass=2 * table1.sleeper_mass), fr))
    assert abs(f_half / f_an - 1) < 0.01
    assert 0.85 < f_total / f_an < 0.95


# ============================================================================ Model 2

@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_model2_static_stiffness_equals_analytical(table1, load_position):
    """Reference: the analytical discrete model at 1e-3 Hz (real part; its inertia and
    damping terms are ~(omega/omega_1)^2 ~ 1e-10 there).  The rail (default element; its
    IIE nodal part is exact in statics, the bubbles do not couple in K) and the supports sit on nodes, so the finite model differs only by truncation at
    +-21.45 m, where the static deflection has decayed by exp(-beta x) ~ e^-28
    (beta = (k_s / 4 EI)^(1/4) = 1.31 1/m).  Tolerance 1e-7 (Floquet round-off; measured
    1e-9).  Being exact in statics, one element per span gives the same value (1e-9)."""
    ref = an.discrete_receptance(table1, [1e-3], load_position)[0].real
    s8 = fe2d.build(table1, load_position=load_position)
    assert s8.static_compliance()[0, 0] == pytest.approx(ref, rel=1e-7)
    n_coarse = 1 if load_position == "sleeper" else 2
    s1 = fe2d.build(table1, load_position=load_position, elements_per_span=n_coarse)
    assert s1.static_compliance()[0, 0] == pytest.approx(s8.static_compliance()[0, 0], rel=1e-9)
    # and it is not K_st (discrete, Timoshenko supports differ from the Winkler estimate)
    assert abs(ref * table1.static_track_stiffness - 1) > 0.02


@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_model2_agrees_with_analytical_outside_pinned_pinned_band(table1, paper_grid, load_position):
    """Issue requirement: Model 2 with n = 8 and 67 sleepers (42.9 m, free ends) within 5 %
    of the analytical discrete receptance (magnitude, the paper's measure) at all 400 points
    of 10 Hz - 2 kHz outside 890-1030 Hz.  Measured max (default element p2): 3.4 % (sleeper),
    3.8 % (mid-span); with the IIE 3.4 %, 4.0 %: what is left is the free ends' reflection."""
    s = fe2d.build(table1, n_sleepers=67, elements_per_span=8, load_position=load_position)
    assert s.info["length"] == pytest.approx(42.9)
    e = magnitude_error(s.receptance(paper_grid)[:, 0, 0], an.discrete_receptance(table1, paper_grid, load_position))
    outside = (paper_grid < 890) | (paper_grid > 1030)
    assert e[outside].max() < 0.05
    # and the pinned-pinned band really is worse with free ends (why it is excluded)
    assert e[~outside].max() > 0.05


@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_model2_mesh_convergence(load_position):
    """Reference: the analytical discrete model.  To see the mesh error alone the rail gets
    a loss factor of 0.1 (in both models), which removes the end reflections of the 42.9 m
    model; the maximum complex error over 10 Hz - 3 kHz then falls with elements_per_span
    like h^2 for the IIE rail element (measured 1.6 -> 0.23 -> 0.060 -> 0.016 for n = 2, 4, 8,
    16; the IIE shear strain is constant per element), each halving of h dividing it by more
    than 3."""
    p = TrackParameters(rail_loss_factor=0.1)
    f = np.geomspace(10, 3000, 100)
    a = an.discrete_receptance(p, f, load_position)
    errs = [rel(fe2d.build(p, elements_per_span=n, load_position=load_position, rail_element="iie")
                .receptance(f)[:, 0, 0], a).max() for n in (2, 4, 8, 16)]
    assert all(e1 > 3 * e2 for e1, e2 in zip(errs, errs[1:])), errs
    assert errs[-1] < 0.02


@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_model2_mesh_convergence_hierarchical_rail(load_position):
    """Reference and set-up as above (rail loss factor 0.1 in both models).  With the
    default rail element p2 (w cubic, theta quadratic per element) the maximum complex error
    over 10 Hz - 3 kHz falls like h^4: measured 0.32 -> 5.1e-3 -> 3.1e-4 for n = 2, 4, 8
    (sleeper; mid-span within 5 %), each halving dividing it by more than 12, and n = 8 is
    below 1e-3 (the IIE's 0.060)."""
    p = TrackParameters(rail_loss_factor=0.1)
    f = np.geomspace(10, 3000, 100)
    a = an.discrete_receptance(p, f, load_position)
    errs = [rel(fe2d.build(p, elements_per_span=n, load_position=load_position, rail_element="p2")
                .receptance(f)[:, 0, 0], a).max() for n in (2, 4, 8)]
    assert all(e1 > 12 * e2 for e1, e2 in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-3


def test_model2_default_element_meets_the_1khz_goal(table1):
    """Reference: the analytical discrete receptance (``analytical_discrete``).  Goal of the
    higher-order rail element: Model 2 (67 sleepers, free ends, load above a sleeper) with
    n = 8 and the default element within 0.1 % of it at 1000 Hz (inside the pinned-pinned
    band; the paper's own figure is 0.4 %); measured 0.038 % (p2), where the IIE errs by
    6.4 % (asserted > 5 %, so the test tells the elements apart)."""
    ref = registry.receptance("analytical_discrete", table1, [1000.0], load_position="sleeper")
    assert registry.get_model("fe2d").options["rail_element"].default == "p2"
    h = registry.receptance("fe2d", table1, [1000.0])
    assert magnitude_error(h, ref)[0] < 1e-3
    h_iie = registry.receptance("fe2d", table1, [1000.0], rail_element="iie")
    assert magnitude_error(h_iie, ref)[0] > 0.05


def test_rail_elements_share_the_static_solution(table1):
    """Reference: the exact statics of the IIE nodal functions, which the hierarchical
    elements keep (their bubbles do not couple to the nodal dofs in K): the static
    compliance of Model 2 is the same for every rail element (1e-9), here on 4 elements
    per span, mid-span load."""
    c = [fe2d.build(table1, elements_per_span=4, load_position="midspan", rail_element=el).static_compliance()[0, 0]
         for el in rail.RAIL_ELEMENTS]
    assert np.allclose(c, c[0], rtol=1e-9, atol=0)


def test_model2_mesh_convergence_table1_track(table1):
    """The same with the Table 1 (undamped) rail, below 800 Hz where the 42.9 m model's end
    reflections are small: with the IIE rail element the error falls monotonically with
    n = 1, 2, 4, 8 (measured 38 %, 6.9 %, 2.0 %, 1.1 %) - unlike the paper's element, a
    locking-free element exact in statics is already exact at 10 Hz with n = 1.  (The p2
    element reaches the 0.6 % floor of the end reflections at n = 4.)"""
    f = np.geomspace(10, 800, 120)
    a = an.discrete_receptance(table1, f)
    errs = []
    for n in (1, 2, 4, 8):
        e = magnitude_error(fe2d.build(table1, elements_per_span=n, rail_element="iie").receptance(f)[:, 0, 0], a)
        errs.append(e.max())
        assert e[0] < 1e-4
    assert all(e1 > e2 for e1, e2 in zip(errs, errs[1:])), errs
    assert errs[-1] < 0.02


@pytest.mark.parametrize("rail_element,n_dofs", [("iie", 1125), ("p2", 1125 + 528 * 3)])
def test_model2_structure(table1, rail_element, n_dofs):
    """Mesh facts: 67 sleepers x 8 elements -> 529 rail nodes, 2 dofs each, (p2: + 3
    interior dofs in each of the 528 elements) + 67 sleeper dofs = 1125 (IIE), 2709 (p2);
    the size estimate counts the same; total mass = rail (rho A * 42.9 m) + 67 half
    sleepers, exactly."""
    s = fe2d.build(table1, rail_element=rail_element)
    assert s.n_dofs == n_dofs == fe2d.dof_count(table1, rail_element=rail_element)[0]
    assert s.info["rail_element"] == rail_element and s.info["rail_dofs"] == n_dofs - 67
    x = s.info["node_x"]
    assert x.size == 529 and x[-1] == pytest.approx(42.9)
    t = np.zeros(s.n_dofs)
    t[0:2 * x.size:2] = 1.0        # rigid vertical translation of rail (bubble amplitudes 0)
    t[n_dofs - 67:] = 1.0          # and of the sleepers
    assert t @ (s.mass @ t) == pytest.approx(59.8955 * 42.9 + 67 * 162.5, rel=1e-12)
    assert s.info["load_x"] == pytest.approx(21.45)
    assert fe2d.build(table1, load_position="midspan").info["load_x"] == pytest.approx(21.45 + 0.325)


# ============================================================================ all system models

def _banded_cholesky_ok(a: sp.spmatrix) -> bool:
    """True if the symmetric sparse matrix is positive definite (banded Cholesky after a
    reverse Cuthill-McKee ordering, or in the given order when that band is narrower: a
    matrix whose graph falls into many pieces, such as K with the p2 rail's bubbles, can
    get a wide RCM band)."""
    a = sp.csr_matrix(a)

    def band(m):
        m = m.tocoo()
        return int(np.max(np.abs(m.row - m.col))) if m.nnz else 0
    order = reverse_cuthill_mckee(a, symmetric_mode=True)
    b = a[order][:, order].tocoo()
    if band(a) < band(b):
        b = a.tocoo()
    bw = band(b)
    n = a.shape[0]
    ab = np.zeros((bw + 1, n))
    lower = b.row >= b.col
    ab[b.row[lower] - b.col[lower], b.col[lower]] = b.data[lower]
    try:
        sla.cholesky_banded(ab, lower=True)
        return True
    except np.linalg.LinAlgError:
        return False


SYSTEM_MODELS = [name for name in registry.model_names() if registry.get_model(name).is_system]
VARIANTS = [(name, {}) for name in SYSTEM_MODELS] + [
    ("fe2d", dict(load_position="midspan")),
    ("fe2d", dict(ends="absorbing", n_sleepers=31)),
    ("fe2d", dict(ends="absorbing", n_sleepers=31, load_position="midspan", elements_per_span=4)),
]


@pytest.mark.parametrize("name,options", VARIANTS, ids=[f"{n}-{'-'.join(map(str, o.values())) or 'default'}"
                                                         for n, o in VARIANTS])
@pytest.mark.slow
def test_system_matrices_symmetric_and_definite(name, options):
    """Energy arguments: kinetic energy > 0 for any motion (M symmetric positive definite),
    dissipation >= 0 (C symmetric positive semi-definite), a supported track stores strain
    energy for any displacement (K symmetric positive definite).  Symmetry to 1e-12 of the
    largest entry; PSD of C checked as C + 1e-9 max|C| I positive definite."""
    s = registry.build_system(name, TrackParameters(), **options)
    for label, a in (("mass", s.mass), ("damping", s.damping), ("stiffness", s.stiffness)):
        a = sp.csr_matrix(a)
        assert abs(a - a.T).max() <= 1e-12 * abs(a).max(), label
    assert _banded_cholesky_ok(s.mass), "mass not positive definite"
    assert _banded_cholesky_ok(s.stiffness), "stiffness not positive definite"
    c = sp.csr_matrix(s.damping)
    assert _banded_cholesky_ok(c + 1e-9 * abs(c).max() * sp.identity(c.shape[0])), "damping not PSD"
    assert s.is_viscous     # Table 1 damping is viscous: time-domain capable


#: Model 5's default mesh (65k dofs) costs minutes per receptance band on an empty cache;
#: passivity is a property of its assembly (symmetric definite M, C, K, collocated B, L),
#: which a short model (9 sleepers) exercises through the same code.
PASSIVITY_VARIANTS = [(n, dict(n_sleepers=9) if n == "fe3d_ballast" and not o else o) for n, o in VARIANTS]


@pytest.mark.parametrize("case", ["table1", "loss_factors"])
@pytest.mark.parametrize("name,options", PASSIVITY_VARIANTS,
                         ids=[f"{n}-{'-'.join(map(str, o.values())) or 'default'}" for n, o in PASSIVITY_VARIANTS])
@pytest.mark.slow
def test_system_models_are_passive(name, options, case):
    """Passivity: for collocated forces and displacements (L = B^T) the receptance matrix
    has Im(H) = (H - H^H)/2i negative semi-definite, so every driving-point receptance -
    each registered load case - has Im(H) <= 0.  Tolerance 1e-10 |H| (round-off)."""
    params = TrackParameters() if case == "table1" else TrackParameters(
        railpad_loss_factor=0.2, ballast_loss_factor=1.0, rail_loss_factor=0.02)
    s = registry.build_system(name, params, **options)
    assert np.allclose(s.output_matrix, s.input_matrix.T)
    f = np.geomspace(1, 3000, 60)
    h = s.receptance(f)
    for hi in h:
        im = (hi - hi.conj().T) / 2j
        assert np.linalg.eigvalsh(im).max() <= 1e-10 * np.abs(hi).max()
    spec = registry.get_model(name)
    for load_case in spec.load_cases:
        hc = registry.receptance(name, params, f, load_case=load_case, **options)
        assert np.all(hc.imag <= 1e-10 * np.abs(hc))


# ============================================================================ damping models

@pytest.mark.parametrize("f0", [100.0, 400.0])
@pytest.mark.parametrize("model", ["two_dof", "fe2d", "analytical_discrete", "analytical_continuous"])
def test_loss_factor_equals_viscous_at_one_frequency(model, f0):
    """At omega_0 a dashpot c and a loss factor eta = omega_0 c / k give the same complex
    stiffness k + i omega_0 c = k (1 + i eta), so the receptances at f_0 agree to round-off
    (1e-10); at 2 f_0 they must differ (> 0.1 %), or the test would prove nothing."""
    w0 = 2 * np.pi * f0
    visc = TrackParameters()
    hyst = TrackParameters(railpad_loss_factor=w0 * visc.railpad.damping / visc.railpad.stiffness,
                           ballast_loss_factor=w0 * visc.ballast.damping / visc.ballast.stiffness)
    opts = dict(n_sleepers=31) if model == "fe2d" else {}
    hv = registry.receptance(model, visc, [f0, 2 * f0], **opts)
    hh = registry.receptance(model, hyst, [f0, 2 * f0], **opts)
    assert rel(hh[0], hv[0]) < 1e-10
    assert rel(hh[1], hv[1]) > 1e-3


# ============================================================================ bad options

@pytest.mark.parametrize("options,name,value", [
    (dict(n_sleepers=66), "n_sleepers", "66"),
    (dict(n_sleepers=1), "n_sleepers", "1"),
    (dict(n_sleepers=33.5), "n_sleepers", "33.5"),
    (dict(n_sleepers=True), "n_sleepers", "True"),
    (dict(elements_per_span=7, load_position="midspan"), "elements_per_span", "7"),
    (dict(elements_per_span=0), "elements_per_span", "0"),
    (dict(elements_per_span=2.5), "elements_per_span", "2.5"),
    (dict(ends="fixed"), "ends", "fixed"),
    (dict(load_position="middle"), "load_position", "middle"),
    (dict(rail_element="p9"), "rail_element", "p9"),
    (dict(rail_element="quadratic"), "rail_element", "quadratic"),
    (dict(ends="absorbing", absorbing_length=-1.0), "absorbing_length", "-1.0"),
    (dict(ends="absorbing", absorbing_length=float("nan")), "absorbing_length", "nan"),
    (dict(ends="absorbing", n_sleepers=11, absorbing_length=4.0), "absorbing_length", "4.0"),
])
def test_bad_fe2d_options_raise_naming_the_option(options, name, value):
    """Bad options raise ParameterError whose message names the option and its value."""
    with pytest.raises(ParameterError) as err:
        fe2d.build(TrackParameters(), **options)
    assert name in str(err.value) and value in str(err.value), str(err.value)


def test_bad_options_through_registry():
    """The registry converts option strings (CLI) and rejects unknown names and bad text."""
    with pytest.raises(ParameterError, match="n_elements"):
        registry.build_system("fe2d", None, n_elements=8)
    with pytest.raises(ParameterError, match="n_sleepers"):
        registry.build_system("fe2d", None, n_sleepers="many")
    with pytest.raises(ParameterError, match="ends"):
        registry.build_system("fe2d", None, ends="clamped")
    s = registry.build_system("fe2d", None, n_sleepers="17", elements_per_span="4")
    assert s.info["n_sleepers"] == 17 and s.info["elements_per_span"] == 4
    with pytest.raises(ParameterError, match="model_x"):
        registry.get_model("model_x")


# ============================================================================ absorbing ends

def _eb_end_impedance(ei, m, w):
    """End dynamic stiffness of a semi-infinite free Euler-Bernoulli beam (applied force F
    and moment -> (w, theta)), by hand: w = A e^{-ikx} + B e^{-kx}, k = (m w^2/EI)^(1/4),
    F = EI w'''(0), moment = -EI w''(0)."""
    k = (m * w**2 / ei) ** 0.25
    # columns: unit A, unit B -> (w, theta) and (F, moment)
    u = np.array([[1, 1], [-1j * k, -k]])
    f = np.array([[ei * 1j * k**3, -ei * k**3], [ei * k**2, -ei * k**2]])
    return f @ np.linalg.inv(u)


@pytest.mark.parametrize("f_hz,tol", [(10.0, 2e-3), (50.0, 1e-2)])
def test_rail_wave_resistance_euler_bernoulli_limit(f_hz, tol):
    """Reference: the closed-form end impedance of a semi-infinite Euler-Bernoulli beam.
    With kappa -> 1e6 the Timoshenko rail differs from it only by rotary inertia,
    (k r_g)^2 = 1e-4 at 10 Hz and 4e-3 at 50 Hz, hence the tolerances.  The resistance
    Im(Z)/omega is symmetric, positive semi-definite and of rank one (only the
    propagating wave carries power)."""
    p = TrackParameters(rail_shear_coefficient=1e6)
    w = 2 * np.pi * f_hz
    r = rail.rail_wave_resistance(p, f_hz)
    ref = _eb_end_impedance(p.rail_bending_stiffness, p.rail_mass_per_length, w).imag / w
    np.testing.assert_allclose(r, ref, rtol=tol)
    assert r[0, 1] == pytest.approx(r[1, 0], rel=1e-12)
    ev = np.linalg.eigvalsh(r)
    assert ev[0] > -1e-9 * ev[1] and abs(ev[0]) < 1e-9 * ev[1]


def test_end_dashpots_table1(table1):
    """The end dashpots are END_DASHPOT_FACTORS x the diagonal of the free Timoshenko rail's
    wave resistance at f_pp = 942.3 Hz: R = (9.724e4 N s/m, 2.706e3 N s m) for Table 1."""
    r = rail.rail_wave_resistance(table1, an.pinned_pinned_frequency(table1))
    assert r[0, 0] == pytest.approx(9.7238e4, rel=1e-4) and r[1, 1] == pytest.approx(2.7065e3, rel=1e-4)
    c_w, c_t = rail.end_dashpots(table1)
    a_w, a_t = rail.END_DASHPOT_FACTORS
    assert c_w == pytest.approx(a_w * r[0, 0], rel=1e-12) and c_t == pytest.approx(a_t * r[1, 1], rel=1e-12)


def test_absorbing_damping_is_local_and_viscous(table1):
    """ends='absorbing' adds only diagonal rail dashpots inside the end zones and at the end
    nodes (same values at both ends; nodal dofs only, none on the default p2 element's
    interior dofs), nothing to K, M or the hysteretic part; with
    absorbing_damping = 0 only the end dashpots remain."""
    free = fe2d.build(table1, n_sleepers=31)
    ab = fe2d.build(table1, n_sleepers=31, ends="absorbing")
    assert abs(ab.stiffness - free.stiffness).max() == 0 and abs(ab.mass - free.mass).max() == 0
    extra = (ab.damping - free.damping).tocsr()
    assert abs(extra - sp.diags(extra.diagonal())).max() == 0          # diagonal only
    d = extra.diagonal()
    x = ab.info["node_x"]
    nz = np.flatnonzero(d)
    depth = np.minimum(x, x[-1] - x)[nz // 2]
    assert depth.max() <= rail.ABSORBING_LENGTH + 1e-12
    np.testing.assert_allclose(d[:2 * x.size], d[:2 * x.size].reshape(-1, 2)[::-1].ravel(), rtol=1e-12)
    assert ab.info["rail_dofs"] > 2 * x.size and not d[2 * x.size:].any()   # none on interior element dofs
    only_end = fe2d.build(table1, n_sleepers=31, ends="absorbing", absorbing_damping=0.0)
    d0 = (only_end.damping - free.damping).diagonal()
    c_w, c_t = rail.end_dashpots(table1)
    assert set(np.flatnonzero(d0)) == {0, 1, 2 * x.size - 2, 2 * x.size - 1}
    assert d0[0] == pytest.approx(c_w) and d0[1] == pytest.approx(c_t)
    assert ab.is_viscous


def _absorbing_errors(params, grid, n_sleepers, load_position, ends):
    s = fe2d.build(params, n_sleepers=n_sleepers, elements_per_span=16, load_position=load_position, ends=ends,
                   rail_element="iie")            # the element the absorbing ends were tuned and measured with
    return magnitude_error(s.receptance(grid)[:, 0, 0], an.discrete_receptance(params, grid, load_position))


@pytest.mark.slow
def test_absorbing_ends_19_5_m_above_sleeper(table1, paper_grid):
    """Goal of the issue: <= 20 m with absorbing ends within 5 % of the discrete analytical
    model at every frequency 10 Hz - 2 kHz (400 log points).  Reached outside the
    pinned-pinned band, NOT inside it.  Model: 31 sleepers (19.5 m), 16 elements per span
    (with 8, the mesh alone errs by 12 % at 951 Hz), defaults of the absorbing ends.
    Measured: max 17.9 % (at 950.8 Hz; free ends 28.7 %), outside 890-1030 Hz 4.8 %
    (free ends 20.5 %).  Asserted: < 18.5 % and < 5 %, and at least 4x better than free
    ends outside the band."""
    e = _absorbing_errors(table1, paper_grid, 31, "sleeper", "absorbing")
    e_free = _absorbing_errors(table1, paper_grid, 31, "sleeper", "free")
    outside = (paper_grid < 890) | (paper_grid > 1030)
    assert e[outside].max() < 0.05
    assert e.max() < 0.185
    assert e[outside].max() < 0.25 * e_free[outside].max()
    assert e.max() < e_free.max()


@pytest.mark.slow
def test_absorbing_ends_19_5_m_mid_span(table1, paper_grid):
    """As above, load at mid-span (report case).  Measured: max 21.3 % (free 100 %),
    outside 890-1030 Hz 4.96 % (free 25.6 %).  Asserted: < 22 % and < 5 %."""
    e = _absorbing_errors(table1, paper_grid, 31, "midspan", "absorbing")
    outside = (paper_grid < 890) | (paper_grid > 1030)
    assert e[outside].max() < 0.05
    assert e.max() < 0.22


@pytest.mark.slow
def test_absorbing_ends_dense_grid_in_pinned_pinned_band(table1):
    """Between the 400 grid points the 19.5 m model is a little worse: on 850-1100 Hz every
    0.25 Hz the error above a sleeper peaks at 20.5 % (941.5 Hz), against 30.2 % with free
    ends.  (Mid-span, 2 Hz away from f_pp where the analytical receptance is singular:
    51 % at 933.5 Hz - lightly damped pinned-pinned modes of the finite rail; not asserted
    beyond being better than free ends, 112 %.)"""
    f = np.arange(850.0, 1100.0, 0.25)
    e = _absorbing_errors(table1, f, 31, "sleeper", "absorbing")
    assert e.max() < 0.21
    assert e.max() < 0.75 * _absorbing_errors(table1, f, 31, "sleeper", "free").max()
    pp = an.pinned_pinned_frequency(table1)
    away = np.abs(f - pp) > 2
    em = _absorbing_errors(table1, f[away], 31, "midspan", "absorbing")
    assert em.max() < 0.6 * _absorbing_errors(table1, f[away], 31, "midspan", "free").max()


def test_absorbing_ends_42_9_m_meet_the_goal_on_the_grid(table1, paper_grid):
    """With the paper's length (67 sleepers, 42.9 m) and 16 elements per span the absorbing
    ends bring the model within 5 % of the analytical one at all 400 grid frequencies,
    pinned-pinned band included (measured 4.07 %; free ends 6.1 %).  On a dense grid
    (0.25 Hz) the in-band peak is 10.7 % (free 18.9 %), so not at every frequency."""
    e = _absorbing_errors(table1, paper_grid, 67, "sleeper", "absorbing")
    assert e.max() < 0.05
    assert e.max() < _absorbing_errors(table1, paper_grid, 67, "sleeper", "free").max()
