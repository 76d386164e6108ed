"""Non-reflecting track ends in the frequency domain: the dynamic stiffness of the
semi-infinite periodic track beyond a cut through the rails at a sleeper.

A model whose rail runs from its first sleeper to its last (:class:`~trackcore.models.
rail.RailMesh`) continues the periodic track exactly when, at each end node, the
semi-infinite track beyond it is attached: bays of one rail span plus the support (railpad,
sleeper, ballast) at the far end of the span, repeated.  Its end dynamic stiffness Z(omega)
(force and moment applied at the cut -> w, theta of each rail) follows from the Floquet
waves going away from the cut (:mod:`trackcore.floquet`).  Two versions:

* :func:`fe_end_stiffness` -- the semi-infinite FE track of the model's own mesh (rail
  elements per span): with it a model of a few bays equals the infinite FE track to
  round-off, for any load position within it;
* :func:`analytical_end_stiffness` -- the exact Timoshenko rail between the supports
  (the bay map of :func:`trackcore.analytical.discrete_receptance`): the only error left
  is the FE mesh error of the model's interior.

The support enters through its dynamic stiffness at the rail seats (one per rail, a
``n_rails x n_rails`` matrix: the sleeper couples the rails of a 3D model); the default
is Model 2's half sleeper on pad and ballast (:func:`trackcore.analytical.
support_dynamic_stiffness`).  Dofs at a cut: (w_1, theta_1, w_2, theta_2, ...) [m, rad],
rail by rail; Z in [N/m, N, N m per rad].  Derivation and measurements:
``docs/track_ends.md``.  Frequency domain only (Z is not a polynomial in omega).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.linalg as sla

from . import analytical
from .floquet import face_transfer_matrix, transfer_end_stiffness
from .models.rail import rail_matrices
from .parameters import NumericalError, ParameterError, TrackParameters
from .system import BoundaryStiffness

__all__ = ["END_TYPES", "fe_end_stiffness", "analytical_end_stiffness", "rail_span_face_stiffness", "TrackEnds",
           "model_ends"]

#: The end stiffnesses :class:`TrackEnds` can attach: "fe" (the model's own semi-infinite FE
#: track) and "analytical" (exact Timoshenko rail between the supports).
END_TYPES = ("fe", "analytical")

SeatStiffness = Callable[[float], np.ndarray]


def _model2_seat(params: TrackParameters) -> SeatStiffness:
    return lambda omega: np.atleast_2d(analytical.support_dynamic_stiffness(params, omega))


def _seat(params, seat_stiffness, n_rails, omega) -> np.ndarray:
    k = np.atleast_2d(np.asarray((seat_stiffness or _model2_seat(params))(omega), dtype=complex))
    if k.shape != (n_rails, n_rails):
        raise ParameterError(f"seat_stiffness must give a {n_rails}x{n_rails} matrix (n_rails={n_rails}), "
                             f"got shape {k.shape}")
    return k


def _check(omega, side, n_rails):
    w = float(omega)
    if not (np.isfinite(w) and w >= 0):
        raise ParameterError(f"omega must be finite and >= 0 rad/s, got {omega!r}")
    if side not in ("right", "left"):
        raise ParameterError(f"side must be 'right' or 'left', got {side!r}")
    if isinstance(n_rails, bool) or int(n_rails) != n_rails or n_rails < 1:
        raise ParameterError(f"n_rails must be an integer >= 1, got {n_rails!r}")
    return w


def _finite(z, what, omega):
    if not np.all(np.isfinite(z)):
        raise NumericalError(f"{what} is not finite at {omega / (2 * np.pi):g} Hz")
    return z


def _units(params: TrackParameters, n_rails: int):
    """(d, f0): face dofs scaled to length units (theta L_s) and forces to EI / L_s^3."""
    L = params.sleeper_spacing
    return np.tile([1.0, L], n_rails), params.rail_bending_stiffness / L**3


class TrackEnds:
    """End dynamic stiffnesses of a model's two rail ends, evaluated together per
    frequency: ``kind`` "fe" (rail of ``elements_per_span`` elements) or "analytical",
    ``n_rails`` rails, supports of ``seat_stiffness(omega)`` [N/m] (n_rails x n_rails;
    default Model 2's).  ``pairs(omegas)`` -> stacked (Z_left, Z_right), ``pair(omega)``
    one of them, ``blocks``/``block`` -> block-diag(Z_left, Z_right) [N/m, N, N m], omega
    in rad/s."""

    def __init__(self, params: TrackParameters, kind: str = "fe", *, elements_per_span: int = 8,
                 seat_stiffness: SeatStiffness | None = None, n_rails: int = 1, rail_element: str = "iie"):
        if kind not in END_TYPES:
            raise ParameterError(f"kind must be one of {END_TYPES}, got {kind!r}")
        _check(0.0, "right", n_rails)
        self.params, self.kind, self.n_rails = params, kind, int(n_rails)
        self.seat_stiffness = seat_stiffness
        if kind == "fe":
            n = int(elements_per_span)
            if isinstance(elements_per_span, bool) or n != elements_per_span or n < 1:
                raise ParameterError(f"elements_per_span must be an integer >= 1, got {elements_per_span!r}")
            ke, khe, me = rail_matrices(params, np.array([0.0, params.sleeper_spacing / n]), rail_element)
            self._element = ((ke + 1j * khe).toarray(), me.toarray())     # all elements of a span are equal
        self.elements_per_span = int(elements_per_span)
        self.rail_element = rail_element

    # ---------------------------------------------------------------- FE semi-infinite track
    def span_face_stiffness(self, omega) -> np.ndarray:
        """One FE rail span condensed onto its end nodes, (w_0, theta_0, w_L, theta_L)
        4x4 [N/m, N, N m] (stacked (n, 4, 4) for n frequencies), omega in rad/s; singular
        at the resonances of the span clamped at both ends (the end stiffness does not use
        it)."""
        if self.kind != "fe":
            raise ParameterError("span_face_stiffness needs kind='fe'")
        if "_rail" not in self.__dict__:
            n = self.elements_per_span
            k, kh, m = rail_matrices(self.params, np.linspace(0.0, self.params.sleeper_spacing, n + 1),
                                     self.rail_element)
            k, m = (k + 1j * kh).toarray(), m.toarray()
            b = np.array([0, 1, 2 * n, 2 * n + 1])
            r = np.setdiff1d(np.arange(k.shape[0]), b)           # inner nodes and element interiors
            self._rail = tuple((a[np.ix_(b, b)], a[np.ix_(b, r)], a[np.ix_(r, b)], a[np.ix_(r, r)]) for a in (k, m))
        w2 = np.asarray(omega, dtype=float)[..., None, None] ** 2
        (kbb, kbr, krb, krr), (mbb, mbr, mrb, mrr) = self._rail
        if krr.size == 0:
            return kbb - w2 * mbb
        return kbb - w2 * mbb - (kbr - w2 * mbr) @ np.linalg.solve(krr - w2 * mrr, krb - w2 * mrb)

    def _fe_pairs(self, w):
        nr = self.n_rails
        k = 2 * nr
        d, f0 = _units(self.params, nr)
        # one element's transfer matrix on (w, theta L, F L^3/EI, M L^2/EI), raised to the
        # elements per span: the span's transfer matrix, without the span's face stiffness (which is
        # singular at the clamped-span resonances, 1357 Hz for Table 1)
        ke, me = self._element
        de = ke[None] - w[:, None, None] ** 2 * me[None]
        if de.shape[-1] > 4:                 # the element's interior (bubble) dofs, condensed exactly
            de = de[:, :4, :4] - de[:, :4, 4:] @ np.linalg.solve(de[:, 4:, 4:], de[:, 4:, :4])
        de = de / (f0 * np.outer(np.tile(d[:2], 2), np.tile(d[:2], 2)))
        span = np.linalg.matrix_power(face_transfer_matrix(de), self.elements_per_span)
        T = np.zeros((w.size, 2 * k, 2 * k), dtype=complex)
        for r in range(nr):                  # state (u, f) = (w_1, theta_1, w_2, ..., F_1, M_1, F_2, ...)
            idx = np.array([2 * r, 2 * r + 1, k + 2 * r, k + 2 * r + 1])
            T[:, idx[:, None], idx[None, :]] = span
        return self._with_supports(T, w, d, f0)

    # ---------------------------------------------------------------- continuum rail
    def _analytical_pairs(self, w):
        p, nr = self.params, self.n_rails
        k = 2 * nr
        ei, gs, m, rho_i = analytical._rail(p)
        L = p.sleeper_spacing
        d, f0 = _units(p, nr)
        # the bay map of analytical.discrete_receptance on s = (w, psi L, M L^2/EI, Q L^3/EI), changed
        # to the face state (u, f) = (w, theta L, F L^3/EI, M L^2/EI) with the force and moment applied
        # to the rail beyond the cut, (F, M_applied) = -(Q, M): the same units as the FE bay's
        scale = np.array([1.0, L, L**2 / np.real(ei), L**3 / np.real(ei)])
        a = np.stack([scale[:, None] * analytical._state_matrix(ei, gs, m, rho_i, wi) / scale[None, :] for wi in w])
        to_face = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, -1], [0, 0, -1, 0]], dtype=float)
        span = to_face @ sla.expm(a * L) @ to_face.T           # to_face is its own inverse's transpose
        T = np.zeros((w.size, 2 * k, 2 * k), dtype=complex)
        for r in range(nr):
            idx = np.array([2 * r, 2 * r + 1, k + 2 * r, k + 2 * r + 1])
            T[:, idx[:, None], idx[None, :]] = span
        return self._with_supports(T, w, d, f0)

    def _with_supports(self, T, w, d, f0):
        """(Z_left, Z_right) [N/m, N, N m] from the span transfer matrices T (scaled face
        state) and the supports at the far end of each span."""
        nr = self.n_rails
        k = 2 * nr
        kseat = np.stack([_seat(self.params, self.seat_stiffness, nr, wi) for wi in w]) / f0
        seat_w = 2 * np.arange(nr)
        # the support at the far end of the span: the force on the next bay loses k_seat w
        jump = np.tile(np.eye(2 * k, dtype=complex), (w.size, 1, 1))
        jump[:, (k + seat_w)[:, None], seat_w[None, :]] = -kseat
        z_right, z_left = transfer_end_stiffness(jump @ T, w)
        # the chain of these bays going to -x ends at a support (its last bay's far end), but the
        # model keeps the support at the cut: take it off the left end stiffness
        z_left[:, seat_w[:, None], seat_w[None, :]] -= kseat
        unscale = f0 * d[:, None] * d[None, :]
        return z_left * unscale, z_right * unscale

    def pairs(self, omega) -> tuple[np.ndarray, np.ndarray]:
        """(Z_left, Z_right) [N/m, N, N m], stacked (n_freq, 2 n_rails, 2 n_rails), at
        the angular frequencies ``omega`` [rad/s]: the stiffnesses to add at the model's
        first and last rail node."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        for wi in w:
            _check(wi, "right", self.n_rails)
        if self.kind == "fe":
            zl, zr = self._fe_pairs(w)
        else:
            zl, zr = self._analytical_pairs(w)
        for z, what in ((zl, "left end stiffness"), (zr, "right end stiffness")):
            bad = ~np.all(np.isfinite(z), axis=(1, 2))
            if bad.any():
                _finite(z[bad][0], what, w[bad][0])
        return zl, zr

    def pair(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """(Z_left, Z_right) [N/m, N, N m], 2 n_rails square each, at ``omega`` [rad/s]."""
        zl, zr = self.pairs([omega])
        return zl[0], zr[0]

    def blocks(self, omega) -> np.ndarray:
        """block-diag(Z_left, Z_right) [N/m, N, N m], stacked over ``omega`` [rad/s]."""
        zl, zr = self.pairs(omega)
        k = zl.shape[-1]
        out = np.zeros((zl.shape[0], 2 * k, 2 * k), dtype=complex)
        out[:, :k, :k], out[:, k:, k:] = zl, zr
        return out

    def block(self, omega: float) -> np.ndarray:
        """block-diag(Z_left, Z_right) [N/m, N, N m] at ``omega`` [rad/s]."""
        return self.blocks([omega])[0]


def fe_end_stiffness(params: TrackParameters, omega: float, *, elements_per_span: int = 8,
                     seat_stiffness: SeatStiffness | None = None, n_rails: int = 1,
                     side: str = "right", rail_element: str = "iie") -> np.ndarray:
    """End dynamic stiffness Z [N/m, N, N m per rad] (2 n_rails square; dofs w, theta
    per rail) of the semi-infinite FE track beyond a cut at a sleeper, at ``omega``
    [rad/s]: bays of ``elements_per_span`` rail elements (``rail_element``) and the support
    ``seat_stiffness(omega)`` [N/m] at the far end, going to +x (``side="right"``: the
    model's last node) or -x ("left": its first).  Default support: Model 2's."""
    _check(omega, side, n_rails)
    zl, zr = TrackEnds(params, "fe", elements_per_span=elements_per_span, seat_stiffness=seat_stiffness,
                       n_rails=n_rails, rail_element=rail_element).pair(omega)
    return zr if side == "right" else zl


def analytical_end_stiffness(params: TrackParameters, omega: float, *, seat_stiffness: SeatStiffness | None = None,
                             n_rails: int = 1, side: str = "right") -> np.ndarray:
    """End dynamic stiffness Z [N/m, N, N m per rad] (2 n_rails square; dofs w, theta
    per rail) of the semi-infinite track with the exact Timoshenko rail beyond a cut at a
    sleeper, at ``omega`` [rad/s]; as :func:`fe_end_stiffness` otherwise."""
    _check(omega, side, n_rails)
    zl, zr = TrackEnds(params, "analytical", seat_stiffness=seat_stiffness, n_rails=n_rails).pair(omega)
    return zr if side == "right" else zl


def rail_span_face_stiffness(params: TrackParameters, omega: float, elements_per_span: int = 8) -> np.ndarray:
    """One FE rail span (``elements_per_span`` IIE elements, L_s) condensed onto its end
    nodes: 4x4 dynamic stiffness [N/m, N, N m] in (w_0, theta_0, w_L, theta_L) at
    ``omega`` [rad/s] (infinite at the clamped-span resonances)."""
    return TrackEnds(params, "fe", elements_per_span=elements_per_span).span_face_stiffness(float(omega))


def model_ends(params: TrackParameters, mesh, rail_offsets=(0,), seat_stiffness: SeatStiffness | None = None):
    """The :class:`~trackcore.system.BoundaryStiffness` of a model's semi-infinite ends, or
    None unless ``mesh.ends`` asks for them: ``mesh`` a
    :class:`~trackcore.models.rail.RailMesh`, ``rail_offsets`` the first dof of each rail
    in the model, ``seat_stiffness(omega)`` [N/m] the model's support at the rail seats
    (n_rails square; default Model 2's).  Dofs: first node of each rail, then last."""
    kind = mesh.semi_infinite
    if kind is None:
        return None
    ends = TrackEnds(params, kind, elements_per_span=mesh.elements_per_span, seat_stiffness=seat_stiffness,
                     n_rails=len(rail_offsets), rail_element=mesh.rail_element)
    first, last = mesh.end_dofs
    dofs = tuple(int(o + d) for end in (first, last) for o in rail_offsets for d in end)
    return BoundaryStiffness(dofs, ends.block, f"semi-infinite track ends (ends={mesh.ends!r})", batch=ends.blocks)
