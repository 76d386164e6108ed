"""The vehicle side of the wheel-rail interaction: the unsprung mass (a wheel, i.e.
half a wheelset, on the half-track models; a rigid wheelset with a contact on each rail
on the two-rail models), optionally a primary suspension (stiffness, damping) to a
share of the sprung mass, and the static wheel load.

Displacements are positive downward [m], from the static equilibrium's reference
(see :mod:`trackcore.interaction.stepper`).  Gravity is not modelled apart: the static
wheel load W [N] acts as a constant downward force at the top of the vehicle (on the
sprung mass if there is one, else on the wheel) and is carried by the contact in
equilibrium; the dynamics about equilibrium do not depend on how W is split between
sprung and unsprung weight (the suspension is linear).  ``docs/interaction.md`` has the
equations.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..parameters import ParameterError
from ._checks import check_range

__all__ = ["Vehicle", "VehicleModel"]

#: Bounds (name: (unit, low, high)), low excluded, high included.
BOUNDS = {
    "wheel_mass": ("kg", 0.0, 1.0e4),
    "static_wheel_load": ("N", 0.0, 1.0e6),
    "wheel_radius": ("m", 0.05, 2.0),
    "primary_stiffness": ("N/m", 0.0, 1.0e10),
    "primary_damping": ("N.s/m", 0.0, 1.0e8),
    "sprung_mass": ("kg", 0.0, 1.0e5),
    "wheelset_roll_inertia": ("kg.m^2", 0.0, 1.0e5),
}


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """Wheel (unsprung mass) parameters, SI units, per wheel.

    wheel_mass [kg]: unsprung mass per wheel (half a wheelset), default 600;
    static_wheel_load [N]: static wheel load W, default 100e3;
    wheel_radius [m]: rolling radius R, default 0.46;
    primary_stiffness [N/m], primary_damping [N s/m] (default 0 when a suspension is
    given) and sprung_mass [kg]: the optional primary suspension to a sprung-mass
    share per wheel (give stiffness and mass together, or neither);
    wheelset_roll_inertia [kg m^2]: roll inertia of a rigid wheelset (two-rail models);
    None gives 2 m_w (g/2)^2 (g the contact spacing), for which the two wheels move
    independently."""

    wheel_mass: float = 600.0
    static_wheel_load: float = 100.0e3
    wheel_radius: float = 0.46
    primary_stiffness: float | None = None
    primary_damping: float | None = None
    sprung_mass: float | None = None
    wheelset_roll_inertia: float | None = None

    def __post_init__(self):
        for name, (unit, low, high) in BOUNDS.items():
            value = getattr(self, name)
            if value is None and name not in ("wheel_mass", "static_wheel_load", "wheel_radius"):
                continue
            low_open = name != "primary_damping"
            object.__setattr__(self, name, check_range(name, value, unit, low, high, low_open=low_open))
        if (self.primary_stiffness is None) != (self.sprung_mass is None):
            given, missing = (("primary_stiffness", "sprung_mass") if self.sprung_mass is None
                              else ("sprung_mass", "primary_stiffness"))
            raise ParameterError(f"{given}={getattr(self, given)!r} needs {missing} too (a primary suspension "
                                 f"has a stiffness and a sprung mass), got {missing}=None")
        if self.primary_damping is not None and self.primary_stiffness is None:
            raise ParameterError(f"primary_damping={self.primary_damping!r} needs primary_stiffness and "
                                 f"sprung_mass (no suspension is given)")

    @classmethod
    def names(cls) -> list[str]:
        """Parameter names."""
        return list(BOUNDS)

    @property
    def has_suspension(self) -> bool:
        return self.primary_stiffness is not None

    def replace(self, **changes) -> "Vehicle":
        """A copy with some parameters changed (validated again)."""
        unknown = sorted(set(changes) - set(self.names()))
        if unknown:
            raise ParameterError(f"unknown vehicle parameter {unknown[0]!r}; known: {', '.join(self.names())}")
        given = {n: getattr(self, n) for n in self.names()}
        given.update(changes)
        return Vehicle(**given)

    def model(self, n_wheels: int = 1, contact_spacing: float | None = None) -> "VehicleModel":
        """The linear vehicle model with ``n_wheels`` (1, or 2 for a wheelset whose
        contacts are ``contact_spacing`` [m] apart)."""
        return VehicleModel.build(self, n_wheels, contact_spacing)


@dataclass
class VehicleModel:
    """Linear vehicle M q'' + C q' + K q = B u, dofs q = (wheel displacements at the
    contacts (n_w), sprung-mass displacements (n_w, if any)) [m], positive down.

    Inputs u = (contact forces F (n_w), pushing the wheels up; external forces on the
    wheels (n_w), down; forces on the sprung masses (n_w, if any), down) [N].
    ``wheel`` (n_w, n_q) selects the wheel displacements."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    input_matrix: np.ndarray
    n_wheels: int
    has_suspension: bool
    static_wheel_load: float
    primary_stiffness: float | None

    @classmethod
    def build(cls, vehicle: Vehicle, n_wheels: int, contact_spacing: float | None) -> "VehicleModel":
        if n_wheels not in (1, 2):
            raise ParameterError(f"n_wheels must be 1 or 2, got {n_wheels!r}")
        m = vehicle.wheel_mass
        if n_wheels == 1:
            mw = np.array([[m]])
        else:
            if contact_spacing is None or not contact_spacing > 0:
                raise ParameterError(f"a wheelset needs a positive contact spacing [m], got {contact_spacing!r}")
            half = 0.5 * contact_spacing
            total = 2.0 * m
            roll = vehicle.wheelset_roll_inertia if vehicle.wheelset_roll_inertia is not None else total * half**2
            # kinetic energy of bounce z = (z_l + z_r)/2 and roll phi = (z_r - z_l)/(2 half)
            d = total / 4.0 + roll / (4.0 * half**2)
            o = total / 4.0 - roll / (4.0 * half**2)
            mw = np.array([[d, o], [o, d]])
        n = n_wheels
        eye = np.eye(n)
        if vehicle.has_suspension:
            k1 = vehicle.primary_stiffness
            c1 = vehicle.primary_damping or 0.0
            ms = vehicle.sprung_mass
            mass = sla.block_diag(mw, ms * eye)
            spring = np.block([[eye, -eye], [-eye, eye]])
            stiffness, damping = k1 * spring, c1 * spring
            b = np.block([[-eye, eye, np.zeros((n, n))], [np.zeros((n, n)), np.zeros((n, n)), eye]])
        else:
            mass, stiffness, damping = mw, np.zeros((n, n)), np.zeros((n, n))
            b = np.hstack([-eye, eye])
        return cls(mass, damping, stiffness, b, n, vehicle.has_suspension, vehicle.static_wheel_load,
                   vehicle.primary_stiffness)

    @property
    def n_dofs(self) -> int:
        return self.mass.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.input_matrix.shape[1]

    def state_matrices(self):
        """(A, B) of x' = A x + B u with x = (q, q')."""
        n = self.n_dofs
        minv = np.linalg.inv(self.mass)
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ self.stiffness, -minv @ self.damping]])
        b = np.vstack([np.zeros((n, self.n_inputs)), minv @ self.input_matrix])
        return a, b

    def static_state(self, wheel_displacement, sprung_force) -> np.ndarray:
        """State x = (q, 0) at rest with the wheels at ``wheel_displacement`` [m] and the
        constant forces ``sprung_force`` [N] on the sprung masses (suspension deflected
        by F / k_1)."""
        zw = np.asarray(wheel_displacement, dtype=float).reshape(self.n_wheels)
        if self.has_suspension:
            q = np.concatenate([zw, zw + np.asarray(sprung_force, dtype=float) / self.primary_stiffness])
        else:
            q = zw
        return np.concatenate([q, np.zeros_like(q)])
