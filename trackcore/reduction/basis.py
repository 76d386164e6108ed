"""What every reduction strategy shares: the reduced system and its error measure, the
growing M-orthonormal projection basis, the passive finish (symmetric matrices, damping
clipped to positive semidefinite, Cholesky check) and the dense reduced response.

The Galerkin projection q ~ V q_r of M q'' + C q' + K q = B f, y = L q gives
M_r = V^T M V, C_r = V^T C V, K_r = V^T K V, B_r = V^T B, L_r = L V: stable and passive
by construction for a real V of full rank and collocated B, L (``docs/reduction.md``).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..linalg import single_blas_thread, sparse_lu
from ..parameters import (NumericalError, ParameterError, REDUCTION_F_MAX_RANGE,
                          REDUCTION_TOLERANCE_RANGE)
from ..system import SecondOrderSystem

__all__ = ["ReducedSystem", "receptance_error", "CROSS_RECEPTANCE_FLOOR", "progress_text"]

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

    @single_blas_thread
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


class Basis:
    """Growing M-orthonormal real basis V with the products P V (P = K, M, C, K_h) and
    the projected matrices V^T P V kept up to date.  ``order`` "F" stores V and P V by
    columns (a new block is one contiguous stretch, and the memory of columns not yet
    used is never touched: for big models), "C" by rows.  ``keep``: the operators whose
    products P V are stored (default all; M V always), the others' are projected and
    dropped (big models: n x r each)."""

    def __init__(self, n, operators: dict, capacity=64, order="C", keep=None):
        self.ops = operators                                   # name -> sparse (n, n)
        self.n = n
        self.r = 0
        self.order = order
        kept = set(operators) if keep is None else set(keep) | {"M"}
        self.V = np.empty((n, capacity), order=order)
        self.PV = {k: np.empty((n, capacity), order=order) for k in operators if k in kept}
        self.red = {k: np.empty((capacity, capacity)) for k in operators}

    def _grow(self, need):
        cap = self.V.shape[1]
        if need <= cap:
            return
        new = max(need, 2 * cap)

        def g(a, square=False):
            b = np.empty((a.shape[0] if not square else new, new), order=self.order)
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
        """Append M-orthonormal columns N (M N = MN given; either may be the basis' own
        next columns) with their products and projected rows/columns; return how many."""
        r, k = self.r, N.shape[1]
        self._grow(r + k)
        if not np.shares_memory(N, self.V):
            self.V[:, r:r + k] = N
        nc = None
        for name, op in self.ops.items():
            if name == "M":
                dest = self.PV[name][:, r:r + k]
                if not np.shares_memory(MN, dest):
                    dest[...] = MN
            else:
                if nc is None:                                 # sparse products by rows
                    nc = np.ascontiguousarray(self.V[:, r:r + k])
                if name in self.PV:
                    dest = self.PV[name][:, r:r + k]
                    dest[...] = op @ nc
                else:
                    dest = np.asarray(op @ nc)
            col = self.V[:, :r + k].T @ dest                   # (r + k, k)
            self.red[name][:r + k, r:r + k] = col
            self.red[name][r:r + k, :r + k] = col.T
        self.r = r + k
        return k

    def add_block(self, vectors: np.ndarray, drop_tolerance=1e-10) -> int:
        """As :meth:`add`, by blocks (for many columns of a big model): block classical
        Gram-Schmidt against the basis, twice, then orthonormalisation of the block
        through the eigenvectors of its M-Gram matrix (directions with relative
        eigenvalue <= drop_tolerance dropped), twice; return how many were appended.
        M X is formed once and carried through the combinations (M V is kept).  The
        block is worked on in place in the basis' free columns (big models: no fresh
        n x k temporaries, whose first touch costs more than the arithmetic)."""
        X = np.asarray(vectors, dtype=float).reshape(self.n, -1)             # only read
        MX = np.asarray(self.ops["M"] @ X)
        nrm0 = np.sqrt(np.maximum(np.einsum("ij,ij->j", X, MX), 0.0))
        ok = np.isfinite(nrm0) & (nrm0 > 0)
        if not ok.all():
            X, MX = X[:, ok], MX[:, ok]
        r, k = self.r, X.shape[1]
        if not k:
            return 0
        self._grow(r + k)
        x, mx = self.V[:, r:r + k], self.PV["M"][:, r:r + k]      # the block, in place
        np.divide(X, nrm0[ok], out=x)
        np.divide(MX, nrm0[ok], out=mx)
        del X, MX
        V, MV = self.V[:, :r], self.PV["M"][:, :r]
        work = None
        for _ in range(2):
            if r:
                c = MV.T @ x
                _subtract_product(x, V, c)
                _subtract_product(mx, MV, c)
            g = x.T @ mx
            lam, q = np.linalg.eigh(0.5 * (g + g.T))
            keep = lam > drop_tolerance * max(1.0, lam.max()) if lam.size else lam > 0
            t = q[:, keep] / np.sqrt(lam[keep])
            if work is None:
                work = np.empty((self.n, k), order=self.order)
            kk = t.shape[1]
            for a in (x, mx):
                np.matmul(a, t, out=work[:, :kk])
                a[:, :kk] = work[:, :kk]
            k = kk
            x, mx = x[:, :k], mx[:, :k]
        del work
        if not k:
            return 0
        return self._append(x, mx)

    def reduced(self, name):
        a = self.red[name][:self.r, :self.r]
        return 0.5 * (a + a.T)


def _subtract_product(x, a, c):
    """x -= a @ c in place (BLAS gemm into x when x is a Fortran-ordered real block)."""
    if x.flags.f_contiguous and x.dtype == a.dtype == c.dtype == np.float64:
        sla.blas.dgemm(-1.0, a, c, beta=1.0, c=x, overwrite_c=True)
    else:
        x -= a @ c


def dynamic_stiffness(ops, omega):
    """Z(omega) = K + i K_h + i omega C - omega^2 M (CSC) from the operators of
    :func:`system_operators`; real (K) at omega = 0 without a K_h."""
    z = ops["K"] - omega**2 * ops["M"] + 1j * omega * ops["C"] if omega else ops["K"].astype(float)
    if "Kh" in ops:
        z = z + 1j * ops["Kh"]
    return sp.csc_matrix(z)


def psd(a):
    """Symmetric positive semidefinite part of a (nearly) symmetric matrix."""
    a = 0.5 * (a + a.T)
    lam, q = np.linalg.eigh(a)
    if lam.min() >= 0:
        return a
    return (q * np.maximum(lam, 0.0)) @ q.T


def check_band(f_min, f_max, tolerance) -> None:
    """ParameterError unless 0 < f_min < f_max [Hz] are finite, f_max lies in
    :data:`~trackcore.parameters.REDUCTION_F_MAX_RANGE` and the tolerance in
    :data:`~trackcore.parameters.REDUCTION_TOLERANCE_RANGE` (their reasons are there)."""
    for name, v in (("f_max", f_max), ("f_min", f_min)):
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(f"{name} must be a positive frequency in Hz, got {v!r}")
    if f_min >= f_max:
        raise ParameterError(f"f_min={f_min!r} Hz must be below f_max={f_max!r} Hz")
    lo, hi = REDUCTION_F_MAX_RANGE
    if not lo <= f_max <= hi:
        raise ParameterError(f"f_max must lie in [{lo:g}, {hi:g}] Hz (a beam model of the rail holds to ~5 kHz; "
                             f"a wider band only inflates the reduced model), got {f_max!r}")
    lo, hi = REDUCTION_TOLERANCE_RANGE
    if not (np.isfinite(tolerance) and lo <= tolerance <= hi):
        raise ParameterError(f"tolerance must lie in [{lo:g}, {hi:g}] (relative error; below {lo:g} the error "
                             f"estimate is round-off), got {tolerance!r}")


def check_integers(*settings) -> None:
    """ParameterError unless each (name, value, lowest) has an integer value >= lowest."""
    for name, v, low in settings:
        if isinstance(v, bool) or int(v) != v or v < low:
            raise ParameterError(f"{name} must be an integer >= {low}, got {v!r}")


def check_frequencies(name, frequencies) -> list:
    """The frequencies [Hz] as floats; ParameterError unless each is finite and >= 0."""
    for fi in frequencies:
        if not (np.isfinite(fi) and fi >= 0):
            raise ParameterError(f"{name} must be >= 0 Hz, got {fi!r}")
    return [float(fi) for fi in frequencies]


def system_operators(system: SecondOrderSystem) -> dict:
    """The sparse operators of ``system`` by name: K, M, C (and K_h when it is set), CSR.
    ParameterError for a system with frequency-dependent boundary terms."""
    system.require_time_domain("a model reduction")
    ops = {"K": system.stiffness.tocsr(), "M": system.mass.tocsr(), "C": system.damping.tocsr()}
    if system.hysteretic_stiffness is not None:
        ops["Kh"] = system.hysteretic_stiffness.tocsr()
    return ops


def factorizer(system: SecondOrderSystem):
    """The default ``matrix -> solve`` of a reduction of ``system``: :func:`sparse_lu`
    in the system's ordering (natural for a banded system)."""
    return partial(sparse_lu, ordering=system.lu_ordering)


def condition_estimate(a, lu, *, iterations: int = 30, block: int = 4) -> float:
    """The 2-norm condition number of the square matrix ``a`` from its LU
    (``scipy.linalg.lu_factor``): block power iterations for its largest singular value
    and that of its inverse, O(n^2) each instead of an SVD's O(n^3) (within 0.5 % of
    ``numpy.linalg.cond`` on the eigenvector matrices of the reductions; inf when ``a``
    is singular)."""
    rng = np.random.default_rng(0)

    def largest(apply):
        x = rng.standard_normal((a.shape[0], min(block, a.shape[0]))).astype(a.dtype)
        with np.errstate(all="ignore"):
            for _ in range(iterations + 1):
                y = apply(x)
                if not np.all(np.isfinite(y)):
                    return np.inf
                x, _ = np.linalg.qr(y)
        return np.sqrt(np.linalg.norm(y, 2))

    def inverse_gram(x):
        return sla.lu_solve(lu, sla.lu_solve(lu, x, trans=2, check_finite=False), check_finite=False)

    return float(largest(lambda x: a.conj().T @ (a @ x)) * largest(inverse_gram))


class ReducedResponse:
    """The frequency response of a small dense second-order system (M_r, C_r, K_r, B_r):
    through the eigenvectors of its first-order form (O(r) per frequency and state, one
    eigen-decomposition for every call) when they are well conditioned (cond < 1e8),
    else by dense solves."""

    def __init__(self, mr, cr, kr, br):
        nr = kr.shape[0]
        self.mr, self.cr, self.kr, self.br = mr, cr, kr, br
        mc = sla.cho_factor(mr)
        a = np.block([[np.zeros((nr, nr)), np.eye(nr)], [-sla.cho_solve(mc, kr), -sla.cho_solve(mc, cr)]])
        lam, vec = np.linalg.eig(a)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)       # singular: an infinite estimate below
            lu = sla.lu_factor(vec)
        self.modal = condition_estimate(vec, lu) < 1e8
        if self.modal:
            self.lam, self.shapes = lam, vec[:nr]
            self.g = sla.lu_solve(lu, np.vstack([np.zeros_like(br), sla.cho_solve(mc, br)]))

    def states(self, w) -> np.ndarray:
        """x_r (n_freq, r, m) at angular frequencies w [rad/s]."""
        if self.modal:
            return self._modal(self.shapes, w)
        z = self.kr[None] - (w**2)[:, None, None] * self.mr[None] + 1j * w[:, None, None] * self.cr[None]
        return np.linalg.solve(z, np.broadcast_to(self.br, (w.size,) + self.br.shape))

    def outputs(self, lr, w) -> np.ndarray:
        """L_r x_r (n_freq, p, m) at angular frequencies w [rad/s], for outputs L_r (p, r):
        without forming x_r (O(p m r) per frequency)."""
        if self.modal:
            return self._modal(lr @ self.shapes, w)
        return np.einsum("pr,frm->fpm", lr, self.states(w))

    def _modal(self, rows, w) -> np.ndarray:
        """sum_k rows[:, k] g_k / (i w - lambda_k): (n_freq, len(rows), m)."""
        return np.einsum("ik,fk,km->fim", rows, 1.0 / (1j * w[:, None] - self.lam[None, :]), self.g, optimize=True)


def reduced_response(mr, cr, kr, br, w) -> np.ndarray:
    """x_r(w) (n_freq, r, m) of a small dense second-order system at angular frequencies
    w [rad/s] (:class:`ReducedResponse`)."""
    return ReducedResponse(mr, cr, kr, br).states(w)


def finish(basis: "Basis", system: SecondOrderSystem, info: dict, *, keep_basis: bool = False) -> ReducedSystem:
    """The :class:`ReducedSystem` on ``basis``: symmetric M_r, K_r (checked positive
    definite), C_r and K_h,r clipped to positive semidefinite (round-off), B_r = V^T B,
    L_r = L V; ``info`` completed with the model name of ``system``."""
    r = basis.r
    V = basis.V[:, :r]
    mr, kr = basis.reduced("M"), basis.reduced("K")
    cr = psd(basis.reduced("C"))
    khr = psd(basis.reduced("Kh")) if "Kh" in basis.ops else None
    try:
        sla.cholesky(mr)
        sla.cholesky(kr)
    except np.linalg.LinAlgError:
        raise NumericalError("reduced mass or stiffness matrix is not positive definite "
                              "(is the full model supported, K > 0?)") from None
    if system.info.get("model") is not None:
        info["model"] = system.info["model"]
    return ReducedSystem(mass=mr, damping=cr, stiffness=kr, input_matrix=V.T @ system.input_matrix,
                         output_matrix=system.output_matrix @ V, hysteretic_stiffness=khr,
                         input_names=system.input_names, output_names=system.output_names, info=info,
                         basis=V.copy() if keep_basis else None)


def progress_text(state: dict) -> str:
    """One line describing a progress report of either strategy (order, factorisations,
    elapsed time and, for the rational Arnoldi one, its stage)."""
    stage = state.get("stage")
    if stage == "factorising":
        what = "factorising at " + ", ".join(f"{f:.0f}" for f in state["shifts_hz"]) + " Hz"
    elif stage == "estimate":
        what = f"error estimate {state['change']:.2g}"
    elif stage == "added":
        what = f"expansion point {state['n_factorizations']} at {state['shift_hz']:.0f} Hz"
    else:
        what = (f"{state.get('n_factorizations')} factorisations, candidate {state.get('candidate_hz', 0.0):.0f} Hz, "
                f"error there {state.get('error_at_candidate', float('nan')):.2g}")
    model = state.get("model")
    return (f"{model + ' ' if model else ''}reduction: {what}, order {state.get('order')}, "
            f"{state.get('elapsed_s', 0.0):.1f} s")
