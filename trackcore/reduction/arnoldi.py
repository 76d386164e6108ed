"""Rational Arnoldi reduction for big models (:func:`arnoldi_reduce`, made for Model 5's
10^5 dofs): a few expansion points, ~80 basis vectors per sparse LU from shift-and-invert
Arnoldi on the linearised pencil, an error estimate that needs no extra solve, and
optional forked workers that factorise the points of a round in parallel.  Method and
measurements: ``docs/reduction.md``.

    red = arnoldi_reduce(system, f_max=2000.0, tolerance=1e-3)   # a ReducedSystem
"""
from __future__ import annotations

import multiprocessing
import os
import time
import warnings
from functools import partial
from typing import Callable

import numpy as np
import scipy.linalg as sla

from ..linalg import small_pages
from ..parameters import ParameterError
from ..system import SecondOrderSystem, log_frequencies
from .basis import (Basis, ReducedSystem, check_band, check_frequencies, check_integers, dynamic_stiffness, factorizer,
                    ReducedResponse, finish, receptance_error, system_operators)
from .substructure import BayOperator, bay_structure

__all__ = ["arnoldi_reduce", "default_workers", "FACTORIZATIONS"]

#: Direct solvers :func:`arnoldi_reduce` can factorise Z(s0) with: one sparse LU of the
#: whole matrix, or the substructured solver over periodic bays.
FACTORIZATIONS = ("sparse_lu", "bays")

#: State shared with forked worker processes of :func:`arnoldi_reduce` (set before the pool starts).
_ARNOLDI_JOB: dict = {}


def _real_times(a, v):
    """Real sparse matrix times a real or complex vector (or block of vectors), without
    the complex copy of ``a`` that scipy makes for a complex operand."""
    if not np.iscomplexobj(v):
        return a @ v
    if v.ndim == 1:
        out = a @ np.column_stack([v.real, v.imag])
        return out[:, 0] + 1j * out[:, 1]
    out = a @ np.hstack([v.real, v.imag])
    return out[:, :v.shape[1]] + 1j * out[:, v.shape[1]:]


def _mass_damping_times(M, C, a, b):
    """M a + C b for real sparse M, C and real or complex a, b."""
    return _real_times(M, a) + _real_times(C, b)


def _arnoldi_at(omega: float) -> dict:
    """Factorise Z(w0) and run ``steps`` shift-and-invert Arnoldi steps on the linearised
    pencil at s0 = i w0 for each input column (see :func:`arnoldi_reduce`); returns, per
    input, the displacement halves of the Arnoldi vectors (n, <= steps), and timings [s]."""
    job = _ARNOLDI_JOB
    ops, B, gamma = job["ops"], job["B"], job["gamma"]
    t0 = time.perf_counter()
    solve = job["factorize"](dynamic_stiffness(ops, omega))
    t1 = time.perf_counter()
    cplx = bool(omega) or "Kh" in ops
    s0 = 1j * omega if cplx else 0.0
    steps = job["steps"] if omega else job["static_steps"]
    dtype = complex if cplx else float
    tops = [_two_level_arnoldi(solve, job["products"], np.asarray(B[:, col], dtype=dtype), s0, gamma, steps)
            for col in range(B.shape[1])]
    t2 = time.perf_counter()
    return dict(omega=omega, vectors=tops, factorization_s=t1 - t0, solve_s=t2 - t1)


def _orthogonalize(basis, v):
    """v minus its components along the orthonormal rows of ``basis`` (classical
    Gram-Schmidt, again if the norm fell by over 1/sqrt(2)); returns (v, coefficients, norm).
    A contiguous v of the basis' type is worked on in place (BLAS gemv: one pass over
    the basis per product, no conjugated copies)."""
    nrm = np.linalg.norm(v)
    dtype = np.result_type(basis, v)
    h = np.zeros(basis.shape[0], dtype=dtype)
    if not basis.shape[0]:
        return v, h, nrm
    bt = basis.T                                               # (n, j), columns = the basis
    if not (bt.flags.f_contiguous and v.dtype == dtype and v.flags.c_contiguous and v.ndim == 1):
        bt, v = np.asfortranarray(bt, dtype=dtype), np.array(v, dtype=dtype)
    gemv = sla.get_blas_funcs("gemv", (bt,))
    for _ in range(2):
        c = gemv(1.0, bt, v, trans=2)                          # basis^H v
        v = gemv(-1.0, bt, c, beta=1.0, y=v, overwrite_y=True)
        h += c
        before, nrm = nrm, np.linalg.norm(v)
        if nrm > 0.7071 * before:
            break
    return v, h, nrm


def _two_level_arnoldi(solve, mc, b, s0, gamma, steps):
    """Up to ``steps`` shift-and-invert Arnoldi vectors at s0 of the linearised pencil
    of s^2 M + s C + K (scaled by ``gamma`` [rad/s]) from the start [x0; (s0/gamma) x0],
    x0 = Z(s0)^-1 b, in two levels: each vector is [U a; U b], U an orthonormal basis of
    the displacement halves, so that the Gram-Schmidt steps work on n-vectors and short
    coefficient vectors (the same Krylov space as on the 2n-vectors); ``mc``: the
    callable (a, b) -> M a + C b; returns the displacement halves U a, (n, <= steps)."""
    n = b.size
    dtype = np.result_type(b, s0)
    U = np.empty((steps + 1, n), dtype=dtype)                  # rows: orthonormal displacement basis
    x0 = np.asarray(solve(b)).ravel()
    nu0 = np.linalg.norm(x0)
    U[0] = x0 / nu0
    j = 1
    A = np.zeros((steps, steps + 1), dtype=dtype)               # Arnoldi vector k = [U^T A[k]; U^T Bc[k]]
    Bc = np.zeros((steps, steps + 1), dtype=dtype)
    top = np.zeros(steps + 1, dtype=dtype)
    bottom = np.zeros(steps + 1, dtype=dtype)
    top[0], bottom[0] = nu0, (s0 / gamma) * nu0
    beta0 = np.hypot(abs(top[0]), abs(bottom[0]))
    n_vec = 0
    gemm = sla.get_blas_funcs("gemm", (U,))
    for k in range(steps):
        r = np.concatenate([top[:j], bottom[:j]])
        r, _, nr = _orthogonalize(np.hstack([A[:k, :j], Bc[:k, :j]]), r)
        if not nr > 1e-12 * beta0:                              # invariant subspace: done
            break
        A[k, :j], Bc[k, :j] = r[:j] / nr, r[j:] / nr
        n_vec = k + 1
        if n_vec == steps:
            break
        q = gemm(1.0, U[:j].T, np.asfortranarray(np.column_stack([A[k, :j], Bc[k, :j]])))   # (n, 2) by columns:
        q1, q2 = q[:, 0], q[:, 1]                               # the displacement and velocity halves
        q2 *= gamma
        q2 += s0 * q1
        y1 = np.asarray(solve(mc(q2, q1))).ravel()
        y1 = np.negative(y1, out=y1) if y1.flags.writeable and y1.flags.c_contiguous else -y1
        y0 = np.linalg.norm(y1)
        y1, h, nu = _orthogonalize(U[:j], y1)
        top[:] = 0.0
        top[:j] = h
        if nu > 1e-12 * y0:                                     # a new displacement direction
            U[j] = y1 / nu
            top[j] = nu
            j += 1
        bottom[:] = 0.0
        bottom[:j] = (A[k, :j] + s0 * top[:j]) / gamma          # (q1 + s0 y1) / gamma in U
    return U[:j].T @ A[:n_vec, :j].T


def default_workers() -> int:
    """Worker processes :func:`arnoldi_reduce` uses when not told: ``$TRACKCORE_WORKERS``
    if set, else 1 (opt-in: parallel LUs gain little on a memory-bound machine, each
    holds its own LU, and forking inside a simulation host is unsafe; measurements in
    ``docs/reduction.md``).  1 where processes cannot be forked."""
    env = os.environ.get("TRACKCORE_WORKERS")
    if not env or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    try:
        value = int(env)
    except ValueError:
        value = 0
    if value < 1:
        raise ParameterError(f"TRACKCORE_WORKERS must be a positive integer, got {env!r}")
    return value


@small_pages
def arnoldi_reduce(system: SecondOrderSystem, *, f_min: float = 10.0, f_max: float = 2000.0,
                   tolerance: float = 1e-3, steps: int = 46, static_steps: int | None = None,
                   initial_frequencies=None, shifts_per_round: int = 2,
                   max_rounds: int = 6, grid_points: int = 400, residual_points: int = 64,
                   factorize: Callable | None = None, factorization: str = "sparse_lu",
                   workers: int | None = None, progress: Callable[[dict], None] | None = None) -> ReducedSystem:
    """Reduce a big ``system`` (10^5 dofs) by rational Arnoldi at a few expansion
    frequencies, few factorisations and no extra solves for the error control
    (``docs/reduction.md``): receptance within ``tolerance`` from ``f_min`` to ``f_max``
    [Hz], the passive Galerkin congruence of :func:`~trackcore.reduction.reduce_system`.

    steps: Arnoldi steps per expansion point (``static_steps`` at 0 Hz, default
    ``steps``); initial_frequencies [Hz]: the first round's points (default f_max,
    0.45 f_max, 0); then rounds of ``shifts_per_round`` points at the largest scaled
    Galerkin residuals (evaluated at ``residual_points`` grid frequencies), at most
    ``max_rounds`` (RuntimeWarning if the estimate is still above the tolerance).  The
    estimate compares the model with the one on the first 3/4 of every point's vectors
    at ``grid_points`` log-spaced frequencies.  factorize: ``matrix -> solve`` (default
    :func:`trackcore.linalg.sparse_lu` in the system's ordering), or, when not given,
    ``factorization`` 'bays' for the substructured direct solver of
    :mod:`~trackcore.reduction.substructure` when the system's bays are periodic
    (``info["factorization"]`` says which ran; the sparse LU otherwise, the default
    'sparse_lu'); workers: forked
    processes factorising the points of a round (default :func:`default_workers`; the
    result does not depend on it); progress: called with a dict before each round
    (stage 'factorising', shifts_hz), after each point (stage 'added': shift_hz, order)
    and after each estimate (stage 'estimate': change), with n_factorizations and
    elapsed_s.  Collocated systems only (L = B^T).

    Returns a :class:`~trackcore.reduction.ReducedSystem` (no basis kept) whose ``info``
    has method, n_dofs_full, order, n_states, shifts_hz, n_factorizations, rounds,
    estimate, converged, timings (factorisation and solve times summed over points)."""
    t0 = time.perf_counter()
    check_band(f_min, f_max, tolerance)
    workers = default_workers() if workers is None else workers
    static_steps = steps if static_steps is None else static_steps
    check_integers(("steps", steps, 3), ("static_steps", static_steps, 3),
                    ("shifts_per_round", shifts_per_round, 1), ("max_rounds", max_rounds, 1),
                    ("grid_points", grid_points, 2), ("residual_points", residual_points, 2),
                    ("workers", workers, 1))
    B = np.asarray(system.input_matrix, dtype=float)
    L = np.asarray(system.output_matrix, dtype=float)
    if L.shape != B.T.shape or not np.allclose(L, B.T):
        raise ValueError("arnoldi_reduce needs collocated inputs and outputs (L = B^T)")
    n = system.n_dofs
    ops = system_operators(system)
    steps, static_steps = int(steps), int(static_steps)
    gamma = 2 * np.pi * f_max
    basis = Basis(n, ops, capacity=2 * steps * B.shape[1] * 4, order="F", keep=("M",))
    w_grid = 2 * np.pi * log_frequencies(f_min, f_max, int(grid_points))
    res_idx = np.unique(np.round(np.linspace(0, w_grid.size - 1, int(residual_points))).astype(int))
    scale = 1.0 / np.sqrt(ops["K"].diagonal())
    small_coords = []                                              # coordinates of the smaller model's vectors
    shifts, t_fact, t_solve = [], 0.0, 0.0
    estimate, converged, rounds = np.inf, False, 0
    if initial_frequencies is None:
        initial_frequencies = (f_max, 0.45 * f_max, 0.0)
    round_shifts = []
    for fi in check_frequencies("initial_frequencies", initial_frequencies):
        if 2 * np.pi * fi not in round_shifts:
            round_shifts.append(2 * np.pi * fi)
    if not round_shifts:
        raise ParameterError("initial_frequencies is empty")

    if factorization not in FACTORIZATIONS:
        raise ParameterError(f"factorization must be one of {FACTORIZATIONS}, got {factorization!r}")
    used = "given" if factorize is not None else "sparse_lu"
    products = partial(_mass_damping_times, ops["M"], ops["C"])
    if factorize is None and factorization == "bays":
        bays = bay_structure(system, [ops[k] for k in ops])
        if bays is not None:
            factorize, used = bays.factorize, f"bays ({bays.n_bays} bays of {bays.n_kinds} kinds)"
            products = BayOperator(bays, ops["M"], ops["C"])
        else:
            used = "sparse_lu (bays not periodic)"
    _ARNOLDI_JOB.clear()
    _ARNOLDI_JOB.update(ops=ops, B=B, steps=steps, static_steps=static_steps, gamma=gamma, products=products,
                        factorize=factorize or factorizer(system))
    pool = None
    try:
        while round_shifts and rounds < max_rounds:
            rounds += 1
            if progress is not None:
                progress(dict(stage="factorising", shifts_hz=[w / (2 * np.pi) for w in round_shifts],
                              n_factorizations=len(shifts), order=basis.r, change=estimate,
                              elapsed_s=time.perf_counter() - t0))
            if workers > 1 and len(round_shifts) > 1 and pool is None:
                pool = multiprocessing.get_context("fork").Pool(int(workers))
            # longest first (complex LUs, highest frequency first): a free worker takes the next
            todo = sorted(round_shifts, key=lambda w: (-(w > 0 or "Kh" in ops), -w))
            if pool is not None and len(todo) > 1:
                results = pool.imap(_arnoldi_at, todo, chunksize=1)     # in order, each as it is done
            else:
                results = (_arnoldi_at(w) for w in todo)
            for res in results:
                # real (and imaginary) parts of each input's Arnoldi vectors; the smaller
                # model keeps the first 3/4 of them
                parts = [p for X in res["vectors"] for p in ((X.real, X.imag) if np.iscomplexobj(X) else (X,))]
                basis.add_block(np.hstack(parts))
                small_coords.append(np.hstack([p[:, :p.shape[1] - max(1, p.shape[1] // 4)] for p in parts]))
                shifts.append(res["omega"])
                t_fact += res["factorization_s"]
                t_solve += res["solve_s"]
                if progress is not None:
                    progress(dict(stage="added", n_factorizations=len(shifts), shift_hz=res["omega"] / (2 * np.pi),
                                  order=basis.r, change=estimate, elapsed_s=time.perf_counter() - t0))
            # the model, and the smaller one on the first 3/4 of the Arnoldi vectors of every point
            r = basis.r
            mats = {k: basis.reduced(k) for k in ops}
            kr = mats["K"] + (1j * mats["Kh"] if "Kh" in mats else 0)
            br = basis.V[:, :r].T @ B
            response = ReducedResponse(mats["M"], mats["C"], kr, br)
            h = response.outputs(br.T, w_grid)
            coords = np.hstack([basis.PV["M"][:, :r].T @ s for s in small_coords])     # V^T M s
            q, sv, _ = np.linalg.svd(coords, full_matrices=False)
            q = q[:, sv > 1e-8 * sv.max()]
            sm = {k: q.T @ a @ q for k, a in mats.items()}
            ks = sm["K"] + (1j * sm["Kh"] if "Kh" in sm else 0)
            bs = q.T @ br
            hs = ReducedResponse(sm["M"], sm["C"], ks, bs).outputs(bs.T, w_grid)
            estimate = float(receptance_error(hs, h).max())
            if progress is not None:
                progress(dict(stage="estimate", n_factorizations=len(shifts), shift_hz=shifts[-1] / (2 * np.pi),
                              order=r, change=estimate, elapsed_s=time.perf_counter() - t0))
            if estimate <= tolerance:
                converged = True
                break
            # next round: the largest scaled Galerkin residuals, apart from each other and earlier points
            wr = w_grid[res_idx]
            xx = response.states(wr).transpose(1, 0, 2).reshape(r, -1)  # (r, nw * m)
            wrep = np.repeat(wr, B.shape[1])
            vx = basis.V[:, :r] @ xx                                      # (n, nw * m)
            zvx = _real_times(ops["K"], vx) - wrep**2 * (basis.PV["M"][:, :r] @ xx) \
                + 1j * wrep * _real_times(ops["C"], vx)
            if "Kh" in ops:
                zvx = zvx + 1j * _real_times(ops["Kh"], vx)
            rhs = np.tile(B, (1, wr.size))                                  # column iw * m + j: input j
            res_norm = np.linalg.norm(scale[:, None] * (rhs - zvx), axis=0).reshape(wr.size, -1).max(axis=1)
            round_shifts = []
            for i in np.argsort(res_norm)[::-1]:
                used = np.array(shifts + round_shifts)
                if np.min(np.abs(used - wr[i])) > 0.1 * gamma:
                    round_shifts.append(float(wr[i]))
                if len(round_shifts) >= int(shifts_per_round):
                    break
    finally:
        if pool is not None:
            pool.close()
            pool.join()
        _ARNOLDI_JOB.clear()
    if not converged:
        warnings.warn(f"arnoldi_reduce did not reach tolerance={tolerance:g} in {rounds} rounds "
                      f"({len(shifts)} expansion points, estimate {estimate:.3g})", RuntimeWarning, stacklevel=2)
    r = basis.r
    info = dict(method="rational Arnoldi (second-order Galerkin), residual-chosen expansion points",
                n_dofs_full=n, order=r, n_states=2 * r, shifts_hz=[w / (2 * np.pi) for w in shifts],
                n_factorizations=len(shifts), rounds=rounds, estimate=estimate, max_error_estimate=estimate,
                converged=converged, tolerance=tolerance, f_min=f_min, f_max=f_max, steps=steps,
                workers=int(workers), factorization=used, factorization_time_s=t_fact, solve_time_s=t_solve,
                build_time_s=time.perf_counter() - t0)
    return finish(basis, system, info)
