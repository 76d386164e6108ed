"""Structure-preserving reduction (trackcore.reduction) and the state-space models the
FMUs step.

Independent references: the full sparse FE receptance of Model 2 (one sparse LU per
frequency, :meth:`SecondOrderSystem.receptance`, no reduction involved), the static
compliance L K^{-1} B of the full model, Model 1's closed-form receptance, and the
energy identities that hold for any Galerkin projection (checked numerically on the
reduced model itself: passivity, pole locations, symmetry and definiteness).
Tolerances: the 1 % accuracy target (README, FMUs) for reduced-vs-full receptances; round-off
(1e-9 ... 1e-12 relative) for identities.
"""
from __future__ import annotations

import gc
import warnings
import weakref

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from trackcore import registry
from trackcore.models import fe2d, two_dof
from trackcore.parameters import ParameterError, TrackParameters
from trackcore.linalg import sparse_lu
from trackcore.reduction import ReducedSystem, receptance_error, reduce_system
from trackcore.statespace import state_space_model
from trackcore.system import SecondOrderSystem, log_frequencies

GRID = log_frequencies(10.0, 2000.0, 400)          # the accuracy grid: 400 log points, 10 Hz - 2 kHz
DENSE = np.geomspace(1.0, 2.0e4, 5000)             # passivity grid [Hz]
CASES = {
    "free_sleeper": dict(),
    "absorbing_sleeper": dict(ends="absorbing"),
    "free_midspan": dict(load_position="midspan"),
}


@pytest.fixture(scope="module", params=list(CASES))
def fe2d_case(request):
    """(system, reduced, full receptance on GRID, state space of the reduced) for Model 2
    with Table 1 parameters (67 sleepers, 8 elements per span)."""
    system = fe2d.build(TrackParameters(), **CASES[request.param])
    red = reduce_system(system)
    return system, red, system.receptance(GRID), state_space_model(red)


def two_input_system(offset_nodes=16) -> SecondOrderSystem:
    """Model 2 with a second wheel force at the rail node ``offset_nodes`` to the right
    of the load point (two sleeper spans, 1.3 m, for n = 8); outputs the displacements
    under both forces (collocated)."""
    s = fe2d.build(TrackParameters())
    b = np.zeros((s.n_dofs, 2))
    b[2 * s.info["load_node"], 0] = 1.0
    b[2 * (s.info["load_node"] + offset_nodes), 1] = 1.0
    return SecondOrderSystem(s.mass, s.damping, s.stiffness, b, b.T, input_names=("wheel_force_1", "wheel_force_2"),
                             output_names=("rail_displacement_1", "rail_displacement_2"), info=dict(model="fe2d_2in"))


# ----------------------------------------------------------------------------- accuracy
@pytest.mark.slow
def test_reduced_receptance_within_one_percent(fe2d_case):
    """Reference: the full FE receptance (default mesh and rail element: 2709 dof; direct
    sparse solves).  Target of
    of the FMUs: complex relative error |H_r - H| / |H| <= 1 % at every one of the 400
    log-spaced frequencies 10 Hz - 2 kHz (free ends, absorbing ends, mid-span load)."""
    system, red, h_full, _ = fe2d_case
    err = receptance_error(red.receptance(GRID), h_full)
    assert err.max() <= 0.01, f"max error {err.max():.3g} at {GRID[err.argmax()]:.0f} Hz"
    info = red.info
    assert info["converged"] and info["n_dofs_full"] == system.n_dofs
    assert info["n_states"] == 2 * info["order"] == 2 * red.n_dofs
    assert info["order"] < system.n_dofs / 5                  # it is a reduction
    assert info["build_time_s"] > 0
    # the estimate the algorithm stopped on is honest to within the safety factor (0.5)
    assert err.max() <= 2 * info["max_error_estimate"] + 1e-6


@pytest.mark.slow
def test_static_response_exact(fe2d_case):
    """Reference: static compliance L K^{-1} B of the full model (sparse solve).  K^{-1} B
    is in the basis, so the reduced model reproduces it to round-off (1e-10)."""
    system, red, _, ss = fe2d_case
    np.testing.assert_allclose(red.static_compliance(), system.static_compliance(), rtol=1e-10)
    np.testing.assert_allclose(red.receptance([0.0])[0], system.static_compliance(), rtol=1e-10)


@pytest.mark.slow
def test_tighter_tolerance_gives_larger_order_and_meets_it():
    """Reference: full FE receptance.  The order is chosen from the tolerance: 0.1 %
    needs more states than 1 % and is met at all 400 frequencies."""
    system = fe2d.build(TrackParameters())
    h_full = system.receptance(GRID)
    coarse = reduce_system(system, tolerance=0.01)
    fine = reduce_system(system, tolerance=0.001)
    assert fine.info["order"] > coarse.info["order"]
    assert receptance_error(fine.receptance(GRID), h_full).max() <= 0.001


@pytest.mark.slow
def test_lower_frequency_limit():
    """Reference: full FE receptance.  With f_max = 500 Hz the grid is 10-500 Hz and
    the reduced order is smaller than for 2 kHz."""
    system = fe2d.build(TrackParameters())
    f = log_frequencies(10.0, 500.0, 400)
    red = reduce_system(system, f_max=500.0)
    assert red.info["order"] < reduce_system(system).info["order"]
    assert receptance_error(red.receptance(f), system.receptance(f)).max() <= 0.01


# ----------------------------------------------------------------------------- structure
def test_reduced_matrices_symmetric_definite_collocated(fe2d_case):
    """Identities of the Galerkin projection: M_r, K_r symmetric positive definite,
    C_r symmetric positive semidefinite, L_r = B_r^T (collocated, as L = B^T).
    Symmetry to round-off (1e-12 of the largest entry)."""
    _, red, _, _ = fe2d_case
    m, c, k = (a.toarray() for a in (red.mass, red.damping, red.stiffness))
    for a in (m, c, k):
        assert np.abs(a - a.T).max() <= 1e-12 * np.abs(a).max()
    sla.cholesky(m)
    sla.cholesky(k)
    assert np.linalg.eigvalsh(c).min() >= -1e-12 * np.abs(c).max()
    np.testing.assert_array_equal(red.output_matrix, red.input_matrix.T)
    assert isinstance(red, ReducedSystem) and red.basis.shape == (fe2d.build(TrackParameters()).n_dofs, red.n_dofs)


def test_poles_in_left_half_plane(fe2d_case):
    """Stability by construction (M_r > 0, C_r >= 0, K_r > 0): every eigenvalue of the
    state matrix has Re < 0 (strictly: no undamped mode)."""
    _, _, _, ss = fe2d_case
    poles = ss.poles()
    assert poles.real.max() < 0
    assert ss.info["max_pole_real_part"] == pytest.approx(poles.real.max(), rel=1e-6)


def test_passive_on_dense_grid(fe2d_case):
    """Passivity by construction: Re(i w H) = w^2 x^H C_r x >= 0 for the reduced model,
    at all frequencies, not only in the band -- checked at 5000 points 1 Hz - 20 kHz on
    the state-space model the FMU steps (its velocity output is i w H).  Round-off
    allowance: 1e-9 of the largest |i w H| (the eigen-decomposition used by
    StateSpace.frequency_response has relative accuracy ~ cond(V) eps)."""
    _, red, _, ss = fe2d_case
    g = ss.frequency_response(DENSE)
    mobility = g[:, 1, 0]                                    # rail velocity / force [m/(N s)]
    assert mobility.real.min() >= -1e-9 * np.abs(mobility).max()
    # and the same from the reduced second-order system directly
    y = 2j * np.pi * DENSE * red.receptance(DENSE)[:, 0, 0]
    assert y.real.min() >= -1e-12 * np.abs(y).max()
    # the velocity output is exactly i w times the displacement output
    np.testing.assert_allclose(mobility, 2j * np.pi * DENSE * g[:, 0, 0], rtol=1e-9,
                               atol=1e-12 * np.abs(mobility).max())


@pytest.mark.slow
def test_state_space_info_and_io(fe2d_case):
    """StateSpace.info carries what the FMU logs; outputs are displacement then velocity;
    the state-space receptance equals the reduced second-order one (two routes: modal
    sum vs dense solves, 1e-9).  state_space_model(full system) reduces the same way."""
    system, red, _, ss = fe2d_case
    for key in ("n_dofs_full", "n_states", "build_time_s", "method", "f_max", "tolerance", "max_error_estimate"):
        assert key in ss.info
    assert ss.info["n_states"] == ss.n_states == 2 * ss.info["order"]
    assert ss.output_names == ("rail_displacement", "rail_velocity")
    assert np.all(ss.D == 0)
    np.testing.assert_allclose(ss.frequency_response(GRID)[:, 0, 0], red.receptance(GRID)[:, 0, 0], rtol=1e-9)
    if system.info["ends"] == "free" and system.info["load_node"] % system.info["elements_per_span"] == 0:
        direct = state_space_model(system)
        assert direct.n_states == ss.n_states and direct.info["n_dofs_full"] == system.n_dofs


# ----------------------------------------------------------------------------- Model 1 path
def test_two_dof_goes_direct_and_equals_closed_form():
    """Reference: Model 1's closed-form receptance (two_dof.receptance).  Model 1 is not
    reduced (2 dof): the state-space model reproduces it to round-off (1e-10) at 400
    frequencies, and its velocity output is i w H."""
    params = TrackParameters()
    ss = state_space_model(two_dof.build(params))
    assert ss.info["method"].startswith("direct") and ss.n_states == 4 and ss.info["max_error_estimate"] == 0.0
    g = ss.frequency_response(GRID)
    exact = two_dof.receptance(params, GRID)
    np.testing.assert_allclose(g[:, 0, 0], exact, rtol=1e-10)
    np.testing.assert_allclose(g[:, 1, 0], 2j * np.pi * GRID * exact, rtol=1e-10)
    assert ss.poles().real.max() < 0


# ----------------------------------------------------------------------------- MIMO
@pytest.mark.slow
def test_two_inputs_two_outputs():
    """Reference: the full 2x2 FE receptance (two wheel forces 1.3 m apart, collocated
    outputs).  Error measure of receptance_error for several inputs: each entry against
    sqrt(|H_ii| |H_jj|); target 1 % at all 400 frequencies.  Structure: the reduced
    receptance is reciprocal (H_12 = H_21 to round-off) and passive as a matrix (the
    Hermitian part of i w H is positive semidefinite on the dense grid)."""
    system = two_input_system()
    h_full = system.receptance(GRID)
    red = reduce_system(system)
    h_red = red.receptance(GRID)
    assert receptance_error(h_red, h_full).max() <= 0.01
    np.testing.assert_allclose(h_red[:, 0, 1], h_red[:, 1, 0], rtol=1e-10)
    ss = state_space_model(red)
    assert ss.B.shape[1] == 2 and ss.C.shape[0] == 4 and ss.poles().real.max() < 0
    y = ss.frequency_response(DENSE)[:, 2:, :]                # velocities / forces
    herm = 0.5 * (y + np.conj(np.swapaxes(y, 1, 2)))
    lam = np.linalg.eigvalsh(herm)
    assert lam.min() >= -1e-9 * np.abs(y).max()


@pytest.mark.slow
def test_non_collocated_output():
    """Reference: full FE transfer receptance from the load point to a rail node two
    spans away (L != B^T: the basis then also holds Z^{-1} L^T).  Error relative to the
    largest entry per frequency (receptance_error, non-square rule does not apply: 1x1,
    so |H_r - H| / |H|); target 1 %."""
    s = fe2d.build(TrackParameters())
    out = np.zeros((1, s.n_dofs))
    out[0, 2 * (s.info["load_node"] + 16)] = 1.0
    system = SecondOrderSystem(s.mass, s.damping, s.stiffness, s.input_matrix, out)
    red = reduce_system(system)
    assert receptance_error(red.receptance(GRID), system.receptance(GRID)).max() <= 0.01


# ----------------------------------------------------------------------------- hysteretic
@pytest.mark.slow
def test_hysteretic_frequency_domain_reduction():
    """Reference: full FE receptance with loss factors (railpad 0.25, ballast 1.0, rail
    0.02: complex stiffness K + i K_h).  The reduction works in the frequency domain
    (K_h,r = V^T K_h V) within 1 %; the time-domain path refuses it (ParameterError)."""
    params = TrackParameters(railpad_loss_factor=0.25, ballast_loss_factor=1.0, rail_loss_factor=0.02)
    system = fe2d.build(params)
    assert not system.is_viscous
    red = reduce_system(system)
    assert red.hysteretic_stiffness is not None
    assert receptance_error(red.receptance(GRID), system.receptance(GRID)).max() <= 0.01
    with pytest.raises(ParameterError, match="hysteretic"):
        state_space_model(system)
    with pytest.raises(ParameterError, match="hysteretic"):
        state_space_model(two_dof.build(params))


# ----------------------------------------------------------------------------- inputs
@pytest.mark.parametrize("kw, name", [
    (dict(f_max=-1.0), "f_max"), (dict(f_max=float("nan")), "f_max"), (dict(tolerance=0.0), "tolerance"),
    (dict(tolerance=1.5), "tolerance"), (dict(moments=0), "moments"), (dict(f_min=3000.0), "f_min"),
])
def test_bad_options_raise_parameter_error(kw, name):
    """Bad reduction options raise ParameterError naming the option."""
    system = fe2d.build(TrackParameters(), n_sleepers=5, elements_per_span=2)
    with pytest.raises(ParameterError, match=name):
        reduce_system(system, **kw)


def test_receptance_error_definition():
    """Hand-computed values of the error measure: SISO |dH|/|H|; 2x2 driving points
    against themselves, cross entries against max(|H_ij|, 0.02 sqrt(|H_ii| |H_jj|))."""
    ref = np.array([2.0 + 0j, 1j])
    assert receptance_error(ref * (1 + 0.01j), ref) == pytest.approx([0.01, 0.01])
    ref2 = np.array([[[4.0, 0.1], [0.1, 1.0]]])
    approx = ref2.copy()
    approx[0, 0, 1] += 0.002                                 # scale max(0.1, 0.02 * 2) = 0.1
    assert receptance_error(approx, ref2)[0] == pytest.approx(0.02)
    approx = ref2.copy()
    approx[0, 0, 0] += 0.02                                  # scale |H_00| = 4
    assert receptance_error(approx, ref2)[0] == pytest.approx(0.005)
    tiny = np.array([[[4.0, 0.001], [0.001, 1.0]]])          # cross entry below the floor
    approx = tiny.copy()
    approx[0, 1, 0] += 0.0004                                # scale 0.02 * sqrt(4 * 1) = 0.04
    assert receptance_error(approx, tiny)[0] == pytest.approx(0.01)
    with pytest.raises(ValueError):
        receptance_error(ref, ref2)


def test_progress_callback_and_small_model():
    """The callback sees every step (order, factorisations, estimate, time); a small
    model (5 sleepers, 2 elements per span: 23 dof) is reduced up to its full size
    without trouble and matches the full receptance within 1 %."""
    system = fe2d.build(TrackParameters(), n_sleepers=5, elements_per_span=2)
    seen = []
    red = reduce_system(system, progress=seen.append)
    assert seen and {"order", "n_factorizations", "max_error_estimate", "elapsed_s"} <= set(seen[-1])
    assert red.n_dofs <= system.n_dofs
    assert receptance_error(red.receptance(GRID), system.receptance(GRID)).max() <= 0.01


def test_not_symmetric_rejected():
    """The projection's guarantees need symmetric M, C, K: a non-symmetric K is refused."""
    s = fe2d.build(TrackParameters(), n_sleepers=5, elements_per_span=2)
    k = s.stiffness.tolil()
    k[0, 1] += 1.0e3
    bad = SecondOrderSystem(s.mass, s.damping, sp.csr_matrix(k), s.input_matrix, s.output_matrix)
    with pytest.raises(ValueError, match="symmetric"):
        reduce_system(bad)


@pytest.mark.slow
def test_factorisation_hook_and_memory_limit():
    """For big models: a user-supplied factorisation (here SuperLU wrapped to count its
    calls and the LUs alive) is used for every shift, and keep_factorizations=3 bounds the
    LUs held while the result still meets 1 % against the full FE receptance."""
    system = fe2d.build(TrackParameters())
    alive, calls = weakref.WeakSet(), []

    class Solver:
        def __init__(self, matrix):
            self.solve = sparse_lu(matrix)

        def __call__(self, rhs):
            return self.solve(rhs)

    def factorize(matrix):
        s = Solver(matrix)
        calls.append(1)
        alive.add(s)
        return s

    red = reduce_system(system, factorize=factorize, keep_factorizations=3)
    assert len(calls) == red.info["n_factorizations"] >= 4
    gc.collect()
    assert len(alive) <= 3
    assert receptance_error(red.receptance(GRID), system.receptance(GRID)).max() <= 0.01


# ---------------------------------------------------------------------- second strategy: arnoldi_reduce
@pytest.mark.slow
def test_arnoldi_reduce_meets_its_tolerance_against_the_full_model():
    """Model 2 (default: 2,709 dofs) by rational Arnoldi: against the full model's sparse
    frequency response at all 400 grid frequencies (independent of the reduction) the
    error is below the tolerance 1e-3 and below the method's own estimate (which
    measures the smaller model on 3/4 of the Arnoldi vectors: measured 5e-9 vs 1.1e-6);
    the reduced matrices are symmetric, M_r and K_r positive definite, C_r >= 0
    (passive by congruence; symmetric and >= 0 to round-off), L_r = B_r^T."""
    from trackcore.reduction import arnoldi_reduce

    system = registry.build_system("fe2d")
    f = log_frequencies()
    red = arnoldi_reduce(system, tolerance=1e-3)
    assert red.info["converged"] and red.info["estimate"] <= 1e-3
    err = receptance_error(red.receptance(f), system.receptance(f)).max()
    assert err < 1e-3 and err <= red.info["estimate"]
    m, c, k = (a.toarray() for a in (red.mass, red.damping, red.stiffness))
    for a in (m, c, k):
        np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12 * np.abs(a).max())
    assert np.linalg.eigvalsh(m).min() > 0 and np.linalg.eigvalsh(k).min() > 0
    lam_c = np.linalg.eigvalsh(c)
    assert lam_c.min() >= -1e-12 * lam_c.max()                      # >= 0 up to round-off of the clipping
    np.testing.assert_allclose(red.output_matrix, red.input_matrix.T, rtol=0, atol=0)


def test_arnoldi_gram_schmidt_in_place_removes_the_basis_components():
    """The Arnoldi steps' Gram-Schmidt (BLAS gemv, in place) against an orthonormal
    basis (rows, from a QR factorisation: the reference), complex and real: the result
    is orthogonal to the basis, the coefficients are basis^H v, v = basis^T h + result,
    and the norm returned is the result's."""
    from trackcore.reduction.arnoldi import _orthogonalize

    rng = np.random.default_rng(11)
    for dtype in (complex, float):
        a = rng.standard_normal((500, 7)) + (1j * rng.standard_normal((500, 7)) if dtype is complex else 0)
        q = np.linalg.qr(a)[0]
        basis = np.ascontiguousarray(q.T)                  # orthonormal rows, as the Arnoldi keeps them
        v = rng.standard_normal(500) + (1j * rng.standard_normal(500) if dtype is complex else 0)
        coeff = q.conj().T @ v
        y, h, nrm = _orthogonalize(basis, v.copy())
        assert np.max(np.abs(basis.conj() @ y)) <= 1e-13 * np.linalg.norm(v)
        assert np.max(np.abs(h - coeff)) <= 1e-13 * np.linalg.norm(v)
        assert np.max(np.abs(basis.T @ h + y - v)) <= 1e-13 * np.linalg.norm(v)
        assert nrm == pytest.approx(np.linalg.norm(y), rel=1e-14)
        strided = np.column_stack([v, v])[:, 0]           # not contiguous: worked on a copy
        y2, _, _ = _orthogonalize(basis, strided)
        assert np.array_equal(strided, v)
        assert np.max(np.abs(y2 - y)) <= 1e-13 * np.linalg.norm(v)


@pytest.mark.slow
def test_arnoldi_reduce_two_inputs_and_workers_do_not_change_the_result():
    """Model 3 (2,250 dofs, two wheel forces): the 2x2 receptance within 1e-3 of the
    full model's (per-entry measure of receptance_error) at 100 grid frequencies; two
    worker processes give exactly the same reduced model (the rounds do not depend on
    the number of workers)."""
    from trackcore.reduction import arnoldi_reduce

    system = registry.build_system("fe3d_rigid_sleeper")
    f = log_frequencies(10.0, 2000.0, 100)
    one = arnoldi_reduce(system, tolerance=1e-3, steps=30)
    assert one.input_matrix.shape[1] == 2
    assert receptance_error(one.receptance(f), system.receptance(f)).max() < 1e-3
    two = arnoldi_reduce(system, tolerance=1e-3, steps=30, workers=2)
    np.testing.assert_array_equal(two.stiffness.toarray(), one.stiffness.toarray())
    np.testing.assert_array_equal(two.receptance(f), one.receptance(f))


@pytest.mark.parametrize("kwargs,name", [
    (dict(steps=2), "steps"), (dict(workers=0), "workers"), (dict(tolerance=0.0), "tolerance"),
    (dict(f_min=3000.0), "f_min"), (dict(initial_frequencies=(-5.0,)), "initial_frequencies"),
    (dict(static_steps=1.5), "static_steps"),
])
def test_arnoldi_reduce_rejects_bad_settings(kwargs, name):
    """Bad settings raise ParameterError naming the setting."""
    from trackcore.reduction import arnoldi_reduce

    with pytest.raises(ParameterError, match=name):
        arnoldi_reduce(registry.build_system("two_dof"), **kwargs)


def test_default_workers_reads_the_environment(monkeypatch):
    """1 unless $TRACKCORE_WORKERS says otherwise; a bad value is a ParameterError."""
    from trackcore.reduction import default_workers

    monkeypatch.delenv("TRACKCORE_WORKERS", raising=False)
    assert default_workers() == 1
    monkeypatch.setenv("TRACKCORE_WORKERS", "2")
    assert default_workers() == 2
    monkeypatch.setenv("TRACKCORE_WORKERS", "two")
    with pytest.raises(ParameterError, match="TRACKCORE_WORKERS"):
        default_workers()


def test_block_basis_keeping_only_m_v_projects_like_direct_products():
    """The block basis of the rational Arnoldi reduction (Basis.add_block, M V kept, K V
    and C V projected and dropped) against direct products: V is M-orthonormal and each
    stored V^T P V equals V^T (P V) formed from the sparse matrices, over three blocks
    (the second one partly dependent on the first, whose dependent columns are dropped)."""
    from trackcore.reduction.basis import Basis, system_operators

    system = fe2d.build(TrackParameters())
    ops = system_operators(system)
    n = system.n_dofs
    rng = np.random.default_rng(4)
    a = rng.standard_normal((n, 6))
    basis = Basis(n, ops, capacity=4, order="F", keep=("M",))
    assert set(basis.PV) == {"M"}
    assert basis.add_block(a) == 6
    assert basis.add_block(np.hstack([a[:, :3] @ rng.standard_normal((3, 2)), rng.standard_normal((n, 3))])) == 3
    assert basis.add_block(rng.standard_normal((n, 4))) == 4
    v = basis.V[:, :basis.r]
    np.testing.assert_allclose(v.T @ (ops["M"] @ v), np.eye(13), atol=1e-10)
    for name, op in ops.items():
        direct = v.T @ (op @ v)
        np.testing.assert_allclose(basis.reduced(name), 0.5 * (direct + direct.T), rtol=0, atol=1e-10 * abs(direct).max())


def test_reduced_response_outputs_and_condition_estimate():
    """ReducedResponse of a random small damped system (M, K positive definite, C
    positive semidefinite): states and outputs against dense solves of
    (K - w^2 M + i w C) x = B at each frequency (an independent method), outputs without
    forming the states; condition_estimate against numpy's SVD-based cond on its
    eigenvector matrix, on an ill-conditioned matrix and a singular one."""
    from trackcore.reduction.basis import ReducedResponse, condition_estimate

    rng = np.random.default_rng(3)
    n, m, p = 40, 2, 3
    a = rng.standard_normal((n, n))
    mr = a @ a.T / n + np.eye(n)
    kr = np.diag(rng.uniform(1e2, 1e6, n)) + 0.1 * (a + a.T)
    c = rng.standard_normal((n, 5))
    cr = 10.0 * c @ c.T
    br = rng.standard_normal((n, m))
    lr = rng.standard_normal((p, n))
    w = 2 * np.pi * np.array([3.0, 50.0, 120.0, 400.0])
    response = ReducedResponse(mr, cr, kr, br)
    assert response.modal
    exact = np.stack([np.linalg.solve(kr - wi**2 * mr + 1j * wi * cr, br) for wi in w])
    assert np.abs(response.states(w) - exact).max() <= 1e-9 * np.abs(exact).max()
    out = np.einsum("pr,frm->fpm", lr, exact)
    assert np.abs(response.outputs(lr, w) - out).max() <= 1e-9 * np.abs(out).max()

    first_order = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mr, kr), -np.linalg.solve(mr, cr)]])
    vec = np.linalg.eig(first_order)[1]
    assert condition_estimate(vec, sla.lu_factor(vec)) == pytest.approx(np.linalg.cond(vec), rel=5e-3)
    u, _, vt = np.linalg.svd(rng.standard_normal((n, n)))
    ill = u @ np.diag(np.geomspace(1.0, 1e-11, n)) @ vt
    assert condition_estimate(ill, sla.lu_factor(ill)) == pytest.approx(np.linalg.cond(ill), rel=0.05)
    singular = np.ones((n, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lu = sla.lu_factor(singular)
    assert condition_estimate(singular, lu) > 1e12
