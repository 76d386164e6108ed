"""Passive mechanical networks that stand in for the semi-infinite track in the time domain.

The end dynamic stiffness Z(omega) of the semi-infinite track (:mod:`trackcore.track_ends`)
is not a polynomial in omega, so it has no M, C, K.  A :class:`EndNetwork` approximates it
with a few extra dofs of positive masses, springs and dashpots: a port spring, dashpot and
mass matrix (K_0, C_0, M_0, positive semidefinite) at the end dofs plus branches, each a
mass m_j on a spring k_j (and dashpot c_j) hung from a rigid lever of the end node (the
direction r_j: r_j . u is the displacement of a point of the lever) and tied to rigid
ground by a spring g_j and a dashpot d_j.  Branch j adds the rank-one term

    phi_j(s) r_j r_j^T,  phi_j = y_a y_m / (y_a + y_m),  y_a = k_j + c_j s,
    y_m = m_j s^2 + d_j s + g_j,  s = i omega,

so the network is passive and its matrices are symmetric positive semidefinite by
construction (time dependence e^{i omega t}: Im Z >= 0 for omega > 0).  Appended to a
model's M, C, K it gives a second-order system like any other (reduction, steppers, FMUs).

:func:`fit_end_network` fits one to a sampled Z: non-negative least squares over a
dictionary of branches (resonances on a log grid and a dense pinned-pinned grid, several
damping ratios and lever directions), weighted by the first-order error of the model's
driving-point receptance it causes, pruned to ``max_dofs`` internal dofs, then least
squares on the exact receptance error with minimax (Lawson) rounds and bounded branch
relaxation rates.  Two rails (Models 3-4): one network per rail combination
(:func:`rail_ports`, :meth:`EndNetwork.through`, :func:`joined`).  The networks of the
Table 1 parameters (and Model 2's with 0.6 m sleeper spacing) are shipped in
``end_network_fits/``.  Derivation, choices and
measurements: ``docs/end_networks.md``.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
import warnings
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .analytical import pinned_pinned_frequency
from .linalg import single_blas_thread
from .parameters import NumericalError, ParameterError, TrackParameters, changed_from_table1
from .system import SecondOrderSystem
from .user_cache import cache_directory

__all__ = ["EndNetwork", "joined", "fit_end_network", "fit_model_end_network", "passivity_margin", "append_networks",
           "with_end_networks", "system_networks", "slowest_band_mode", "fit_load_nodes", "network_facts", "UNDAMPED_DECAY",
           "fit_frequencies", "model_fit_data", "rail_ports", "pinned_pinned_scale", "FIT_BAND", "PINNED_PINNED_BAND",
           "DENSE_RESONANCE_BAND", "DECAY_BOUND_VERSIONS", "MAX_NETWORK_DOFS", "NETWORK_DOFS", "FIT_VERSION",
           "IMPEDANCE_WEIGHT", "FIT_ITERATIONS", "FIT_STAGES", "BAND_BRANCHES", "BAND_BRANCH_HZ", "BAND_STAGE", "fit_file_name", "with_band_branches", "SLOWEST_RATE", "FASTEST_RATE", "SHIPPED_FITS",
           "save_network", "load_network", "NetworkNotFittedError", "fits_refused", "fit_progress"]

#: Band [Hz] the end networks are fitted on (wider than the 10 Hz - 2 kHz of the models).
FIT_BAND = (5.0, 3000.0)
#: Band [Hz] of the dense fit grid (the track's pinned-pinned band, where the end stiffness
#: has its stop-band edges), for Table 1's pinned-pinned frequency (942.3 Hz); this band,
#: DENSE_RESONANCE_BAND and BAND_BRANCH_HZ move with a track's own pinned-pinned frequency
#: (:func:`pinned_pinned_scale`).
PINNED_PINNED_BAND = (860.0, 1100.0)
#: Band [Hz] of the dictionary's dense resonance grid (Table 1's pinned-pinned frequency).
DENSE_RESONANCE_BAND = (880.0, 1060.0)
#: Largest number of internal dofs of one end network (a fit asks for at most this).
MAX_NETWORK_DOFS = 40
#: Internal dofs per end of the networks the models attach (the dictionary's, then the band
#: branches).
NETWORK_DOFS = 20
#: Weight of the relative impedance error beside the receptance error in the models' fits.
IMPEDANCE_WEIGHT = 0.2
#: Least-squares evaluations of the models' fits.
FIT_ITERATIONS = 5000
#: The models' fit after the dictionary start and its FIT_ITERATIONS least-squares
#: evaluations: stages (Lawson rounds, evaluations per least-squares run), each stage
#: restarting from the last network with equal weights.
FIT_STAGES = ((6, 400), (8, 400), (10, 400))
#: Then BAND_BRANCHES lightly damped branches (resonances evenly over BAND_BRANCH_HZ [Hz],
#: damping ratio 0.01, springs 3e-4 x the median |Z_ww|: they start with no effect) are
#: added for a last stage of BAND_STAGE: the pinned-pinned band's stop-band edges.
BAND_BRANCHES = 6
BAND_BRANCH_HZ = (935.0, 990.0)
BAND_STAGE = (10, 400)
#: Smallest and largest relaxation rate [rad/s] of a branch (1 Hz, 30 kHz): no nearly free
#: slow mode, no stiff pair of modes.
SLOWEST_RATE = 2 * np.pi
FASTEST_RATE = 2 * np.pi * 3e4
#: Version of the fit; part of the cache key (bump it when the fit changes).
FIT_VERSION = "end-network-5"
#: The fit versions with the decay bound of :class:`_BranchRates` (5: the pinned-pinned
#: bands move with the track's pinned-pinned frequency; the same fit for Table 1's).
DECAY_BOUND_VERSIONS = ("end-network-4", "end-network-5")
#: Networks fitted for the Table 1 parameters (and Model 2's with 0.6 m sleeper spacing),
#: shipped with the package (file names: the fit's key).
SHIPPED_FITS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "end_network_fits")

#: Decay rate [1/s] below which a mode (in FIT_BAND) of a model with freshly fitted networks
#: counts as nearly undamped, a time constant above 100 s: its build warns
#: (:func:`with_end_networks`).
UNDAMPED_DECAY = 0.01
#: Largest model (dofs) whose modes are checked after a fresh fit (dense eigenvalues).
MODE_CHECK_DOFS = 3000

#: Networks fitted in this process, by cache key.
_FITTED: dict[str, "EndNetwork"] = {}

#: Why a fit is refused in this context (:func:`fits_refused`), else None.
_REFUSAL: ContextVar[str | None] = ContextVar("trackcore_end_network_fit_refusal", default=None)
#: Where a fit in this context reports its stages (:func:`fit_progress`), else None.
_PROGRESS = ContextVar("trackcore_end_network_fit_progress", default=None)


class NetworkNotFittedError(ParameterError):
    """A model with ends='semi_infinite_network' whose networks are neither shipped nor
    in the cache, built where a fit (tens of minutes) is refused (:func:`fits_refused`)."""


@contextmanager
def fit_progress(report):
    """Within it, :func:`fit_model_end_network` calls ``report(message: str)`` after each
    stage of a fit (its largest error so far and the time taken)."""
    token = _PROGRESS.set(report)
    try:
        yield
    finally:
        _PROGRESS.reset(token)


@contextmanager
def fits_refused(how_to_fit: str):
    """Within it, :func:`fit_model_end_network` raises :class:`NetworkNotFittedError`
    (its message ends with ``how_to_fit``) instead of fitting a network it does not find:
    for a simulator's initialisation, which must not run for tens of minutes."""
    token = _REFUSAL.set(how_to_fit)
    try:
        yield
    finally:
        _REFUSAL.reset(token)


def _table1_pinned_pinned_hz() -> float:
    return pinned_pinned_frequency(TrackParameters())


def pinned_pinned_scale(pinned_pinned_hz: float | None) -> float:
    """The factor the fit's pinned-pinned bands are moved by for a track whose pinned-pinned
    frequency is ``pinned_pinned_hz`` [Hz] (:func:`trackcore.analytical.pinned_pinned_frequency`):
    its ratio to Table 1's (942.3 Hz); 1 for None (Table 1's track)."""
    if pinned_pinned_hz is None:
        return 1.0
    if not (np.isfinite(pinned_pinned_hz) and pinned_pinned_hz > 0):
        raise ParameterError(f"pinned_pinned_hz must be a positive frequency in Hz, got {pinned_pinned_hz!r}")
    return float(pinned_pinned_hz) / _table1_pinned_pinned_hz()


def _scaled(band, scale):
    return (band[0] * scale, band[1] * scale)


def _psd(name, a, k):
    a = np.zeros((k, k)) if a is None else np.asarray(a, dtype=float)
    if a.shape != (k, k) or not np.all(np.isfinite(a)) or not np.allclose(a, a.T, rtol=1e-12, atol=0):
        raise ParameterError(f"{name} must be a finite symmetric {k}x{k} matrix, got shape {a.shape}")
    if k and np.linalg.eigvalsh(a).min() < -1e-12 * max(np.abs(a).max(), 1e-300):
        raise ParameterError(f"{name} must be positive semidefinite (a passive port element)")
    return 0.5 * (a + a.T)


@dataclass(frozen=True)
class EndNetwork:
    """A passive end network on k end dofs (w [m], theta [rad], ...): port matrices
    ``port_stiffness`` K_0 [N/m ...], ``port_damping`` C_0 [N s/m ...], ``port_mass`` M_0
    [kg ...] (k x k, symmetric PSD) and branches j with lever ``directions`` r_j (n_b x k;
    r_j . u the lever point's displacement [m]), ``coupling_stiffness`` k_j [N/m],
    ``coupling_damping`` c_j [N s/m], ``mass`` m_j [kg] (> 0), ``ground_stiffness`` g_j
    [N/m], ``ground_damping`` d_j [N s/m] (all >= 0).  ``info``: fit facts."""

    directions: np.ndarray
    coupling_stiffness: np.ndarray
    coupling_damping: np.ndarray
    mass: np.ndarray
    ground_stiffness: np.ndarray
    ground_damping: np.ndarray
    port_stiffness: np.ndarray | None = None
    port_damping: np.ndarray | None = None
    port_mass: np.ndarray | None = None
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        r = np.atleast_2d(np.asarray(self.directions, dtype=float))
        nb, k = r.shape
        object.__setattr__(self, "directions", r)
        for name in ("coupling_stiffness", "coupling_damping", "mass", "ground_stiffness", "ground_damping"):
            v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if v.size != nb or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ParameterError(f"{name} must be {nb} finite values >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        if np.any(self.mass <= 0):
            raise ParameterError(f"mass must be > 0 kg for every branch, got {self.mass!r}")
        if not np.all(np.isfinite(r)):
            raise ParameterError("directions must be finite")
        for name in ("port_stiffness", "port_damping", "port_mass"):
            object.__setattr__(self, name, _psd(name, getattr(self, name), k))

    @property
    def n_ports(self) -> int:
        """Number of end dofs k."""
        return self.directions.shape[1]

    @property
    def n_internal(self) -> int:
        """Number of internal dofs (one per branch)."""
        return self.directions.shape[0]

    def branch_stiffness(self, omega) -> np.ndarray:
        """phi_j(omega) [N/m], shape (n_omega, n_b), omega in rad/s."""
        s = 1j * np.atleast_1d(np.asarray(omega, dtype=float))[:, None]
        ya = self.coupling_stiffness + s * self.coupling_damping
        ym = self.mass * s**2 + self.ground_damping * s + self.ground_stiffness
        return ya * ym / (ya + ym)

    def dynamic_stiffness(self, omega) -> np.ndarray:
        """Z(omega) [N/m, N, N m] of the network at its end dofs, shape (n_omega, k, k),
        omega in rad/s (closed form)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        s = 1j * w[:, None, None]
        z = self.port_stiffness + s * self.port_damping + s**2 * self.port_mass
        r = self.directions
        return z + np.einsum("fj,ja,jb->fab", self.branch_stiffness(w), r, r)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, K) [kg, N s/m, N/m ...] of the network, (k + n_b) square, dofs: the k end
        dofs then the branch masses; symmetric PSD (sums of positive elements)."""
        k, nb, r = self.n_ports, self.n_internal, self.directions
        out = []
        for port, coupling, ground in ((self.port_mass, np.zeros(nb), self.mass),
                                       (self.port_damping, self.coupling_damping, self.ground_damping),
                                       (self.port_stiffness, self.coupling_stiffness, self.ground_stiffness)):
            a = np.zeros((k + nb, k + nb))
            a[:k, :k] = port + (r.T * coupling) @ r
            a[:k, k:] = -(r.T * coupling)
            a[k:, :k] = a[:k, k:].T
            a[k:, k:] = np.diag(coupling + ground)
            out.append(a)
        return tuple(out)

    def mirrored(self, signs) -> "EndNetwork":
        """The same network seen through dofs multiplied by ``signs`` (e.g. (1, -1): the
        left end of a track, theta reversed)."""
        d = np.asarray(signs, dtype=float)
        return EndNetwork(self.directions * d, self.coupling_stiffness, self.coupling_damping, self.mass,
                          self.ground_stiffness, self.ground_damping, d[:, None] * self.port_stiffness * d,
                          d[:, None] * self.port_damping * d, d[:, None] * self.port_mass * d, dict(self.info))

    def through(self, ports) -> "EndNetwork":
        """The same network on end dofs u whose combinations ``ports`` [-] (n_u x k,
        orthonormal columns) are its own end dofs, q = ports^T u (e.g. the symmetric
        combination of two rails' w, theta)."""
        p = np.asarray(ports, dtype=float)
        if p.ndim != 2 or p.shape[1] != self.n_ports or not np.allclose(p.T @ p, np.eye(self.n_ports), atol=1e-12):
            raise ParameterError(f"ports must be n x {self.n_ports} with orthonormal columns, got shape {p.shape}")
        return EndNetwork(self.directions @ p.T, self.coupling_stiffness, self.coupling_damping, self.mass,
                          self.ground_stiffness, self.ground_damping, p @ self.port_stiffness @ p.T,
                          p @ self.port_damping @ p.T, p @ self.port_mass @ p.T, dict(self.info))

    def to_arrays(self) -> dict:
        """The network as named arrays (SI), for caching."""
        return dict(directions=self.directions, coupling_stiffness=self.coupling_stiffness,
                    coupling_damping=self.coupling_damping, mass=self.mass, ground_stiffness=self.ground_stiffness,
                    ground_damping=self.ground_damping, port_stiffness=self.port_stiffness,
                    port_damping=self.port_damping, port_mass=self.port_mass)


def joined(networks) -> EndNetwork:
    """One network of all the branches and the summed port matrices of ``networks`` (on
    the same end dofs): they act side by side."""
    nets = list(networks)
    cat = {name: np.concatenate([getattr(n, name) for n in nets]) for name in (
        "coupling_stiffness", "coupling_damping", "mass", "ground_stiffness", "ground_damping")}
    ports = {name: sum(getattr(n, name) for n in nets) for name in ("port_stiffness", "port_damping", "port_mass")}
    return EndNetwork(np.vstack([n.directions for n in nets]), **cat, **ports,
                      info=dict(parts=[dict(n.info) for n in nets]))


def passivity_margin(network: EndNetwork, omega) -> float:
    """min over ``omega`` [rad/s] of the smallest eigenvalue of Im Z(omega) (the
    dissipation matrix, >= 0 for a passive end), relative to max |Z|; and the matrices'
    smallest eigenvalues (relative) if lower.  >= -1e-12 means passive to round-off."""
    z = network.dynamic_stiffness(omega)
    scale = np.abs(z).max() or 1.0
    herm = 0.5 * (z - np.conj(np.swapaxes(z, 1, 2))) / 1j          # (Z - Z^H) / 2i
    lo = float(np.linalg.eigvalsh(herm).min() / scale)
    for a in network.matrices():
        top = np.abs(a).max()
        if top > 0:
            lo = min(lo, float(np.linalg.eigvalsh(a).min() / top))
    return lo


def append_networks(mass, damping, stiffness, attachments) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix, int]:
    """(M, C, K, n_extra): the sparse model matrices grown by the internal dofs of each
    (network, dofs) in ``attachments`` (dofs: the model's end dofs the network's ports
    sit on), internal dofs appended after the model's."""
    n = mass.shape[0]
    blocks = [[], [], []]
    extra = 0
    for net, dofs in attachments:
        mats = net.matrices()
        k, nb = net.n_ports, net.n_internal
        idx = np.concatenate([np.asarray(dofs, dtype=int), n + extra + np.arange(nb)])
        r, c = np.meshgrid(idx, idx, indexing="ij")
        for store, a in zip(blocks, mats):
            store.append((a.ravel(), r.ravel(), c.ravel()))
        if len(dofs) != k:
            raise ValueError(f"network has {k} ports, attached to {len(dofs)} dofs")
        extra += nb
    size = n + extra
    out = []
    for base, store in zip((mass, damping, stiffness), blocks):
        grown = sp.block_diag([sp.csr_matrix(base), sp.csr_matrix((extra, extra))]).tocsr()
        if store:
            v, r, c = (np.concatenate(x) for x in zip(*store))
            grown = grown + sp.csr_matrix((v, (r, c)), shape=(size, size))
        out.append(grown.tocsr())
    return out[0], out[1], out[2], extra


def fit_load_nodes(mesh) -> list[int]:
    """The rail nodes of a :class:`~trackcore.models.rail.RailMesh` whose receptance a
    model's end-network fit weights: above the middle sleeper and, with an even
    ``elements_per_span``, at mid-span of the bay right of it."""
    mid = (mesh.n_sleepers - 1) // 2 * mesh.elements_per_span
    return [mid] + ([mid + mesh.elements_per_span // 2] if mesh.elements_per_span % 2 == 0 else [])


def network_facts(net: EndNetwork) -> dict:
    """The scalar entries of a network's ``info`` (fit facts for a system's ``info``)."""
    return {k: v for k, v in net.info.items() if isinstance(v, (int, float, str))}


def system_networks(info: dict) -> dict:
    """The end networks' facts in a system's ``info``: rail combination name ->
    :func:`network_facts` (Models 3-4: 'symmetric', 'antisymmetric'; Model 2: '');
    empty for a model without fitted ends."""
    if "end_networks" in info:
        return dict(info["end_networks"])
    return {"": info["end_network"]} if "end_network" in info else {}


def slowest_band_mode(system: SecondOrderSystem, band_hz=FIT_BAND) -> tuple[float, float]:
    """(frequency [Hz], decay rate [1/s]) of the least decaying oscillatory mode of the
    viscous ``system`` (M, C, K) whose frequency lies in ``band_hz`` [Hz]; (nan, nan) when
    none does.  Dense eigenvalues of the first-order form: small models only (seconds at
    10^3 dofs)."""
    m, c, k = (a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)
               for a in (system.mass, system.damping, system.stiffness))
    n = m.shape[0]
    mk_mc = np.linalg.solve(m, np.hstack([k, c]))                 # M^-1 K, M^-1 C with one factorisation
    lam = np.linalg.eigvals(np.block([[np.zeros((n, n)), np.eye(n)], [-mk_mc[:, :n], -mk_mc[:, n:]]]))
    f = lam.imag / (2 * np.pi)
    pick = (f >= band_hz[0]) & (f <= band_hz[1])
    if not pick.any():
        return float("nan"), float("nan")
    i = int(np.argmax(lam.real[pick]))
    return float(f[pick][i]), float(-lam.real[pick][i])


def with_end_networks(exact: SecondOrderSystem, right: EndNetwork, end_dofs, info: dict, *,
                      check_modes: bool = False) -> SecondOrderSystem:
    """The model ``exact`` (built with ``ends="semi_infinite"``) with the network ``right``
    at its last end dofs and its mirror image (theta reversed) at its first, instead of
    the exact ends: ``end_dofs`` (first end's k, last end's k), the networks' internal
    dofs appended; ``info`` added to the system's.  ``check_modes`` (after a fresh fit):
    ``info["slowest_band_mode"]`` = (Hz, 1/s) of :func:`slowest_band_mode`, and a
    RuntimeWarning when it decays slower than :data:`UNDAMPED_DECAY` (a fit can leave a
    nearly undamped coupled mode, unfit for the time domain: ``docs/end_networks.md``)."""
    k = right.n_ports
    left = right.mirrored(np.tile([1.0, -1.0], k // 2))
    end_dofs = np.asarray(end_dofs)
    mass, damping, stiffness, extra = append_networks(exact.mass, exact.damping, exact.stiffness,
                                                      [(left, end_dofs[:k]), (right, end_dofs[k:])])
    b = np.vstack([exact.input_matrix, np.zeros((extra, exact.input_matrix.shape[1]))])
    c = np.hstack([exact.output_matrix, np.zeros((exact.output_matrix.shape[0], extra))])
    kh = exact.hysteretic_stiffness
    system = SecondOrderSystem(
        mass=mass, damping=damping, stiffness=stiffness,
        hysteretic_stiffness=None if kh is None else sp.block_diag([kh, sp.csr_matrix((extra, extra))]).tocsr(),
        input_matrix=b, output_matrix=c, input_names=exact.input_names, output_names=exact.output_names,
        info=dict(exact.info, ends="semi_infinite_network", n_network_dofs=extra, **info))
    if check_modes and kh is None and system.n_dofs <= MODE_CHECK_DOFS:
        hz, decay = slowest_band_mode(system)
        system.info["slowest_band_mode"] = (hz, decay)
        if decay < UNDAMPED_DECAY:
            warnings.warn(f"the model with its freshly fitted end networks has a nearly undamped mode at {hz:.1f} Hz "
                          f"(decay {decay:.3g} 1/s, time constant {1 / decay:.3g} s): unfit for time-domain use "
                          "(docs/end_networks.md)", RuntimeWarning, stacklevel=2)
    return system


# ---------------------------------------------------------------------------- fitting
def _dictionary(f_lo, f_hi, dense_band):
    """Normalised branch shapes (omega_j [rad/s], zeta_j, beta_j): y_a = 1, y_m =
    (s/omega_j)^2 + 2 zeta_j s/omega_j + beta_j."""
    rows = []
    for f in np.geomspace(f_lo, f_hi, 30):
        for z in (0.05, 0.3, 1.5):
            for b in (0.0, 1.0):
                rows.append((2 * np.pi * f, z, b))
    if dense_band is not None:
        for f in np.linspace(dense_band[0], dense_band[1], 30):
            for z in (0.003, 0.015):
                for b in (0.0, 1.0):
                    rows.append((2 * np.pi * f, z, b))
    return np.array(rows)


def _shapes(s, dic):
    ym = (s[:, None] / dic[:, 0]) ** 2 + 2 * dic[:, 1] * s[:, None] / dic[:, 0] + dic[:, 2]
    return ym / (1 + ym)


def _sym_entries(z):
    """The k(k+1)/2 independent entries of symmetric (.., k, k), off-diagonals x sqrt 2."""
    k = z.shape[-1]
    iu = np.triu_indices(k)
    w = np.where(iu[0] == iu[1], 1.0, np.sqrt(2.0))
    return z[..., iu[0], iu[1]] * w


@single_blas_thread
def fit_end_network(omega, z_target, *, port_scale: float = 1.0, sensitivities=None, impedance_weight: float = 0.2,
                    max_dofs: int = 20, n_directions: int = 8, dense_band=None, max_iterations: int = 200,
                    compliance=None, start: "EndNetwork | None" = None, minimax_rounds: int = 0,
                    round_iterations: int = 300, slowest_rate: float = 0.0) -> EndNetwork:
    """Fit an :class:`EndNetwork` to the end dynamic stiffness ``z_target`` [N/m, N, N m]
    (n_omega, k, k) sampled at ``omega`` [rad/s] (k = 1 or 2: w, theta).

    ``port_scale`` [m] (e.g. L_s) puts theta in length units for the fit.
    ``sensitivities``: list of (g, h): g (n_omega, n_sides, k) the end-dof responses per
    unit load [m/N, rad/N] of the model with the exact ends (theta already mirrored for
    a left end) and h (n_omega,) its receptance [m/N]: the fit minimises the first-order
    relative receptance error sum_sides g^T dZ g / h, plus ``impedance_weight`` x the
    relative error of Z itself.  At most ``max_dofs`` internal dofs; resonances also on
    a dense grid over ``dense_band`` [Hz] (e.g. the pinned-pinned band).  ``compliance``:
    (n_omega, 2k + n_c, 2k + n_c) receptances [m/N ...] of the model without ends at
    (left end dofs, right end dofs, the n_c load dofs of ``sensitivities``): the
    least-squares stage then fits the exact receptance error, not its first order.
    ``start``: a network to refine (skips the dictionary stage).  ``minimax_rounds``:
    further least-squares runs of ``round_iterations`` evaluations, each reweighting the
    receptance rows by their error (Lawson), towards the smallest largest error.
    ``slowest_rate`` [rad/s]: each branch's relaxation rate (k_j + g_j)/(c_j + d_j) is
    held above it, and (c_j + d_j)/m_j below :data:`FASTEST_RATE`, by a penalty (no
    nearly free slow mode, no stiff pair of modes); so is an underdamped branch's decay
    (c_j + d_j)/(2 m_j) below the band (:class:`_BranchRates`)."""
    # here, not at the top: loaded, scipy.optimize makes a C host of an FMU segfault at exit
    # (see trackcore.fmi.wheel)
    import scipy.optimize as so

    t0 = time.perf_counter()
    w = np.asarray(omega, dtype=float)
    zt = np.asarray(z_target, dtype=complex)
    if w.ndim != 1 or zt.shape[:1] != w.shape or zt.ndim != 3 or zt.shape[1] != zt.shape[2] or zt.shape[1] > 2:
        raise ParameterError(f"z_target must be (n_omega, k, k) with k <= 2, got {zt.shape}")
    if not (np.all(np.isfinite(w)) and np.all(w > 0) and np.all(np.isfinite(zt))):
        raise ParameterError("omega must be finite and > 0 rad/s and z_target finite")
    if isinstance(max_dofs, bool) or int(max_dofs) != max_dofs or not 1 <= max_dofs <= MAX_NETWORK_DOFS:
        raise ParameterError(f"max_dofs must be an integer in [1, {MAX_NETWORK_DOFS}], got {max_dofs!r}")
    if not (np.isfinite(port_scale) and port_scale > 0):
        raise ParameterError(f"port_scale must be > 0 m, got {port_scale!r}")
    if isinstance(minimax_rounds, bool) or int(minimax_rounds) != minimax_rounds or not 0 <= minimax_rounds <= 50:
        raise ParameterError(f"minimax_rounds must be an integer in [0, 50], got {minimax_rounds!r}")
    if minimax_rounds and compliance is None:
        raise ParameterError("minimax_rounds > 0 needs the compliance (the rounds reweight the exact receptance error)")
    if not (np.isfinite(slowest_rate) and 0 <= slowest_rate <= 1e4):
        raise ParameterError(f"slowest_rate must be in [0, 1e4] rad/s, got {slowest_rate!r}")
    k = zt.shape[1]
    dsc = np.array([1.0, port_scale])[:k]                       # u_s = u * dsc (theta -> theta L)
    zs = zt / dsc[None, :, None] / dsc[None, None, :]
    s = 1j * w
    w_ref = float(np.sqrt(w.min() * w.max()))
    nrm = np.linalg.norm(zs, axis=(1, 2))
    f_lo, f_hi = w.min() / (2 * np.pi), w.max() / (2 * np.pi)
    if start is None:
        branches, port, residual_dictionary = _dictionary_start(
            w, zs, nrm, dsc, impedance_weight, sensitivities, max_dofs, n_directions, dense_band, w_ref)
    else:
        branches, port = _parameters_of(start, dsc)
        residual_dictionary = float("nan")
    t_dict = time.perf_counter() - t0
    objective = _Objective(w, zs, nrm, impedance_weight, sensitivities, dsc, compliance)
    z_ref = float(np.median(nrm))
    x0, units = _pack(branches, port, k, z_ref, w_ref)
    lo = np.where(units == -1, -np.inf, -25.0)       # log parameters within e^+-25 of their scale
    hi = np.where(units == -1, np.inf, 25.0)
    lo[units == 2] = np.log(1e-6)                    # masses: not below 1e-6 z_ref / w_ref^2
    off = np.zeros(x0.size, bool)                    # Cholesky off-diagonals are free
    i0 = int(np.flatnonzero(units == 3)[0])
    for blk in range(3):
        off[i0 + blk * _n_chol(k) + k:i0 + (blk + 1) * _n_chol(k)] = True
    lo[off], hi[off] = -np.inf, np.inf
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    nb = len(branches)
    slow = _BranchRates(units, slowest_rate, FASTEST_RATE if slowest_rate > 0 else 0.0, w_ref, w.min())

    def residual(v):
        return np.concatenate([objective.residual(_model(v, nb, k, z_ref, w_ref, s)[0]), slow.residual(v)])

    def jacobian(v):
        return np.concatenate([objective.jacobian(*_model(v, nb, k, z_ref, w_ref, s)[::-1]), slow.jacobian(v)])

    x_fit, evaluations, best = x0, 0, (np.inf, x0, 0)
    for rnd in range(1 + minimax_rounds):
        sol = so.least_squares(residual, x_fit, jac=jacobian, bounds=(lo, hi), method="trf", x_scale="jac",
                               max_nfev=max_iterations if rnd == 0 else round_iterations)
        x_fit, evaluations = sol.x, evaluations + int(sol.nfev)
        errors = objective.errors(_model(x_fit, nb, k, z_ref, w_ref, s)[0])
        if errors.max() < best[0]:                    # the round with the smallest largest error
            best = (float(errors.max()), x_fit, rnd)
        if rnd < minimax_rounds:
            objective.reweight(errors)
    largest, x_fit, best_round = best
    br, port = _unpack(x_fit, nb, k, z_ref, w_ref)
    unscale = dsc[:, None] * dsc[None, :]
    r, ka, ca, m, kg, cg = (np.array(v) for v in zip(*br))
    net = EndNetwork(r * dsc, ka, ca, m, kg, cg, port[0] * unscale, port[1] * unscale, port[2] * unscale)
    net.info.update(dictionary_time_s=t_dict, iterations=evaluations, relative_residual_dictionary=residual_dictionary,
                    largest_fit_error=largest, best_round=best_round)
    zf = net.dynamic_stiffness(w)
    err = np.linalg.norm(zf - zt, axis=(1, 2)) / np.linalg.norm(zt, axis=(1, 2))
    net.info.update(fit_time_s=time.perf_counter() - t0, n_internal=net.n_internal, impedance_error_max=float(err.max()),
                    impedance_error_median=float(np.median(err)), band_hz=(float(f_lo), float(f_hi)))
    return net


def _dictionary_start(w, zs, nrm, dsc, impedance_weight, sensitivities, max_dofs, n_directions, dense_band, w_ref):
    """The dictionary stage: NNLS over branch shapes, pruned to ``max_dofs``; (branches,
    port matrices, relative residual), all in the fit's scaled dofs."""
    import scipy.optimize as so

    k = zs.shape[1]
    s = 1j * w
    if k == 1:
        dirs = np.ones((1, 1))
    else:
        a = np.pi * np.arange(n_directions) / n_directions
        dirs = np.stack([np.cos(a), np.sin(a)], 1)
    rr = np.einsum("da,db->dab", dirs, dirs)                    # (n_d, k, k)
    f_lo, f_hi = w.min() / (2 * np.pi), w.max() / (2 * np.pi)
    dic = _dictionary(f_lo / 2, f_hi * 2, dense_band)
    shapes = np.concatenate([np.ones((w.size, 1)), s[:, None] / w_ref, (s[:, None] / w_ref) ** 2,
                             _shapes(s, dic)], 1)             # (n_omega, 3 + n_dic): K0, C0, M0, branches
    # residual rows: (A x - b), A columns = shape_i * r_d r_d^T
    blocks_a = [impedance_weight * (shapes[:, :, None, None] * _sym_entries(rr)[None, None]) / nrm[:, None, None, None]]
    blocks_b = [impedance_weight * _sym_entries(zs) / nrm[:, None]]
    blocks_a[0] = blocks_a[0].reshape(w.size, -1, blocks_a[0].shape[-1]).transpose(0, 2, 1).reshape(-1, shapes.shape[1] * len(dirs))
    blocks_b[0] = blocks_b[0].reshape(-1)
    for g, h in sensitivities or ():
        gs = np.asarray(g, dtype=complex) * dsc                  # (n_omega, n_sides, k) in scaled dofs
        h = np.asarray(h, dtype=complex)
        proj = np.einsum("fsa,da->fsd", gs, dirs) ** 2           # (r_d . g)^2
        a_rows = (shapes[:, :, None] * proj.sum(1)[:, None, :]) / h[:, None, None]
        blocks_a.append(a_rows.reshape(w.size, -1))
        blocks_b.append(np.einsum("fsa,fab,fsb->f", gs, zs, gs) / h)
    a_all = np.concatenate(blocks_a, 0)
    b_all = np.concatenate(blocks_b)
    A = np.concatenate([a_all.real, a_all.imag], 0)
    b = np.concatenate([b_all.real, b_all.imag])
    nd = len(dirs)
    col_norm = np.linalg.norm(A, axis=0)
    col_norm[col_norm == 0] = 1.0
    An = A / col_norm

    def solve(cols):
        x = np.zeros(A.shape[1])
        if cols.size:
            x[cols] = so.nnls(An[:, cols], b, maxiter=50 * cols.size)[0]
        return x / col_norm

    def n_internal(x):
        coef = x.reshape(-1, nd)[3:]                             # per branch shape, per direction
        used = np.flatnonzero(np.abs(coef).sum(1) > 0)
        return used, sum(min(int((coef[j] > 0).sum()), k) for j in used)

    cols = np.arange(A.shape[1])
    x = solve(cols)
    used, count = n_internal(x)
    while count > max_dofs:                                      # drop the least useful branch shapes, refit
        contrib = np.array([np.linalg.norm(A[:, (3 + j) * nd:(4 + j) * nd] @ x[(3 + j) * nd:(4 + j) * nd])
                            for j in used])
        drop = max(1, (count - max_dofs) // 3)
        used = np.delete(used, np.argsort(contrib)[:drop])
        keep = np.concatenate([np.arange(3 * nd)] + [np.arange((3 + j) * nd, (4 + j) * nd) for j in used])
        x = solve(keep)
        used, count = n_internal(x)
    coef = x.reshape(-1, nd)
    port = [np.einsum("d,dab->ab", coef[i], rr) * sc for i, sc in enumerate((1.0, 1 / w_ref, 1 / w_ref**2))]
    branches = []
    for j in used:
        rj = np.einsum("d,dab->ab", coef[3 + j], rr)
        lam, vec = np.linalg.eigh(rj)
        for lv, v in zip(lam, vec.T):
            if lv > 1e-14 * lam.max():
                om, zeta, beta = dic[j]
                branches.append((v, lv, 0.0, lv / om**2, beta * lv, 2 * zeta * lv / om))
    if not branches:
        raise NumericalError("end network fit found no branch (target not resonant?)")
    return branches, port, float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))


class _Objective:
    """The fit's residual from the scaled Z_fit(omega): relative impedance error rows and
    relative receptance error rows (real, imaginary): first order in dZ, or exact
    through the model's compliance at its end and load dofs when given."""

    def __init__(self, w, zs, nrm, weight, sensitivities, dsc, compliance=None):
        self.nrm, self.weight, self.dsc, self.zs = nrm, weight, dsc, zs
        self.sens = [(np.asarray(g, dtype=complex) * dsc, np.asarray(h, dtype=complex)) for g, h in sensitivities or ()]
        self.exact = None
        if compliance is not None and self.sens:
            self.exact = np.linalg.inv(np.asarray(compliance, dtype=complex))      # condensed dynamic stiffness
        self.row_weight = np.ones(len(self.sens) * w.size) if self.exact is not None else None
        self.b = self._impedance_rows(zs[:, None])[:, 0]
        if self.exact is None:
            self.b = np.concatenate([self.b, self._first_order(zs[:, None])[:, 0]])

    def _impedance_rows(self, z):                        # z (n_w, n_p, k, k) -> (rows, n_p) real
        c = (self.weight * _sym_entries(z) / self.nrm[:, None, None]).transpose(0, 2, 1).reshape(-1, z.shape[1])
        return np.concatenate([c.real, c.imag], 0)

    def _first_order(self, z, gs=None):
        out = []
        for c, (g, h) in enumerate(self.sens):
            g = g if gs is None else gs[c]
            out.append(np.einsum("fsa,fpab,fsb->fp", g, z, g) / h[:, None])
        if not out:
            return np.zeros((0, z.shape[1]))
        c = np.concatenate(out, 0)
        return np.concatenate([c.real, c.imag], 0)

    def _solve(self, z):
        """Receptances (n_c, n_w) and end responses (n_c, n_w, 2, k) (scaled, left mirrored)
        of the model with the network z (scaled, n_w x k x k) at both ends."""
        k = z.shape[-1]
        zp = z * self.dsc[:, None] * self.dsc[None, :]
        mirror = np.array([1.0, -1.0])[:k]
        a = self.exact.copy()
        a[:, :k, :k] += mirror[:, None] * zp * mirror[None, :]
        a[:, k:2 * k, k:2 * k] += zp
        n_c = len(self.sens)
        rhs = np.zeros(a.shape[:2] + (n_c,), dtype=complex)
        rhs[:, 2 * k + np.arange(n_c), np.arange(n_c)] = 1.0
        y = np.linalg.solve(a, rhs)                       # (n_w, 2k + n_c, n_c)
        h = np.stack([y[:, 2 * k + c, c] for c in range(n_c)])
        g = np.stack([np.stack([mirror * y[:, :k, c], y[:, k:2 * k, c]], 1) * self.dsc for c in range(n_c)])
        return h, g

    def residual(self, z):
        r = self._impedance_rows(z[:, None])[:, 0]
        if self.exact is None:
            return np.concatenate([r, self._first_order(z[:, None])[:, 0]]) - self.b
        e = self.receptance_error(z) * np.sqrt(self.row_weight)
        return np.concatenate([r - self.b, e.real, e.imag])

    def receptance_error(self, z):
        """Relative receptance errors of the model with the network z (exact path), one per
        (load, frequency), load-major."""
        h, _ = self._solve(z)
        return np.concatenate([(h[c] - hc) / hc for c, (_, hc) in enumerate(self.sens)])

    def errors(self, z) -> np.ndarray:
        """|relative receptance error| per (load, frequency) (exact path), or the relative
        error of Z per frequency when fitting Z only."""
        if self.exact is not None:
            return np.abs(self.receptance_error(z))
        return np.linalg.norm(z - self.zs, axis=(1, 2)) / self.nrm

    def reweight(self, errors):
        """Lawson step: multiply each receptance row's weight by its error (``errors``, from
        :meth:`errors`; relative to the mean), so the next least-squares run leans towards
        the largest errors."""
        self.row_weight = np.clip(self.row_weight * errors / errors.mean(), 1e-3, 1e3)
        self.row_weight /= self.row_weight.mean()

    def jacobian(self, dz, z):
        r = self._impedance_rows(dz)
        if self.exact is None:
            return np.concatenate([r, self._first_order(dz)], 0)
        _, g = self._solve(z)
        return np.concatenate([r, -self._first_order(dz, g) * np.tile(np.sqrt(self.row_weight), 2)[:, None]], 0)


class _BranchRates:
    """Penalty rows keeping each branch's mass dof (port held) from being too slow or too
    stiff, in [``slowest``, ``fastest``] [rad/s]: the slow root (k_j + g_j)/(c_j + d_j) and
    the fast root (c_j + d_j)/m_j of an overdamped m_j s^2 + (c_j + d_j) s + k_j + g_j (a
    stiff pair of roots is lost to round-off in the state space), and the decay rate
    (c_j + d_j)/(2 m_j) of an underdamped one whose natural frequency omega_j is below
    ``band_low`` [rad/s], where the fit does not see it; that bound relaxes as
    (band_low / omega_j)^2 above it, where the track the fit does see damps the branch.
    Rows PENALTY x max(0, ln(bound violation)) in the fit's log parameters; ``slowest`` = 0
    switches them off."""

    PENALTY = 1.0

    def __init__(self, units, slowest, fastest, w_ref, band_low=0.0):
        starts = np.flatnonzero(units == 0)[::2] if slowest > 0 else np.zeros(0, int)   # log k_j per branch
        self.idx = np.stack([starts, starts + 1, starts + 2, starts + 3, starts + 4], 1)  # k, c, m, g, d
        self.log_slow, self.log_fast = (np.log(r / w_ref) if r > 0 else 0.0 for r in (slowest, fastest))
        self.log_band = np.log(max(band_low, slowest) / w_ref) if slowest > 0 else 0.0
        self.n_x = units.size

    def _parts(self, x):
        ka, ca, m, kg, cg = (np.exp(x[self.idx[:, i]]) for i in range(5))
        slow = self.log_slow - np.log(ka + kg) + np.log(ca + cg)      # > 0: too slow
        fast = np.log(ca + cg) - np.log(m) - self.log_fast            # > 0: too fast
        above = 0.5 * (np.log(ka + kg) - np.log(m)) - self.log_band   # ln(omega_j / band_low)
        decay = self.log_slow + np.log(2.0) - fast - self.log_fast - 2.0 * np.maximum(0.0, above)   # > 0: too slow
        return slow, fast, decay, above, ka, ca, m, kg, cg

    def residual(self, x):
        return self.PENALTY * np.concatenate([np.maximum(0.0, r) for r in self._parts(x)[:3]])

    def jacobian(self, x):
        slow, fast, decay, above, ka, ca, m, kg, cg = self._parts(x)
        nb = slow.size
        jac = np.zeros((3 * nb, self.n_x))
        rows = np.arange(nb)
        k_share = (ka / (ka + kg), kg / (ka + kg))
        c_share = (ca / (ca + cg), cg / (ca + cg))
        for col, d in zip(self.idx[:, [0, 1, 3, 4]].T, (-k_share[0], c_share[0], -k_share[1], c_share[1])):
            jac[rows, col] = self.PENALTY * d * (slow > 0)
        for col, d in zip(self.idx[:, [1, 4, 2]].T, (c_share[0], c_share[1], -np.ones(nb))):
            jac[nb + rows, col] = self.PENALTY * d * (fast > 0)
        a = (above > 0).astype(float)                                 # d decay: -d fast - 2 d above
        for col, d in zip(self.idx[:, [1, 4, 2, 0, 3]].T, (-c_share[0], -c_share[1], 1.0 + a, -a * k_share[0],
                                                         -a * k_share[1])):
            jac[2 * nb + rows, col] = self.PENALTY * d * (decay > 0)
        return jac


def _parameters_of(net: EndNetwork, dsc):
    """(branches, port matrices) of a network in the fit's scaled dofs (u_s = u * dsc)."""
    unscale = dsc[:, None] * dsc[None, :]
    r = net.directions / dsc
    r = r / np.linalg.norm(r, axis=1, keepdims=True)
    scale = np.linalg.norm(net.directions / dsc, axis=1) ** 2          # r_j r_j^T carries |r_j|^2
    branches = [(r[j], *(scale[j] * np.array([net.coupling_stiffness[j], net.coupling_damping[j], net.mass[j],
                                              net.ground_stiffness[j], net.ground_damping[j]])))
                for j in range(net.n_internal)]
    return branches, [net.port_stiffness / unscale, net.port_damping / unscale, net.port_mass / unscale]


def _chol(a, scale):
    k = a.shape[0]
    c = np.linalg.cholesky(a / scale + 1e-8 * np.eye(k))
    out = [np.log(c[i, i]) for i in range(k)]
    return out + [c[i, j] for i in range(k) for j in range(i)]


def _from_chol(v, k):
    c = np.zeros((k, k))
    for i in range(k):
        c[i, i] = np.exp(v[i])
    idx = k
    dc = []                                              # d c / d v_t
    for t in range(k):
        e = np.zeros((k, k))
        e[t, t] = c[t, t]
        dc.append(e)
    for i in range(k):
        for j in range(i):
            c[i, j] = v[idx]
            e = np.zeros((k, k))
            e[i, j] = 1.0
            dc.append(e)
            idx += 1
    return c @ c.T, [d @ c.T + c @ d.T for d in dc]


def _n_chol(k):
    return k * (k + 1) // 2


def _pack(branches, port, k, z_ref, w_ref):
    """Parameter vector (angle, log k_j, log c_j, log m_j, log g_j, log d_j per branch, then
    the Cholesky factors of K_0, C_0, M_0) and a unit code per entry (2: a mass)."""
    x, units = [], []
    for v, ka, ca, m, kg, cg in branches:
        if k == 2:
            x.append(np.arctan2(v[1], v[0]))
            units.append(-1)
        x += [np.log(ka / z_ref), np.log(max(ca, 1e-6 * ka / w_ref) / (z_ref / w_ref)),
              np.log(m / (z_ref / w_ref**2)), np.log(max(kg, 1e-6 * ka) / z_ref),
              np.log(max(cg, 1e-6 * ka / w_ref) / (z_ref / w_ref))]
        units += [0, 1, 2, 0, 1]
    for a, sc in zip(port, (z_ref, z_ref / w_ref, z_ref / w_ref**2)):
        x += _chol(a, sc)
        units += [3] * _n_chol(k)
    return np.array(x), np.array(units)


def _unpack(x, nb, k, z_ref, w_ref):
    br, i = [], 0
    for _ in range(nb):
        if k == 2:
            v = np.array([np.cos(x[i]), np.sin(x[i])])
            i += 1
        else:
            v = np.ones(1)
        ka, ca, m, kg, cg = np.exp(x[i:i + 5]) * np.array([z_ref, z_ref / w_ref, z_ref / w_ref**2, z_ref,
                                                         z_ref / w_ref])
        br.append((v, ka, ca, m, kg, cg))
        i += 5
    port = []
    for sc in (z_ref, z_ref / w_ref, z_ref / w_ref**2):
        a, _ = _from_chol(x[i:i + _n_chol(k)], k)
        port.append(a * sc)
        i += _n_chol(k)
    return br, port


def _model(x, nb, k, z_ref, w_ref, s):
    """(Z_s(omega) (n_w, k, k), dZ_s/dx (n_w, n_x, k, k)) of the scaled network."""
    br, _ = _unpack(x, nb, k, z_ref, w_ref)
    nw = s.size
    z = np.zeros((nw, k, k), dtype=complex)
    dz = np.zeros((nw, x.size, k, k), dtype=complex)
    i = 0
    for v, ka, ca, m, kg, cg in br:
        ya = ka + ca * s
        ym = m * s**2 + cg * s + kg
        den = ya + ym
        phi = ya * ym / den
        dya, dym = (ym / den) ** 2, (ya / den) ** 2
        rr = np.outer(v, v)
        z += phi[:, None, None] * rr
        if k == 2:
            dv = np.array([-v[1], v[0]])
            dz[:, i] = phi[:, None, None] * (np.outer(dv, v) + np.outer(v, dv))
            i += 1
        for d in (dya * ka, dya * ca * s, dym * m * s**2, dym * kg, dym * cg * s):
            dz[:, i] = d[:, None, None] * rr
            i += 1
    for sc, pw in ((z_ref, 0), (z_ref / w_ref, 1), (z_ref / w_ref**2, 2)):
        n = _n_chol(k)
        a, da = _from_chol(x[i:i + n], k)
        z += sc * s[:, None, None] ** pw * a
        for t in range(n):
            dz[:, i + t] = sc * s[:, None, None] ** pw * da[t]
        i += n
    return z, dz


# ---------------------------------------------------------------------------- a model's ends
def fit_frequencies(pinned_pinned_hz: float | None = None) -> np.ndarray:
    """The fit grid [Hz]: 240 log points over :data:`FIT_BAND` and 120 evenly spaced over
    :data:`PINNED_PINNED_BAND` (every 2 Hz) moved to the track's pinned-pinned frequency
    ``pinned_pinned_hz`` [Hz] (:func:`pinned_pinned_scale`; default Table 1's), the part
    within FIT_BAND."""
    scale = pinned_pinned_scale(pinned_pinned_hz)
    dense = np.arange(*PINNED_PINNED_BAND, 2.0) * scale
    dense = dense[(dense >= FIT_BAND[0]) & (dense <= FIT_BAND[1])]
    return np.unique(np.concatenate([np.geomspace(*FIT_BAND, 240), dense]))


def rail_ports(rail_combination) -> np.ndarray:
    """(2 n_rails x 2) port map of a combination c of the rails (unit norm): the fitted
    network's (w, theta) are sum_r c_r (w_r, theta_r) of the end dofs (w_1, theta_1, w_2,
    theta_2, ...)."""
    c = np.atleast_1d(np.asarray(rail_combination, dtype=float))
    if c.ndim != 1 or not np.all(np.isfinite(c)) or abs(np.linalg.norm(c) - 1.0) > 1e-12:
        raise ParameterError(f"rail_combination must be a unit vector over the rails, got {rail_combination!r}")
    return np.kron(c[:, None], np.eye(2))


def model_fit_data(system: SecondOrderSystem, load_dofs, end_dofs, rail_combination=(1.0,),
                   pinned_pinned_hz: float | None = None):
    """What a model's end-network fit needs, on :func:`fit_frequencies` (of the track's
    pinned-pinned frequency ``pinned_pinned_hz`` [Hz], default Table 1's): (omega [rad/s],
    the right end's exact Z (n_omega, 2, 2), the sensitivities (per load: end-dof
    responses, left mirrored, and receptance of the model with the exact ends), the
    compliance of the model without its ends at (end dofs, load dofs)).  Several rails
    (``end_dofs``: w, theta of each rail's first node, then of each rail's last):
    everything in the ``rail_combination`` c of the rails (unit norm; e.g. (1, 1)/sqrt 2,
    the symmetric motion of two identical rails, exact when the model keeps it apart from
    the others), ``load_dofs`` (n_loads, n_rails) the load dofs on each rail, each load
    sum_r c_r at them."""
    f = fit_frequencies(pinned_pinned_hz)
    w = 2 * np.pi * f
    term = system.boundary[0]
    ports = rail_ports(rail_combination)
    nr = ports.shape[0] // 2
    end_dofs = np.asarray(end_dofs, dtype=int)
    loads = np.asarray(load_dofs, dtype=int).reshape(-1, nr)
    n_c = loads.shape[0]
    if end_dofs.size != 4 * nr:
        raise ParameterError(f"end_dofs must be 4 per rail ({4 * nr}), got {end_dofs.size}")
    both = np.zeros((4 * nr, 4))                           # (left, right) end dofs -> the fit's 4
    both[:2 * nr, :2], both[2 * nr:, 2:] = ports, ports
    combos = np.zeros((system.n_dofs, 4 + n_c))            # the fit's end and load coordinates
    combos[end_dofs, :4] = both
    for i in range(n_c):
        combos[loads[i], 4 + i] = ports[::2, 0]
    z_right = np.empty((w.size, 2, 2), dtype=complex)
    compliance = np.empty((w.size, 4 + n_c, 4 + n_c), dtype=complex)
    z_ends = np.empty((w.size, 4, 4), dtype=complex)
    kh = system.hysteretic_stiffness
    for i, wi in enumerate(w):
        zb = both.T @ term.at(wi) @ both
        z_ends[i], z_right[i] = zb, zb[2:, 2:]
        a = system.stiffness - wi**2 * system.mass + 1j * wi * system.damping
        if kh is not None:
            a = a + 1j * kh
        compliance[i] = combos.T @ spla.splu(sp.csc_matrix(a)).solve(combos.astype(complex))   # without its ends
    # the model with the exact ends: its receptances and end responses (left end mirrored)
    cond = np.linalg.inv(compliance)
    cond[:, :4, :4] += z_ends
    rhs = np.zeros((w.size, 4 + n_c, n_c), dtype=complex)
    rhs[:, 4 + np.arange(n_c), np.arange(n_c)] = 1.0
    y = np.linalg.solve(cond, rhs)
    mirror = np.array([1.0, -1.0])
    sens = [(np.stack([mirror * y[:, :2, c], y[:, 2:4, c]], 1), y[:, 4 + c, c]) for c in range(n_c)]
    return w, z_right, sens, compliance


def fit_file_name(key: dict, max_dofs: int = NETWORK_DOFS, *, shipped: bool = False) -> str:
    """File name of a model's network: in the user cache a hash of ``key`` and of the
    fit's settings; ``shipped``: of ``key`` alone (a shipped network is the one for that
    model, however it was fitted: its ``info["provenance"]`` says how)."""
    what = dict(key=key) if shipped else dict(
        version=FIT_VERSION, key=key, max_dofs=max_dofs, weight=IMPEDANCE_WEIGHT, iterations=FIT_ITERATIONS,
        stages=FIT_STAGES, rates=(SLOWEST_RATE, FASTEST_RATE), band=(BAND_BRANCHES, BAND_BRANCH_HZ, BAND_STAGE),
        dense=(PINNED_PINNED_BAND, DENSE_RESONANCE_BAND))
    text = json.dumps(what, sort_keys=True, default=str)
    return f"end-network-{hashlib.sha256(text.encode()).hexdigest()[:24]}.npz"


def with_band_branches(net: EndNetwork, z_ww_scale: float, port_scale: float,
                       pinned_pinned_hz: float | None = None) -> EndNetwork:
    """``net`` plus the :data:`BAND_BRANCHES` pinned-pinned branches (alternately on w and
    on theta; springs 3e-4 x ``z_ww_scale`` [N/m]) over BAND_BRANCH_HZ moved to the track's
    pinned-pinned frequency ``pinned_pinned_hz`` [Hz] (default Table 1's); ``port_scale``
    [m]: L_s."""
    om = 2 * np.pi * np.linspace(*_scaled(BAND_BRANCH_HZ, pinned_pinned_scale(pinned_pinned_hz)), BAND_BRANCHES)
    ka = np.full(BAND_BRANCHES, 3e-4 * z_ww_scale)
    m = ka / om**2
    a = np.where(np.arange(BAND_BRANCHES) % 2, np.pi / 2, 0.0)
    r = np.stack([np.cos(a), port_scale * np.sin(a)], 1)
    return EndNetwork(np.vstack([net.directions, r]), np.r_[net.coupling_stiffness, ka],
                      np.r_[net.coupling_damping, 1e-6 * ka / om], np.r_[net.mass, m],
                      np.r_[net.ground_stiffness, 1e-3 * ka], np.r_[net.ground_damping, 0.02 * np.sqrt(m * ka)],
                      net.port_stiffness, net.port_damping, net.port_mass, dict(net.info))


@single_blas_thread
def fit_model_end_network(system: SecondOrderSystem, load_dofs, end_dofs, *, port_scale: float,
                          key: dict | None = None, max_dofs: int = NETWORK_DOFS,
                          rail_combination=(1.0,), pinned_pinned_hz: float | None = None) -> EndNetwork:
    """The end network (right end; mirror theta for the left) of a model built with its
    exact semi-infinite ends: ``system`` carries them as its one boundary term on
    ``end_dofs`` = (w, theta of the first node, w, theta of the last; per rail, see
    :func:`model_fit_data`) and the fit weights the receptance error at each of
    ``load_dofs`` (unit loads).  Several rails: the network of their
    ``rail_combination`` (its ports: :func:`rail_ports`).  ``port_scale`` [m]: L_s.
    ``pinned_pinned_hz`` [Hz]: the track's pinned-pinned frequency, where the fit grid and
    the band resonances are dense (:func:`pinned_pinned_scale`; default Table 1's).
    Per ``key`` (JSON-able: what determines the fit) taken from this process, the shipped
    networks (:data:`SHIPPED_FITS`) or the disk cache (``$TRACKCORE_CACHE`` or
    ~/.cache/trackcore), else fitted (:data:`FIT_STAGES`, minutes; stages reported under
    :func:`fit_progress`, refused under :func:`fits_refused`) and cached;
    ``info["cache"]`` says which ('shipped', 'hit', 'miss'; 'process' for a network this
    process fitted earlier)."""
    if len(system.boundary) != 1 or tuple(system.boundary[0].dofs) != tuple(end_dofs):
        raise ParameterError("fit_model_end_network needs the system with exactly its two semi-infinite ends "
                             "as boundary terms on end_dofs")
    name = None if key is None else fit_file_name(key, max_dofs)
    if name is not None:
        if name in _FITTED:
            net = _FITTED[name]
            if net.info.get("cache") == "miss":          # fitted earlier in this process: checked then
                net.info["cache"] = "process"
            return net
        shipped = fit_file_name(key, max_dofs, shipped=True)
        for folder, file, origin in ((SHIPPED_FITS, shipped, "shipped"), (cache_directory(), name, "hit")):
            path = os.path.join(folder, file) if folder else None
            if path and os.path.isfile(path):
                net = _checked(load_network(path), f"the end network in {path}",
                               2 * np.pi * fit_frequencies(pinned_pinned_hz))
                net.info["cache"] = origin
                _FITTED[name] = net
                return net
    refusal = _REFUSAL.get()
    if refusal is not None:
        d = cache_directory()
        raise NetworkNotFittedError(
            f"ends='semi_infinite_network': no end network is fitted for {_changed(key)}: it is neither shipped "
            f"nor in the cache ({d if d else 'none: no writable cache folder'}, file "
            f"{name or 'of this model'}), and fitting one takes tens of minutes, refused here; {refusal}")
    report = _PROGRESS.get()
    what = _changed(key)
    t0 = time.perf_counter()

    def stage(i, net):
        if report is not None:
            report(f"end network fit for {what}: stage {i}/{len(FIT_STAGES) + 2} done, largest error on the fit "
                   f"grid {100 * net.info['largest_fit_error']:.2f} %, {time.perf_counter() - t0:.0f} s")
        return net

    w, z_right, sens, compliance = model_fit_data(system, load_dofs, end_dofs, rail_combination, pinned_pinned_hz)
    scale = pinned_pinned_scale(pinned_pinned_hz)
    common = dict(port_scale=port_scale, sensitivities=sens, impedance_weight=IMPEDANCE_WEIGHT,
                  compliance=compliance, slowest_rate=SLOWEST_RATE)
    net = stage(1, fit_end_network(w, z_right, max_dofs=max_dofs, dense_band=_scaled(DENSE_RESONANCE_BAND, scale),
                                   max_iterations=FIT_ITERATIONS, **common))
    evaluations = net.info["iterations"]
    for i, (rounds, iterations) in enumerate(FIT_STAGES, 2):
        net = stage(i, fit_end_network(w, z_right, start=net, max_iterations=iterations, minimax_rounds=rounds,
                                       round_iterations=iterations, **common))
        evaluations += net.info["iterations"]
    start = with_band_branches(net, np.median(np.abs(z_right[:, 0, 0])), port_scale, pinned_pinned_hz)
    net = stage(len(FIT_STAGES) + 2, fit_end_network(w, z_right, start=start, max_iterations=BAND_STAGE[1],
                                                      minimax_rounds=BAND_STAGE[0], round_iterations=BAND_STAGE[1],
                                                      **common))
    evaluations += net.info["iterations"]
    net.info.update(fit_time_s=time.perf_counter() - t0, iterations=evaluations)
    net = _checked(net, "the fitted end network", w)
    net.info.update(cache="miss", file_name=name)
    if name is not None:
        _FITTED[name] = net
        d = cache_directory()
        if d:
            save_network(net, os.path.join(d, name))
    return net


def _changed(key: dict | None) -> str:
    """What a fit key holds beyond Table 1's parameters, in words."""
    if key is None:
        return "this model"
    changed = [f"{k}={v!r}" for k, v in changed_from_table1(key.get("params", {})).items()]
    mesh = [f"{k}={key[k]!r}" for k in ("n_sleepers", "elements_per_span", "rail_element") if k in key]
    return (f"model {key.get('model')!r} with {', '.join(changed) or 'the Table 1 parameters'} "
            f"({', '.join(mesh)}{', ' + key['rail_combination'] if 'rail_combination' in key else ''})")


def _checked(net: EndNetwork, what: str, omega) -> EndNetwork:
    """``net`` with its passivity margin on ``omega`` [rad/s] (its fit grid) in ``info``;
    NumericalError if it is not passive (below -1e-9)."""
    margin = passivity_margin(net, omega)
    if not margin >= -1e-9:
        raise NumericalError(f"{what} is not passive (margin {margin:.3g})")
    net.info["passivity_margin"] = margin
    return net


def save_network(net: EndNetwork, path) -> None:
    """Write ``net`` (arrays SI, its fit facts) to ``path`` (.npz), atomically."""
    tmp = str(path) + ".tmp.npz"
    info = {k: v for k, v in net.info.items() if isinstance(v, (int, float, str, tuple, list)) and k != "cache"}
    np.savez(tmp, info=json.dumps(info), **net.to_arrays())
    os.replace(tmp, path)


def load_network(path) -> EndNetwork:
    """The network :func:`save_network` wrote to ``path``."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "info"}
        info = json.loads(str(z["info"]))
    return EndNetwork(**arrays, info=info)
