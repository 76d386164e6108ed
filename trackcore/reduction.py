"""Structure-preserving model-order reduction of track models, and the state-space
model the FMUs step.

Galerkin projection of the second-order system
(:class:`~trackcore.system.SecondOrderSystem`)

    M q'' + C q' + K q = B f,     y = L q          (q: dofs [m, rad], f [N], y [m])

onto a real basis V (n x r): q ~ V q_r, with

    M_r = V^T M V,  C_r = V^T C V,  K_r = V^T K V,  B_r = V^T B,  L_r = L V.

The reduced model is again a second-order system of the same kind
(:class:`ReducedSystem`), so everything downstream treats it like the full one.

Why it is stable and passive by construction
--------------------------------------------
* M_r, C_r, K_r are congruence transforms of M > 0, C >= 0, K > 0 with a real V of
  full column rank, so M_r > 0, C_r >= 0, K_r > 0 and all three are symmetric
  (round-off is removed: the matrices are symmetrised, and C_r's eigenvalues clipped
  at zero).
* Our track models are collocated: the outputs are the displacements under the forces,
  L = B^T, hence L_r = L V = (V^T B)^T = B_r^T.
* Energy: with E = q_r'^T M_r q_r' / 2 + q_r^T K_r q_r / 2 (kinetic + strain energy),
  the power the wheel forces put in is

      f^T (L_r q_r') = q_r'^T B_r f = dE/dt + q_r'^T C_r q_r' >= dE/dt,

  so the reduced track can only store or dissipate energy: it is passive.  In the
  frequency domain, for any complex force amplitude u, x = Z_r^{-1} B_r u with
  Z_r = K_r - w^2 M_r + i w C_r gives u^H (i w H_r) u = i w x^H Z_r^H x, whose real
  part is w^2 x^H C_r x >= 0: the mobility i w H_r (force -> rail velocity) is
  positive real, Re(i w H_r) >= 0 at every frequency (not only below f_max).
  Coupled to any passive wheel and contact spring, the total energy cannot grow.
* Stability: an eigenpair (lambda, x) of lambda^2 M_r + lambda C_r + K_r gives
  lambda^2 m + lambda c + k = 0 with m = x^H M_r x > 0, c = x^H C_r x >= 0,
  k = x^H K_r x > 0, so Re(lambda) = -c / (2 m) <= 0 (complex pair) or both roots are
  negative real (c^2 >= 4 m k).  Re(lambda) = 0 needs C_r x = 0, an undamped mode that
  no dashpot of the track takes part in.  Such a mode is harmless if the wheel force
  does not reach it (B_r^T x = 0: uncontrollable and unobservable, never excited from
  rest); if it did, it would be an undamped resonance of the receptance, which the
  error check sees.  In the track models the modes move some railpad or ballast
  dashpot, if only slightly (full Model 2: the least damped mode below 2 kHz decays at
  12 1/s, zeta = 0.2 %; one at 23.7 kHz at only 0.003 1/s; reduced Model 2: 41 1/s);
  :func:`state_space_model` checks that every pole has Re(lambda) < 0 and reports the
  largest real part.
* With a hysteretic stiffness K_h the same projection gives K_h,r = V^T K_h V >= 0,
  which only adds w x^H K_h,r x >= 0 to Re(i w H_r).  Such a model is for the frequency
  domain only (a constant loss factor is not causal); :func:`state_space_model`, the
  time-domain path, accepts viscous systems only.

Method: second-order rational Krylov with adaptive expansion points
-------------------------------------------------------------------
The basis spans the response vectors x(w) = Z(w)^{-1} B and their first ``moments``
Taylor coefficients in w at a few expansion frequencies w_j ("shifts"), with
Z(w) = K + i K_h + i w C - w^2 M:

    Z_j r_0 = B,   Z_j r_1 = -Z'_j r_0,   Z_j r_k = -Z'_j r_{k-1} + M r_{k-2},
    Z'_j = i C - 2 w_j M,

one sparse LU of Z_j per shift (:func:`scipy.sparse.linalg.splu`, reused for all its
moments).  The complex vectors are split into real and imaginary parts (a real basis
keeps the matrices real and the state space real), M-orthonormalised (block classical
Gram-Schmidt, twice) and near-dependent vectors are dropped.  The static shift w = 0
puts K^{-1} B in the basis (exact static response, the residual flexibility of every
mode left out).  Because the projection is one-sided with L^T = B and Z symmetric,
the reduced receptance matches H and dH/dw at every shift (Hermite interpolation);
for a non-collocated system the vectors Z_j^{-1} L^T are added as well.

Shifts are added greedily.  For a Galerkin model the error is exactly
H - H_r = R^T Z(w)^{-1} R with the residual R(w) = B - Z(w) V x_r(w) (the dual residual
for a non-collocated output).  It is estimated at the grid frequencies by replacing
Z(w)^{-1} with its Galerkin approximation on W = [Z_lo^{-1} R, Z_hi^{-1} R], the LUs of
the nearest factorisations below and above w:
E(w) = (W^T R)^T (W^T Z(w) W)^{-1} (W^T R) (second order in the error of W, no new
factorisation).  Measured on Model 2 (16 parameter and mesh variants) and Models 3-4,
the true error at the end was within 1.0-2.0 times this estimate wherever it mattered;
with the nearest LU alone the estimate was up to 25 times too small far from shifts.
The frequencies of the largest estimated errors (``shifts_per_step`` separate peaks)
are then factorised; each factorisation gives the exact response there, so the
estimate is checked, and only where the exact error exceeds the target do the vectors
enter the basis.  The estimate runs on a ``search_points`` subset of the grid while the
error is large, and on the whole grid before stopping; the reduction stops when the
largest error (estimated, or exact where a factorisation is) is below
``safety * tolerance`` (default 0.5 x 1 %).

Second strategy, for 10^5 dofs: :func:`arnoldi_reduce`
------------------------------------------------------
:func:`reduce_system`'s error estimate costs sparse solves at every test frequency, and
raw moments stop adding directions after ~10 per shift; on Model 5 (6.5e4-1.8e5 dofs,
one LU ~3-11 s, one solve 0.1-0.3 s) both matter.  :func:`arnoldi_reduce` builds the
same kind of basis (displacement parts of the second-order Krylov space at a few
expansion points, real and imaginary parts, M-orthonormal) by shift-and-invert Arnoldi
on the linearised pencil, orthogonalised as it goes, so that one LU gives ~40-50 useful
directions; three points (f_max, 0.45 f_max, 0) suffice for 1e-3 on Model 5.  Its error
control needs no solve: the model is compared with the one on the first 3/4 of every
point's Arnoldi vectors (an over-estimate of the error in the cases measured); more
points are added in rounds, at the largest Galerkin residuals, only when that estimate
is above the tolerance.  Points of a round can be factorised by forked worker
processes.  Model 5 (:class:`trackcore.models.ballast.BallastTrackSystem`) reduces
itself with it through the :meth:`~trackcore.system.SecondOrderSystem.reduce` hook.

Why not modal truncation?  Model 2 (67 sleepers, 1125 dof) has 175 undamped modes
below 2 kHz.  Modal truncation with the static (residual-flexibility) correction
vector, damping projected in full (non-proportional), needs every mode up to 6 kHz
(366 dof, 732 states) for 1 % at all 400 frequencies (3 kHz: 214 dof, still 1.3 %),
because the railpad and ballast dashpots couple the undamped modes strongly.  The
adaptive Krylov basis meets 1 % with 58-78 dof (116-156 states) from 15-20
factorisations (``benchmarks/reduction_benchmark.py``).  It needs no eigenvalue solve,
which matters for large (3D, ~175k dof) models: its cost is the sparse LUs at the
shifts plus, per estimate, two sparse solves per input and frequency.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .parameters import ParameterError
from .statespace import StateSpace, state_space_from_second_order
from .system import SecondOrderSystem, log_frequencies

__all__ = ["ReducedSystem", "reduce_system", "arnoldi_reduce", "state_space_model", "receptance_error",
           "splu_factorize", "default_workers", "DIRECT_MAX_DOFS"]

#: Systems with at most this many dofs go to the state space without reduction.
DIRECT_MAX_DOFS = 40


# ---------------------------------------------------------------------- errors
#: Cross receptances smaller than this fraction of the driving-point receptances are
#: measured against that fraction (see :func:`receptance_error`).
CROSS_RECEPTANCE_FLOOR = 0.02


def receptance_error(receptance, reference) -> np.ndarray:
    """Complex relative error of ``receptance`` against ``reference`` at each frequency.

    Both have shape (n_freq, p, m) [m/N] (or (n_freq,) for one input and output).
    One input and output: |H - H_ref| / |H_ref|.  Several (square, p = m): the max over
    entries of |H_ij - H_ref,ij| / s_ij with s_ii = |H_ref,ii| and, for a cross
    receptance, s_ij = max(|H_ref,ij|, CROSS_RECEPTANCE_FLOOR sqrt(|H_ref,ii| |H_ref,jj|)):
    a cross receptance between wheels is held to the tolerance relative to itself wherever
    it is at least 2 % of the driving-point receptances, and only relative to that floor
    where it passes through zero (where its own size is no scale).
    Non-square: max |H_ij - H_ref,ij| / max |H_ref,ij| per frequency.  Dimensionless,
    shape (n_freq,)."""
    h = np.asarray(receptance)
    r = np.asarray(reference)
    if h.shape != r.shape:
        raise ValueError(f"shapes differ: {h.shape} and {r.shape}")
    if h.ndim == 1:
        h, r = h[:, None, None], r[:, None, None]
    d = np.abs(h - r)
    p, m = r.shape[1:]
    if p == m:
        diag = np.abs(np.diagonal(r, axis1=1, axis2=2))            # (nf, p)
        scale = np.maximum(np.abs(r), CROSS_RECEPTANCE_FLOOR * np.sqrt(diag[:, :, None] * diag[:, None, :]))
    else:
        scale = np.max(np.abs(r), axis=(1, 2), keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(scale > 0, d / scale, np.where(d > 0, np.inf, 0.0))
    return e.max(axis=(1, 2))


# ---------------------------------------------------------------------- reduced system
@dataclass
class ReducedSystem(SecondOrderSystem):
    """A reduced second-order system M_r q_r'' + C_r q_r' + K_r q_r = B_r f, y = L_r q_r
    (small dense matrices stored as sparse like any :class:`SecondOrderSystem`), with
    the projection basis V [-] (full dofs = V q_r) when it was kept.  Its
    :meth:`receptance` [m/N] solves the small dense systems directly."""

    basis: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        super().__post_init__()
        self._dense = dict(M=self.mass.toarray(), C=self.damping.toarray(), K=self.stiffness.toarray(),
                           Kh=None if self.hysteretic_stiffness is None else self.hysteretic_stiffness.toarray())

    @property
    def order(self) -> int:
        """Number of generalised coordinates r (the state space has 2 r states)."""
        return self.n_dofs

    def receptance(self, frequencies_hz) -> np.ndarray:
        """Receptance matrix [m/N], shape (n_freq, n_outputs, n_inputs), at
        ``frequencies_hz`` [Hz] (>= 0), by dense solves of the reduced system."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        if np.any(~np.isfinite(f)) or np.any(f < 0):
            raise ValueError("frequencies must be finite and >= 0 Hz")
        d = self._dense
        k = d["K"] if d["Kh"] is None else d["K"] + 1j * d["Kh"]
        out = np.empty((f.size, self.output_matrix.shape[0], self.input_matrix.shape[1]), dtype=complex)
        chunk = max(1, int(2e6 // max(1, self.n_dofs**2)))
        for s in range(0, f.size, chunk):
            w = 2 * np.pi * f[s:s + chunk, None, None]
            z = k[None] - w**2 * d["M"][None] + 1j * w * d["C"][None]
            x = np.linalg.solve(z, np.broadcast_to(self.input_matrix, (z.shape[0],) + self.input_matrix.shape))
            out[s:s + chunk] = self.output_matrix @ x
        return out

    def expand(self, reduced_dofs) -> np.ndarray:
        """Full dofs V q_r [m, rad] from reduced coordinates q_r (needs the basis)."""
        if self.basis is None:
            raise ValueError("the basis was not kept (reduce_system(..., keep_basis=False))")
        return self.basis @ np.asarray(reduced_dofs)


# ---------------------------------------------------------------------- factorisation
def splu_factorize(matrix: sp.spmatrix) -> Callable[[np.ndarray], np.ndarray]:
    """Sparse LU of a (complex) symmetric matrix (SuperLU, minimum-degree ordering on
    A^T + A, diagonal pivots preferred); returns ``solve(rhs)`` for (n,) or (n, k)
    right-hand sides, complex allowed even when the matrix is real."""
    a = sp.csc_matrix(matrix)
    lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A", options=dict(SymmetricMode=True))
    real = not np.iscomplexobj(a.data)

    def solve(rhs):
        rhs = np.asarray(rhs)
        if real and np.iscomplexobj(rhs):                      # real and imaginary parts at once
            shape = rhs.shape
            x = np.ascontiguousarray(rhs, dtype=complex).reshape(shape[0], -1)
            return np.ascontiguousarray(lu.solve(x.view(float))).view(complex).reshape(shape)
        return lu.solve(rhs)

    return solve


class _Basis:
    """Growing M-orthonormal real basis V with the products P V (P = K, M, C, K_h) and
    the projected matrices V^T P V kept up to date."""

    def __init__(self, n, operators: dict, capacity=64):
        self.ops = operators                                   # name -> sparse (n, n)
        self.n = n
        self.r = 0
        self.V = np.empty((n, capacity))
        self.PV = {k: np.empty((n, capacity)) for k in operators}
        self.red = {k: np.empty((capacity, capacity)) for k in operators}

    def _grow(self, need):
        cap = self.V.shape[1]
        if need <= cap:
            return
        new = max(need, 2 * cap)

        def g(a, square=False):
            b = np.empty((a.shape[0] if not square else new, new))
            if square:
                b[:self.r, :self.r] = a[:self.r, :self.r]
            else:
                b[:, :self.r] = a[:, :self.r]
            return b

        self.V = g(self.V)
        self.PV = {k: g(v) for k, v in self.PV.items()}
        self.red = {k: g(v, True) for k, v in self.red.items()}

    def add(self, vectors: np.ndarray, drop_tolerance=1e-8) -> int:
        """M-orthonormalise the real columns of ``vectors`` against the basis (block
        classical Gram-Schmidt, twice) and among themselves, drop near-dependent ones
        (relative M-norm left <= drop_tolerance), append the rest; return how many."""
        M = self.ops["M"]
        X = self._unit_columns(vectors)
        r = self.r
        V, MV = self.V[:, :r], self.PV["M"][:, :r]

        def against_basis(x):
            for _ in range(2):
                if r:
                    x = x - V @ (MV.T @ x)
            return x

        X = against_basis(X)
        new, new_m = [], []
        for j in range(X.shape[1]):
            x = X[:, j]
            for sweep in range(3):
                for v, mv in zip(new, new_m):
                    x = x - v * (mv @ x)
                mx = M @ x
                nrm = np.sqrt(max(x @ mx, 0.0))
                if nrm > 0.5 or nrm <= drop_tolerance or sweep == 2:
                    break
                x = against_basis(x)                           # cancellation: once more
            if nrm <= drop_tolerance:
                continue
            new.append(x / nrm)
            new_m.append(mx / nrm)
        if not new:
            return 0
        return self._append(np.column_stack(new), np.column_stack(new_m))

    def _unit_columns(self, vectors) -> np.ndarray:
        """The real columns of ``vectors`` scaled to unit M-norm; zero or non-finite
        ones left out."""
        X = np.array(vectors, dtype=float).reshape(self.n, -1)
        nrm0 = np.sqrt(np.maximum(np.einsum("ij,ij->j", X, self.ops["M"] @ X), 0.0))
        ok = np.isfinite(nrm0) & (nrm0 > 0)
        return X[:, ok] / nrm0[ok]

    def _append(self, N, MN) -> int:
        """Append M-orthonormal columns N (M N = MN given) with their products and
        projected rows/columns; return how many."""
        r, k = self.r, N.shape[1]
        self._grow(r + k)
        self.V[:, r:r + k] = N
        for name, op in self.ops.items():
            PN = MN if name == "M" else np.asarray(op @ N)
            self.PV[name][:, r:r + k] = PN
            col = self.V[:, :r + k].T @ PN                     # (r + k, k)
            self.red[name][:r + k, r:r + k] = col
            self.red[name][r:r + k, :r + k] = col.T
        self.r = r + k
        return k

    def add_block(self, vectors: np.ndarray, drop_tolerance=1e-10) -> int:
        """As :meth:`add`, by blocks (for many columns of a big model): block classical
        Gram-Schmidt against the basis, twice, then orthonormalisation of the block
        through the eigenvectors of its M-Gram matrix (directions with relative
        eigenvalue <= drop_tolerance dropped), twice; return how many were appended."""
        M = self.ops["M"]
        X = self._unit_columns(vectors)
        r = self.r
        V, MV = self.V[:, :r], self.PV["M"][:, :r]
        for _ in range(2):
            if r:
                X = X - V @ (MV.T @ X)
            MX = M @ X
            lam, q = np.linalg.eigh(0.5 * (X.T @ MX + MX.T @ X))
            keep = lam > drop_tolerance * max(1.0, lam.max()) if lam.size else lam > 0
            T = q[:, keep] / np.sqrt(lam[keep])
            X, MX = X @ T, MX @ T
        if not X.shape[1]:
            return 0
        return self._append(X, MX)

    def reduced(self, name):
        a = self.red[name][:self.r, :self.r]
        return 0.5 * (a + a.T)


def _dynamic_stiffness(ops, omega):
    z = ops["K"] - omega**2 * ops["M"] + 1j * omega * ops["C"] if omega else ops["K"].astype(float)
    if "Kh" in ops:
        z = z + 1j * ops["Kh"]
    return sp.csc_matrix(z)


def _bgram(wt, z2):
    """Per-frequency products W_f^T Z_f: wt (nf, q, n), z2 (nf * k, n) -> (nf, q, k)."""
    nf = wt.shape[0]
    return wt @ np.swapaxes(np.asarray(z2).reshape(nf, -1, wt.shape[2]), 1, 2)


def _solve_rows(solve, rows):
    """solve() applied to the rows of ``rows`` (k, n); result (k, n)."""
    return np.asarray(solve(rows.T)).T


def _psd(a):
    """Symmetric positive semidefinite part of a (nearly) symmetric matrix."""
    a = 0.5 * (a + a.T)
    lam, q = np.linalg.eigh(a)
    if lam.min() >= 0:
        return a
    return (q * np.maximum(lam, 0.0)) @ q.T


def _check_band(f_min, f_max, tolerance) -> None:
    """ParameterError unless 0 < f_min < f_max [Hz] are finite and 0 < tolerance < 1."""
    for name, v in (("f_max", f_max), ("f_min", f_min)):
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{name} must be a positive frequency in Hz, got {v!r}")
    if f_min >= f_max:
        raise ParameterError(f"f_min={f_min!r} Hz must be below f_max={f_max!r} Hz")
    if not (np.isfinite(tolerance) and 0 < tolerance < 1):
        raise ParameterError(f"tolerance must be in (0, 1) (relative error), got {tolerance!r}")


def _check_integers(*settings) -> None:
    """ParameterError unless each (name, value, lowest) has an integer value >= lowest."""
    for name, v, low in settings:
        if isinstance(v, bool) or int(v) != v or v < low:
            raise ParameterError(f"{name} must be an integer >= {low}, got {v!r}")


def _check_frequencies(name, frequencies) -> list:
    """The frequencies [Hz] as floats; ParameterError unless each is finite and >= 0."""
    for fi in frequencies:
        if not (np.isfinite(fi) and fi >= 0):
            raise ParameterError(f"{name} must be >= 0 Hz, got {fi!r}")
    return [float(fi) for fi in frequencies]


# ---------------------------------------------------------------------- reduction
class _Reducer:
    """State of one adaptive reduction: operators, basis, factorisations, exact values."""

    def __init__(self, system, moments, factorize, neighbours, keep=None):
        n = system.n_dofs
        self.n = n
        ops = {"K": system.stiffness.tocsr(), "M": system.mass.tocsr(), "C": system.damping.tocsr()}
        if system.hysteretic_stiffness is not None:
            ops["Kh"] = system.hysteretic_stiffness.tocsr()
        for name, a in ops.items():
            asym = abs(a - a.T).max() if a.nnz else 0.0
            if asym > 1e-10 * max(abs(a).max(), 1e-300):
                raise ValueError(f"{name} matrix is not symmetric (max |A - A^T| = {asym:.3g})")
        self.ops = ops
        B = system.input_matrix
        L = system.output_matrix
        self.B, self.L = B, L
        self.m = B.shape[1]
        self.collocated = L.shape == (self.m, n) and np.allclose(L, B.T, rtol=0, atol=1e-14 * np.abs(B).max())
        self.F = B if self.collocated else np.hstack([B, L.T])      # (n, m'): inputs (and outputs)
        self.moments = moments
        self.factorize = factorize
        self.neighbours = neighbours
        self.basis = _Basis(n, ops)
        self.shifts: list[list] = []                                # [omega, solve or None, x0]
        self.keep = keep                                            # LUs kept at most (None: all)
        self.n_factorizations = 0
        self.exact: dict[float, np.ndarray] = {}                    # omega -> exact H (p, m)
        self.added: set[float] = set()                              # omegas whose vectors are in V

    def factor_at(self, omega):
        """Factorise Z(omega), solve for F: exact H(omega) for free."""
        solve = self.factorize(_dynamic_stiffness(self.ops, omega))
        self.n_factorizations += 1
        rhs = self.F.astype(complex) if omega or "Kh" in self.ops else self.F
        x0 = np.asarray(solve(rhs)).reshape(self.n, -1)
        old = next((s for s in self.shifts if s[0] == omega), None)
        if old is None:
            self.shifts.append([omega, solve, x0])
        else:
            old[1] = solve
        self.exact[omega] = self.L @ x0[:, :self.m]
        if self.keep is not None:                                   # free the oldest LUs
            live = [s for s in self.shifts if s[1] is not None and s[0] != omega]
            for s in live[:max(0, len(live) + 1 - self.keep)]:
                s[1] = None
        return solve, x0

    def add_shift(self, omega):
        """Put the response vectors at omega and their Taylor coefficients into V."""
        entry = next((s for s in self.shifts if s[0] == omega), None)
        if entry is None or entry[1] is None:
            self.factor_at(omega)
            entry = next(s for s in self.shifts if s[0] == omega)
        _, solve, x0 = entry
        ops = self.ops
        z1 = 1j * ops["C"] - 2 * omega * ops["M"]
        xs = [x0]
        for k in range(1, self.moments):
            rhs = z1 @ xs[-1]
            if k >= 2:
                rhs = rhs - ops["M"] @ xs[-2]
            xs.append(-np.asarray(solve(rhs)).reshape(self.n, -1))
        cols = []
        for x in xs:
            cols.append(x.real)
            if np.iscomplexobj(x) and np.any(x.imag):
                cols.append(x.imag)
        self.added.add(omega)
        return self.basis.add(np.hstack(cols))

    def reduced_solve(self, w):
        """x_r (nw, r, m') and H_r (nw, p, m) at angular frequencies w: through the
        eigenvectors of the reduced first-order form when they are well conditioned
        (O(r) per frequency), else by dense solves."""
        basis, r = self.basis, self.basis.r
        k = basis.reduced("K").astype(complex)
        if "Kh" in self.ops:
            k = k + 1j * basis.reduced("Kh")
        mr, cr = basis.reduced("M"), basis.reduced("C")
        Fr = basis.V[:, :r].T @ self.F
        Lr = self.L @ basis.V[:, :r]
        mc = sla.cho_factor(mr)
        a = np.block([[np.zeros((r, r)), np.eye(r)], [-sla.cho_solve(mc, k), -sla.cho_solve(mc, cr)]])
        lam, vec = np.linalg.eig(a)
        if np.linalg.cond(vec) < 1e8:
            g = np.linalg.solve(vec, np.vstack([np.zeros_like(Fr), sla.cho_solve(mc, Fr)]))   # (2r, m')
            x = np.einsum("ik,fk,km->fim", vec[:r], 1.0 / (1j * w[:, None] - lam[None, :]), g, optimize=True)
        else:
            z = k[None] - (w**2)[:, None, None] * mr[None] + 1j * w[:, None, None] * cr[None]
            x = np.linalg.solve(z, np.broadcast_to(Fr, (w.size,) + Fr.shape))
        return x, Lr @ x[:, :, :self.m]

    def estimate(self, w):
        """Estimated error H - H_r (nw, p, m) and H_r at angular frequencies w.

        H - H_r = R_d^T Z^{-1} R (exact, Galerkin), R = F - Z V x_r the residuals.  Z^{-1}
        is replaced by the Galerkin approximation on W = [Z_j^{-1} R] with the LUs Z_j of
        the nearest factorisation on each side of w (``neighbours`` = 2) or the nearest
        one (1): E = (W^T R_d)^T (W^T Z W)^{-1} (W^T R)."""
        n, r, F, nb = self.n, self.basis.r, self.F, self.m
        mp = F.shape[1]
        x, hr = self.reduced_solve(w)
        e = np.empty_like(hr)
        live = [s for s in self.shifts if s[1] is not None]
        om = np.array([s[0] for s in live])
        order = np.argsort(om)
        oms = om[order]
        pos = np.searchsorted(oms, w)
        lo = order[np.clip(pos - 1, 0, om.size - 1)]
        hi = order[np.clip(pos, 0, om.size - 1)]
        near = np.where(np.abs(om[lo] - w) <= np.abs(om[hi] - w), lo, hi)
        pairs = np.stack([near, near], 1) if self.neighbours == 1 else np.sort(np.stack([lo, hi], 1), axis=1)
        chunk = max(1, int(4e6 // (n * mp)))
        names = [k for k in ("K", "M", "C", "Kh") if k in self.ops]
        PVall = np.hstack([self.basis.PV[k][:, :r] for k in names])
        factor = {"K": lambda wc: 1.0, "M": lambda wc: -wc**2, "C": lambda wc: 1j * wc, "Kh": lambda wc: 1j}
        coefs = [factor[k] for k in names]
        FT = np.ascontiguousarray(F.T)
        for pair in np.unique(pairs, axis=0):
            sel = np.flatnonzero(np.all(pairs == pair, axis=1))
            js = np.unique(pair)
            for s in range(0, sel.size, chunk):
                ii = sel[s:s + chunk]
                nc = ii.size
                # arrays are kept as (columns, n): each vector contiguous, as the LU solves
                # and the per-frequency products over n want them
                xx = np.moveaxis(x[ii], 0, 1).reshape(r, -1)      # (r, nc * m')
                wc = np.repeat(w[ii], mp)
                coef = np.vstack([phi(wc) * xx for phi in coefs]).T  # Z(w) V x = [KV MV CV ..] coef
                resT = np.tile(FT, (nc, 1)) - (coef.real @ PVall.T + 1j * (coef.imag @ PVall.T))
                ys = [_solve_rows(live[j][1], resT).reshape(nc, mp, n) for j in js]
                WT = np.concatenate(ys, axis=1)                    # W^T: (nc, q, n)
                q = WT.shape[1]
                W2 = WT.reshape(nc * q, n)
                wf = w[ii][:, None, None]
                g = _bgram(WT, W2 @ self.ops["K"]) - wf**2 * _bgram(WT, W2 @ self.ops["M"]) + (
                    1j * wf * _bgram(WT, W2 @ self.ops["C"]))      # W^T Z(w) W (symmetric P)
                if "Kh" in self.ops:
                    g = g + 1j * _bgram(WT, W2 @ self.ops["Kh"])
                wr = _bgram(WT, resT)                              # W^T R: (nc, q, m')
                dual = wr if self.collocated else wr[:, :, nb:]
                e[ii] = np.swapaxes(dual, 1, 2) @ (np.linalg.pinv(g, rcond=1e-12) @ wr[:, :, :nb])
        return e, hr

    def error_on(self, w):
        """Relative error estimate on w (exact where a factorisation is) and H_r."""
        e, hr = self.estimate(w)
        err = receptance_error(hr, hr + e)
        for i, om in enumerate(w):
            if om in self.exact:
                err[i] = receptance_error(hr[i:i + 1], self.exact[om][None])[0]
        return err, hr


def reduce_system(system: SecondOrderSystem, *, f_max: float = 2000.0, tolerance: float = 0.01,
                  f_min: float = 10.0, n_frequencies: int = 400, moments: int = 2, safety: float = 0.5,
                  max_shifts: int = 60, shifts_per_step: int = 2, neighbours: int = 2,
                  search_points: int | None = 100, check_points: int | None = None,
                  keep_factorizations: int | None = None, initial_frequencies=None,
                  factorize: Callable | None = None, keep_basis: bool = True,
                  callback: Callable[[dict], None] | None = None) -> ReducedSystem:
    """Reduce ``system`` by adaptive second-order rational Krylov projection (see the
    module docstring) until its receptance is within ``tolerance`` of the full one.

    f_max [Hz], f_min [Hz], n_frequencies: the error grid, ``log_frequencies(f_min,
    f_max, n_frequencies)`` (default 400 points, 10 Hz - 2 kHz); tolerance: complex
    relative error allowed at every grid frequency (:func:`receptance_error`);
    moments: Taylor coefficients per shift (more moments, fewer factorisations, a
    slightly larger basis: 3-4 pays for big models); safety: the reduction stops when
    the largest estimated (or checked) error is below safety * tolerance;
    max_shifts: limit on factorisations (a RuntimeWarning if the tolerance is not met);
    shifts_per_step: expansion points added per step (at separate error peaks: fewer
    error estimates, a slightly larger order; 1 is the plain greedy choice);
    neighbours: factorisations used per frequency by the error estimate (2: the nearest
    below and above; 1: the nearest, half the solves, less reliable far from shifts);
    keep_factorizations: keep at most this many LUs in memory (oldest freed first; the
    estimate then uses the nearest kept ones; None: all) -- for big models;
    search_points: while the estimated error is above target, evaluate it on this many
    grid frequencies only (an evenly spread subset; None: all), to save solves;
    check_points: the final check before stopping uses this many (None: the whole
    grid; fewer saves time on big models at the risk of missing a narrow error peak);
    initial_frequencies [Hz]: first shifts (default (0, f_max): static and top of band);
    factorize: ``matrix -> solve`` (default :func:`splu_factorize`; e.g. a CHOLMOD or
    MUMPS wrapper); callback: called with a progress dict after every checked candidate.

    Cost per step: a sparse LU per new shift, and for the estimate, per evaluated
    frequency, ``neighbours`` x (inputs (+ outputs)) sparse solves and O(n r) work.

    Returns a :class:`ReducedSystem` whose ``info`` has: method, n_dofs_full, order
    (r), n_states (2 r), shifts_hz, n_factorizations, max_error_estimate, converged,
    build_time_s, f_min, f_max, tolerance, n_frequencies, moments."""
    t_start = time.perf_counter()
    _check_band(f_min, f_max, tolerance)
    _check_integers(("moments", moments, 1), ("shifts_per_step", shifts_per_step, 1),
                    ("max_shifts", max_shifts, 1), ("n_frequencies", n_frequencies, 2))
    if neighbours not in (1, 2):
        raise ParameterError(f"neighbours must be 1 or 2, got {neighbours!r}")
    if not (0 < safety <= 1):
        raise ParameterError(f"safety must be in (0, 1], got {safety!r}")
    if keep_factorizations is not None and (isinstance(keep_factorizations, bool) or
                                            int(keep_factorizations) != keep_factorizations or keep_factorizations < 1):
        raise ParameterError(f"keep_factorizations must be an integer >= 1 or None, got {keep_factorizations!r}")
    red = _Reducer(system, int(moments), factorize or splu_factorize, neighbours, keep_factorizations)

    f_grid = log_frequencies(f_min, f_max, int(n_frequencies))
    def subset(w, k):
        if k is None or k >= w.size:
            return w
        if isinstance(k, bool) or int(k) != k or k < 2:
            raise ParameterError(f"search_points / check_points must be integers >= 2, got {k!r}")
        return w[np.unique(np.round(np.linspace(0, w.size - 1, int(k))).astype(int))]

    w_grid = subset(2 * np.pi * f_grid, check_points)
    w_search = subset(w_grid, search_points)

    if initial_frequencies is None:
        initial_frequencies = (0.0, f_max)
    for fi in _check_frequencies("initial_frequencies", initial_frequencies):
        red.add_shift(2 * np.pi * fi)

    target = safety * tolerance
    full = w_search.size == w_grid.size
    converged = False
    max_est = np.inf
    while True:
        w_est = w_grid if full else w_search
        err, hr = red.error_on(w_est)
        max_est = float(err.max())
        if max_est <= target:
            if full or w_search.size == w_grid.size:
                converged = True
                break
            full = True                                            # near the target: check everywhere
            continue
        if red.n_factorizations >= max_shifts:
            break
        # candidates: the largest error peaks above the target, at most one between two
        # neighbouring factorisation frequencies (errors there are nearly independent)
        peaks = np.flatnonzero((err > target) & (err >= np.r_[-1.0, err[:-1]]) & (err >= np.r_[err[1:], -1.0]))
        peaks = peaks[np.argsort(-err[peaks])]
        om_f = np.sort([s[0] for s in red.shifts])
        chosen, intervals = [], set()
        for i in peaks:
            iv = int(np.searchsorted(om_f, w_est[i]))
            if iv not in intervals:
                intervals.add(iv)
                chosen.append(int(i))
            if len(chosen) >= shifts_per_step:
                break
        progress = False
        for k in chosen:
            omega = float(w_est[k])
            if omega in red.added:
                continue
            if omega not in red.exact:
                if red.n_factorizations >= max_shifts:
                    break
                red.factor_at(omega)
            err[k] = receptance_error(hr[k:k + 1], red.exact[omega][None])[0]
            progress = True
            if callback is not None:
                callback(dict(order=red.basis.r, n_factorizations=red.n_factorizations,
                              candidate_hz=omega / (2 * np.pi),
                              error_at_candidate=float(err[k]), max_error_estimate=float(err.max()),
                              elapsed_s=time.perf_counter() - t_start))
            if err[k] > target:                                    # else the estimate was pessimistic
                red.add_shift(omega)
        max_est = float(err.max())
        if not progress:
            break
        if full and w_search.size < w_grid.size:                   # back to the search grid, which
            w_search = np.union1d(w_search, w_est[chosen])          # now holds the peaks just found
            full = False

    if not converged:
        warnings.warn(f"reduction did not reach tolerance={tolerance:g} (estimated max error {max_est:.3g}) "
                      f"with {red.n_factorizations} factorisations and order {red.basis.r}", RuntimeWarning,
                      stacklevel=2)
    basis = red.basis
    r = basis.r
    V = basis.V[:, :r].copy()
    mr = basis.reduced("M")
    kr = basis.reduced("K")
    cr = _psd(basis.reduced("C"))
    khr = _psd(basis.reduced("Kh")) if "Kh" in red.ops else None
    try:
        sla.cholesky(mr)
        sla.cholesky(kr)
    except np.linalg.LinAlgError:
        raise ArithmeticError("reduced mass or stiffness matrix is not positive definite "
                              "(is the full model supported, K > 0?)") from None
    info = dict(method="second-order rational Krylov (Galerkin, adaptive shifts)", n_dofs_full=red.n, order=r,
                n_states=2 * r, shifts_hz=sorted(om / (2 * np.pi) for om in red.added),
                n_factorizations=red.n_factorizations, max_error_estimate=max_est, converged=converged, f_min=f_min,
                f_max=f_max, tolerance=tolerance, n_frequencies=int(n_frequencies), moments=int(moments),
                build_time_s=time.perf_counter() - t_start)
    model = system.info.get("model")
    if model is not None:
        info["model"] = model
    return ReducedSystem(mass=mr, damping=cr, stiffness=kr, input_matrix=V.T @ system.input_matrix,
                         output_matrix=system.output_matrix @ V, hysteretic_stiffness=khr,
                         input_names=system.input_names, output_names=system.output_names, info=info,
                         basis=V if keep_basis else None)


# ---------------------------------------------------------------------- second strategy: big models
#: State shared with forked worker processes of :func:`arnoldi_reduce` (set before the pool starts).
_ARNOLDI_JOB: dict = {}


def _real_times(a, v):
    """Real sparse matrix times a real or complex vector, without the complex copy of
    ``a`` that scipy makes for a complex operand."""
    if not np.iscomplexobj(v):
        return a @ v
    out = a @ np.column_stack([v.real, v.imag])
    return out[:, 0] + 1j * out[:, 1]


def _arnoldi_at(omega: float) -> dict:
    """Factorise Z(w0) and run ``steps`` shift-and-invert Arnoldi steps on the linearised
    pencil at s0 = i w0 for each input column (see :func:`arnoldi_reduce`); returns, per
    input, the displacement halves of the Arnoldi vectors (n, <= steps), and timings [s]."""
    job = _ARNOLDI_JOB
    ops, B, gamma = job["ops"], job["B"], job["gamma"]
    n = B.shape[0]
    t0 = time.perf_counter()
    solve = job["factorize"](_dynamic_stiffness(ops, omega))
    t1 = time.perf_counter()
    cplx = bool(omega) or "Kh" in ops
    s0 = 1j * omega if cplx else 0.0
    steps = job["steps"] if omega else job["static_steps"]
    M, C = ops["M"], ops["C"]
    dtype = complex if cplx else float
    tops = []
    for col in range(B.shape[1]):
        Q = np.empty((2 * n, steps), dtype=dtype)
        x0 = np.asarray(solve(B[:, col].astype(dtype))).ravel()
        r = np.concatenate([x0, (s0 / gamma) * x0])
        beta0 = np.linalg.norm(r)
        k = 0
        for k in range(steps):
            nr = np.linalg.norm(r)
            for _ in range(2):                                     # classical Gram-Schmidt, and again
                if not k:                                          # if the norm fell by over 1/sqrt(2)
                    break
                r = r - Q[:, :k] @ (Q[:, :k].T @ r.conj()).conj()
                before, nr = nr, np.linalg.norm(r)
                if nr > 0.7071 * before:
                    break
            if not nr > 1e-12 * beta0:                             # invariant subspace: done
                break
            Q[:, k] = r / nr
            q1, q2 = Q[:n, k], Q[n:, k]
            y1 = -np.asarray(solve(_real_times(M, gamma * q2 + s0 * q1) + _real_times(C, q1))).ravel()
            r = np.concatenate([y1, (q1 + s0 * y1) / gamma])
            k += 1
        tops.append(Q[:n, :k])
    t2 = time.perf_counter()
    return dict(omega=omega, vectors=tops, factorization_s=t1 - t0, solve_s=t2 - t1)


def _reduced_response(mr, cr, kr, br, w):
    """x_r(w) (n_freq, r, m) of a small dense second-order system: through the
    eigenvectors of its first-order form (O(r) per frequency) when they are well
    conditioned, else by dense solves."""
    nr = kr.shape[0]
    mc = sla.cho_factor(mr)
    a = np.block([[np.zeros((nr, nr)), np.eye(nr)], [-sla.cho_solve(mc, kr), -sla.cho_solve(mc, cr)]])
    lam, vec = np.linalg.eig(a)
    if np.linalg.cond(vec) < 1e8:
        g = np.linalg.solve(vec, np.vstack([np.zeros_like(br), sla.cho_solve(mc, br)]))
        return np.einsum("ik,fk,km->fim", vec[:nr], 1.0 / (1j * w[:, None] - lam[None, :]), g)
    z = kr[None] - (w**2)[:, None, None] * mr[None] + 1j * w[:, None, None] * cr[None]
    return np.linalg.solve(z, np.broadcast_to(br, (w.size,) + br.shape))


def default_workers() -> int:
    """Worker processes :func:`arnoldi_reduce` uses when not told: ``$TRACKCORE_WORKERS``
    if set, else 1.  Parallel LUs help little on a machine whose memory bandwidth the
    sparse LU and solves already use up (this 2-core machine: two at once take ~1.9 x
    as long each, the ~175k-dof Model 5 reduction goes from 105 to 75 s) and each worker
    holds its own LU (+2.3 GB there), and forking inside a simulation host is unsafe;
    so it is opt-in.  1 where processes cannot be forked."""
    import multiprocessing
    import os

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


def arnoldi_reduce(system: SecondOrderSystem, *, f_min: float = 10.0, f_max: float = 2000.0,
                   tolerance: float = 1e-3, steps: int = 46, static_steps: int | None = None,
                   initial_frequencies=None, shifts_per_round: int = 2,
                   max_rounds: int = 6, grid_points: int = 400, residual_points: int = 64,
                   factorize: Callable | None = None, workers: int = 1,
                   progress: Callable[[dict], None] | None = None) -> ReducedSystem:
    """Reduce a big ``system`` (10^5 dofs) by rational Arnoldi at a few expansion
    frequencies, few factorisations and no extra solves for the error control: the
    second strategy of this module, made for Model 5.

    Basis.  At each expansion frequency w0 (s0 = i w0) one sparse LU of
    Z(w0) = K + i K_h + i w0 C - w0^2 M, then ``steps`` (at w0 = 0: ``static_steps``,
    default ``steps``; that LU and its solves are real) shift-and-invert Arnoldi steps
    on the linearised pencil of s^2 M + s C + K (state [q; s q / gamma], gamma =
    2 pi f_max): q1 <- -Z(w0)^{-1} (gamma M q2 + (C + s0 M) q1), q2 <- (q1 + s0 y1) /
    gamma, orthogonalised (classical Gram-Schmidt, twice), started from the response
    [x0; s0 x0 / gamma], x0 = Z(w0)^{-1} B.  The displacement halves of the Arnoldi
    vectors span the second-order Krylov subspace of the moments at w0 (as
    :func:`reduce_system`'s basis), but orthogonalised while they are made, so one LU
    gives 40-50 useful directions (46 steps: 92 real vectors, ~80 kept after deflation)
    where raw moments stall after ~10 (measured on Model 5: 18-24 new directions per LU
    from 12 or 24 raw moments).  Real and imaginary parts enter the M-orthonormal real
    basis; the projection is the same congruence as
    :func:`reduce_system`'s (passive and stable by construction).

    Expansion points come in rounds: first ``initial_frequencies`` [Hz] (default f_max,
    0.45 f_max and 0), then rounds of ``shifts_per_round`` at the
    grid frequencies with the largest scaled Galerkin residual
    |diag(K)^{-1/2} (B - Z(w) V x_r(w))| (sparse products only, at ``residual_points``
    grid frequencies), at least f_max / 10 apart from each other and from earlier
    points.  The points of a round are factorised in parallel by ``workers`` forked
    processes (one LU each; the rounds, hence the result, do not depend on ``workers``).

    Error control, no extra solve: after each round the receptance of the model is
    compared, at ``grid_points`` log-spaced frequencies f_min..f_max [Hz], with that of
    the model on the first 3/4 of the Arnoldi vectors of every point (a
    subspace of the basis, projected through the reduced matrices).  The largest
    :func:`receptance_error` between the two estimates the error of the smaller model
    and so bounds that of the full one in practice (measured on Model 5, default mesh:
    estimate 3.5e-4, error of the final model against direct solves at 16 frequencies
    8e-6; paper-size mesh: 3.7e-4 and 1.2e-5; Model 2: 1.1e-6 and 5e-9).  It stops when
    the estimate is at most ``tolerance``, or after ``max_rounds`` (RuntimeWarning).  Check the result against direct solves (tests and
    benchmarks do).

    ``factorize``: ``matrix -> solve`` (default :func:`splu_factorize`); ``progress``:
    called with a dict before each round (stage 'factorising', shifts_hz) and after
    each point (stage 'added': n_factorizations, shift_hz, order, change (the estimate,
    inf until a round is complete), elapsed_s).  Collocated systems only (L = B^T).
    Returns a :class:`ReducedSystem` (no basis kept) whose ``info`` has method,
    n_dofs_full, order, n_states, shifts_hz, n_factorizations, rounds, estimate,
    converged, timings (factorisation and solve times summed over points)."""
    t0 = time.perf_counter()
    _check_band(f_min, f_max, tolerance)
    static_steps = steps if static_steps is None else static_steps
    _check_integers(("steps", steps, 3), ("static_steps", static_steps, 3),
                    ("shifts_per_round", shifts_per_round, 1), ("max_rounds", max_rounds, 1),
                    ("grid_points", grid_points, 2), ("residual_points", residual_points, 2),
                    ("workers", workers, 1))
    B = np.asarray(system.input_matrix, dtype=float)
    L = np.asarray(system.output_matrix, dtype=float)
    if L.shape != B.T.shape or not np.allclose(L, B.T):
        raise ValueError("arnoldi_reduce needs collocated inputs and outputs (L = B^T)")
    n = system.n_dofs
    ops = {"K": system.stiffness.tocsr(), "M": system.mass.tocsr(), "C": system.damping.tocsr()}
    if system.hysteretic_stiffness is not None:
        ops["Kh"] = system.hysteretic_stiffness.tocsr()
    steps, static_steps = int(steps), int(static_steps)
    gamma = 2 * np.pi * f_max
    basis = _Basis(n, ops, capacity=2 * steps * B.shape[1] * 4)
    w_grid = 2 * np.pi * log_frequencies(f_min, f_max, int(grid_points))
    res_idx = np.unique(np.round(np.linspace(0, w_grid.size - 1, int(residual_points))).astype(int))
    scale = 1.0 / np.sqrt(ops["K"].diagonal())
    small_coords = []                                              # coordinates of the smaller model's vectors
    shifts, t_fact, t_solve = [], 0.0, 0.0
    estimate, converged, rounds = np.inf, False, 0
    if initial_frequencies is None:
        initial_frequencies = (f_max, 0.45 * f_max, 0.0)
    round_shifts = []
    for fi in _check_frequencies("initial_frequencies", initial_frequencies):
        if 2 * np.pi * fi not in round_shifts:
            round_shifts.append(2 * np.pi * fi)
    if not round_shifts:
        raise ParameterError("initial_frequencies is empty")

    _ARNOLDI_JOB.clear()
    _ARNOLDI_JOB.update(ops=ops, B=B, steps=steps, static_steps=static_steps, gamma=gamma,
                        factorize=factorize or splu_factorize)
    pool = None
    try:
        while round_shifts and rounds < max_rounds:
            rounds += 1
            if progress is not None:
                progress(dict(stage="factorising", shifts_hz=[w / (2 * np.pi) for w in round_shifts],
                              n_factorizations=len(shifts), order=basis.r, change=estimate,
                              elapsed_s=time.perf_counter() - t0))
            if workers > 1 and len(round_shifts) > 1 and pool is None:
                import multiprocessing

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
            xr = _reduced_response(mats["M"], mats["C"], kr, br, w_grid)
            h = np.einsum("pr,frm->fpm", br.T, xr)
            coords = np.hstack([basis.V[:, :r].T @ (ops["M"] @ s) for s in small_coords])
            q, sv, _ = np.linalg.svd(coords, full_matrices=False)
            q = q[:, sv > 1e-8 * sv.max()]
            sm = {k: q.T @ a @ q for k, a in mats.items()}
            ks = sm["K"] + (1j * sm["Kh"] if "Kh" in sm else 0)
            bs = q.T @ br
            hs = np.einsum("pr,frm->fpm", bs.T, _reduced_response(sm["M"], sm["C"], ks, bs, w_grid))
            estimate = float(receptance_error(hs, h).max())
            if progress is not None:
                progress(dict(stage="estimate", n_factorizations=len(shifts), shift_hz=shifts[-1] / (2 * np.pi),
                              order=r, change=estimate, elapsed_s=time.perf_counter() - t0))
            if estimate <= tolerance:
                converged = True
                break
            # next round: the largest scaled Galerkin residuals, apart from each other and earlier points
            wr = w_grid[res_idx]
            xx = xr[res_idx].transpose(1, 0, 2).reshape(r, -1)           # (r, nw * m)
            wrep = np.repeat(wr, B.shape[1])
            zvx = basis.PV["K"][:, :r] @ xx - wrep**2 * (basis.PV["M"][:, :r] @ xx) \
                + 1j * wrep * (basis.PV["C"][:, :r] @ xx)
            if "Kh" in ops:
                zvx = zvx + 1j * (basis.PV["Kh"][:, :r] @ xx)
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
    mr, kr = basis.reduced("M"), basis.reduced("K")
    cr = _psd(basis.reduced("C"))
    khr = _psd(basis.reduced("Kh")) if "Kh" in ops else None
    try:
        sla.cholesky(mr)
        sla.cholesky(kr)
    except np.linalg.LinAlgError:
        raise ArithmeticError("reduced mass or stiffness matrix is not positive definite "
                              "(is the full model supported, K > 0?)") from None
    V = basis.V[:, :r]
    info = dict(method="rational Arnoldi (second-order Galerkin), residual-chosen expansion points",
                n_dofs_full=n, order=r, n_states=2 * r, shifts_hz=[w / (2 * np.pi) for w in shifts],
                n_factorizations=len(shifts), rounds=rounds, estimate=estimate, max_error_estimate=estimate,
                converged=converged, tolerance=tolerance, f_min=f_min, f_max=f_max, steps=steps,
                workers=int(workers), factorization_time_s=t_fact, solve_time_s=t_solve,
                build_time_s=time.perf_counter() - t0)
    if system.info.get("model") is not None:
        info["model"] = system.info["model"]
    return ReducedSystem(mass=mr, damping=cr, stiffness=kr, input_matrix=V.T @ B, output_matrix=L @ V,
                         hysteretic_stiffness=khr, input_names=system.input_names,
                         output_names=system.output_names, info=info)


# ---------------------------------------------------------------------- state space
def state_space_model(system: SecondOrderSystem, *, f_max: float = 2000.0, tolerance: float = 0.01,
                      direct_max_dofs: int = DIRECT_MAX_DOFS, **reduce_options) -> StateSpace:
    """The state-space model the FMUs step: x = (q_r, q_r'), input the wheel force(s)
    [N], outputs the rail displacement(s) [m] then velocity(ies) [m/s].

    Systems with at most ``direct_max_dofs`` dofs (Model 1) and :class:`ReducedSystem`
    objects are converted directly; larger ones are reduced first by their
    :meth:`~trackcore.system.SecondOrderSystem.reduce` (:func:`reduce_system` unless the
    model has its own; ``f_max`` [Hz], ``tolerance`` and ``reduce_options`` passed on).  The system must be viscous: a
    hysteretic (loss-factor) stiffness has no causal time-domain form, so it raises
    :class:`ParameterError`.  ``info``: n_dofs_full, n_states, build_time_s, method,
    f_max, tolerance, max_error_estimate, max_pole_real_part [1/s] (< 0), and the
    reduction's own facts."""
    t_start = time.perf_counter()
    if not system.is_viscous:
        raise ParameterError(
            "hysteretic_stiffness is set (a loss factor: railpad_loss_factor, ballast_loss_factor or "
            "rail_loss_factor > 0): a time-domain model accepts viscous damping only; give "
            "railpad_damping / ballast_damping in N s/m and rail_loss_factor=0")
    if isinstance(system, ReducedSystem):                          # reduced already: convert
        reduced = system
        info = dict(system.info)
        info.setdefault("method", "reduced system (given)")
        info.setdefault("max_error_estimate", None)
    elif system.n_dofs <= direct_max_dofs:
        reduced = system
        info = dict(method="direct (no reduction)", n_dofs_full=system.n_dofs, max_error_estimate=0.0,
                    f_max=f_max, tolerance=tolerance)
    else:
        reduced = system.reduce(f_max=f_max, tolerance=tolerance, **reduce_options)
        info = dict(reduced.info)
    if "model" in system.info:
        info["model"] = system.info["model"]
    ss = state_space_from_second_order(reduced.mass, reduced.damping, reduced.stiffness, reduced.input_matrix,
                                       reduced.output_matrix, input_names=system.input_names,
                                       output_names=system.output_names, info=info)
    poles = ss.poles()
    info["max_pole_real_part"] = float(poles.real.max())
    if not poles.real.max() < 0:
        raise ArithmeticError(f"state-space model has a pole with Re >= 0 ({poles.real.max():.3g} 1/s): "
                              "an undamped mode is excited by the input")
    info["n_states"] = ss.n_states
    info["build_time_s"] = time.perf_counter() - t_start
    ss.info = info
    return ss
