"""The stepping core of the wheel-rail interaction: wheel (and optional suspension),
non-linear Hertz contact, irregularity and track integrated together (monolithic),
implicit in the contact force.

One step of length h from t_k to t_{k+1}:

* the linear parts -- the track and the vehicle -- are advanced exactly for inputs that
  vary linearly over the step (first-order hold): the contact force(s) from F_k to the
  unknown F_{k+1}, the external forces from their values at both ends;
* so their displacements at the contact at t_{k+1} are affine in F_{k+1}:
  u_rail = a_r + S_r F_{k+1}, z_wheel = a_w + S_w F_{k+1};
* the contact law at t_{k+1} is then one scalar equation per contact,
  F = C_H max(delta, 0)^(3/2) with delta = (a_w - a_r + r_{k+1}) - (S_r - S_w) F,
  solved by Newton's method on delta (monotone and convex, so it converges from above
  without safeguards); a wheelset's two contacts are coupled through the track and the
  wheelset and solved by Gauss-Seidel sweeps of the scalar solve.

Track parts: :class:`ModalTrack` (the reduced state space in its modal coordinates,
exact first-order-hold coefficients), :class:`NewmarkTrack` (the full sparse FE model,
average-acceleration Newmark with the contact force's mean over the step, the
verification reference) and :class:`RigidTrack`.  The vehicle is stepped exactly by the
matrix exponential (:class:`VehicleStepper`).

:class:`InteractionStepper` holds all of it and advances by a communication step h
with the vehicle force on the wheel as input (held or linearly interpolated over the
step), sub-stepping internally at ``max_step``; its state can be read and restored
(:meth:`InteractionStepper.get_state`).  Derivations: ``docs/interaction.md``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from scipy.linalg import blas as _scipy_blas

from ..linalg import sparse_lu
from ..parameters import ParameterError
from ..statespace import modal_form
from .contact import linearised_stiffness, static_compression
from .vehicle import Vehicle, VehicleModel

__all__ = ["foh_coefficients", "ModalDecomposition", "modal_decomposition", "ModalTrack", "NewmarkTrack", "RigidTrack", "VehicleStepper",
           "InteractionStepper", "solve_contact", "check_time_step", "STEPS_PER_HERTZ_PERIOD"]

_blas = (_scipy_blas.zaxpy, _scipy_blas.zdotu)

#: The internal step must be at most the period of the wheel on the linearised Hertz
#: spring divided by this (see :func:`check_time_step` and ``docs/interaction.md``).
STEPS_PER_HERTZ_PERIOD = 50


def foh_coefficients(eigenvalues, h: float):
    """(phi, g0, g1) of z' = lambda z + u(t) over a step h [s] with u linear from u_k to
    u_{k+1}: z_{k+1} = phi z_k + g0 u_k + g1 (u_{k+1} - u_k), phi = e^{lambda h},
    g0 = (e^{lambda h} - 1)/lambda, g1 = (e^{lambda h} - 1 - lambda h)/(lambda^2 h)
    (series near lambda h = 0)."""
    lam = np.asarray(eigenvalues)
    x = lam * h
    small = np.abs(x) < 1e-2
    xs = np.where(small, 1.0, x)
    em1 = np.expm1(xs)
    r0 = em1 / xs
    r1 = (em1 - xs) / (xs * xs)
    s0 = 1 + x * (1 / 2 + x * (1 / 6 + x * (1 / 24 + x * (1 / 120 + x / 720))))
    s1 = 1 / 2 + x * (1 / 6 + x * (1 / 24 + x * (1 / 120 + x * (1 / 720 + x / 5040))))
    return np.exp(x), h * np.where(small, s0, r0), h * np.where(small, s1, r1)


class _Cache(dict):
    """Per-step-size coefficients, a few at a time."""

    def put(self, key, value):
        if len(self) >= 8:
            self.pop(next(iter(self)))
        self[key] = value
        return value


class ModalDecomposition(NamedTuple):
    """A = V diag(eigenvalues) V^{-1} of a real state space, one mode of each conjugate
    pair kept: ``eigenvalues``, V^{-1} B (``bm``) and the displacement and velocity
    output rows C V (``cd``, ``cv``, doubled for the pairs); outputs are Re(cd z)."""

    eigenvalues: np.ndarray
    bm: np.ndarray
    cd: np.ndarray
    cv: np.ndarray
    n_states: int


def modal_decomposition(ss) -> ModalDecomposition:
    """The :class:`ModalDecomposition` of a track state space (x = (q, q'), one
    displacement and one velocity output per input); NumericalError (an ArithmeticError)
    if A is too close to defective or not asymptotically stable."""
    p = ss.C.shape[0] // 2
    if p != ss.B.shape[1]:
        raise ValueError(f"expected one displacement output per input, got {p} for {ss.B.shape[1]}")
    modal = modal_form(ss.A, ss.B, ss.C)
    lam, bm, cm = modal.eigenvalues, modal.bm, modal.cm
    # A is real: its complex eigenvalues come in conjugate pairs (LAPACK returns them
    # exactly conjugate, with conjugate eigenvectors), and for real inputs the two modal
    # coordinates of a pair stay conjugate.  Keep one of each pair, doubled in the
    # outputs (Re(c z) + Re(conj(c) conj(z)) = 2 Re(c z)): half the work per step.
    upper = lam.imag > 0
    real = lam.imag == 0
    if np.count_nonzero(lam.imag < 0) != np.count_nonzero(upper):
        raise ArithmeticError("eigenvalues of the real state matrix are not in conjugate pairs")
    keep = upper | real
    weight = np.where(upper[keep], 2.0, 1.0)
    return ModalDecomposition(lam[keep], bm[keep], cm[:p, keep] * weight, cm[p:, keep] * weight, lam.size)


class ModalTrack:
    """A reduced track (:class:`trackcore.statespace.StateSpace`, x = (q_r, q_r'),
    outputs rail displacements then velocities) stepped exactly in its modal
    coordinates z = V^{-1} x for force inputs linear over each step.  Give the state
    space, or its :func:`modal_decomposition` (computed once per track and shared)."""

    def __init__(self, ss=None, *, modal: ModalDecomposition | None = None):
        modal = modal if modal is not None else modal_decomposition(ss)
        self.eigenvalues = modal.eigenvalues
        self.n_states = modal.n_states               # of the state space (pairs counted twice)
        self.n_contacts = modal.bm.shape[1]
        self._bm, self._cd, self._cv = modal.bm, modal.cd, modal.cv
        self.z = np.zeros(self.eigenvalues.size, dtype=complex)
        self._cache = _Cache()
        self._pending = None

    def _coefficients(self, h):
        c = self._cache.get(h)
        if c is None:
            phi, g0, g1 = foh_coefficients(self.eigenvalues, h)
            G1 = g1[:, None] * self._bm
            GD = g0[:, None] * self._bm - G1
            both = np.ascontiguousarray(np.hstack([GD, G1]))      # one product per step
            cphi = self._cd * phi[None, :]
            c = self._cache.put(h, (phi, both, cphi, (self._cd @ GD).real, (self._cd @ G1).real))
        return c

    def fast_coefficients(self, h):
        """Per contact i: contiguous complex vectors (phi, gd_i, g1_i, cd_i) and the
        real sensitivities sd, s1 (lists of lists) for the BLAS loop of
        :meth:`InteractionStepper._fast_steps`."""
        key = ("fast", h)
        c = self._cache.get(key)
        if c is None:
            phi, g0, g1 = foh_coefficients(self.eigenvalues, h)
            col = lambda a: [np.ascontiguousarray(a[:, i]) for i in range(a.shape[1])]  # noqa: E731
            G1 = g1[:, None] * self._bm
            GD = g0[:, None] * self._bm - G1
            c = self._cache.put(key, (np.ascontiguousarray(phi), col(GD), col(G1),
                                      [np.ascontiguousarray(r) for r in self._cd],
                                      (self._cd @ GD).real.tolist(), (self._cd @ G1).real.tolist()))
        return c

    def set_static(self, forces) -> None:
        """Static equilibrium under constant forces [N]: z = -V^{-1} B F / lambda."""
        f = np.asarray(forces, dtype=float).reshape(self.n_contacts)
        self.z = -(self._bm @ f) / self.eigenvalues

    def begin(self, h, f_start):
        """Rail displacements at t + h [m] for a zero end force, and their sensitivity to
        the end force [m/N] (forces linear over the step from ``f_start``)."""
        phi, both, cphi, sd, s1 = self._coefficients(h)
        self._pending = (phi, both, f_start)
        return (cphi @ self.z).real + sd @ f_start, s1

    def commit(self, f_end) -> None:
        phi, both, f_start = self._pending
        self.z = phi * self.z + both @ np.concatenate([f_start, f_end]).astype(complex)

    def displacement(self) -> np.ndarray:
        """Rail displacements at the contacts [m]."""
        return (self._cd @ self.z).real

    def velocity(self) -> np.ndarray:
        """Rail velocities at the contacts [m/s]."""
        return (self._cv @ self.z).real

    def get_state(self) -> list[float]:
        return np.concatenate([self.z.real, self.z.imag]).tolist()

    def set_state(self, values) -> None:
        a = np.asarray(values, dtype=float)
        m = self.z.size
        self.z = a[:m] + 1j * a[m:]

    @property
    def state_size(self) -> int:
        return 2 * self.z.size


class RigidTrack:
    """A rigid rail: zero displacement under any force (for closed-form checks)."""

    n_states = 0
    state_size = 0

    def __init__(self, n_contacts: int = 1):
        self.n_contacts = int(n_contacts)
        self._zero = np.zeros(self.n_contacts)
        self._s = np.zeros((self.n_contacts, self.n_contacts))

    def set_static(self, forces) -> None:
        pass

    def begin(self, h, f_start):
        return self._zero.copy(), self._s

    def commit(self, f_end) -> None:
        pass

    def displacement(self):
        return self._zero.copy()

    def velocity(self):
        return self._zero.copy()

    def get_state(self):
        return []

    def set_state(self, values) -> None:
        pass


class NewmarkTrack:
    """The full sparse FE track (:class:`trackcore.system.SecondOrderSystem`, viscous)
    stepped by average-acceleration Newmark with the mean force over the step
    ((F_k + F_{k+1}) / 2): S dq = (4/h) M v - 2 K q + B (F_k + F_{k+1}),
    S = K + (2/h) C + (4/h^2) M, one sparse LU and S^{-1} B per step size."""

    def __init__(self, system):
        system.require_time_domain("the Newmark reference")
        if not system.is_viscous:
            raise ParameterError("the Newmark reference accepts viscous damping only (no loss factor)")
        self._M = system.mass.tocsr()
        self._C = system.damping.tocsr()
        self._K = system.stiffness.tocsr()
        self._ordering = system.lu_ordering
        self._B = np.asarray(system.input_matrix, dtype=float)
        self._L = np.asarray(system.output_matrix, dtype=float)
        self.n_contacts = self._B.shape[1]
        self.n_states = 2 * system.n_dofs
        self.q = np.zeros(system.n_dofs)
        self.v = np.zeros(system.n_dofs)
        self._cache = _Cache()
        self._pending = None

    @property
    def state_size(self) -> int:
        return self.n_states

    def _factor(self, h):
        c = self._cache.get(h)
        if c is None:
            solve = sparse_lu(self._K + (2.0 / h) * self._C + (4.0 / h**2) * self._M, ordering=self._ordering)
            x = solve(self._B)
            c = self._cache.put(h, (solve, x, self._L @ x))
        return c

    def set_static(self, forces) -> None:
        f = np.asarray(forces, dtype=float).reshape(self.n_contacts)
        self.q = sparse_lu(self._K, ordering=self._ordering)(self._B @ f)
        self.v = np.zeros_like(self.q)

    def begin(self, h, f_start):
        solve, x, lx = self._factor(h)
        rhs = (4.0 / h) * (self._M @ self.v) - 2.0 * (self._K @ self.q) + self._B @ f_start
        dq0 = solve(rhs)
        self._pending = (dq0, x, h)
        return self._L @ (self.q + dq0), lx

    def commit(self, f_end) -> None:
        dq0, x, h = self._pending
        dq = dq0 + x @ f_end
        self.q = self.q + dq
        self.v = 2.0 * dq / h - self.v

    def displacement(self):
        return self._L @ self.q

    def velocity(self):
        return self._L @ self.v

    def get_state(self):
        return np.concatenate([self.q, self.v]).tolist()

    def set_state(self, values) -> None:
        a = np.asarray(values, dtype=float)
        n = self.q.size
        self.q, self.v = a[:n].copy(), a[n:].copy()


class VehicleStepper:
    """Exact stepping of the linear :class:`~trackcore.interaction.vehicle.VehicleModel`
    for inputs linear over each step (matrix exponential of the augmented system)."""

    def __init__(self, model: VehicleModel):
        self.model = model
        self._A, self._Bu = model.state_matrices()
        self.n_wheels = model.n_wheels
        self._nq = model.n_dofs
        self.x = np.zeros(2 * self._nq)
        self._cache = _Cache()
        self._pending = None

    def _coefficients(self, h):
        c = self._cache.get(h)
        if c is None:
            n, m = self._A.shape[0], self._Bu.shape[1]
            big = np.zeros((n + 2 * m, n + 2 * m))
            big[:n, :n] = self._A * h
            big[:n, n:n + m] = self._Bu * h
            big[n:n + m, n + m:] = np.eye(m)
            e = sla.expm(big)
            phi, g0, g1 = e[:n, :n], e[:n, n:n + m], e[:n, n + m:]
            w = self.n_wheels
            c = self._cache.put(h, (phi, g0 - g1, g1[:, w:], g1[:, :w], g1[:w, :w]))
        return c

    def fast_coefficients(self, h):
        """(Phi, gd_c, g1_c, g0_e, g1_e) as lists of lists: the state transition, the
        contact-force columns of G_0 - G_1 and G_1, and the other inputs' columns of G_0
        and G_1 (for :meth:`InteractionStepper._fast_steps`)."""
        key = ("fast", h)
        c = self._cache.get(key)
        if c is None:
            phi, gd, g1_ext, g1_c, _ = self._coefficients(h)
            w = self.n_wheels
            g0 = gd + np.hstack([g1_c, g1_ext])
            c = self._cache.put(key, (phi.tolist(), gd[:, :w].tolist(), g1_c.tolist(), g0[:, w:].tolist(),
                                      g1_ext.tolist()))
        return c

    def set_static(self, wheel_displacement, sprung_force) -> None:
        self.x = self.model.static_state(wheel_displacement, sprung_force)

    def begin(self, h, f_start, ext_start, ext_end):
        """Wheel displacements at t + h [m] for a zero end contact force, and their
        sensitivity to it [m/N]; ``ext_*``: the other inputs at both ends [N]."""
        phi, gd, g1_ext, g1_c, s_w = self._coefficients(h)
        u0 = np.concatenate([f_start, ext_start])
        x_free = phi @ self.x + gd @ u0 + g1_ext @ ext_end
        self._pending = (x_free, g1_c)
        return x_free[: self.n_wheels], s_w

    def commit(self, f_end) -> None:
        x_free, g1_c = self._pending
        self.x = x_free + g1_c @ f_end

    def wheel_displacement(self):
        return self.x[: self.n_wheels].copy()

    def wheel_velocity(self):
        return self.x[self._nq: self._nq + self.n_wheels].copy()

    def get_state(self):
        return self.x.tolist()

    def set_state(self, values) -> None:
        self.x = np.asarray(values, dtype=float).copy()

    @property
    def state_size(self) -> int:
        return self.x.size


def _solve_one(d0: float, g: float, c: float, guess: float) -> float:
    """Compression delta >= 0 [m] solving delta + g c delta^1.5 = d0 (d0 > 0, g c > 0):
    Newton from above (the residual is increasing and convex)."""
    gc = g * c
    x = guess if 0.0 < guess < d0 else d0
    tol = 1e-14 * d0
    for _ in range(100):
        s = math.sqrt(x)
        xn = x - (x + gc * x * s - d0) / (1.0 + 1.5 * gc * s)
        if xn > d0:
            xn = d0
        elif xn <= 0.0:
            xn = 0.5 * x
        if abs(xn - x) <= tol:
            return xn
        x = xn
    raise ArithmeticError(f"contact Newton iteration did not converge (d0={d0!r}, g={g!r})")


def solve_contact(d0, g, constant: float, guess=None):
    """Contact forces F [N] and compressions delta [m] at the end of a step:
    F = C_H max(delta, 0)^1.5 with delta = d0 - g F (``d0`` [m], ``g`` [m/N] matrix,
    positive diagonal).  A separated contact has F = 0 and delta = d0 - g F < 0."""
    d0 = np.asarray(d0, dtype=float)
    n = d0.size
    f = np.zeros(n)
    delta = d0.copy()
    guess = d0 if guess is None else guess
    if n == 1:
        gg = float(g[0, 0])
        if not gg > 0:
            raise ArithmeticError(f"step compliance must be positive, got {gg!r} m/N")
        if d0[0] > 0.0:
            x = _solve_one(float(d0[0]), gg, constant, float(guess[0]))
            f[0] = constant * x * math.sqrt(x)
            delta[0] = x
        return f, delta
    g = np.asarray(g, dtype=float)
    if not np.all(np.diag(g) > 0):
        raise ArithmeticError(f"step compliances must be positive, got {np.diag(g)!r} m/N")
    gl = g.tolist()
    d = d0.tolist()
    gs = [float(x) for x in guess]
    ff = [constant * x * math.sqrt(x) if x > 0.0 else 0.0 for x in gs]   # start from the guess
    dd = list(d)
    scale = 1e-13 * max(abs(constant) * max(max(d), 0.0) ** 1.5, 1.0)
    for _ in range(200):
        change = 0.0
        for i in range(n):
            row = gl[i]
            di = d[i] - sum(row[j] * ff[j] for j in range(n) if j != i)
            if di > 0.0:
                x = _solve_one(di, row[i], constant, gs[i] if 0.0 < gs[i] < di else di)
                fi = constant * x * math.sqrt(x)
                gs[i] = x
            else:
                x, fi = di, 0.0
            change = max(change, abs(fi - ff[i]))
            ff[i], dd[i] = fi, x
        if change <= scale:
            return np.array(ff), np.array(dd)
    raise ArithmeticError("coupled contact iteration did not converge")


def check_time_step(time_step, wheel_mass: float, stiffness: float) -> float:
    """``time_step`` [s] if it resolves the contact: at most T_H /
    :data:`STEPS_PER_HERTZ_PERIOD`, T_H = 2 pi sqrt(m_w / k_H) the period of the wheel
    mass m_w [kg] on the linearised Hertz spring k_H [N/m]; ParameterError otherwise."""
    try:
        h = float(time_step)
    except (TypeError, ValueError):
        raise ParameterError(f"time_step must be a real number [s], got {time_step!r}") from None
    if isinstance(time_step, bool) or not (math.isfinite(h) and h > 0):
        raise ParameterError(f"time_step must be positive and finite [s], got {time_step!r}")
    period = 2.0 * math.pi * math.sqrt(wheel_mass / stiffness)
    limit = period / STEPS_PER_HERTZ_PERIOD
    if h > limit:
        raise ParameterError(
            f"time_step={h!r} s is too large for the contact: the wheel ({wheel_mass:g} kg) on the linearised "
            f"Hertz spring ({stiffness:.3g} N/m) has a period of {period:.3g} s; use time_step <= {limit:.3g} s")
    return h


class InteractionStepper:
    """Wheel(s) + Hertz contact(s) + irregularity + track, advanced together.

    track: a :class:`ModalTrack`, :class:`NewmarkTrack` or :class:`RigidTrack` with one
    input per contact (1: a wheel on a half track; 2: a wheelset, left and right);
    vehicle: :class:`~trackcore.interaction.vehicle.Vehicle`; hertz_constant [N/m^1.5];
    irregularities: one callable r(distance [m]) -> [m] per contact (or None);
    speed [m/s]; max_step [s]: the internal step (checked by :func:`check_time_step`);
    contact_spacing [m]: distance of a wheelset's two contacts.

    It starts at static equilibrium under the static wheel load W on every contact
    (contact force W, track deflected by it, wheel at u_rail + (W/C_H)^(2/3) - r(0)).
    The vehicle force on the wheel [N, down] is the input of :meth:`advance`; by default
    it is W without a suspension (the static load goes through it) and 0 with one (W then
    acts on the sprung mass).  ``fast``: step a modal track with the unrolled BLAS loops
    (default; False: the generic loop, same arithmetic)."""

    fast = True

    def __init__(self, track, vehicle: Vehicle, hertz_constant: float, irregularities=None, *, speed: float,
                 max_step: float, contact_spacing: float | None = None, start_distance: float = 0.0):
        self.track = track
        self.vehicle = vehicle
        self.n_contacts = int(track.n_contacts)
        self.hertz_constant = float(hertz_constant)
        if not (math.isfinite(speed) and speed > 0):
            raise ParameterError(f"speed must be positive and finite [m/s], got {speed!r}")
        self.speed = float(speed)
        self.start_distance = float(start_distance)
        irr = list(irregularities) if irregularities is not None else [None] * self.n_contacts
        if len(irr) != self.n_contacts:
            raise ValueError(f"{len(irr)} irregularities for {self.n_contacts} contacts")
        self.irregularities = irr
        w = vehicle.static_wheel_load
        self.static_stiffness = linearised_stiffness(w, self.hertz_constant)
        self.max_step = check_time_step(max_step, vehicle.wheel_mass, self.static_stiffness)
        self._vehicle = VehicleStepper(vehicle.model(self.n_contacts, contact_spacing))
        self._sprung = np.full(self.n_contacts, w) if vehicle.has_suspension else np.zeros(0)
        self.default_wheel_force = np.zeros(self.n_contacts) if vehicle.has_suspension else np.full(self.n_contacts, w)
        self.reset()

    # ------------------------------------------------------------------ state
    def builtin_irregularity(self, distance) -> np.ndarray:
        """Built-in irregularity [m] per contact at ``distance`` [m], shape (n_contacts, ...)."""
        s = np.asarray(distance, dtype=float)
        return np.array([np.zeros_like(s) if r is None else np.asarray(r(s), dtype=float) * np.ones_like(s)
                         for r in self.irregularities])

    def reset(self) -> None:
        """Back to static equilibrium at t = 0."""
        w = self.vehicle.static_wheel_load
        f0 = np.full(self.n_contacts, w)
        self.track.set_static(f0)
        self.time = 0.0
        self.r = self.builtin_irregularity(self.start_distance).reshape(self.n_contacts)
        self.delta = np.full(self.n_contacts, static_compression(w, self.hertz_constant))
        zw = self.track.displacement() + self.delta - self.r
        self._vehicle.set_static(zw, self._sprung)
        self.force = f0
        self.wheel_force = self.default_wheel_force.copy()

    @property
    def distance(self) -> float:
        """Distance travelled [m]."""
        return self.start_distance + self.speed * self.time

    def outputs(self) -> dict:
        """Current contact_force [N], compression [m], wheel_displacement [m],
        wheel_velocity [m/s], rail_displacement [m], rail_velocity [m/s] and
        irregularity [m], one value per contact."""
        return dict(contact_force=self.force.copy(), compression=self.delta.copy(),
                    wheel_displacement=self._vehicle.wheel_displacement(),
                    wheel_velocity=self._vehicle.wheel_velocity(),
                    rail_displacement=self.track.displacement(), rail_velocity=self.track.velocity(),
                    irregularity=self.r.copy())

    def get_state(self) -> list[float]:
        """The whole state as a flat list of floats (time, contact forces, compressions,
        irregularity, last wheel force, vehicle, track)."""
        return ([self.time] + self.force.tolist() + self.delta.tolist() + self.r.tolist()
                + self.wheel_force.tolist() + self._vehicle.get_state() + self.track.get_state())

    def set_state(self, values) -> None:
        """Restore a state from :meth:`get_state`."""
        a = np.asarray(values, dtype=float)
        n = self.n_contacts
        expected = 1 + 4 * n + self._vehicle.state_size + self.track.state_size
        if a.size != expected:
            raise ValueError(f"state has {a.size} values, expected {expected}")
        self.time = float(a[0])
        self.force, self.delta, self.r, self.wheel_force = (a[1 + i * n: 1 + (i + 1) * n].copy() for i in range(4))
        k = 1 + 4 * n
        self._vehicle.set_state(a[k:k + self._vehicle.state_size])
        self.track.set_state(a[k + self._vehicle.state_size:])

    # ------------------------------------------------------------------ stepping
    def _vector(self, value, default):
        if value is None:
            return default.copy()
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.size == 1 and self.n_contacts > 1:
            v = np.full(self.n_contacts, float(v[0]))
        if v.size != self.n_contacts:
            raise ValueError(f"expected {self.n_contacts} value(s), got {v.size}")
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"inputs must be finite, got {v.tolist()!r}")
        return v

    def advance(self, h: float, wheel_force=None, wheel_force_end=None, irregularity=None,
                irregularity_end=None, *, record: bool = False):
        """Advance by h [s] (sub-steps of at most ``max_step``).

        wheel_force [N]: the vehicle force on each wheel at the start of the step (None:
        the default, see the class); wheel_force_end: its value at the end (None: held);
        irregularity / irregularity_end [m]: an extra irregularity input per contact,
        linearly interpolated (None: 0 / held).  With ``record`` returns the outputs
        after every sub-step (dict of arrays (n_sub, n_contacts) and 'time' (n_sub,))."""
        if not (math.isfinite(h) and h > 0):
            raise ParameterError(f"step h must be positive and finite [s], got {h!r}")
        n = max(1, math.ceil(h / self.max_step * (1.0 - 1e-12)))
        return self._steps(n, h / n, wheel_force, wheel_force_end, irregularity, irregularity_end, record)

    def steps(self, n: int, h: float | None = None, *, record: bool = False):
        """Advance by ``n`` steps of exactly h [s] (default ``max_step``, at most it) with
        the default vehicle force and no extra irregularity input; see :meth:`advance`."""
        h = self.max_step if h is None else float(h)
        if not (0 < h <= self.max_step * (1 + 1e-12)):
            raise ParameterError(f"step h must lie in (0, max_step={self.max_step!r}] s, got {h!r}")
        return self._steps(int(n), h, None, None, None, None, record)

    def _steps(self, n, hs, wheel_force, wheel_force_end, irregularity, irregularity_end, record):
        uw0 = self._vector(wheel_force, self.default_wheel_force)
        uw1 = uw0 if wheel_force_end is None else self._vector(wheel_force_end, uw0)
        zero = np.zeros(self.n_contacts)
        ri0 = self._vector(irregularity, zero)
        ri1 = ri0 if irregularity_end is None else self._vector(irregularity_end, ri0)
        t0 = self.time
        frac = np.arange(1, n + 1) / n
        t_end = t0 + hs * np.arange(1, n + 1)
        r_end = self.builtin_irregularity(self.start_distance + self.speed * t_end).reshape(
            self.n_contacts, n)
        r_end = r_end + ri0[:, None] + (ri1 - ri0)[:, None] * frac[None, :]
        self.wheel_force = uw0
        if self.fast and isinstance(self.track, ModalTrack):
            if self.n_contacts == 1:
                return self._fast_single(n, hs, uw0, uw1, r_end, t_end, record)
            return self._fast_steps(n, hs, uw0, uw1, r_end, t_end, record)
        rec = None
        if record:
            rec = {k: np.empty((n, self.n_contacts)) for k in
                   ("contact_force", "compression", "wheel_displacement", "rail_displacement", "irregularity")}
        ext_a = np.concatenate([uw0, self._sprung])
        constant = self.hertz_constant
        du = (uw1 - uw0) / n
        varying = bool(np.any(du != 0))
        ext_b = ext_a
        for j in range(n):
            if varying:
                ext_a = np.concatenate([uw0 + du * j, self._sprung])
                ext_b = np.concatenate([uw0 + du * (j + 1), self._sprung])
            u_free, s_r = self.track.begin(hs, self.force)
            z_free, s_w = self._vehicle.begin(hs, self.force, ext_a, ext_b)
            r = r_end[:, j]
            f, delta = solve_contact(z_free - u_free + r, s_r - s_w, constant, self.delta)
            self.track.commit(f)
            self._vehicle.commit(f)
            self.force, self.delta, self.r = f, delta, r
            if rec is not None:
                rec["contact_force"][j] = f
                rec["compression"][j] = delta
                rec["wheel_displacement"][j] = z_free + s_w @ f
                rec["rail_displacement"][j] = u_free + s_r @ f
                rec["irregularity"][j] = r
        self.time = float(t_end[-1])
        self.wheel_force = uw1
        if rec is not None:
            rec["time"] = t_end
        return rec

    def _fast_single(self, n, hs, uw0, uw1, r_end, t_end, record):
        """:meth:`_fast_steps` for one contact, unrolled (the common case)."""
        zaxpy, zdotu = _blas
        track, veh = self.track, self._vehicle
        phi, (gd,), (g1,), (cd,), ((sd,),), ((s1,),) = track.fast_coefficients(hs)
        P, vgd, vg1, vg0e, vg1e = veh.fast_coefficients(hs)
        nv = len(P)
        ext0 = uw0.tolist() + self._sprung.tolist()
        dext = ((uw1 - uw0) / n).tolist() + [0.0] * self._sprung.size
        ne = len(ext0)
        c0 = [sum(vg0e[i][k] * ext0[k] + vg1e[i][k] * dext[k] for k in range(ne)) for i in range(nv)]
        c1 = [sum(vg0e[i][k] * dext[k] for k in range(ne)) for i in range(nv)]
        a = [vgd[i][0] for i in range(nv)]
        b = [vg1[i][0] for i in range(nv)]
        g = s1 - b[0]
        constant = self.hertz_constant
        z = np.array(track.z, dtype=complex)
        x = veh.x.tolist()
        f = float(self.force[0])
        delta = float(self.delta[0])
        r_list = r_end[0].tolist()
        rows = range(nv)
        out_f, out_d, out_w, out_u = [], [], [], []
        sqrt = math.sqrt
        for j in range(n):
            np.multiply(phi, z, out=z)
            if f != 0.0:
                z = zaxpy(gd, z, a=f)
            u_free = zdotu(cd, z).real
            xf = []
            for i in rows:
                acc = a[i] * f + c0[i] + j * c1[i]
                pi = P[i]
                for k in rows:
                    acc += pi[k] * x[k]
                xf.append(acc)
            d0 = xf[0] - u_free + r_list[j]
            if d0 > 0.0:
                delta = _solve_one(d0, g, constant, delta if 0.0 < delta < d0 else d0)
                f = constant * delta * sqrt(delta)
                z = zaxpy(g1, z, a=f)
            else:
                f, delta = 0.0, d0
            x = [xf[i] + b[i] * f for i in rows]
            if record:
                out_f.append(f)
                out_d.append(delta)
                out_w.append(x[0])
                out_u.append(u_free + s1 * f)
        track.z = z
        veh.x = np.array(x)
        self.force, self.delta = np.array([f]), np.array([delta])
        self.r = r_end[:, -1].copy()
        self.time = float(t_end[-1])
        self.wheel_force = uw1
        if not record:
            return None
        col = lambda v: np.array(v).reshape(n, 1)  # noqa: E731
        return dict(contact_force=col(out_f), compression=col(out_d), wheel_displacement=col(out_w),
                    rail_displacement=col(out_u), irregularity=r_end.T.copy(), time=t_end)

    def _fast_steps(self, n, hs, uw0, uw1, r_end, t_end, record):
        """The loop of :meth:`_steps` for a modal track: the track's vectors updated by
        BLAS in place, the small vehicle and the contact in Python floats (the same
        arithmetic as the generic loop, less overhead)."""
        zaxpy, zdotu = _blas
        track, veh = self.track, self._vehicle
        nc = self.n_contacts
        phi, gd, g1, cd, sd, s1 = track.fast_coefficients(hs)
        P, vgd, vg1, vg0e, vg1e = veh.fast_coefficients(hs)
        nv = len(P)
        ext0 = uw0.tolist() + self._sprung.tolist()
        dext = ((uw1 - uw0) / n).tolist() + [0.0] * self._sprung.size
        # other inputs over sub-step j: e_j = G0e (ext0 + j d) + G1e d
        c0 = [sum(vg0e[i][k] * ext0[k] + vg1e[i][k] * dext[k] for k in range(len(ext0))) for i in range(nv)]
        c1 = [sum(vg0e[i][k] * dext[k] for k in range(len(ext0))) for i in range(nv)]
        varying = any(dext)
        gw = [[s1[a][b] - vg1[a][b] for b in range(nc)] for a in range(nc)]     # S_r - S_w
        g_matrix = np.array(gw)
        constant = self.hertz_constant
        z = np.array(track.z, dtype=complex)
        x = veh.x.tolist()
        f = self.force.tolist()
        delta = self.delta.tolist()
        r_all = r_end.T.tolist()
        if record:
            out_f = np.empty((n, nc))
            out_d = np.empty((n, nc))
            out_w = np.empty((n, nc))
            out_u = np.empty((n, nc))
        rng_c, rng_v = range(nc), range(nv)
        for j in range(n):
            np.multiply(phi, z, out=z)
            for i in rng_c:
                if f[i] != 0.0:
                    z = zaxpy(gd[i], z, a=f[i])
            u_free = [zdotu(cd[i], z).real for i in rng_c]
            xf = [sum(P[i][k] * x[k] for k in rng_v) + sum(vgd[i][k] * f[k] for k in rng_c)
                  + (c0[i] + j * c1[i] if varying else c0[i]) for i in rng_v]
            r = r_all[j]
            if nc == 1:
                d0 = xf[0] - u_free[0] + r[0]
                if d0 > 0.0:
                    guess = delta[0]
                    xd = _solve_one(d0, gw[0][0], constant, guess if 0.0 < guess < d0 else d0)
                    fn = [constant * xd * math.sqrt(xd)]
                    delta = [xd]
                else:
                    fn, delta = [0.0], [d0]
            else:
                fa, da = solve_contact([xf[i] - u_free[i] + r[i] for i in rng_c], g_matrix, constant,
                                       np.array(delta))
                fn, delta = fa.tolist(), da.tolist()
            for i in rng_c:
                if fn[i] != 0.0:
                    z = zaxpy(g1[i], z, a=fn[i])
            x = [xf[i] + sum(vg1[i][k] * fn[k] for k in rng_c) for i in rng_v]
            f = fn
            if record:
                out_f[j] = f
                out_d[j] = delta
                out_w[j] = x[:nc]
                out_u[j] = [u_free[a] + sum(s1[a][b] * f[b] for b in rng_c) for a in rng_c]
        track.z = z
        veh.x = np.array(x)
        self.force, self.delta = np.array(f), np.array(delta)
        self.r = r_end[:, -1].copy()
        self.time = float(t_end[-1])
        self.wheel_force = uw1
        if not record:
            return None
        return dict(contact_force=out_f, compression=out_d, wheel_displacement=out_w, rail_displacement=out_u,
                    irregularity=r_end.T.copy(), time=t_end)
