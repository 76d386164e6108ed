"""Non-linear Hertz wheel-rail contact: F = C_H delta^(3/2) for delta > 0, else 0.

delta [m] is the compression of the contact (positive pressing wheel and rail
together), F [N] the contact force (>= 0), C_H [N/m^1.5] the Hertz constant, computed
from the wheel rolling radius, the rail-head transverse radius, an optional wheel
transverse radius and the elastic constants (exact elliptical Hertz contact, Johnson,
*Contact Mechanics*, 1985, Section 4.2), or given directly.  Formulas and their
derivation: ``docs/interaction.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ellipe, ellipk

from ._checks import check_range

__all__ = ["HertzContact", "hertz_constant", "contact_ellipse", "hertz_force", "static_compression",
           "linearised_stiffness"]

#: Bounds of the contact parameters (name: (unit, low, high)), low excluded, high included.
BOUNDS = {
    "hertz_constant": ("N/m^1.5", 1e9, 1e13),
    "rail_head_radius": ("m", 0.01, 100.0),
    "wheel_transverse_radius": ("m", 0.01, 100.0),
    "contact_youngs_modulus": ("Pa", 1e9, 1e12),
    "contact_poisson_ratio": ("1", 0.0, 0.5),
}


def _curvature_sums(wheel_radius: float, rail_head_radius: float, wheel_transverse_radius: float | None):
    """Relative curvatures (A along the rail, B across it) [1/m]: A = 1/(2 R_w),
    B = (1/R_r + 1/R_w') / 2 (a rail straight along its length, R_w' = inf for a
    cylindrical or conical tread)."""
    a = 0.5 / wheel_radius
    b = 0.5 / rail_head_radius + (0.0 if wheel_transverse_radius is None else 0.5 / wheel_transverse_radius)
    return a, b


def _eccentricity(ratio: float) -> float:
    """e^2 of the contact ellipse for the curvature ratio B/A >= 1 (major axis along A's
    direction): B/A = (E(e)/(1 - e^2) - K(e)) / (K(e) - E(e))."""
    if ratio <= 1.0 + 1e-12:
        return 0.0

    def f(m):
        k, e = ellipk(m), ellipe(m)
        return (e / (1.0 - m) - k) / (k - e) - ratio

    from scipy.optimize import brentq  # here: see trackcore.fmi.wheel

    return brentq(f, 1e-12, 1.0 - 1e-15, xtol=1e-15, rtol=1e-14)


def contact_ellipse(wheel_radius: float, rail_head_radius: float, force: float, *,
                    youngs_modulus: float = 2.1e11, poisson_ratio: float = 0.3,
                    wheel_transverse_radius: float | None = None) -> dict:
    """Hertz contact of wheel and rail (same material) under ``force`` [N]: semi-axes
    along and across the rail [m], maximum pressure p0 [Pa], compression delta [m] and
    Hertz constant C_H = force / delta^1.5 [N/m^1.5].  Radii [m], E [Pa]."""
    e_star = youngs_modulus / (2.0 * (1.0 - poisson_ratio**2))
    a_c, b_c = _curvature_sums(wheel_radius, rail_head_radius, wheel_transverse_radius)
    small, large = min(a_c, b_c), max(a_c, b_c)
    m = _eccentricity(large / small)       # major semi-axis a lies along the smaller curvature sum
    if m == 0.0:
        a = (3.0 * force / (8.0 * e_star * small)) ** (1.0 / 3.0)   # circle: a^3 = 3 P R / (4 E*), R = 1/(2A)
        b = a
        delta = a * a * 2.0 * small                                  # delta = a^2 / R
    else:
        k, e = ellipk(m), ellipe(m)
        a = (3.0 * force * (k - e) / (2.0 * math.pi * e_star * m * small)) ** (1.0 / 3.0)
        b = a * math.sqrt(1.0 - m)
        delta = 3.0 * force * k / (2.0 * math.pi * a * e_star)
    p0 = 3.0 * force / (2.0 * math.pi * a * b)
    along, across = (a, b) if a_c <= b_c else (b, a)
    return dict(semi_axis_along=along, semi_axis_across=across, max_pressure=p0, compression=delta,
                hertz_constant=force / delta**1.5, eccentricity_squared=m)


def hertz_constant(wheel_radius: float, rail_head_radius: float, *, youngs_modulus: float = 2.1e11,
                   poisson_ratio: float = 0.3, wheel_transverse_radius: float | None = None) -> float:
    """Hertz constant C_H [N/m^1.5] of a wheel of rolling radius ``wheel_radius`` [m] on
    a rail head of transverse radius ``rail_head_radius`` [m] (both steel of Young's
    modulus E [Pa] and Poisson ratio nu unless told), exact elliptical Hertz theory."""
    return contact_ellipse(wheel_radius, rail_head_radius, 1.0e5, youngs_modulus=youngs_modulus,
                           poisson_ratio=poisson_ratio,
                           wheel_transverse_radius=wheel_transverse_radius)["hertz_constant"]


def hertz_force(compression, constant: float):
    """F = C_H max(delta, 0)^1.5 [N] for compression delta [m] and C_H [N/m^1.5]."""
    d = np.maximum(np.asarray(compression, dtype=float), 0.0)
    return constant * d * np.sqrt(d)


def static_compression(force: float, constant: float) -> float:
    """delta = (F / C_H)^(2/3) [m] under a force F [N] > 0."""
    return (force / constant) ** (2.0 / 3.0)


def linearised_stiffness(force: float, constant: float) -> float:
    """k_H = dF/d delta = 1.5 C_H^(2/3) F^(1/3) [N/m] at the force F [N]."""
    return 1.5 * constant ** (2.0 / 3.0) * force ** (1.0 / 3.0)


@dataclass(frozen=True, kw_only=True)
class HertzContact:
    """Hertz contact parameters, SI units.

    hertz_constant [N/m^1.5]: C_H; if None it is computed (:func:`hertz_constant`) from
    the wheel radius (the vehicle's), ``rail_head_radius`` [m] (0.3: UIC 60 crown),
    ``wheel_transverse_radius`` [m] (None: a conical tread, infinite) and the steel's
    ``contact_youngs_modulus`` [Pa] and ``contact_poisson_ratio``."""

    hertz_constant: float | None = None
    rail_head_radius: float = 0.3
    wheel_transverse_radius: float | None = None
    contact_youngs_modulus: float = 2.1e11
    contact_poisson_ratio: float = 0.3

    def __post_init__(self):
        for name, (unit, low, high) in BOUNDS.items():
            value = getattr(self, name)
            if value is None and name in ("hertz_constant", "wheel_transverse_radius"):
                continue
            object.__setattr__(self, name, check_range(name, value, unit, low, high,
                                                       high_open=name == "contact_poisson_ratio"))

    @classmethod
    def names(cls) -> list[str]:
        """Parameter names."""
        return list(BOUNDS)

    def constant(self, wheel_radius: float) -> float:
        """C_H [N/m^1.5] for a wheel of rolling radius ``wheel_radius`` [m]."""
        if self.hertz_constant is not None:
            return self.hertz_constant
        return hertz_constant(wheel_radius, self.rail_head_radius, youngs_modulus=self.contact_youngs_modulus,
                              poisson_ratio=self.contact_poisson_ratio,
                              wheel_transverse_radius=self.wheel_transverse_radius)
