"""The linear second-order system every track model produces, and its frequency response.

    M q'' + C q' + (K + i K_h) q = B f,      y = L q

q: dofs [m, rad]; f: input forces [N] (wheel forces, positive pressing the rail
down); y: outputs [m] (rail displacements under the loads, positive down).
K_h is the imaginary (hysteretic) part of the stiffness, frequency-domain only.
Time dependence e^{i omega t}.  Receptance H(omega) = L Z(omega)^{-1} B [m/N] with
the dynamic stiffness Z = K + i K_h + i omega C - omega^2 M, plus any
frequency-dependent boundary terms Z_b(omega) at a few dofs (:class:`BoundaryStiffness`,
e.g. the semi-infinite track at the model's ends), which make the system
frequency-domain only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .linalg import BandSolver, single_blas_thread, sparse_lu
from .parameters import NumericalError, ParameterError

__all__ = ["SecondOrderSystem", "BoundaryStiffness", "log_frequencies", "BAND_SOLVER_MAX_HALF_BANDWIDTH"]

#: Frequency responses of matrices whose reverse Cuthill-McKee half bandwidth is at most
#: this use the LAPACK band solver, wider ones SuperLU (crossover measured in
#: ``docs/table5.md``).
BAND_SOLVER_MAX_HALF_BANDWIDTH = 12


def log_frequencies(f_min: float = 10.0, f_max: float = 2000.0, points: int = 400) -> np.ndarray:
    """``points`` log-spaced frequencies [Hz] from f_min to f_max inclusive."""
    if not (np.isfinite(f_min) and np.isfinite(f_max) and 0 < f_min < f_max):
        raise ValueError(f"need 0 < f_min < f_max, got f_min={f_min!r}, f_max={f_max!r}")
    if int(points) != points or points < 2:
        raise ValueError(f"points must be an integer >= 2, got {points!r}")
    return np.geomspace(f_min, f_max, int(points))


def _sparse(a, n):
    if a is None:
        return sp.csr_matrix((n, n))
    return sp.csr_matrix(a)


@dataclass(frozen=True)
class BoundaryStiffness:
    """A frequency-dependent dynamic stiffness added to Z(omega) at ``dofs`` (k of them):
    ``dynamic_stiffness(omega)`` -> (k, k) complex [N/m and rotational equivalents],
    omega in rad/s; ``description`` names it in errors (e.g. "semi-infinite track ends");
    ``batch(omegas)`` -> (n, k, k), optional, the same for many frequencies at once."""

    dofs: tuple
    dynamic_stiffness: Callable[[float], np.ndarray]
    description: str = "frequency-dependent boundary stiffness"
    batch: Callable[[np.ndarray], np.ndarray] | None = None

    def at(self, omega) -> np.ndarray:
        """Z_b(omega) [N/m, ...] (k, k) for a scalar omega [rad/s], (n, k, k) for an
        array, checked for shape and finiteness."""
        k = len(self.dofs)
        w = np.asarray(omega, dtype=float)
        if w.ndim == 0:
            z = np.asarray(self.dynamic_stiffness(float(w)), dtype=complex)
        elif self.batch is not None:
            z = np.asarray(self.batch(w), dtype=complex)
        else:
            z = np.stack([np.asarray(self.dynamic_stiffness(float(wi)), dtype=complex) for wi in w])
        if z.shape != w.shape + (k, k):
            raise ValueError(f"{self.description}: dynamic_stiffness gave shape {z.shape}, expected {w.shape + (k, k)}")
        bad = ~np.isfinite(z.reshape(-1, k * k)).all(axis=1)
        if bad.any():
            raise NumericalError(f"{self.description}: not finite at {np.ravel(w)[bad][0] / (2 * np.pi):g} Hz")
        return z


@dataclass
class SecondOrderSystem:
    """Sparse second-order model with force inputs and displacement outputs.

    mass, damping, stiffness: (n, n) symmetric, M > 0, C >= 0, K >= 0 (K + K_h
    positive definite for a supported track) [kg, N s/m, N/m and rotational
    equivalents]; input_matrix B (n, m); output_matrix L (p, n);
    hysteretic_stiffness K_h (n, n) or None.  ``input_names``/``output_names``
    label the columns of B and rows of L; ``info`` carries model facts (mesh,
    node positions) for reports; ``banded``: the dofs are numbered along the track
    (factorise in natural order, see :mod:`trackcore.linalg`); ``boundary``:
    :class:`BoundaryStiffness` terms added to Z(omega) by :meth:`receptance` (a system
    with any is frequency-domain only: :meth:`require_time_domain`)."""

    mass: sp.spmatrix
    damping: sp.spmatrix
    stiffness: sp.spmatrix
    input_matrix: np.ndarray
    output_matrix: np.ndarray
    hysteretic_stiffness: sp.spmatrix | None = None
    input_names: tuple[str, ...] = ("wheel_force",)
    output_names: tuple[str, ...] = ("rail_displacement",)
    info: dict = field(default_factory=dict)
    banded: bool = False
    boundary: tuple = ()

    def __post_init__(self):
        n = self.mass.shape[0]
        self.mass = _sparse(self.mass, n)
        self.damping = _sparse(self.damping, n)
        self.stiffness = _sparse(self.stiffness, n)
        if self.hysteretic_stiffness is not None:
            self.hysteretic_stiffness = _sparse(self.hysteretic_stiffness, n)
            if self.hysteretic_stiffness.nnz == 0 or not np.any(self.hysteretic_stiffness.data):
                self.hysteretic_stiffness = None
        self.input_matrix = np.atleast_2d(np.asarray(self.input_matrix, dtype=float).reshape(n, -1))
        self.output_matrix = np.atleast_2d(np.asarray(self.output_matrix, dtype=float).reshape(-1, n))
        for name, a in (("mass", self.mass), ("damping", self.damping), ("stiffness", self.stiffness)):
            if a.shape != (n, n):
                raise ValueError(f"{name} matrix has shape {a.shape}, expected {(n, n)}")
        if len(self.input_names) != self.input_matrix.shape[1]:
            raise ValueError("input_names does not match the columns of input_matrix")
        if len(self.output_names) != self.output_matrix.shape[0]:
            raise ValueError("output_names does not match the rows of output_matrix")
        self.boundary = tuple(self.boundary)
        for term in self.boundary:
            d = np.asarray(term.dofs)
            if d.ndim != 1 or d.size == 0 or np.any((d < 0) | (d >= n)) or np.unique(d).size != d.size:
                raise ValueError(f"{term.description}: dofs must be distinct indices in [0, {n}), got {term.dofs!r}")

    # ------------------------------------------------------------------ facts
    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom n."""
        return self.mass.shape[0]

    @property
    def lu_ordering(self) -> str:
        """The :func:`~trackcore.linalg.sparse_lu` ordering for this system's matrices."""
        return "NATURAL" if self.banded else "MMD_AT_PLUS_A"

    @property
    def is_viscous(self) -> bool:
        """True when there is no hysteretic stiffness and no frequency-dependent boundary
        term (time-domain capable)."""
        return self.hysteretic_stiffness is None and not self.boundary

    def require_time_domain(self, purpose: str = "a time-domain model") -> None:
        """ParameterError when ``boundary`` terms are set: Z_b(omega) has no time-domain
        realization here (use ends='free' or 'absorbing' for ``purpose``)."""
        if self.boundary:
            names = ", ".join(sorted({t.description for t in self.boundary}))
            raise ParameterError(
                f"{purpose} needs constant M, C, K, but this system has frequency-dependent boundary terms "
                f"({names}): it is frequency-domain only; build it with ends='free' or ends='absorbing'")

    def _boundary_pattern(self) -> sp.csr_matrix:
        n = self.n_dofs
        rows = [np.repeat(np.asarray(t.dofs), len(t.dofs)) for t in self.boundary]
        cols = [np.tile(np.asarray(t.dofs), len(t.dofs)) for t in self.boundary]
        if not rows:
            return sp.csr_matrix((n, n))
        r, c = np.concatenate(rows), np.concatenate(cols)
        return sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))

    def dynamic_stiffness(self, omega: float) -> sp.csc_matrix:
        """Z(omega) = K + i K_h + i omega C - omega^2 M + Z_b(omega) [N/m], omega in rad/s."""
        z = self.stiffness - omega**2 * self.mass + 1j * omega * self.damping
        if self.hysteretic_stiffness is not None:
            z = z + 1j * self.hysteretic_stiffness
        for t in self.boundary:
            d = np.asarray(t.dofs)
            r, c = np.meshgrid(d, d, indexing="ij")
            z = z + sp.csr_matrix((t.at(omega).ravel(), (r.ravel(), c.ravel())), shape=z.shape)
        return sp.csc_matrix(z)

    def _bandwidth_order(self) -> np.ndarray:
        if self.banded:
            return np.arange(self.n_dofs)
        if "_rcm" not in self.__dict__:
            pattern = (abs(self.mass) + abs(self.stiffness) + abs(self.damping) + self._boundary_pattern()).tocsr()
            self.__dict__["_rcm"] = reverse_cuthill_mckee(pattern, symmetric_mode=True)
        return self.__dict__["_rcm"]

    # ------------------------------------------------------------------ responses
    @single_blas_thread
    def receptance(self, frequencies_hz) -> np.ndarray:
        """Receptance matrix H [m/N], shape (n_freq, n_outputs, n_inputs), at
        ``frequencies_hz`` [Hz] (>= 0), by one LU per frequency.

        The dofs are put in reverse Cuthill-McKee order first (unless ``banded``), so
        each factorisation of the banded track matrix is cheap and fills in little; a
        half bandwidth up to :data:`BAND_SOLVER_MAX_HALF_BANDWIDTH` is solved by LAPACK's
        band LU, a wider one by SuperLU."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        if np.any(~np.isfinite(f)) or np.any(f < 0):
            raise ValueError("frequencies must be finite and >= 0 Hz")
        order = self._bandwidth_order()
        M = self.mass[order][:, order].tocsc()
        C = self.damping[order][:, order].tocsc()
        K = self.stiffness[order][:, order].tocsc()
        if self.hysteretic_stiffness is not None:
            K = (K + 1j * self.hysteretic_stiffness[order][:, order]).tocsc()
        B = self.input_matrix[order]
        L = self.output_matrix[:, order]
        # one sparsity pattern for every frequency: Z(w) is formed on its data array alone
        bnd = self._boundary_pattern()[order][:, order]
        pattern = (abs(K) + abs(M) + abs(C) + bnd).tocsc()
        pattern.sort_indices()
        at = pattern.tocoo()                      # entries in the pattern's (column-major) data order
        k, m, c = (np.asarray(a.tocsr()[at.row, at.col]).ravel() for a in (K, M, C))
        # each boundary term's (k, k) block -> its places in the data array
        where = sp.csr_matrix((np.arange(1, at.row.size + 1), (at.row, at.col)), shape=pattern.shape)
        inverse = np.empty(self.n_dofs, dtype=int)
        inverse[order] = np.arange(self.n_dofs)
        slots = []
        for t in self.boundary:
            d = inverse[np.asarray(t.dofs)]
            slots.append(np.asarray(where[np.repeat(d, d.size), np.tile(d, d.size)]).ravel() - 1)
        z_b = [t.at(2 * np.pi * f).reshape(f.size, -1) for t in self.boundary]
        out = np.empty((f.size, L.shape[0], B.shape[1]), dtype=complex)
        rhs = B.astype(complex)
        band = BandSolver(at.row, at.col, self.n_dofs)
        narrow = max(band.lower, band.upper) <= BAND_SOLVER_MAX_HALF_BANDWIDTH
        for i, fi in enumerate(f):
            w = 2 * np.pi * fi
            values = k - w**2 * m + 1j * w * c
            for slot, z in zip(slots, z_b):
                values[slot] += z[i]
            if narrow:
                x = band.solve(values, rhs)
            else:
                z = sp.csc_matrix((values, pattern.indices, pattern.indptr), shape=pattern.shape)
                # threshold pivoting (diagonal kept unless 10x smaller than the column's largest
                # entry): stable, and the RCM band is kept; measured 25-30 % faster than 1.0
                x = sparse_lu(z, ordering="NATURAL", pivot_threshold=0.1)(rhs)
            out[i] = L @ x
        return out

    @single_blas_thread
    def static_compliance(self) -> np.ndarray:
        """Static receptance L K^{-1} B [m/N], shape (n_outputs, n_inputs), with the
        real (elastic) stiffness K: a loss factor describes damping under vibration
        and has no static meaning.  Not for a system with ``boundary`` terms (their
        elastic part is not separated): ParameterError."""
        self.require_time_domain("a static compliance from K alone")
        x = sparse_lu(self.stiffness, ordering=self.lu_ordering)(self.input_matrix)
        return self.output_matrix @ np.asarray(x).reshape(self.n_dofs, -1)
