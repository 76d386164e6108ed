"""Adaptive second-order rational Krylov reduction (:func:`reduce_system`), the
default strategy: response vectors and their moments at greedily chosen expansion
frequencies, an a-posteriori error estimate from the nearest factorisations, stop when
the receptance is within the tolerance on the whole grid.  Method and measurements:
``docs/reduction.md``.

    red = reduce_system(system, f_max=2000.0, tolerance=0.01)    # a ReducedSystem
"""
from __future__ import annotations

import time
import warnings
from typing import Callable

import numpy as np

from ..parameters import ParameterError
from ..system import SecondOrderSystem, log_frequencies
from .basis import (Basis, ReducedSystem, check_band, check_frequencies, check_integers, dynamic_stiffness, factorizer,
                    finish, receptance_error, reduced_response, system_operators)

__all__ = ["reduce_system"]


def _bgram(wt, z2):
    """Per-frequency products W_f^T Z_f: wt (nf, q, n), z2 (nf * k, n) -> (nf, q, k)."""
    nf = wt.shape[0]
    return wt @ np.swapaxes(np.asarray(z2).reshape(nf, -1, wt.shape[2]), 1, 2)


def _solve_rows(solve, rows):
    """solve() applied to the rows of ``rows`` (k, n); result (k, n)."""
    return np.asarray(solve(rows.T)).T


class _Reducer:
    """State of one adaptive reduction: operators, basis, factorisations, exact values."""

    def __init__(self, system, moments, factorize, neighbours, keep=None):
        n = system.n_dofs
        self.n = n
        ops = system_operators(system)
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
        self.basis = Basis(n, ops)
        self.shifts: list[list] = []                                # [omega, solve or None, x0]
        self.keep = keep                                            # LUs kept at most (None: all)
        self.n_factorizations = 0
        self.exact: dict[float, np.ndarray] = {}                    # omega -> exact H (p, m)
        self.added: set[float] = set()                              # omegas whose vectors are in V

    def factor_at(self, omega):
        """Factorise Z(omega), solve for F: exact H(omega) for free."""
        solve = self.factorize(dynamic_stiffness(self.ops, omega))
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
        """x_r (nw, r, m') and H_r (nw, p, m) at angular frequencies w
        (:func:`~trackcore.reduction.basis.reduced_response`)."""
        basis, r = self.basis, self.basis.r
        k = basis.reduced("K").astype(complex)
        if "Kh" in self.ops:
            k = k + 1j * basis.reduced("Kh")
        x = reduced_response(basis.reduced("M"), basis.reduced("C"), k, basis.V[:, :r].T @ self.F, w)
        return x, (self.L @ basis.V[:, :r]) @ x[:, :, :self.m]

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
                # unit columns: E does not change, but the pseudo-inverse's cut-off is then
                # relative to a well-scaled W^T Z W (columns of very different norms made it
                # drop real directions and report a small estimate for a large error)
                norms = np.linalg.norm(WT, axis=2, keepdims=True)
                WT = WT / np.where(norms > 0, norms, 1.0)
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
                  progress: Callable[[dict], None] | None = None) -> ReducedSystem:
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
    factorize: ``matrix -> solve`` (default :func:`trackcore.linalg.sparse_lu` in the
    system's ordering; e.g. a CHOLMOD or MUMPS wrapper); progress: called with a dict
    after every checked candidate (order, n_factorizations, candidate_hz,
    error_at_candidate, max_error_estimate, elapsed_s).

    Cost per step: a sparse LU per new shift, and for the estimate, per evaluated
    frequency, ``neighbours`` x (inputs (+ outputs)) sparse solves and O(n r) work.

    Returns a :class:`ReducedSystem` whose ``info`` has: method, n_dofs_full, order
    (r), n_states (2 r), shifts_hz, n_factorizations, max_error_estimate, converged,
    build_time_s, f_min, f_max, tolerance, n_frequencies, moments."""
    t_start = time.perf_counter()
    check_band(f_min, f_max, tolerance)
    check_integers(("moments", moments, 1), ("shifts_per_step", shifts_per_step, 1),
                    ("max_shifts", max_shifts, 1), ("n_frequencies", n_frequencies, 2))
    if neighbours not in (1, 2):
        raise ParameterError(f"neighbours must be 1 or 2, got {neighbours!r}")
    if not (0 < safety <= 1):
        raise ParameterError(f"safety must be in (0, 1], got {safety!r}")
    if keep_factorizations is not None and (isinstance(keep_factorizations, bool) or
                                            int(keep_factorizations) != keep_factorizations or keep_factorizations < 1):
        raise ParameterError(f"keep_factorizations must be an integer >= 1 or None, got {keep_factorizations!r}")
    red = _Reducer(system, int(moments), factorize or factorizer(system), neighbours, keep_factorizations)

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
    for fi in check_frequencies("initial_frequencies", initial_frequencies):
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
        advanced = False
        for k in chosen:
            omega = float(w_est[k])
            if omega in red.added:
                continue
            if omega not in red.exact:
                if red.n_factorizations >= max_shifts:
                    break
                red.factor_at(omega)
            err[k] = receptance_error(hr[k:k + 1], red.exact[omega][None])[0]
            advanced = True
            if progress is not None:
                progress(dict(order=red.basis.r, n_factorizations=red.n_factorizations,
                              candidate_hz=omega / (2 * np.pi),
                              error_at_candidate=float(err[k]), max_error_estimate=float(err.max()),
                              elapsed_s=time.perf_counter() - t_start))
            if err[k] > target:                                    # else the estimate was pessimistic
                red.add_shift(omega)
        max_est = float(err.max())
        if not advanced:
            break
        if full and w_search.size < w_grid.size:                   # back to the search grid, which
            w_search = np.union1d(w_search, w_est[chosen])          # now holds the peaks just found
            full = False

    if not converged:
        warnings.warn(f"reduction did not reach tolerance={tolerance:g} (estimated max error {max_est:.3g}) "
                      f"with {red.n_factorizations} factorisations and order {red.basis.r}", RuntimeWarning,
                      stacklevel=2)
    r = red.basis.r
    info = dict(method="second-order rational Krylov (Galerkin, adaptive shifts)", n_dofs_full=red.n, order=r,
                n_states=2 * r, shifts_hz=sorted(om / (2 * np.pi) for om in red.added),
                n_factorizations=red.n_factorizations, max_error_estimate=max_est, converged=converged, f_min=f_min,
                f_max=f_max, tolerance=tolerance, n_frequencies=int(n_frequencies), moments=int(moments),
                build_time_s=time.perf_counter() - t_start)
    return finish(red.basis, system, info, keep_basis=keep_basis)
