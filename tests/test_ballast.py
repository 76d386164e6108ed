"""Model 5 (brick-element ballast layer): the element, the mesh and the model.

Every comparison names its independent reference in the docstring."""
import numpy as np
import pytest
import scipy.sparse.linalg as spla

from trackcore import brick, registry
from trackcore.analytical import discrete_receptance
from trackcore.elements import assemble
from trackcore.models import ballast
from trackcore.parameters import ParameterError, TrackParameters

E, NU, RHO = 2.0e7, 0.3, 1800.0


def _block(nx, ny, nz, a=1.0, b=1.5, h=0.3, distort=0.0, seed=0):
    """Structured block mesh [0,a]x[0,b]x[0,h]; interior nodes moved by up to
    ``distort`` of an element size (a general, non-affine patch)."""
    x, y, z = np.linspace(0, a, nx + 1), np.linspace(0, b, ny + 1), np.linspace(0, h, nz + 1)
    X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
    nodes = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    idx = np.arange(nodes.shape[0]).reshape(nx + 1, ny + 1, nz + 1)
    corners = [idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
               idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]]
    el = np.stack([c.ravel() for c in corners], axis=1)
    if distort:
        rng = np.random.default_rng(seed)
        inner = np.zeros(idx.shape, bool)
        inner[1:-1, 1:-1, 1:-1] = True
        step = np.array([a / nx, b / ny, h / nz])
        nodes[inner.ravel()] += distort * step * rng.uniform(-1, 1, (inner.sum(), 3))
    return nodes, el


def _stiffness(nodes, el, e=E, nu=NU):
    ke = brick.hexahedron_stiffness(nodes[el], e, nu)
    return assemble(ke, brick.hexahedron_dof_map(el), 3 * nodes.shape[0])


def _solve_prescribed(k, prescribed, values):
    """Solve K u = 0 for the free dofs with u[prescribed] = values; return u and the
    reactions K u."""
    n = k.shape[0]
    u = np.zeros(n)
    u[prescribed] = values
    free = np.setdiff1d(np.arange(n), prescribed)
    k = k.tocsr()
    u[free] = spla.spsolve(k[free][:, free].tocsc(), -k[free][:, prescribed] @ values)
    return u, k @ u


# --------------------------------------------------------------------------- element
def test_patch_test_reproduces_any_linear_field():
    """Patch test (Irons): with the boundary nodes of a distorted 3x3x3 patch given a
    linear displacement field u = G x + c, the interior nodes must take the same linear
    field and every element's stress must be the constant D eps(G).  Reference: the
    exact linear field; tolerance 1e-9 (round-off only; a failed patch test is O(1))."""
    nodes, el = _block(3, 3, 3, distort=0.3, seed=3)
    k = _stiffness(nodes, el)
    g = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.25, 0.2, 0.7]]) * 1e-3
    exact = nodes @ g.T + np.array([1e-4, -2e-4, 3e-4])
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    boundary = np.flatnonzero(np.any(np.isclose(nodes, lo) | np.isclose(nodes, hi), axis=1))
    assert boundary.size < nodes.shape[0]
    pres = (3 * boundary[:, None] + np.arange(3)).ravel()
    u, reaction = _solve_prescribed(k, pres, exact[boundary].ravel())
    np.testing.assert_allclose(u.reshape(-1, 3), exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    interior = np.setdiff1d(np.arange(nodes.shape[0]), boundary)
    np.testing.assert_allclose(reaction.reshape(-1, 3)[interior], 0.0, atol=1e-9 * np.abs(reaction).max())


def test_rigid_body_modes_are_stress_free():
    """Six rigid-body motions give zero nodal forces (reference: exact, K r = 0)."""
    nodes, el = _block(1, 1, 1, distort=0.0)
    nodes = nodes + 0.05 * np.random.default_rng(1).uniform(-1, 1, nodes.shape)
    k = brick.hexahedron_stiffness(nodes[el], E, NU)[0]
    x = nodes[el[0]]
    modes = []
    for d in np.eye(3):
        modes.append(np.tile(d, 8))
    for axis in np.eye(3):
        modes.append(np.cross(axis, x).ravel())
    for r in modes:
        assert np.abs(k @ r).max() < 1e-9 * np.abs(k).max() * np.abs(r).max()
    assert np.linalg.matrix_rank(k, tol=1e-8 * np.abs(k).max()) == 18


@pytest.mark.parametrize("confined", [False, True])
def test_block_compression_stiffness_closed_form(confined):
    """A block a x b x h on a frictionless rigid base, its top pressed down by delta.
    Lateral sides free: uniaxial stress, total force E A delta / h.  Sides on
    frictionless walls (confined): uniaxial strain, force M A delta / h with the
    constrained modulus M = E (1 - nu) / ((1 + nu)(1 - 2 nu)).  Both exact solutions are
    linear fields, which trilinear bricks represent exactly: tolerance 1e-9."""
    a, b, h = 0.8, 1.2, 0.3
    nodes, el = _block(2, 3, 2, a=a, b=b, h=h)
    k = _stiffness(nodes, el)
    delta = 1e-3
    x, y, z = nodes.T
    pres, vals = [], []

    def fix(mask, comp, value=0.0):
        i = np.flatnonzero(mask)
        pres.append(3 * i + comp)
        vals.append(np.full(i.size, value))

    fix(np.isclose(z, 0), 2)
    fix(np.isclose(z, h), 2, -delta)
    if confined:
        fix(np.isclose(x, 0) | np.isclose(x, a), 0)
        fix(np.isclose(y, 0) | np.isclose(y, b), 1)
    else:                                   # just enough to stop rigid sliding / spinning
        origin = np.flatnonzero(np.isclose(x, 0) & np.isclose(y, 0) & np.isclose(z, 0))
        corner_x = np.flatnonzero(np.isclose(x, a) & np.isclose(y, 0) & np.isclose(z, 0))
        fix(np.isin(np.arange(x.size), origin), 0)
        fix(np.isin(np.arange(x.size), origin), 1)
        fix(np.isin(np.arange(x.size), corner_x), 1)
    pres, vals = np.concatenate(pres), np.concatenate(vals)
    pres, first = np.unique(pres, return_index=True)
    u, reaction = _solve_prescribed(k, pres, vals[first])
    force = -reaction[3 * np.flatnonzero(np.isclose(z, h)) + 2].sum()
    modulus = E * (1 - NU) / ((1 + NU) * (1 - 2 * NU)) if confined else E
    assert force == pytest.approx(modulus * a * b * delta / h, rel=1e-9)
    if not confined:                         # lateral expansion nu * strain
        top_corner = np.flatnonzero(np.isclose(x, a) & np.isclose(y, b) & np.isclose(z, h))[0]
        assert u[3 * top_corner] == pytest.approx(NU * delta / h * a, rel=1e-9)


def test_mass_matrix_total_mass_and_trapezoid_prism():
    """Consistent mass: summing all u_z-u_z entries gives the element's mass rho V;
    for a prism of a trapezoid (the ballast cross-section) V = l (w1 + w2)/2 h exactly
    (reference: geometry), and 2x2x2 Gauss is exact there (det J linear)."""
    l, w1, w2, h = 0.3, 1.3, 1.6, 0.3
    x = np.array([[0, 0, 0], [l, 0, 0], [l, w2, 0], [0, w2, 0],
                  [0, 0, h], [l, 0, h], [l, w1, h], [0, w1, h]], dtype=float)
    m = brick.hexahedron_mass(x[None], RHO)[0]
    volume = l * 0.5 * (w1 + w2) * h
    assert m[2::3, 2::3].sum() == pytest.approx(RHO * volume, rel=1e-13)
    assert brick.hexahedron_volume(x[None])[0] == pytest.approx(volume, rel=1e-13)
    assert np.allclose(m[0::3, 1::3], 0.0)


def test_against_scikit_fem():
    """The same distorted hexahedra assembled by scikit-fem (an independent, widely used
    FE library: ElementHex1, linear_elasticity, 2x2x2 quadrature): stiffness and mass
    agree entry by entry to 1e-10 relative."""
    skfem = pytest.importorskip("skfem")
    from skfem.helpers import dot
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    nodes, el = _block(2, 2, 1, distort=0.0)
    nodes = nodes + 0.03 * np.random.default_rng(7).uniform(-1, 1, nodes.shape)
    # scikit-fem's corner order is (0,0,0), (0,0,1), (0,1,0), (1,0,0), (0,1,1), (1,0,1), (1,1,0), (1,1,1)
    mesh = skfem.MeshHex(nodes.T.copy(), el[:, [0, 4, 3, 1, 7, 5, 2, 6]].T.copy())
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementHex1()), intorder=2)
    k_ref = linear_elasticity(*lame_parameters(E, NU)).assemble(basis)

    @skfem.BilinearForm
    def mass(u, v, w):
        return RHO * dot(u, v)

    m_ref = mass.assemble(basis)
    perm = basis.nodal_dofs.T.ravel()          # our dof 3 node + c -> scikit-fem's dof
    k_ref = k_ref[perm][:, perm]
    m_ref = m_ref[perm][:, perm]
    k = _stiffness(nodes, el)
    m = assemble(brick.hexahedron_mass(nodes[el], RHO), brick.hexahedron_dof_map(el), 3 * nodes.shape[0])
    assert abs(k - k_ref).max() < 1e-10 * abs(k_ref).max()
    assert abs(m - m_ref).max() < 1e-10 * abs(m_ref).max()


def test_inverted_element_raises():
    nodes, el = _block(1, 1, 1)
    with pytest.raises(ValueError, match="inverted"):
        brick.hexahedron_stiffness(nodes[el][:, [4, 5, 6, 7, 0, 1, 2, 3]], E, NU)


# --------------------------------------------------------------------------- model
SMALL = dict(n_sleepers=7, elements_per_span=4, footprint_elements=1, gap_elements=2, ballast_layers=2,
             sleeper_element_length=0.4)


def _compliance(system):
    return system.static_compliance()[0, 0]


def test_ballast_mesh_volume_and_mass():
    """The half layer's volume is n_sleepers L_s (w_b1 + w_b2)/2 h_b (a trapezoid
    prism; reference: geometry), and the model reports that mass times rho."""
    p = TrackParameters()
    mesh = ballast.ballast_mesh(p, n_sleepers=5, footprint_elements=2, gap_elements=4, ballast_layers=3)
    v = brick.hexahedron_volume(mesh.nodes[mesh.elements]).sum()
    exact = 5 * p.sleeper_spacing * 0.5 * (p.ballast_top_half_width + p.ballast_bottom_half_width) * p.ballast_height
    assert v == pytest.approx(exact, rel=1e-12)
    s = ballast.build(p, **{**SMALL, "n_sleepers": 5})
    assert s.info["ballast_mass"] == pytest.approx(exact * p.ballast_density, rel=1e-12)
    assert s.info["ballast_youngs_modulus"] == pytest.approx(p.ballast_youngs_modulus(), rel=1e-15)
    assert s.info["ballast_damping_coefficient"] == pytest.approx(114.5e3 / 65e6, rel=1e-12)


def test_system_is_symmetric_definite_and_banded():
    """M, C, K symmetric; K and M positive definite (the base is fixed); C >= 0."""
    s = ballast.build(TrackParameters(), **SMALL)
    for a in (s.mass, s.damping, s.stiffness):
        assert abs(a - a.T).max() <= 1e-12 * abs(a).max()
    kd = s.stiffness.toarray()
    assert np.linalg.eigvalsh(kd).min() > 0
    assert np.linalg.eigvalsh(s.mass.toarray()).min() > 0
    assert np.linalg.eigvalsh(s.damping.toarray()).min() > -1e-9 * abs(s.damping).max()


def test_rail_interior_dofs_keep_the_band_order():
    """The p2 rail's interior dofs (3 per element) take their element's midpoint x in the
    band order: the dofs stay sorted along the track and the half bandwidth grows by at
    most twice the interior block (measured 40 -> 46); the static compliance equals the
    IIE rail's (1e-12; reference: the exact nodal statics of the IIE functions, which
    the bubbles do not couple to in K); the size estimate counts the interior dofs."""
    p = TrackParameters()
    bw, comp = {}, {}
    for el in ("iie", "p2"):
        s = ballast.build(p, rail_element=el, **SMALL)
        k = s.stiffness.tocoo()
        bw[el] = int(np.abs(k.row - k.col).max())
        comp[el] = _compliance(s)
        assert np.all(np.diff(np.round(s.info["dof_x"], 9)) >= 0)
        assert s.info["rail_element"] == el
    n_el = (SMALL["n_sleepers"] - 1) * SMALL["elements_per_span"]
    assert (ballast.dof_count(p, rail_element="p2", **SMALL)[0]
            - ballast.dof_count(p, rail_element="iie", **SMALL)[0]) == 3 * n_el
    assert bw["iie"] < bw["p2"] <= bw["iie"] + 2 * 3
    assert comp["p2"] == pytest.approx(comp["iie"], rel=1e-12)


def test_rigid_ballast_limit_is_rail_on_pads():
    """With the ballast made 1e5 times stiffer (and undamped) the bonded sleepers are
    clamped, so the track becomes a rail on discrete pads to rigid ground.  Reference:
    the exact Floquet receptance of an infinite rail on discrete supports
    (trackcore.analytical.discrete_receptance) with the same k_b.  Tolerance 1 %, from
    Model 2's agreement with it at 8 elements per span (0.2 % to 500 Hz) plus the
    finite length (21 sleepers; the decay length of the pad-supported rail is ~0.5 m).
    Frequencies stay below the rail-on-pad resonance (~360 Hz, sqrt(k_p / (L_s m'_r))),
    where, undamped by ballast, a 13 m model's end reflections show (cf. Table 4)."""
    p = TrackParameters().replace(ballast_stiffness=65e6 * 1e5, ballast_damping=0.0)
    s = ballast.build(p, n_sleepers=21, elements_per_span=8, footprint_elements=1, gap_elements=2,
                      ballast_layers=2, sleeper_element_length=0.4)
    f = np.array([0.0, 50.0, 150.0, 250.0])
    ref = discrete_receptance(p, np.maximum(f, 1e-3), "sleeper")
    h = s.receptance(f)[:, 0, 0]
    np.testing.assert_allclose(np.abs(h), np.abs(ref), rtol=1e-2)
    assert _compliance(s) == pytest.approx(abs(ref[0]), rel=1e-2)


def test_smooth_interface_is_softer_than_bonded():
    """Removing constraints cannot stiffen a structure (minimum potential energy):
    the frictionless ('smooth') tie must give a larger static compliance than the
    bonded one, and by a non-trivial margin."""
    p = TrackParameters()
    cb = _compliance(ballast.build(p, **SMALL, interface="bonded"))
    cs = _compliance(ballast.build(p, **SMALL, interface="smooth"))
    assert cs > cb * 1.001


@pytest.mark.parametrize("option", ["x", "z"])
def test_nested_refinement_increases_compliance(option):
    """For a compatible displacement FE model, refining by subdividing elements (nested
    spaces, the constraints included) can only lower the potential energy, so the static
    compliance under the wheel force grows monotonically towards the exact value."""
    p = TrackParameters()
    if option == "x":
        seq = [dict(footprint_elements=1, gap_elements=2), dict(footprint_elements=2, gap_elements=4),
               dict(footprint_elements=4, gap_elements=8)]
    else:
        seq = [dict(ballast_layers=1), dict(ballast_layers=2), dict(ballast_layers=4)]
    c = [_compliance(ballast.build(p, **{**SMALL, **kw})) for kw in seq]
    assert c[0] < c[1] < c[2]
    assert c[2] - c[1] < c[1] - c[0]                     # converging


def test_loss_factor_equals_viscous_at_matching_frequency():
    """The ballast loss factor option puts eta_b K_ballast where the viscous one puts
    i w beta K_ballast, beta = c_b/k_b (the derivation in the module docstring): at
    f0 with eta_b = 2 pi f0 beta both receptances must agree to round-off (1e-10)."""
    p = TrackParameters()
    f0 = 150.0
    beta = ballast.ballast_damping_coefficient(p)
    hv = ballast.build(p, **SMALL).receptance([f0])[0, 0, 0]
    ph = p.replace(ballast_loss_factor=2 * np.pi * f0 * beta)
    hh = ballast.build(ph, **SMALL).receptance([f0])[0, 0, 0]
    assert abs(hh - hv) < 1e-10 * abs(hv)
    hv2 = ballast.build(p, **SMALL).receptance([2 * f0])[0, 0, 0]
    assert abs(ballast.build(ph, **SMALL).receptance([2 * f0])[0, 0, 0] - hv2) > 1e-3 * abs(hv2)


def test_bad_options_raise_parameter_error():
    p = TrackParameters()
    with pytest.raises(ParameterError, match="gap_elements"):
        ballast.build(p, **{**SMALL, "gap_elements": 3})
    with pytest.raises(ParameterError, match="interface"):
        ballast.build(p, **SMALL, interface="glued")
    with pytest.raises(ParameterError, match="ballast_layers"):
        ballast.build(p, **{**SMALL, "ballast_layers": 0})
    with pytest.raises(ParameterError, match="sleeper_length"):
        ballast.build(p.replace(sleeper_length=3.0), **SMALL)


def test_reduced_model_matches_direct_solves_and_is_cached(tmp_path, monkeypatch):
    """The Krylov-reduced Model 5 (what ``receptance`` uses) against the independent
    direct sparse solve of the full model at 7 frequencies across 10 Hz - 2 kHz:
    relative error below the reduction tolerance 1e-3 (its stopping rule is a change
    below 1e-3 on the 400-point grid).  A second call reads the cache and gives the
    identical receptance."""
    monkeypatch.setenv("TRACKCORE_CACHE", str(tmp_path))
    p = TrackParameters()
    opts = dict(n_sleepers=11, elements_per_span=4, footprint_elements=1, gap_elements=2, ballast_layers=2,
                sleeper_element_length=0.4)
    s = ballast.build(p, **opts)
    f = np.geomspace(10, 2000, 7)
    direct = s.receptance(f)[:, 0, 0]
    red = registry.reduced_model("fe3d_ballast", p, **opts)
    assert red.info["cache"] == "miss" and red.info["converged"]
    h = red.receptance(f)[:, 0, 0]
    assert np.max(np.abs(h - direct) / np.abs(direct)) < 1e-3
    again = registry.reduced_model("fe3d_ballast", p, **opts)
    assert again.info["cache"] == "hit"
    np.testing.assert_array_equal(again.receptance(f), red.receptance(f))
    assert len(list(tmp_path.glob("fe3d_ballast-*.npz"))) == 1
    # through the registry's receptance (same band -> the same cache entry is not required, but the values agree)
    hr = registry.receptance("fe3d_ballast", p, f, **opts)
    assert np.max(np.abs(hr - direct) / np.abs(direct)) < 1e-3
