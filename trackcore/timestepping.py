"""Time-domain responses: the independent Newmark reference for the full sparse
model, and a driver for the exact zero-order-hold stepper of a state-space model.

    y = newmark_response(system, force, h, substeps=4)    # full model, from rest
    y = zoh_response(state_space, force, h)               # exact for a held force

:class:`NewmarkIntegrator` is average-acceleration Newmark (the trapezoidal rule, second
order, unconditionally stable) on M, C, K with one sparse LU per step size: no
reduction, no eigenvectors, so it checks the reduced models and the stepper
independently.  Its accuracy, the effect of the zero-order hold near 2 kHz and how to
choose h: ``docs/time_stepping.md``.
"""
from __future__ import annotations

from functools import partial
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .parameters import ParameterError
from .linalg import sparse_lu
from .statespace import StateSpace, ZohStepper
from .system import SecondOrderSystem

__all__ = ["NewmarkIntegrator", "TimeResponse", "newmark_response", "zoh_response", "richardson"]


class TimeResponse(NamedTuple):
    """Sampled response: time [s] (n + 1,), displacement [m] and velocity [m/s]
    (n + 1, n_outputs) at the system's outputs (row 0: the initial state)."""

    time: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray


def _check_step(h):
    if not (np.isfinite(h) and h > 0):
        raise ParameterError(f"time step h must be positive and finite [s], got {h!r}")
    return float(h)


class NewmarkIntegrator:
    """Average-acceleration Newmark (trapezoidal) stepping of the full sparse system
    (see the module docstring).  State: dofs q [m, rad] and their rates v [m/s, rad/s],
    at rest initially.  One sparse LU of K + (2/h) C + (4/h^2) M per step size h
    (cached).  The system must be viscous (ParameterError otherwise)."""

    def __init__(self, system: SecondOrderSystem, *, factorize=None):
        system.require_time_domain("time integration")
        if not system.is_viscous:
            raise ParameterError(
                "hysteretic_stiffness is set (a loss factor > 0): time integration accepts viscous damping "
                "only; give railpad_damping / ballast_damping in N s/m and rail_loss_factor=0")
        self.system = system
        self._M = system.mass.tocsr()
        self._C = system.damping.tocsr()
        self._K = system.stiffness.tocsr()
        self._B = system.input_matrix
        self._L = system.output_matrix
        self._factorize = factorize or partial(sparse_lu, ordering=system.lu_ordering)
        self._solvers: dict[float, object] = {}
        self.q = np.zeros(system.n_dofs)
        self.v = np.zeros(system.n_dofs)

    def _solver(self, h):
        if h not in self._solvers:
            if len(self._solvers) > 4:
                self._solvers.pop(next(iter(self._solvers)))
            s = self._K + (2.0 / h) * self._C + (4.0 / h**2) * self._M
            self._solvers[h] = self._factorize(sp.csc_matrix(s))
        return self._solvers[h]

    def reset(self) -> None:
        """Back to rest (q = v = 0)."""
        self.q[:] = 0.0
        self.v[:] = 0.0

    def outputs(self) -> np.ndarray:
        """(L q, L v): output displacements [m] then velocities [m/s]."""
        return np.concatenate([self._L @ self.q, self._L @ self.v])

    def step(self, mean_force, h: float) -> np.ndarray:
        """Advance by h [s] with the mean input force(s) [N] over the step; return
        the outputs at the end of the step."""
        h = _check_step(h)
        u = np.atleast_1d(np.asarray(mean_force, dtype=float))
        rhs = (4.0 / h) * (self._M @ self.v) - 2.0 * (self._K @ self.q) + 2.0 * (self._B @ u)
        dq = np.asarray(self._solver(h)(rhs)).ravel()
        self.q = self.q + dq
        self.v = 2.0 * dq / h - self.v
        return self.outputs()


def newmark_response(system: SecondOrderSystem, force, h: float, *, substeps: int = 1,
                     interpolation: str = "hold") -> TimeResponse:
    """Response of the full system, from rest, to a sampled force with Newmark.

    force [N]: shape (n_steps,) or (n_steps, n_inputs).  ``interpolation="hold"``:
    force[k] is held over (k h, (k + 1) h) (zero-order hold, as an FMI master applies
    it); ``"linear"``: force[k] is the value at t = k h, linear in between (then the
    last sample only ends the last interval: n_steps = len(force) - 1).  Each interval
    h [s] is split into ``substeps`` Newmark steps.  Returns the outputs at the
    interval ends (:class:`TimeResponse`)."""
    h = _check_step(h)
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps must be an integer >= 1, got {substeps!r}")
    if interpolation not in ("hold", "linear"):
        raise ParameterError(f"interpolation must be 'hold' or 'linear', got {interpolation!r}")
    substeps = int(substeps)
    u = np.asarray(force, dtype=float)
    u = u.reshape(u.shape[0], -1)
    if not np.all(np.isfinite(u)):
        raise ParameterError("force contains NaN or infinite values")
    n_steps = u.shape[0] - (1 if interpolation == "linear" else 0)
    integ = NewmarkIntegrator(system)
    p = system.output_matrix.shape[0]
    y = np.empty((n_steps + 1, 2 * p))
    y[0] = integ.outputs()
    hs = h / substeps
    frac = (np.arange(substeps) + 0.5) / substeps
    for k in range(n_steps):
        if interpolation == "hold":
            for _ in range(substeps):
                integ.step(u[k], hs)
        else:
            for a in frac:
                integ.step(u[k] + a * (u[k + 1] - u[k]), hs)
        y[k + 1] = integ.outputs()
    return TimeResponse(h * np.arange(n_steps + 1), y[:, :p], y[:, p:])


def zoh_response(model: StateSpace | ZohStepper, force, h: float) -> TimeResponse:
    """Response of a state-space model (from rest, or from a stepper's current state)
    to force[k] [N] held over (k h, (k + 1) h), stepped exactly with
    :class:`~trackcore.statespace.ZohStepper`.  Outputs are split into the first half
    (displacements [m]) and the second half (velocities [m/s])."""
    h = _check_step(h)
    stepper = model if isinstance(model, ZohStepper) else ZohStepper(model)
    u = np.asarray(force, dtype=float)
    u = u.reshape(u.shape[0], -1)
    y0 = stepper.outputs()
    y = np.empty((u.shape[0] + 1, y0.size))
    y[0] = y0
    for k in range(u.shape[0]):
        y[k + 1] = stepper.step(u[k], h)
    p = y0.size // 2
    return TimeResponse(h * np.arange(u.shape[0] + 1), y[:, :p], y[:, p:])


def richardson(coarse: np.ndarray, fine: np.ndarray, order: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Richardson extrapolation of two results of a method of ``order`` run with steps
    h and h/2 (same sample times): returns (extrapolated, error estimate of ``fine``)."""
    c = np.asarray(coarse)
    f = np.asarray(fine)
    err = (f - c) / (2**order - 1)
    return f + err, err
