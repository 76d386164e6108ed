"""Irregularities of wheel and rail as functions of the distance travelled s [m] (from
the start of the run; the load stays at one point of the track and the irregularity
moves past it at the speed v, s = v t).

Sign: an irregularity r [m] is positive where material is added (a bump presses wheel
and rail together), so a flat or a dip is negative; it enters the contact compression
delta = z_wheel - u_rail + r.

Kinds (names as the command line uses them):

* ``flat`` -- new (chordal) wheel flat of length L on a wheel of radius R, depth
  d = R - sqrt(R^2 - L^2/4) (~ L^2 / (8 R));
* ``rounded_flat`` -- worn flat of length L (along the circumference) and depth d,
  profile deviation -(d/2)(1 + cos(2 pi u / L)) for |u| <= L/2;
* ``joint`` -- dipped rail joint: two parabolic rail-end droops meeting at the joint with
  a total change of slope ``angle`` [rad] over ``length``, depth angle length / 8;
* ``sine`` -- sinusoidal roughness / corrugation (wavelength, amplitude);
* ``csv`` -- a measured profile (columns ``distance_m,irregularity_m``), linearly
  interpolated, zero outside.

A wheel flat acts through the wheel-centre trajectory of the rigid wheel rolling without
slip over a rigid rail (``input="trajectory"``, the default), computed from the
geometry; ``input="profile"`` feeds the profile deviation instead, for comparison.  The
derivations are in ``docs/interaction.md``.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..parameters import ParameterError
from ._checks import check_choice, check_range

__all__ = ["Irregularity", "WheelFlat", "RoundedFlat", "DippedJoint", "Sine", "TabulatedProfile",
           "wheel_centre_trajectory", "rail_profile_trajectory", "make_irregularity", "KINDS",
           "read_profile_csv"]

#: Largest run distance accepted for positions [m].
_MAX_DISTANCE = 1.0e4


class Irregularity:
    """Base class: ``r = irr(distance)`` [m] for distances [m] (scalar or array);
    ``extent`` (start, end) [m] outside which r = 0 (end may be inf)."""

    kind = "none"

    def __call__(self, distance):
        raise NotImplementedError

    @property
    def extent(self) -> tuple[float, float]:
        raise NotImplementedError

    def describe(self) -> dict:
        """Kind and parameters (for reports)."""
        return {"kind": self.kind}


def _position(value) -> float:
    return check_range("position", value, "m", 0.0, _MAX_DISTANCE, low_open=False)


def _input(value) -> str:
    return check_choice("input", value, ("trajectory", "profile"))


def wheel_centre_trajectory(deviation, wheel_radius: float, half_length: float, *, points: int = 2001,
                            profile_points: int = 4001):
    """Wheel-centre trajectory of a rigid wheel with a local profile defect rolling without
    slip on a rigid, straight rail.

    ``deviation(u)``: radial deviation [m] (<= 0) of the wheel profile at the arc
    coordinate u [m] from the defect's centre, zero for |u| >= ``half_length`` [m].
    Returns (xi, r): centre position relative to the defect's centre [m] (increasing)
    and the centre's drop as an irregularity [m] (<= 0), r = h - R with h the centre
    height, from the support function of the wheel (its convex hull: a hollow is
    bridged) and x_c = integral of h over the rotation angle (rolling without slip)."""
    R = float(wheel_radius)
    beta = half_length / R
    phi = np.linspace(-beta, beta, int(profile_points))
    rho = R + np.asarray(deviation(R * phi), dtype=float)
    psi = np.linspace(-beta, beta, int(points))
    h = np.empty_like(psi)
    for i in range(0, psi.size, 256):
        p = psi[i:i + 256]
        h[i:i + 256] = np.max(rho[None, :] * np.cos(phi[None, :] - p[:, None]), axis=1)
    h = np.minimum(h, R)
    # rolling without slip: dx_c / dpsi = h (instantaneous rotation about the contact point)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * np.diff(psi))])
    return x - 0.5 * x[-1], h - R


def rail_profile_trajectory(distance, profile, wheel_radius: float, *, step: float | None = None):
    """Wheel-centre trajectory of a rigid wheel of radius R [m] rolling over a rigid rail
    whose surface is raised by ``profile`` [m] at ``distance`` [m] (tabulated, linearly
    interpolated, zero outside): r(x_c) = max_x [y(x) + sqrt(R^2 - (x - x_c)^2)] - R.
    Returns (x_c, r) on a grid of spacing ``step`` [m] (default: 1/4000 of the extent)."""
    d = np.asarray(distance, dtype=float)
    y = np.asarray(profile, dtype=float)
    R = float(wheel_radius)
    slope = np.max(np.abs(np.diff(y) / np.diff(d))) if d.size > 1 else 0.0
    reach = min(R, 1.5 * R * slope / math.sqrt(1.0 + slope**2))
    span = d[-1] - d[0]
    dx = step if step is not None else span / 4000.0
    grid = np.arange(d[0] - reach - 2 * dx, d[-1] + reach + 2 * dx + 0.5 * dx, dx)
    yg = np.interp(grid, d, y, left=0.0, right=0.0)
    w = int(math.ceil(reach / dx)) + 1
    offsets = np.arange(-w, w + 1) * dx
    cap = np.sqrt(np.maximum(R * R - offsets**2, 0.0)) - R
    padded = np.concatenate([np.zeros(w), yg, np.zeros(w)])
    out = np.full(grid.size, -np.inf)
    for j, c in enumerate(cap):
        out = np.maximum(out, padded[j:j + grid.size] + c)
    return grid, out


class _Tabulated(Irregularity):
    """An irregularity interpolated (PCHIP) from a computed trajectory, zero outside."""

    def _set_table(self, x, r):
        object.__setattr__(self, "_x0", float(x[0]))
        object.__setattr__(self, "_x1", float(x[-1]))
        from scipy.interpolate import PchipInterpolator  # here: see trackcore.fmi.wheel

        object.__setattr__(self, "_interp", PchipInterpolator(x, r, extrapolate=False))

    def _table(self, s):
        s = np.asarray(s, dtype=float)
        out = self._interp(np.clip(s, self._x0, self._x1))
        return np.where((s > self._x0) & (s < self._x1), out, 0.0)


@dataclass(frozen=True)
class WheelFlat(Irregularity):
    """New (chordal) wheel flat: ``length`` L [m] (0 < L < 2R), on a wheel of radius
    ``wheel_radius`` R [m]; the flat's leading edge reaches the contact at the distance
    ``position`` [m].  ``input``: 'trajectory' (wheel centre pivoting about the flat's
    edges: r = -(R - sqrt(R^2 - (L/2 - |xi|)^2)), |xi| <= L/2 from the flat's centre) or
    'profile' (the radial profile deviation R cos(beta)/cos(u/R) - R over the flat's arc)."""

    length: float
    wheel_radius: float = 0.46
    position: float = 0.05
    input: str = "trajectory"
    kind = "flat"

    def __post_init__(self):
        r = check_range("wheel_radius", self.wheel_radius, "m", 0.05, 2.0)
        object.__setattr__(self, "wheel_radius", r)
        object.__setattr__(self, "length", check_range("length", self.length, "m", 0.0, 2.0 * r, high_open=True))
        object.__setattr__(self, "position", _position(self.position))
        object.__setattr__(self, "input", _input(self.input))

    @property
    def depth(self) -> float:
        """d = R - sqrt(R^2 - L^2/4) [m]."""
        R, L = self.wheel_radius, self.length
        return R - math.sqrt(R * R - 0.25 * L * L)

    @property
    def half_angle(self) -> float:
        """beta = asin(L / (2 R)) [rad]."""
        return math.asin(0.5 * self.length / self.wheel_radius)

    @property
    def _half_extent(self) -> float:
        return 0.5 * self.length if self.input == "trajectory" else self.wheel_radius * self.half_angle

    @property
    def centre(self) -> float:
        """Distance [m] at which the flat's centre is at the contact."""
        return self.position + self._half_extent

    @property
    def extent(self):
        return (self.position, self.position + 2.0 * self._half_extent)

    def profile_deviation(self, u):
        """Radial profile deviation [m] at the arc coordinate u [m] from the flat's centre."""
        u = np.asarray(u, dtype=float)
        R, b = self.wheel_radius, self.half_angle
        inside = np.abs(u) < R * b
        ang = np.where(inside, u / R, 0.0)
        return np.where(inside, R * math.cos(b) / np.cos(ang) - R, 0.0)

    def __call__(self, distance):
        xi = np.asarray(distance, dtype=float) - self.centre
        if self.input == "profile":
            return self.profile_deviation(xi)
        R, half = self.wheel_radius, 0.5 * self.length
        a = np.clip(half - np.abs(xi), 0.0, None)
        return np.where(np.abs(xi) < half, np.sqrt(R * R - a * a) - R, 0.0)

    def describe(self):
        return dict(kind=self.kind, length=self.length, depth=self.depth, wheel_radius=self.wheel_radius,
                    position=self.position, input=self.input)


@dataclass(frozen=True)
class RoundedFlat(_Tabulated):
    """Worn (rounded) wheel flat of ``length`` L [m] along the circumference
    (0 < L < 2R) and ``depth`` d [m] (0 < d <= 0.02 m): profile deviation
    -(d/2)(1 + cos(2 pi u / L)), |u| <= L/2 from its centre.  ``position`` [m]: distance
    at which it reaches the contact; ``input`` 'trajectory' (rolling rigid wheel,
    :func:`wheel_centre_trajectory`) or 'profile'."""

    length: float
    depth: float
    wheel_radius: float = 0.46
    position: float = 0.05
    input: str = "trajectory"
    kind = "rounded_flat"
    _x: np.ndarray = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        r = check_range("wheel_radius", self.wheel_radius, "m", 0.05, 2.0)
        object.__setattr__(self, "wheel_radius", r)
        object.__setattr__(self, "length", check_range("length", self.length, "m", 0.0, 2.0 * r, high_open=True))
        object.__setattr__(self, "depth", check_range("depth", self.depth, "m", 0.0, 0.02))
        object.__setattr__(self, "position", _position(self.position))
        object.__setattr__(self, "input", _input(self.input))
        if self.input == "trajectory":
            xi, rr = wheel_centre_trajectory(self.profile_deviation, r, 0.5 * self.length)
            self._set_table(xi + self.position + 0.5 * (xi[-1] - xi[0]), rr)
            half = 0.5 * (xi[-1] - xi[0])
        else:
            half = 0.5 * self.length
        object.__setattr__(self, "_x", np.array([self.position, self.position + 2 * half]))

    def profile_deviation(self, u):
        """Radial profile deviation [m] at the arc coordinate u [m] from the flat's centre."""
        u = np.asarray(u, dtype=float)
        L, d = self.length, self.depth
        return np.where(np.abs(u) < 0.5 * L, -0.5 * d * (1.0 + np.cos(2.0 * np.pi * u / L)), 0.0)

    @property
    def extent(self):
        return (float(self._x[0]), float(self._x[1]))

    def __call__(self, distance):
        if self.input == "profile":
            return self.profile_deviation(np.asarray(distance, dtype=float) - self.position - 0.5 * self.length)
        return self._table(distance)

    def describe(self):
        return dict(kind=self.kind, length=self.length, depth=self.depth, wheel_radius=self.wheel_radius,
                    position=self.position, input=self.input)


@dataclass(frozen=True)
class DippedJoint(_Tabulated):
    """Dipped rail joint: total dip ``angle`` [rad] (the change of rail slope at the joint,
    0 < angle <= 0.1) over ``length`` [m] (0 < length <= 10), starting at the distance
    ``position`` [m]: r = -(angle/4)(length/2)(1 - 2|xi|/length)^2, |xi| <= length/2 from
    the joint (slopes -+angle/2 at the joint, tangent to the rail at the ends; depth
    angle length / 8).  ``input`` 'profile' (the rail geometry as given, default) or
    'trajectory' (the centre path of a rigid wheel of radius ``wheel_radius`` [m] over it,
    :func:`rail_profile_trajectory`)."""

    angle: float
    length: float
    position: float = 0.05
    input: str = "profile"
    wheel_radius: float = 0.46
    kind = "joint"

    def __post_init__(self):
        object.__setattr__(self, "angle", check_range("angle", self.angle, "rad", 0.0, 0.1))
        object.__setattr__(self, "length", check_range("length", self.length, "m", 0.0, 10.0))
        object.__setattr__(self, "position", _position(self.position))
        object.__setattr__(self, "input", _input(self.input))
        object.__setattr__(self, "wheel_radius", check_range("wheel_radius", self.wheel_radius, "m", 0.05, 2.0))
        if self.input == "trajectory":
            x = np.linspace(*self.extent, 4001)
            grid, r = rail_profile_trajectory(x, self._profile(x), self.wheel_radius)
            self._set_table(grid, r)

    @property
    def depth(self) -> float:
        """angle length / 8 [m]."""
        return self.angle * self.length / 8.0

    @property
    def extent(self):
        return (self.position, self.position + self.length)

    def _profile(self, distance):
        xi = np.asarray(distance, dtype=float) - self.position - 0.5 * self.length
        q = np.clip(1.0 - 2.0 * np.abs(xi) / self.length, 0.0, None)
        return np.where(np.abs(xi) < 0.5 * self.length, -0.125 * self.angle * self.length * q * q, 0.0)

    def __call__(self, distance):
        return self._table(distance) if self.input == "trajectory" else self._profile(distance)

    def describe(self):
        return dict(kind=self.kind, angle=self.angle, length=self.length, depth=self.depth,
                    position=self.position, input=self.input)


@dataclass(frozen=True)
class Sine(Irregularity):
    """Sinusoidal roughness: r = amplitude sin(2 pi (s - start) / wavelength) for
    start <= s <= end [m] (``end`` None: no end); wavelength [m] in [1e-3, 100],
    amplitude [m] in (0, 0.01]."""

    wavelength: float
    amplitude: float
    start: float = 0.0
    end: float | None = None
    kind = "sine"

    def __post_init__(self):
        object.__setattr__(self, "wavelength", check_range("wavelength", self.wavelength, "m", 1e-3, 100.0,
                                                           low_open=False))
        object.__setattr__(self, "amplitude", check_range("amplitude", self.amplitude, "m", 0.0, 0.01))
        object.__setattr__(self, "start", check_range("start", self.start, "m", 0.0, _MAX_DISTANCE,
                                                      low_open=False))
        if self.end is not None:
            object.__setattr__(self, "end", check_range("end", self.end, "m", self.start, _MAX_DISTANCE))

    @property
    def extent(self):
        return (self.start, math.inf if self.end is None else self.end)

    def __call__(self, distance):
        s = np.asarray(distance, dtype=float)
        inside = (s >= self.start) & (s <= (math.inf if self.end is None else self.end))
        return np.where(inside, self.amplitude * np.sin(2.0 * np.pi * (s - self.start) / self.wavelength), 0.0)

    def describe(self):
        return dict(kind=self.kind, wavelength=self.wavelength, amplitude=self.amplitude, start=self.start,
                    end=self.end)


@dataclass(frozen=True, eq=False)
class TabulatedProfile(Irregularity):
    """A profile given at increasing ``distance`` [m] (>= 0) as ``irregularity`` [m]
    (|r| <= 0.05), linearly interpolated, zero outside; ``source`` names its file."""

    distance: np.ndarray
    irregularity: np.ndarray
    source: str | None = None
    kind = "csv"

    def __post_init__(self):
        d = np.asarray(self.distance, dtype=float).ravel()
        r = np.asarray(self.irregularity, dtype=float).ravel()
        where = f" in {self.source}" if self.source else ""
        if d.size != r.size or d.size < 2:
            raise ParameterError(f"a profile needs at least 2 (distance, irregularity) rows{where}, got {d.size}")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(r))):
            raise ParameterError(f"distance_m and irregularity_m must be finite{where}")
        if np.any(np.diff(d) <= 0):
            i = int(np.argmax(np.diff(d) <= 0)) + 1
            raise ParameterError(f"distance_m must increase strictly{where}, got {d[i]!r} after {d[i - 1]!r}")
        if d[0] < 0:
            raise ParameterError(f"distance_m must be >= 0 m{where}, got {d[0]!r}")
        if np.max(np.abs(r)) > 0.05:
            raise ParameterError(f"irregularity_m must lie in [-0.05, 0.05] m{where}, got {r[np.argmax(np.abs(r))]!r}")
        object.__setattr__(self, "distance", d)
        object.__setattr__(self, "irregularity", r)

    @property
    def extent(self):
        return (float(self.distance[0]), float(self.distance[-1]))

    def __call__(self, distance):
        return np.interp(np.asarray(distance, dtype=float), self.distance, self.irregularity, left=0.0, right=0.0)

    @classmethod
    def from_csv(cls, path) -> "TabulatedProfile":
        """Read :func:`read_profile_csv` ``path``."""
        d, r = read_profile_csv(path)
        return cls(d, r, source=str(path))

    def describe(self):
        return dict(kind=self.kind, file=self.source, rows=int(self.distance.size),
                    start=self.extent[0], end=self.extent[1])


def read_profile_csv(path):
    """(distance [m], irregularity [m]) from a CSV file with a header naming the columns
    ``distance_m`` and ``irregularity_m`` (others are ignored).  Missing file or
    columns and non-numeric cells raise ParameterError naming them."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ParameterError(f"file: cannot read profile {str(p)!r} ({exc.strerror or exc})") from None
    rows = list(csv.reader(text.splitlines()))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise ParameterError(f"file {str(p)!r} is empty: expected the columns distance_m,irregularity_m")
    header = [c.strip() for c in rows[0]]
    for col in ("distance_m", "irregularity_m"):
        if col not in header:
            raise ParameterError(f"file {str(p)!r} has no column {col!r} (header: {','.join(header)})")
    i_d, i_r = header.index("distance_m"), header.index("irregularity_m")
    out = []
    for line, row in enumerate(rows[1:], start=2):
        vals = []
        for col, i in (("distance_m", i_d), ("irregularity_m", i_r)):
            cell = row[i].strip() if i < len(row) else ""
            try:
                vals.append(float(cell))
            except ValueError:
                raise ParameterError(f"file {str(p)!r} line {line}: column {col} is not a number: {cell!r}") from None
        out.append(vals)
    a = np.array(out, dtype=float).reshape(-1, 2)
    return a[:, 0], a[:, 1]


#: Irregularity kinds: name -> (class, parameter names (required first), required count).
KINDS = {
    "flat": (WheelFlat, ("length", "position", "input"), 1),
    "rounded_flat": (RoundedFlat, ("length", "depth", "position", "input"), 2),
    "joint": (DippedJoint, ("angle", "length", "position", "input"), 2),
    "sine": (Sine, ("wavelength", "amplitude", "start", "end"), 2),
    "csv": (TabulatedProfile, ("file",), 1),
}


def make_irregularity(kind: str, values: dict | None = None, *, wheel_radius: float = 0.46) -> Irregularity:
    """Irregularity of ``kind`` (:data:`KINDS`) from ``values`` (name -> value; strings
    are converted), on a wheel of radius ``wheel_radius`` [m] (flats, joint trajectory).
    Unknown kinds or names and missing values raise ParameterError."""
    if kind not in KINDS:
        raise ParameterError(f"unknown irregularity kind {kind!r}; known: {', '.join(KINDS)}")
    cls, names, n_required = KINDS[kind]
    values = dict(values or {})
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ParameterError(f"unknown parameter {unknown[0]!r} for irregularity {kind}; known: {', '.join(names)}")
    missing = [n for n in names[:n_required] if n not in values]
    if missing:
        raise ParameterError(f"irregularity {kind} needs {', '.join(missing)}")
    if kind == "csv":
        return TabulatedProfile.from_csv(values["file"])
    kw = {}
    for name, value in values.items():
        if name == "input":
            kw[name] = value
            continue
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise ParameterError(f"{name} must be a real number, got {value!r}") from None
        kw[name] = value
    if cls in (WheelFlat, RoundedFlat, DippedJoint):
        kw["wheel_radius"] = wheel_radius
    return cls(**kw)
