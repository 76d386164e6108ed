"""The substructured direct solver over identical bays (trackcore.reduction.substructure)
and its use by the rational Arnoldi reduction of Model 5.

Every comparison names its independent reference in the docstring."""
import numpy as np
import pytest
import scipy.sparse as sp

from trackcore import registry
from trackcore.linalg import sparse_lu
from trackcore.models import ballast
from trackcore.parameters import NumericalError, ParameterError, TrackParameters
from trackcore.reduction import arnoldi_reduce
from trackcore.reduction.basis import dynamic_stiffness, system_operators
from trackcore.reduction.substructure import BayOperator, bay_structure

#: A coarse Model 5 mesh: 7 sleepers, 1,000-odd dofs.
COARSE = dict(n_sleepers=7, elements_per_span=4, footprint_elements=1, gap_elements=2, ballast_layers=2,
              sleeper_element_length=0.4)


@pytest.fixture(scope="module")
def coarse():
    return ballast.build(TrackParameters(), **COARSE)


def test_bays_of_a_free_track_are_found(coarse):
    """Free ends: the two end bays differ (half a gap of ballast beyond the rail ends),
    the five interior ones share one kind; every interface is one mid-gap plane of the
    mesh (ballast nodes + one rail node), all of one size (reference: the mesh counts)."""
    st = bay_structure(coarse)
    assert st is not None and st.n_bays == 7
    assert st.kind[0] == 0 and st.kind[-1] == 6 and np.all(st.kind[1:-1] == 1) and st.n_kinds == 3
    n_y, n_z = coarse.info["ballast_mesh_shape"][1:]
    plane = 3 * n_y * (n_z - 1) - (n_z - 1) + 2        # free ballast dofs of a plane (u_y = 0 on the centre line) + w, theta
    assert np.all(np.diff(st.iface, axis=1) == plane)


@pytest.mark.parametrize("frequency", [0.0, 37.0, 900.0, 2000.0])
def test_substructured_solve_equals_sparse_lu(coarse, frequency):
    """Z(w) x = b for three right-hand sides (real and complex) by the substructured
    solver against one sparse LU of the full matrix (SuperLU, the independent direct
    solver): equal to round-off (relative 1e-11)."""
    ops = system_operators(coarse)
    z = dynamic_stiffness(ops, 2 * np.pi * frequency)
    rng = np.random.default_rng(3)
    b = rng.standard_normal((coarse.n_dofs, 3)) + 1j * rng.standard_normal((coarse.n_dofs, 3))
    b[:, 0] = b[:, 0].real
    solve = bay_structure(coarse).factorize(z)
    x = solve(b)
    ref = sparse_lu(z)(b)
    assert np.max(np.abs(x - ref)) <= 1e-11 * np.max(np.abs(ref))
    np.testing.assert_allclose(solve(b[:, 1]), x[:, 1], rtol=0, atol=1e-14 * np.max(np.abs(x)))
    assert solve.backward_error < 1e-13


def test_absorbing_ends_give_more_kinds_and_stay_exact():
    """Absorbing ends grade the rail damping over the end bays: those bays become kinds
    of their own (more than 3), the undamped middle still shares one, and the solve at
    900 Hz still equals one sparse LU of the full matrix (reference: SuperLU)."""
    s = ballast.build(TrackParameters(), **dict(COARSE, n_sleepers=21, ends="absorbing", absorbing_length=2.0))
    st = bay_structure(s)
    assert st is not None and st.n_kinds > 3
    assert np.bincount(st.kind).max() >= 0.5 * st.n_bays
    z = dynamic_stiffness(system_operators(s), 2 * np.pi * 900.0)
    b = np.random.default_rng(4).standard_normal(s.n_dofs)
    ref = sparse_lu(z)(b)
    assert np.max(np.abs(st.factorize(z)(b) - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_no_bays_when_a_rail_element_crosses_the_cut_or_bays_differ(coarse):
    """Cases the detection must refuse (so the reduction falls back to one sparse LU):
    an odd number of rail elements per span puts no rail node on the mid-gap cut (an
    element couples the two sides); a random mass on every dof makes every bay
    different; a system without ``bay_cuts``."""
    odd = ballast.build(TrackParameters(), **dict(COARSE, elements_per_span=3))
    assert bay_structure(odd) is None
    rng = np.random.default_rng(5)
    m = coarse.mass + sp.diags(1e-3 * rng.uniform(size=coarse.n_dofs))
    assert bay_structure(coarse, [coarse.stiffness, m, coarse.damping]) is None
    bare = ballast.build(TrackParameters(), **COARSE)
    bare.info.pop("bay_cuts")
    assert bay_structure(bare) is None


def test_a_matrix_that_breaks_the_bays_fails_the_check(coarse):
    """The factorisation checks itself by one solve: a matrix whose interior bays are not
    all equal (one diagonal entry of bay 3 changed) gives a large backward error, which
    raises NumericalError instead of a wrong solve."""
    st = bay_structure(coarse)
    z = dynamic_stiffness(system_operators(coarse), 2 * np.pi * 500.0).tolil()
    i = int(st.inner[3, 0])
    z[i, i] = 3.0 * z[i, i]
    with pytest.raises(NumericalError, match="backward error"):
        st.factorize(z.tocsc())


def test_reduction_with_bays_equals_reduction_with_sparse_lu(coarse):
    """arnoldi_reduce with the substructured solver against the same reduction with one
    sparse LU per expansion point (the independent direct solver): the same order and
    receptances equal within 1e-8 at 400 frequencies; an odd rail mesh falls back to
    the sparse LU and says so."""
    f = np.geomspace(10, 2000, 400)
    a = arnoldi_reduce(coarse, tolerance=1e-3, factorization="bays")
    b = arnoldi_reduce(coarse, tolerance=1e-3, factorization="sparse_lu")
    assert a.info["factorization"].startswith("bays (7 bays of 3 kinds)")
    assert b.info["factorization"] == "sparse_lu" and a.order == b.order
    ha, hb = a.receptance(f)[:, 0, 0], b.receptance(f)[:, 0, 0]
    assert np.max(np.abs(ha - hb) / np.abs(hb)) < 1e-8
    odd = ballast.build(TrackParameters(), **dict(COARSE, elements_per_span=3))
    c = arnoldi_reduce(odd, tolerance=1e-3, factorization="bays")
    assert c.info["factorization"] == "sparse_lu (bays not periodic)"
    with pytest.raises(ParameterError, match="factorization"):
        arnoldi_reduce(coarse, factorization="cholesky")


def test_model5_reduces_with_bays_through_the_registry():
    """The registry names the method: Model 5's ReductionSpec sets factorization='bays'
    for its own strategy only (a Krylov reduction asked for instead gets no such setting)."""
    how = registry.get_model("fe3d_ballast").reduction
    assert dict(how.settings) == {"factorization": "bays"}
    own = registry._reduction_settings(how, 10.0, 2000.0, 1e-3)
    other = registry._reduction_settings(how, 10.0, 2000.0, 1e-3, strategy="krylov")
    assert own["factorization"] == "bays" and "factorization" not in other


def test_bay_operator_equals_the_sparse_product(coarse):
    """M x and C x by bays (one block per kind, all its bays at once) against scipy's
    sparse product of the whole matrix, real and complex x: equal to round-off; a
    matrix without equal bays is refused."""
    st = bay_structure(coarse)
    rng = np.random.default_rng(6)
    x = rng.standard_normal(coarse.n_dofs) + 1j * rng.standard_normal(coarse.n_dofs)
    for a in (coarse.mass, coarse.damping, coarse.stiffness):
        op = BayOperator(st, a)
        for v in (x, x.real):
            ref = a @ v
            assert np.max(np.abs(op(v) - ref)) <= 1e-13 * np.max(np.abs(ref))
    m = coarse.mass + sp.diags(rng.uniform(size=coarse.n_dofs))
    with pytest.raises(ValueError, match="equal bays"):
        BayOperator(st, m)


def test_bay_operator_of_two_matrices_equals_the_sum_of_sparse_products(coarse):
    """M a + C b in one pass by bays against scipy's two sparse products of the whole
    matrices (the reference), real and complex a, b: equal to round-off; the number of
    vectors must match the number of matrices."""
    st = bay_structure(coarse)
    rng = np.random.default_rng(7)
    op = BayOperator(st, coarse.mass, coarse.damping)
    a = rng.standard_normal(coarse.n_dofs) + 1j * rng.standard_normal(coarse.n_dofs)
    b = rng.standard_normal(coarse.n_dofs) + 1j * rng.standard_normal(coarse.n_dofs)
    for u, v in ((a, b), (a.real, b.real), (a.real, b)):
        ref = coarse.mass @ u + coarse.damping @ v
        assert np.max(np.abs(op(u, v) - ref)) <= 1e-13 * np.max(np.abs(ref))
    block = np.column_stack([a.real, a.imag])
    ref = coarse.mass @ block + coarse.damping @ block
    assert np.max(np.abs(op(block, block) - ref)) <= 1e-13 * np.max(np.abs(ref))
    with pytest.raises(ValueError, match="2 vectors"):
        op(a)
