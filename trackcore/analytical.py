"""Analytical receptances: the references every model is compared with.

Conventions: receptance = rail displacement / force at the load point, both positive
downward, time dependence e^{i omega t}, in m/N.  A passive driving-point receptance has
Im(H) <= 0, i.e. phase in [-180 deg, 0 deg].

Rail: infinite Timoshenko beam (shear deformation and rotary inertia), state vector
s = (w, psi, M, Q); its equations and the power-flow rule that decides a wave's
direction where damping does not are in ``docs/models.md``.

* :func:`continuous_receptance` -- rail on a continuous pad / sleeper-mass / ballast
  support (Table 2's analytical column), closed form from the two wavenumber pairs.
* :func:`discrete_receptance` -- rail on discrete supports every L_s (pad - half sleeper -
  ballast), exact by periodic-structure theory: the transfer matrix of one bay, its
  Floquet multipliers (lambda, 1/lambda pairs) and the invariant subspaces of the waves
  that decay (or carry energy) away from the load on each side.  One 4x4 problem per
  frequency, no truncation, so the pinned-pinned frequency is no harder than any other.
* :func:`discrete_receptance_truncated` -- an independent check of the former: the
  free-rail Green's function with the reactions of 2N+1 supports, solved as a Toeplitz
  system.  It converges only as the waves decay over N bays (slowly near the
  pinned-pinned frequency of an undamped rail), which is why it is not the reference.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .floquet import split_floquet_waves
from .parameters import ParameterError, TrackParameters, table2_inputs

__all__ = [
    "support_dynamic_stiffness",
    "continuous_receptance",
    "discrete_receptance",
    "discrete_receptance_truncated",
    "free_rail_green_function",
    "pinned_pinned_frequency",
]


def _omega(frequencies_hz):
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("analytical receptances need finite frequencies > 0 Hz")
    return 2 * np.pi * f


def _rail(params: TrackParameters):
    """(EI, kappa G A, m', rho I) with the rail loss factor applied to E and G."""
    eta = params.rail_loss_factor
    return (params.rail_bending_stiffness * (1 + 1j * eta), params.rail_shear_stiffness * (1 + 1j * eta),
            params.rail_mass_per_length, params.rail_density * params.rail_second_moment)


def support_dynamic_stiffness(params: TrackParameters, omega) -> np.ndarray:
    """Dynamic stiffness [N/m] of one discrete support: the railpad in series with half
    a sleeper (M_s/2) on the ballast, k_d = Z_p (Z_b - w^2 m_s) / (Z_p + Z_b - w^2 m_s).
    omega in rad/s."""
    t = table2_inputs(params, "fe2d")
    zp = t.railpad.dynamic_stiffness(omega)
    zs = t.ballast.dynamic_stiffness(omega) - np.asarray(omega) ** 2 * t.sleeper_mass
    return zp * zs / (zp + zs)


def _continuous_foundation(params: TrackParameters, omega):
    """Foundation dynamic stiffness per unit length [N/m^2] of the continuous model:
    pad k_p/L_s, sleeper mass M_s/(2 L_s), ballast k_b/L_s (Table 2)."""
    t = table2_inputs(params, "analytical")
    zp = t.railpad.dynamic_stiffness(omega)
    zs = t.ballast.dynamic_stiffness(omega) - np.asarray(omega) ** 2 * t.sleeper_mass
    return zp * zs / (zp + zs)


def _symmetric_point_load(ei, gs, m, rho_i, omega, foundation):
    """Closed-form point receptance [m/N] of an infinite Timoshenko beam on a continuous
    foundation (complex stiffness per length ``foundation``), and its two decaying
    exponents mu_j and amplitudes a_j (w(x) = sum a_j exp(mu_j |x|) per unit force)."""
    S = foundation - m * omega**2
    J = rho_i * omega**2
    # EI D mu^4 + (D J - S EI) mu^2 + S (D - J) = 0
    a = ei * gs
    b = gs * J - S * ei
    c = S * (gs - J)
    disc = np.sqrt(b * b - 4 * a * c + 0j)
    mu2 = np.stack([(-b + disc) / (2 * a), (-b - disc) / (2 * a)])
    mu = np.sqrt(mu2 + 0j)
    # choose the root decaying (or, undamped, travelling) away from the load in +x
    flip = (mu.real > 1e-12 * np.abs(mu)) | ((np.abs(mu.real) <= 1e-12 * np.abs(mu)) & (mu.imag > 0))
    mu = np.where(flip, -mu, mu)
    # per unit amplitude of w: Q = S w / mu, psi = -Q / (EI mu^2 + J)
    q = S / mu
    psi = -q / (ei * mu2 + J)
    # psi(0) = 0 (symmetry) and Q(0+) = -F/2 with F = 1
    det = psi[0] * q[1] - psi[1] * q[0]
    a0 = (0.5 * psi[1]) / det
    a1 = -(0.5 * psi[0]) / det
    return a0 + a1, mu, np.stack([a0, a1])


def continuous_receptance(params: TrackParameters, frequencies_hz) -> np.ndarray:
    """Point receptance [m/N] of an infinite Timoshenko rail on a continuous two-layer
    support (pad k_p/L_s, distributed sleeper mass M_s/(2 L_s), ballast k_b/L_s; Table 2),
    closed form, at ``frequencies_hz`` [Hz]."""
    w = _omega(frequencies_hz)
    ei, gs, m, rho_i = _rail(params)
    h, _, _ = _symmetric_point_load(ei, gs, m, rho_i, w, _continuous_foundation(params, w))
    return h


def free_rail_green_function(params: TrackParameters, omega: float, x) -> np.ndarray:
    """Displacement [m/N] at distance ``x`` [m] from a unit harmonic point force on an
    infinite, unsupported Timoshenko rail at angular frequency ``omega`` [rad/s]."""
    ei, gs, m, rho_i = _rail(params)
    _, mu, amp = _symmetric_point_load(ei, gs, m, rho_i, np.atleast_1d(omega), 0.0)
    ax = np.abs(np.asarray(x, dtype=float))
    return amp[0, 0] * np.exp(mu[0, 0] * ax) + amp[1, 0] * np.exp(mu[1, 0] * ax)


def _state_matrix(ei, gs, m, rho_i, omega):
    return np.array([
        [0, 1, 0, 1 / gs],
        [0, 0, 1 / ei, 0],
        [0, -rho_i * omega**2, 0, -1],
        [-m * omega**2, 0, 0, 0],
    ], dtype=complex)


def _power_flow(s, omega):
    w, psi, mom, q = s
    return -0.5 * np.real(mom * np.conj(1j * omega * psi) + q * np.conj(1j * omega * w))


def _decaying_subspaces(T, omega, scale, tol=1e-9):
    """Bases (4x2 each) of the Floquet waves of bay map T that go away from the load to
    the right (|lambda| < 1) and to the left (|lambda| > 1); where a pair sits on the
    unit circle (no damping) the direction of power flow decides
    (:func:`~trackcore.floquet.split_floquet_waves`).  T acts on the scaled state
    ``scale * s``."""
    return split_floquet_waves(T, lambda v: _power_flow(v / scale, omega), tol=tol,
                               where=f" at {omega / (2 * np.pi):g} Hz")


def discrete_receptance(params: TrackParameters, frequencies_hz, load_position: str = "sleeper") -> np.ndarray:
    """Point receptance [m/N] of an infinite Timoshenko rail on discrete supports every
    L_s (each: railpad k_p, c_p - half sleeper M_s/2 - ballast k_b, c_b; Table 2 Model 2
    column), loaded above a sleeper (``load_position="sleeper"``) or at mid-span
    (``"midspan"``), at ``frequencies_hz`` [Hz].  Exact (periodic-structure theory)."""
    if load_position not in ("sleeper", "midspan"):
        raise ParameterError(f"load_position must be 'sleeper' or 'midspan', got {load_position!r}")
    w_all = _omega(frequencies_hz)
    ei, gs, m, rho_i = _rail(params)
    L = params.sleeper_spacing
    x0 = 0.0 if load_position == "sleeper" else 0.5 * L   # load position from the support
    kd = support_dynamic_stiffness(params, w_all)
    out = np.empty(w_all.size, dtype=complex)
    # scale the state to one unit (length): (w, psi L, M L^2/EI, Q L^3/EI); without this the
    # bay matrix mixes 1e-9 and 1e8 entries and its Floquet split is lost to round-off
    scale = np.array([1.0, L, L**2 / np.real(ei), L**3 / np.real(ei)])
    for i, (w, k) in enumerate(zip(w_all, kd)):
        A = scale[:, None] * _state_matrix(ei, gs, m, rho_i, w) / scale[None, :]
        P = np.eye(4, dtype=complex)
        P[3, 0] = k * scale[3]            # support reaction: Q jumps by +k_d w
        # map from just right of the load point to the same point one bay to the right
        T = sla.expm(A * x0) @ P @ sla.expm(A * (L - x0))
        right, left = _decaying_subspaces(T, w, scale)
        # s(0+) = right a ; s(0+) - (state left of the load after any support jump) = -F e4
        jump = np.array([0, 0, 0, -scale[3]])
        coef = np.linalg.solve(np.column_stack([right, -left]), jump)
        out[i] = (right @ coef[:2])[0]
    return out


def discrete_receptance_truncated(params: TrackParameters, frequencies_hz, load_position: str = "sleeper",
                                  n_supports_each_side: int = 200) -> np.ndarray:
    """Point receptance [m/N] of the discretely supported rail by superposition: the
    free Timoshenko rail's Green's function G plus the reactions of 2N+1 supports
    (N = ``n_supports_each_side``) around the load, (I + k_d G) w = G_load F, a symmetric
    Toeplitz system.  An independent check of :func:`discrete_receptance`; it converges
    as the waves decay over N bays."""
    w_all = _omega(frequencies_hz)
    L = params.sleeper_spacing
    N = int(n_supports_each_side)
    if load_position == "sleeper":
        xs = L * np.arange(-N, N + 1)
    elif load_position == "midspan":
        xs = L * (np.arange(-N, N + 2) - 0.5)
    else:
        raise ParameterError(f"load_position must be 'sleeper' or 'midspan', got {load_position!r}")
    kd = support_dynamic_stiffness(params, w_all)
    out = np.empty(w_all.size, dtype=complex)
    for i, (w, k) in enumerate(zip(w_all, kd)):
        col = k * free_rail_green_function(params, w, xs - xs[0])
        col[0] += 1.0
        g_load = free_rail_green_function(params, w, xs)
        ws = sla.solve_toeplitz((col, col), g_load)  # complex symmetric, not Hermitian
        out[i] = free_rail_green_function(params, w, 0.0) - k * np.dot(g_load, ws)
    return out


def pinned_pinned_frequency(params: TrackParameters) -> float:
    """Pinned-pinned frequency [Hz]: the free Timoshenko rail's bending wave of
    wavelength 2 L_s (nodes at every support)."""
    ei, gs, m, rho_i = (np.real(v) for v in _rail(params))
    k = np.pi / params.sleeper_spacing

    # with mu = i k: EI D k^4 - (D J - S EI) k^2 + S (D - J) = 0, J = rho I w^2, S = -m' w^2,
    # a quadratic in W = w^2: m' rho I W^2 - b W + EI D k^4 = 0; the bending branch is the
    # smaller root (a bracket at the Euler-Bernoulli value fails for short, deep spans)
    a = m * rho_i
    b = k**2 * (gs * rho_i + m * ei) + m * gs
    c = ei * gs * k**4
    w2 = 2 * c / (b + np.sqrt(b * b - 4 * a * c))
    return float(np.sqrt(w2) / (2 * np.pi))
