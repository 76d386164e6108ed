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

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .linalg import RCM_PIVOT_THRESHOLD, BandSolver, single_blas_thread, sparse_lu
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
    with any is frequency-domain only: :meth:`require_time_domain`); ``element_interior``:
    (n_elements, p) dofs of element interiors (bubble modes), each row coupled only to
    itself and its element's other dofs, which :meth:`receptance` condenses exactly at
    every frequency (:class:`InteriorCondensation`)."""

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
    element_interior: np.ndarray | None = None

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
        if self.element_interior is not None:
            ei = np.atleast_2d(np.asarray(self.element_interior, dtype=np.int64))
            if ei.size == 0 or np.any((ei < 0) | (ei >= n)) or np.unique(ei).size != ei.size:
                raise ValueError("element_interior must hold distinct dof indices in [0, n)")
            self.element_interior = ei

    # ------------------------------------------------------------------ facts
    @property
    def n_dofs(self) -> int:
        """Number of degrees of freedom n."""
        return self.mass.shape[0]

    @property
    def lu_ordering(self) -> str:
        """The :func:`~trackcore.linalg.sparse_lu` ordering for this system's matrices."""
        return "NATURAL" if self.banded else "RCM"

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
        condensed = self._condensation()
        if condensed is not None:
            return condensed.receptance(f)
        return self._receptance(f)

    def _condensation(self) -> "InteriorCondensation | None":
        if self.element_interior is None:
            return None
        if "_condensed" not in self.__dict__:
            self.__dict__["_condensed"] = InteriorCondensation.of(self)
        return self.__dict__["_condensed"]

    def _receptance(self, f: np.ndarray, corrections=None) -> np.ndarray:
        """The frequency response by one LU per frequency; ``corrections`` (optional):
        (dof pairs (k, 2), column of each pair (k,), values (n_freq, n_columns)): Z gains
        values[i, column] at each pair at frequency index i (contributions summed)."""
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
        inverse = np.empty(self.n_dofs, dtype=np.int64)
        inverse[order] = np.arange(self.n_dofs)
        if corrections is not None:
            pairs, column, extra = corrections
            pr, pc = inverse[pairs[:, 0]], inverse[pairs[:, 1]]
            pattern = (pattern + sp.csc_matrix((np.ones(pr.size), (pr, pc)), shape=pattern.shape)).tocsc()
        pattern.sort_indices()
        at = pattern.tocoo()                      # entries in the pattern's (column-major) data order
        k, m, c = (np.asarray(a.tocsr()[at.row, at.col]).ravel() for a in (K, M, C))
        # each boundary term's (k, k) block -> its places in the data array
        where = sp.csr_matrix((np.arange(1, at.row.size + 1), (at.row, at.col)), shape=pattern.shape)
        slots = []
        for t in self.boundary:
            d = inverse[np.asarray(t.dofs)]
            slots.append(np.asarray(where[np.repeat(d, d.size), np.tile(d, d.size)]).ravel() - 1)
        z_b = [t.at(2 * np.pi * f).reshape(f.size, -1) for t in self.boundary]
        if corrections is not None:
            scatter = sp.csr_matrix((np.ones(pr.size), (np.asarray(where[pr, pc]).ravel() - 1, column)),
                                    shape=(at.row.size, extra.shape[1]))
        out = np.empty((f.size, L.shape[0], B.shape[1]), dtype=complex)
        rhs = B.astype(complex)
        band = BandSolver(at.row, at.col, self.n_dofs)
        narrow = max(band.lower, band.upper) <= BAND_SOLVER_MAX_HALF_BANDWIDTH
        for i, fi in enumerate(f):
            w = 2 * np.pi * fi
            values = k - w**2 * m + 1j * w * c
            for slot, z in zip(slots, z_b):
                values[slot] += z[i]
            if corrections is not None:
                values += scatter @ extra[i]
            if narrow:
                x = band.solve(values, rhs)
            else:
                z = sp.csc_matrix((values, pattern.indices, pattern.indptr), shape=pattern.shape)
                # threshold pivoting on the RCM order (as sparse_lu's "RCM" ordering): stable, and
                # the band is kept; measured 25-30 % faster than partial pivoting
                x = sparse_lu(z, ordering="NATURAL", pivot_threshold=RCM_PIVOT_THRESHOLD)(rhs)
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


#: Elements whose blocks (scaled by each matrix's largest entry) agree to this share one
#: condensation (they are rounded to 11 digits to be grouped).
_SAME_ELEMENT_RTOL = 1e-10


@dataclass
class InteriorCondensation:
    """Exact condensation of element-interior dofs, frequency by frequency:
    Z_NN(omega) - sum_e Z_Ne Z_ee^-1 Z_eN on the other (nodal) dofs N, the interior blocks
    Z_ee of identical elements (equal to :data:`_SAME_ELEMENT_RTOL`) inverted once for all
    frequencies.  Build it with :meth:`of`; ``docs/models.md`` has the measurements."""

    system: SecondOrderSystem
    nodal: SecondOrderSystem
    pairs: np.ndarray              # (n_elements * nb * nb, 2) nodal dof pairs of each element's boundary block
    element_group: np.ndarray      # (n_elements,) group of each element
    interior: dict                 # "k", "kh", "c", "m" -> (G, p, p) interior blocks of each group
    coupling: dict                 # the same -> (G, p, nb) interior-to-boundary blocks
    coupling_t: dict               # the same -> (G, nb, p) boundary-to-interior blocks

    @classmethod
    def of(cls, system: SecondOrderSystem) -> "InteriorCondensation | None":
        """The condensation of ``system.element_interior``, or None where it does not
        apply (loads or outputs on interior dofs, interiors coupled across elements,
        elements with different numbers of boundary dofs)."""
        el = system.element_interior
        n, (n_el, p) = system.n_dofs, el.shape
        interior = el.ravel()
        if np.any(system.input_matrix[interior]) or np.any(system.output_matrix[:, interior]):
            return None
        is_interior = np.zeros(n, dtype=bool)
        is_interior[interior] = True
        element_of = np.full(n, -1, dtype=np.int64)
        element_of[el] = np.arange(n_el)[:, None]
        kh = system.hysteretic_stiffness if system.hysteretic_stiffness is not None else sp.csr_matrix((n, n))
        mats = {"k": system.stiffness.tocsr(), "kh": kh.tocsr(), "c": system.damping.tocsr(),
                "m": system.mass.tocsr()}
        pattern = (abs(mats["k"]) + abs(mats["kh"]) + abs(mats["c"]) + abs(mats["m"])).tocsr()
        rows = pattern[interior].tocoo()
        row_element, col = rows.row // p, rows.col
        if np.any(is_interior[col] & (element_of[col] != row_element)):
            return None                                  # interiors coupled across elements
        pairs = np.unique(np.stack([row_element[~is_interior[col]], col[~is_interior[col]]], axis=1), axis=0)
        counts = np.bincount(pairs[:, 0], minlength=n_el)
        if counts.min() != counts.max() or counts[0] == 0:
            return None
        boundary = pairs[:, 1].reshape(n_el, counts[0])  # sorted per element
        nb = boundary.shape[1]

        def gather(a, r, c, shape):
            return np.asarray(a[r.ravel(), c.ravel()]).reshape(shape)

        ii_r, ii_c = np.broadcast_arrays(el[:, :, None], el[:, None, :])
        ib_r, ib_c = np.broadcast_arrays(el[:, :, None], boundary[:, None, :])
        blocks = {name: (gather(a, ii_r, ii_c, (n_el, p, p)), gather(a, ib_r, ib_c, (n_el, p, nb)),
                         gather(a, ib_c, ib_r, (n_el, p, nb)).transpose(0, 2, 1)) for name, a in mats.items()}
        # identical elements: the same blocks to round-off (scaled by each matrix's largest entry)
        parts = []
        for name in mats:
            stack = np.concatenate([b.reshape(n_el, -1) for b in blocks[name]], axis=1)
            scale = np.max(np.abs(stack)) or 1.0
            parts.append(stack / scale)
        key = np.concatenate(parts, axis=1)
        _, first, group = np.unique(np.round(key, 11), axis=0, return_index=True, return_inverse=True)
        group = group.ravel()
        if np.max(np.abs(key - key[first][group])) > _SAME_ELEMENT_RTOL:
            return None
        nodal_dofs = np.flatnonzero(~is_interior)
        new_index = np.full(n, -1, dtype=np.int64)
        new_index[nodal_dofs] = np.arange(nodal_dofs.size)
        if any(np.any(is_interior[np.asarray(t.dofs)]) for t in system.boundary):
            return None                                  # a boundary term on an interior dof
        boundary_terms = tuple(replace(t, dofs=tuple(int(d) for d in new_index[np.asarray(t.dofs)]))
                               for t in system.boundary)

        def sub(a):
            return a[nodal_dofs][:, nodal_dofs]

        nodal = SecondOrderSystem(
            mass=sub(mats["m"]), damping=sub(mats["c"]), stiffness=sub(mats["k"]),
            hysteretic_stiffness=None if system.hysteretic_stiffness is None else sub(mats["kh"]),
            input_matrix=system.input_matrix[nodal_dofs], output_matrix=system.output_matrix[:, nodal_dofs],
            input_names=system.input_names, output_names=system.output_names, info=system.info,
            banded=system.banded, boundary=boundary_terms)
        nb_new = new_index[boundary]
        pairs = np.stack([np.broadcast_to(nb_new[:, :, None], (n_el, nb, nb)).ravel(),
                          np.broadcast_to(nb_new[:, None, :], (n_el, nb, nb)).ravel()], axis=1)
        return cls(system=system, nodal=nodal, pairs=pairs, element_group=group,
                   interior={k: v[0][first] for k, v in blocks.items()},
                   coupling={k: v[1][first] for k, v in blocks.items()},
                   coupling_t={k: v[2][first] for k, v in blocks.items()})

    def _at(self, blocks: dict, w: np.ndarray) -> np.ndarray:
        """Z(omega) = K + i K_h + i omega C - omega^2 M of ``blocks`` at every omega [rad/s]."""
        w = w[:, None, None, None]
        return blocks["k"] + 1j * blocks["kh"] + 1j * w * blocks["c"] - w**2 * blocks["m"]

    def receptance(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """H [m/N] of the full system at ``frequencies_hz`` [Hz] (see :class:`SecondOrderSystem`)."""
        f = np.asarray(frequencies_hz, dtype=float)
        w = 2 * np.pi * f
        try:
            x = np.linalg.solve(self._at(self.interior, w), self._at(self.coupling, w))
        except np.linalg.LinAlgError:      # an element's clamped-interior resonance: no condensation
            return self.system._receptance(f)
        correction = -self._at(self.coupling_t, w) @ x          # (F, G, nb, nb)
        if not np.all(np.isfinite(correction)):
            return self.system._receptance(f)
        nb = correction.shape[-1]
        column = (self.element_group[:, None] * nb**2 + np.arange(nb**2)[None, :]).ravel()
        return self.nodal._receptance(f, corrections=(self.pairs, column, correction.reshape(f.size, -1)))
