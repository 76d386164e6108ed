"""Real block-diagonal modal form of a :class:`~trackcore.statespace.StateSpace`, the
form the native FMUs store and step.

For x' = A x + B u, y = C x (D = 0) with A = V diag(lambda) V^{-1}, the modal
coordinates z = V^{-1} x obey z' = lambda z + (V^{-1} B) u and y = (C V) z.  Complex
eigenvalues of the real matrix A come in conjugate pairs whose modal coordinates are
conjugate; each pair lambda = sigma +- i omega (omega > 0) is kept once, as the real
coordinates (a, b) = (Re z, Im z) of its omega > 0 member, with

    y = sum over pairs 2 Re((C V)_k z_k) + sum over real modes (C V)_k z_k.

Every number is taken from the same ``numpy.linalg.eig`` / ``solve`` / product as
:class:`~trackcore.statespace.ZohStepper` uses, so the C stepper reproduces it to
round-off.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..statespace import modal_form

__all__ = ["RealModalForm", "real_modal_form"]


@dataclass(frozen=True)
class RealModalForm:
    """Modal data of a stable, diagonalisable state-space model with no feedthrough.

    pair_lambda (n_pairs, 2): sigma [1/s] < 0, omega [rad/s] > 0 of each oscillating pair;
    pair_b (n_pairs, m, 2): Re, Im of the modal input row (V^{-1} B) of its omega > 0 member;
    pair_c (n_pairs, p, 2): 2 Re, -2 Im of its modal output column (C V), so that a pair
    contributes pair_c[k, o, 0] a + pair_c[k, o, 1] b to output o;
    real_lambda (n_real,) [1/s] < 0, real_b (n_real, m), real_c (n_real, p): real modes;
    condition: 1-norm condition estimate of the eigenvector matrix V (:func:`trackcore.statespace.modal_form`)."""

    pair_lambda: np.ndarray
    pair_b: np.ndarray
    pair_c: np.ndarray
    real_lambda: np.ndarray
    real_b: np.ndarray
    real_c: np.ndarray
    condition: float

    @property
    def n_pairs(self) -> int:
        return self.pair_lambda.shape[0]

    @property
    def n_real(self) -> int:
        return self.real_lambda.size

    @property
    def n_states(self) -> int:
        return 2 * self.n_pairs + self.n_real

    @property
    def n_inputs(self) -> int:
        return self.pair_b.shape[1] if self.n_pairs else self.real_b.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.pair_c.shape[1] if self.n_pairs else self.real_c.shape[1]

    def frequency_response(self, frequencies_hz) -> np.ndarray:
        """G(i omega) [output units per input unit], shape (n_freq, p, m), from the modal
        data alone (for checks against StateSpace.frequency_response)."""
        s = 2j * np.pi * np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        lam = self.pair_lambda[:, 0] + 1j * self.pair_lambda[:, 1]
        b = self.pair_b[..., 0] + 1j * self.pair_b[..., 1]              # (k, m)
        c = 0.5 * (self.pair_c[..., 0] - 1j * self.pair_c[..., 1])      # (k, p): (C V)_k
        g = np.einsum("kp,fk,km->fpm", c, 1.0 / (s[:, None] - lam[None, :]), b)
        g += np.einsum("kp,fk,km->fpm", c.conj(), 1.0 / (s[:, None] - lam.conj()[None, :]), b.conj())
        g += np.einsum("kp,fk,km->fpm", self.real_c, 1.0 / (s[:, None] - self.real_lambda[None, :]), self.real_b)
        return g


def real_modal_form(state_space, *, max_condition: float = 1e10, pair_tolerance: float = 1e-10) -> RealModalForm:
    """The :class:`RealModalForm` of ``state_space`` (a StateSpace: dense A, B, C, D).

    Raises ValueError for non-finite matrices, inconsistent shapes or direct feedthrough
    (D != 0), ArithmeticError for a model that is not asymptotically stable, too close to
    defective (cond(V) > max_condition, the limit ZohStepper applies) or whose complex
    eigenvalues do not pair up into conjugates (relative mismatch > pair_tolerance)."""
    A = np.asarray(state_space.A, dtype=float)
    B = np.asarray(state_space.B, dtype=float)
    C = np.asarray(state_space.C, dtype=float)
    D = np.asarray(state_space.D, dtype=float)
    n = A.shape[0]
    if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or C.ndim != 2 or C.shape[1] != n:
        raise ValueError(f"inconsistent state-space shapes A {A.shape}, B {B.shape}, C {C.shape}")
    if D.size and D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(f"D has shape {D.shape}, expected {(C.shape[0], B.shape[1])}")
    if n == 0 or B.shape[1] == 0 or C.shape[0] == 0:
        raise ValueError("the state-space model needs at least one state, input and output")
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"state-space matrix {name} has non-finite entries")
    if D.size and np.any(D != 0):
        raise ValueError("the state-space model has direct feedthrough (D != 0); a native FMU declares none")

    modal = modal_form(A, B, C, max_condition=max_condition)   # the check ZohStepper applies
    lam, Bm, Cm, condition = modal.eigenvalues, modal.bm, modal.cm, modal.condition

    scale = np.abs(lam)
    used = np.zeros(n, dtype=bool)
    pairs, reals = [], []
    for i in range(n):
        if used[i]:
            continue
        if lam[i].imag == 0.0:
            used[i] = True
            reals.append(i)
            continue
        candidates = [j for j in range(n) if not used[j] and j != i and lam[j].imag * lam[i].imag < 0]
        if not candidates:
            raise ArithmeticError(f"complex eigenvalue {lam[i]:.6g} has no conjugate partner")
        j = min(candidates, key=lambda j: abs(lam[j] - lam[i].conjugate()))
        if abs(lam[j] - lam[i].conjugate()) > pair_tolerance * scale[i]:
            raise ArithmeticError(f"eigenvalues {lam[i]:.6g} and {lam[j]:.6g} are not a conjugate pair")
        used[i] = used[j] = True
        pairs.append(i if lam[i].imag > 0 else j)

    # real modes: the eigenvector is real, so are its input and output weights; V^{-1} B is
    # formed in complex arithmetic, so its imaginary part is round-off up to ~cond(V) eps
    real_tolerance = max(1e-8, 100.0 * condition * np.finfo(float).eps)
    for i in reals:
        for what, w in (("input", Bm[i]), ("output", Cm[:, i])):
            if np.any(np.abs(w.imag) > real_tolerance * max(np.abs(w).max(), np.finfo(float).tiny)):
                raise ArithmeticError(f"real eigenvalue {lam[i].real:.6g} has complex {what} weights")

    p_idx = np.array(pairs, dtype=int)
    r_idx = np.array(reals, dtype=int)
    m, p = B.shape[1], C.shape[0]
    pair_lambda = np.stack([lam[p_idx].real, lam[p_idx].imag], axis=-1).reshape(-1, 2)
    pair_b = np.stack([Bm[p_idx].real, Bm[p_idx].imag], axis=-1).reshape(-1, m, 2)
    cp = Cm[:, p_idx].T                                             # (k, p)
    pair_c = np.stack([2.0 * cp.real, -2.0 * cp.imag], axis=-1).reshape(-1, p, 2)
    return RealModalForm(
        pair_lambda=np.ascontiguousarray(pair_lambda), pair_b=np.ascontiguousarray(pair_b),
        pair_c=np.ascontiguousarray(pair_c), real_lambda=np.ascontiguousarray(lam[r_idx].real),
        real_b=np.ascontiguousarray(Bm[r_idx].real.reshape(-1, m)),
        real_c=np.ascontiguousarray(Cm[:, r_idx].real.T.reshape(-1, p)), condition=condition)
