"""Waves of a periodic structure: the Floquet split of a transfer matrix and the end
dynamic stiffness of a semi-infinite periodic chain.

A cell of a periodic structure maps the state at one of its faces to the state at the
next, s_{n+1} = T s_n.  Its Floquet multipliers come in pairs (lambda, 1/lambda) for a
reciprocal cell; half of the waves go to +x (|lambda| < 1, or, on the unit circle of an
undamped cell, carrying power to +x) and half to -x.  :func:`split_floquet_waves`
separates them (used by the analytical discrete-support rail and by the track ends).

For a cell given by its dynamic stiffness condensed onto its two faces (k dofs each),
f_near = S11 u_near + S12 u_far, f_far = S21 u_near + S22 u_far, the state is
(u_n, f_n) with f_n the force applied to cell n at its near face, and
:func:`face_transfer_matrix` gives T.  The chain that starts at face 0 and carries only
waves going away from it has f_0 = Z u_0 (:func:`semi_infinite_stiffness`); the
derivation and its checks are in ``docs/track_ends.md``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.linalg as sla

from .parameters import NumericalError

__all__ = ["split_floquet_waves", "face_transfer_matrix", "face_power_flow", "semi_infinite_stiffness",
           "transfer_end_stiffness"]


def split_floquet_waves(T: np.ndarray, power_flow: Callable[[np.ndarray], float], *, tol: float = 1e-9,
                        where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Bases (n x n/2 each) of the Floquet waves of the cell map ``T`` (n x n) that go
    to +x (|lambda| < 1) and to -x (|lambda| > 1).  Off the unit circle (within ``tol``
    in log|lambda|) the bases are orthonormal Schur vectors; where a pair is on it (no
    damping) the eigenvectors are split by ``power_flow(v)`` > 0 (power to +x, any
    unit).  NumericalError when the waves do not split half and half; ``where`` (e.g.
    the frequency) goes into the message."""
    n = T.shape[0]
    half = n // 2
    lam = np.linalg.eigvals(T)
    if not np.all(np.isfinite(lam)):
        raise NumericalError(f"non-finite Floquet multipliers{where}: the cell's transfer matrix is singular")
    if np.all(np.abs(np.log(np.abs(lam))) > tol):
        _, right, n_in = sla.schur(T, output="complex", sort="iuc")
        _, left, n_out = sla.schur(T, output="complex", sort="ouc")
        if n_in != half or n_out != half:
            raise NumericalError(f"Floquet multipliers do not split {half}/{half} about the unit circle{where} "
                                 f"(the transfer matrix of one cell is too ill-conditioned): {lam}")
        return right[:, :half], left[:, :half]
    lam, vec = np.linalg.eig(T)
    logm = np.log(np.abs(lam))
    goes_right = np.where(np.abs(logm) > tol, logm < 0, [power_flow(vec[:, j]) > 0 for j in range(n)])
    if goes_right.sum() != half:
        raise NumericalError(f"could not separate +x and -x Floquet waves{where} (ill-conditioned cell)")
    return vec[:, goes_right], vec[:, ~goes_right]


def face_transfer_matrix(face_stiffness: np.ndarray) -> np.ndarray:
    """Transfer matrix T (2k x 2k; stacked (..., 2k, 2k) for stacked S) of a cell from its
    face dynamic stiffness S (near face dofs first): (u_{n+1}, f_{n+1}) = T (u_n, f_n),
    f_n the force applied to cell n at its near face (units of S: force per displacement)."""
    s = np.asarray(face_stiffness)
    k = s.shape[-1] // 2
    s11, s12 = s[..., :k, :k], s[..., :k, k:]
    s21, s22 = s[..., k:, :k], s[..., k:, k:]
    inv12 = np.linalg.inv(s12)
    top = np.concatenate([-inv12 @ s11, inv12], axis=-1)
    bottom = np.concatenate([-s21 + s22 @ inv12 @ s11, -s22 @ inv12], axis=-1)
    return np.concatenate([top, bottom], axis=-2)


def face_power_flow(v: np.ndarray, omega: float) -> float:
    """Time-averaged power to +x, 0.5 Re(f . conj(i omega u)), of the face state
    v = (u, f) (units of u times units of f per second)."""
    k = v.size // 2
    return 0.5 * float(np.real(np.vdot(1j * omega * v[:k], v[k:])))


#: Eigenvector matrices of T with a larger 2-norm condition number fall back to the Schur
#: split of :func:`split_floquet_waves` (nearly coincident multipliers, e.g. at a band edge).
EIGENVECTOR_CONDITION_LIMIT = 1e8


def semi_infinite_stiffness(face_stiffness: np.ndarray, omega, *, tol: float = 1e-9,
                            where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """End dynamic stiffnesses (Z_right, Z_left), k x k each (units of the face
    stiffness S, near face dofs first), of the chains of this cell at ``omega``
    [rad/s]: Z_right u = the force to apply at face 0 of the chain of cells 0, 1, 2, ...
    going to +x; Z_left u = the force to apply at the far face of the chain of cells
    -1, -2, ... going to -x.  Only outgoing Floquet waves; complex symmetric for a
    reciprocal cell.  Stacked S (n_freq, 2k, 2k) with omega (n_freq,) give stacked Z
    (:func:`transfer_end_stiffness` of :func:`face_transfer_matrix`)."""
    return transfer_end_stiffness(face_transfer_matrix(np.asarray(face_stiffness, dtype=complex)), omega,
                                  tol=tol, where=where)


def transfer_end_stiffness(transfer: np.ndarray, omega, *, tol: float = 1e-9,
                           where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """(Z_right, Z_left) as :func:`semi_infinite_stiffness`, from the cell's transfer
    matrix T (2k x 2k or stacked (n_freq, 2k, 2k)) on the face state (u, f).

    The waves are split as :func:`split_floquet_waves` does (the k multipliers inside
    the unit circle go to +x); from one batched eigen-decomposition where its
    eigenvectors are well conditioned and no multiplier is on the unit circle, else by
    :func:`split_floquet_waves` itself (Schur vectors, or power flow)."""
    T = np.asarray(transfer, dtype=complex)
    single = T.ndim == 2
    T = T[None] if single else T
    w = np.broadcast_to(np.atleast_1d(np.asarray(omega, dtype=float)), T.shape[:1])
    k = T.shape[-1] // 2
    if not np.all(np.isfinite(T)):
        raise NumericalError(f"non-finite transfer matrix{where}: a cell's coupling block is singular")
    lam, vec = np.linalg.eig(T)
    logm = np.log(np.abs(lam))
    order = np.argsort(logm, axis=-1)
    cond = np.linalg.cond(vec)
    right = np.take_along_axis(vec, order[:, None, :k], axis=-1)
    left = np.take_along_axis(vec, order[:, None, k:], axis=-1)
    for i in range(T.shape[0]):
        if not (np.all(np.abs(logm[i]) > tol) and cond[i] < EIGENVECTOR_CONDITION_LIMIT
                and logm[i, order[i, k - 1]] < 0 < logm[i, order[i, k]]):
            here = where or f" at {w[i] / (2 * np.pi):g} Hz"
            right[i], left[i] = split_floquet_waves(T[i], lambda v, wi=w[i]: face_power_flow(v, wi), tol=tol,
                                                    where=here)
    # F U^{-1}; cells to the left: the force on cell 0 is -(S21 u_{-1} + S22 u_0) = f_0, so the force
    # to apply on that chain at its end is -f_0
    z_right = np.swapaxes(np.linalg.solve(np.swapaxes(right[:, :k], 1, 2), np.swapaxes(right[:, k:], 1, 2)), 1, 2)
    z_left = -np.swapaxes(np.linalg.solve(np.swapaxes(left[:, :k], 1, 2), np.swapaxes(left[:, k:], 1, 2)), 1, 2)
    return (z_right[0], z_left[0]) if single else (z_right, z_left)
