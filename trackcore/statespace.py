"""First-order state-space models, their exact zero-order-hold stepping, and the
conversion of a (reduced) second-order track model.

    x' = A x + B u,    y = C x + D u

For M q'' + C q' + K q = B_f f with displacement outputs L q, the state is x = (q, q')
and the outputs are (L q, L q'): rail displacements [m] then rail velocities [m/s] under
the loads; u are the wheel forces [N]; D = 0.

    ss = state_space_model(system, f_max=2000.0)     # reduces a large system first
    stepper = ZohStepper(ss); y = stepper.step(u, h) # input held over h [s]

:class:`ZohStepper` is exact for an input held over each step (how FMI masters apply
inputs), in modal coordinates, O(states) per step; the effect of the hold on identified
responses is in ``docs/time_stepping.md``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .parameters import NumericalError, ParameterError
from .linalg import single_blas_thread
from .reduction import ReducedSystem, reduce
from .system import SecondOrderSystem

__all__ = ["StateSpace", "state_space_from_second_order", "state_space_model", "ZohStepper", "DIRECT_MAX_DOFS",
           "ModalForm", "modal_form", "MAX_MODAL_CONDITION"]

#: Systems with at most this many dofs go to the state space without reduction.
DIRECT_MAX_DOFS = 40

#: Largest condition number (1-norm estimate) of the eigenvector matrix accepted for
#: modal stepping: beyond it A is too close to defective for V^{-1} to be trusted.
MAX_MODAL_CONDITION = 1e10


@dataclass(frozen=True)
class ModalForm:
    """A = V diag(eigenvalues) V^{-1} of an asymptotically stable state matrix, with
    ``V^{-1} B`` (``bm``) and ``C V`` (``cm``); ``condition``: the 1-norm condition
    estimate of V."""

    eigenvalues: np.ndarray
    bm: np.ndarray
    cm: np.ndarray
    condition: float


@single_blas_thread
def modal_form(A, B, C, *, max_condition: float = MAX_MODAL_CONDITION) -> ModalForm:
    """The :class:`ModalForm` of (A, B, C); NumericalError if A is too close to defective
    (condition of V above ``max_condition``) or not asymptotically stable.  The
    condition comes from the LU factors that also give V^{-1} B (LAPACK gecon: about a
    tenth of the cost of an SVD of V)."""
    lam, V = np.linalg.eig(A)
    lu, piv = sla.lu_factor(V, check_finite=False)
    gecon = sla.get_lapack_funcs("gecon", (lu,))
    rcond, info = gecon(lu, np.linalg.norm(V, 1), norm="1")
    condition = 1.0 / rcond if info == 0 and rcond > 0 else np.inf
    if not np.isfinite(condition) or condition > max_condition:
        raise NumericalError(f"state matrix is too close to defective for modal stepping (cond(V)={condition:.3g})")
    if np.any(lam.real >= 0):
        raise NumericalError(f"state-space model is not asymptotically stable (max Re(lambda) = "
                             f"{lam.real.max():.6g} 1/s): cannot step it")
    bm = sla.lu_solve((lu, piv), np.asarray(B, dtype=complex), check_finite=False)
    return ModalForm(lam, bm, np.asarray(C) @ V, float(condition))


@dataclass
class StateSpace:
    """Continuous-time state-space model (dense). A (n,n), B (n,m), C (p,n), D (p,m)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    input_names: tuple[str, ...] = ("wheel_force",)
    output_names: tuple[str, ...] = ("rail_displacement", "rail_velocity")
    info: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @single_blas_thread
    def poles(self) -> np.ndarray:
        """Eigenvalues of A [rad/s]."""
        return np.linalg.eigvals(self.A)

    @single_blas_thread
    def frequency_response(self, frequencies_hz) -> np.ndarray:
        """G(i omega) = C (i omega I - A)^{-1} B + D, shape (n_freq, p, m)."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        lam, V = np.linalg.eig(self.A)
        Bm = np.linalg.solve(V, self.B)
        Cm = self.C @ V
        s = 2j * np.pi * f
        return np.einsum("pk,fk,km->fpm", Cm, 1.0 / (s[:, None] - lam[None, :]), Bm) + self.D[None]


def state_space_from_second_order(mass, damping, stiffness, input_matrix, output_matrix,
                                  input_names=("wheel_force",), output_names=("rail_displacement",),
                                  info=None) -> StateSpace:
    """State space of M q'' + C q' + K q = B u with outputs (L q, L q') (dense matrices,
    for small or reduced systems).  Output names get a ``_velocity`` twin:
    ``rail_displacement`` -> ``rail_velocity``."""
    M = np.asarray(mass.toarray() if hasattr(mass, "toarray") else mass, dtype=float)
    Cd = np.asarray(damping.toarray() if hasattr(damping, "toarray") else damping, dtype=float)
    K = np.asarray(stiffness.toarray() if hasattr(stiffness, "toarray") else stiffness, dtype=float)
    Bf = np.asarray(input_matrix, dtype=float).reshape(M.shape[0], -1)
    L = np.asarray(output_matrix, dtype=float).reshape(-1, M.shape[0])
    n, m, p = M.shape[0], Bf.shape[1], L.shape[0]
    Minv = sla.cho_solve(sla.cho_factor(M), np.eye(n))
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ Cd]])
    B = np.vstack([np.zeros((n, m)), Minv @ Bf])
    C = np.block([[L, np.zeros((p, n))], [np.zeros((p, n)), L]])
    vel = tuple(o.replace("displacement", "velocity") for o in output_names)
    return StateSpace(A, B, C, np.zeros((2 * p, m)), tuple(input_names), tuple(output_names) + vel,
                      dict(info or {}))


class ZohStepper:
    """Exact zero-order-hold time stepping of a :class:`StateSpace` in modal coordinates.

    ``step(u, h)`` holds input u [N] over h [s] and returns the outputs at the end of the
    step.  The state (complex modal coordinates) can be read and restored exactly with
    :meth:`get_state` / :meth:`set_state` (plain lists of floats, JSON-compatible)."""

    @single_blas_thread
    def __init__(self, ss: StateSpace, *, max_condition: float = MAX_MODAL_CONDITION):
        modal = modal_form(ss.A, ss.B, ss.C, max_condition=max_condition)
        self.ss = ss
        self.eigenvalues = modal.eigenvalues
        self._Bm = modal.bm
        self._Cm = modal.cm
        self._D = ss.D
        self._has_feedthrough = bool(np.any(ss.D != 0))
        self._h = None
        self._gamma_vec = None
        self.z = np.zeros(self.eigenvalues.size, dtype=complex)

    @property
    def n_states(self) -> int:
        return self.eigenvalues.size

    def _coefficients(self, h: float):
        if h != self._h:
            lh = self.eigenvalues * h
            self._phi = np.exp(lh)
            self._gamma = (np.expm1(lh) / self.eigenvalues)[:, None] * self._Bm
            # one input: a vector, so that a step is a few elementwise operations
            self._gamma_vec = np.ascontiguousarray(self._gamma[:, 0]) if self._gamma.shape[1] == 1 else None
            self._h = h
        return self._phi, self._gamma

    def reset(self) -> None:
        """State to rest (zero displacement and velocity)."""
        self.z = np.zeros_like(self.z)

    def outputs(self, u=None) -> np.ndarray:
        """Outputs y = C x + D u [m, m/s] at the current state."""
        y = (self._Cm @ self.z).real
        if u is not None:
            y = y + self._D @ np.atleast_1d(u)
        return y

    def step(self, u, h: float) -> np.ndarray:
        """Advance by h [s] with input(s) u [N] held; return the outputs at t + h."""
        if h != self._h:
            self._coefficients(h)
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.size != self._Bm.shape[1]:
            raise ValueError(f"expected {self._Bm.shape[1]} input(s), got {u.size}")
        z = self._phi * self.z
        if self._gamma_vec is not None:
            z += self._gamma_vec * u[0]
        else:
            z += self._gamma @ u
        self.z = z
        y = (self._Cm @ z).real
        if self._has_feedthrough:
            y = y + self._D @ u
        return y

    def try_step(self, u, h: float) -> list[float] | None:
        """As :meth:`step`, for the FMU's step path: ``u`` a list of floats, outputs
        returned as a list of floats; when an output would not be finite the state is
        left unchanged and None returned."""
        if h != self._h:
            self._coefficients(h)
        if self._gamma_vec is not None:
            z = self._phi * self.z
            z += self._gamma_vec * u[0]
        else:
            z = self._phi * self.z + self._gamma @ np.asarray(u, dtype=float)
        y = (self._Cm @ z).real
        if self._has_feedthrough:
            y = y + self._D @ np.asarray(u, dtype=float)
        out = y.tolist()
        for v in out:
            if v - v != 0.0:                     # inf or NaN
                return None
        self.z = z
        return out

    def get_state(self) -> list[float]:
        """State as a flat list of floats (real and imaginary parts)."""
        return np.concatenate([self.z.real, self.z.imag]).tolist()

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state`."""
        a = np.asarray(state, dtype=float)
        if a.shape != (2 * self.z.size,):
            raise ValueError(f"state has {a.size} values, expected {2 * self.z.size}")
        self.z = a[: self.z.size] + 1j * a[self.z.size:]


@single_blas_thread
def state_space_model(system: SecondOrderSystem, *, f_max: float = 2000.0, tolerance: float = 0.01,
                      strategy: str = "krylov", direct_max_dofs: int = DIRECT_MAX_DOFS,
                      **reduce_options) -> StateSpace:
    """The state-space model the FMUs step: x = (q_r, q_r'), input the wheel force(s)
    [N], outputs the rail displacement(s) [m] then velocity(ies) [m/s].

    Systems with at most ``direct_max_dofs`` dofs (Model 1) and
    :class:`~trackcore.reduction.ReducedSystem` objects are converted directly; larger
    ones are reduced first by :func:`trackcore.reduction.reduce` with ``strategy``
    (``f_max`` [Hz], ``tolerance`` and ``reduce_options`` passed on).  The system must be viscous: a
    hysteretic (loss-factor) stiffness has no causal time-domain form, so it raises
    :class:`ParameterError`.  ``info``: n_dofs_full, n_states, build_time_s, method,
    f_max, tolerance, max_error_estimate, max_pole_real_part [1/s] (< 0), and the
    reduction's own facts."""
    t_start = time.perf_counter()
    system.require_time_domain("a state-space model")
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
        reduced = reduce(system, strategy=strategy, f_max=f_max, tolerance=tolerance, **reduce_options)
        info = dict(reduced.info)
    if "model" in system.info:
        info["model"] = system.info["model"]
    ss = state_space_from_second_order(reduced.mass, reduced.damping, reduced.stiffness, reduced.input_matrix,
                                       reduced.output_matrix, input_names=system.input_names,
                                       output_names=system.output_names, info=info)
    poles = ss.poles()
    info["max_pole_real_part"] = float(poles.real.max())
    if not poles.real.max() < 0:
        raise NumericalError(f"state-space model has a pole with Re >= 0 ({poles.real.max():.3g} 1/s): "
                              "an undamped mode is excited by the input")
    info["n_states"] = ss.n_states
    info["build_time_s"] = time.perf_counter() - t_start
    ss.info = info
    return ss
