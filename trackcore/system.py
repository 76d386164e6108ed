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
from scipy.sparse.csgraph import breadth_first_order, reverse_cuthill_mckee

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


#: Patterns up to this many entries have Z(w) formed on their distinct entries only (a sort
#: of the entries once); larger ones (Model 5's) entry by entry, where the sparse LU dominates.
_DISTINCT_ENTRIES_MAX_PATTERN = 2**18


def _half_bandwidth(pattern: sp.spmatrix, order: np.ndarray) -> int:
    """The larger half bandwidth of ``pattern`` with its dofs in ``order``."""
    at = pattern.tocoo()
    place = np.empty_like(order)
    place[order] = np.arange(order.size)
    return int(np.max(np.abs(place[at.row] - place[at.col]), initial=0))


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
            order = reverse_cuthill_mckee(pattern, symmetric_mode=True)
            # scipy starts its search at a dof of least degree, which may lie inside the track (a
            # sleeper next to the end): search again, backwards, from the dof it reached last (an
            # end: a peripheral dof), and keep the narrower band
            again = breadth_first_order(pattern, order[0], directed=False, return_predecessors=False)[::-1]
            if again.size == order.size and _half_bandwidth(pattern, again) < _half_bandwidth(pattern, order):
                order = again
            self.__dict__["_rcm"] = order
        return self.__dict__["_rcm"]

    # ------------------------------------------------------------------ responses
    @single_blas_thread
    def receptance(self, frequencies_hz) -> np.ndarray:
        """Receptance matrix H [m/N], shape (n_freq, n_outputs, n_inputs), at
        ``frequencies_hz`` [Hz] (>= 0), by one LU per frequency.

        The dofs are put in reverse Cuthill-McKee order first (unless ``banded``; the
        narrower of scipy's and a breadth-first order from the track's end), so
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
        n = self.n_dofs
        order = self._bandwidth_order()
        inverse = np.empty(n, dtype=np.int64)
        inverse[order] = np.arange(n)
        # every term of Z(w) on one sparsity pattern of the reordered matrix, its entries in
        # column-major order: Z(w) is formed on that data array alone, frequencies in blocks
        mats = [self.stiffness, self.hysteretic_stiffness, self.mass, self.damping]
        coo = [None if a is None else a.tocoo() for a in mats]
        coo = [None if a is None else (a.row[a.data != 0], a.col[a.data != 0], a.data[a.data != 0]) for a in coo]
        terms = [(r, c) for r, c, _ in (a for a in coo if a is not None)]
        for t in self.boundary:
            d = np.asarray(t.dofs)
            terms.append((np.repeat(d, d.size), np.tile(d, d.size)))
        if corrections is not None:
            pairs, column, extra = corrections
            terms.append((pairs[:, 0], pairs[:, 1]))
        code = np.concatenate([inverse[c] * n + inverse[r] for r, c in terms])
        pattern, place = np.unique(code, return_inverse=True)
        place = np.split(place.ravel(), np.cumsum([r.size for r, _ in terms])[:-1])
        size = pattern.size

        def on_pattern(a):
            return None if a is None else np.bincount(place.pop(0), weights=a[2], minlength=size)

        k, kh, m, c = (on_pattern(a) for a in coo)
        k = k.astype(complex) if kh is None else k + 1j * kh
        c = np.zeros(size) if c is None else c
        # Z(w) takes one value per distinct (k, m, c, boundary entry, correction columns) of an
        # entry: a track's elements and supports repeat, so it has few of them.  Z(w) is formed
        # on those and gathered into the solver's storage (the same arithmetic entry by entry).
        signature = [k.real, k.imag, m, c]
        z_b = []
        for t in self.boundary:
            z = t.at(2 * np.pi * f).reshape(f.size, -1)
            z_b.append(np.concatenate([z, np.zeros((f.size, 1))], axis=1))    # last column: no entry
            entry = np.full(size, z.shape[1])
            entry[place.pop(0)] = np.arange(z.shape[1])
            signature.append(entry)
        if corrections is not None:
            at, column = place.pop(0), np.asarray(column)
            o = np.argsort(at, kind="stable")
            at, column = at[o], column[o]
            rank = np.arange(at.size) - np.searchsorted(at, at)       # contributions to an entry, in given order
            columns = np.full((size, rank.max(initial=-1) + 1), extra.shape[1])  # extra.shape[1]: no contribution
            columns[at, rank] = column
            signature += list(columns.T)
            extra = np.concatenate([extra, np.zeros((f.size, 1))], axis=1)
        if size <= _DISTINCT_ENTRIES_MAX_PATTERN:
            keys = np.stack(signature, axis=1)
            o = np.lexsort(keys.T[::-1])
            new = np.ones(size, dtype=bool)
            new[1:] = np.any(keys[o[1:]] != keys[o[:-1]], axis=1)
            label = np.empty(size, dtype=np.intp)
            label[o] = np.cumsum(new) - 1
            first = o[new]
        else:                                   # a large model: the sort would cost more than it saves
            label = first = np.arange(size)
        distinct = first.size
        k, m, c = k[first], m[first], c[first]
        entries = [e[first] for e in signature[4:4 + len(z_b)]]
        contributions = [] if corrections is None else list(columns[first].T)
        damped = bool(np.any(c))
        B = self.input_matrix[order]
        used = np.flatnonzero(np.any(self.output_matrix != 0, axis=0)[order])   # outputs read only these dofs
        L = self.output_matrix[:, order][:, used]
        out = np.empty((f.size, L.shape[0], B.shape[1]), dtype=complex)
        rhs = B.astype(complex)
        rows, cols = pattern % n, pattern // n
        band = BandSolver(rows, cols, n)
        narrow = max(band.lower, band.upper) <= BAND_SOLVER_MAX_HALF_BANDWIDTH
        if narrow:
            index = band.storage_index(label, empty=distinct)
        else:
            indptr = np.searchsorted(cols, np.arange(n + 1))
        table = np.zeros(distinct + 1, dtype=complex)          # last entry: zero (no entry)
        values = table[:distinct]
        for i, fi in enumerate(f):
            w = 2 * np.pi * fi
            np.subtract(k, w**2 * m, out=values)
            if damped:
                values += 1j * w * c
            for z, entry in zip(z_b, entries):
                values += z[i, entry]
            if contributions:                                # summed first, then added (as a matrix product)
                correction = extra[i, contributions[0]]
                for j in contributions[1:]:
                    correction += extra[i, j]
                values += correction
            if narrow:
                x = band.solve_gathered(table, index, rhs)
            else:
                z = sp.csc_matrix((table[label], rows, indptr), shape=(n, n))
                # threshold pivoting on the RCM order (as sparse_lu's "RCM" ordering): stable, and
                # the band is kept; measured 25-30 % faster than partial pivoting
                x = sparse_lu(z, ordering="NATURAL", pivot_threshold=RCM_PIVOT_THRESHOLD)(rhs)
            out[i] = L @ x[used]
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
        code = np.unique(row_element[~is_interior[col]] * n + col[~is_interior[col]])   # (element, dof), sorted
        pairs = np.stack([code // n, code % n], axis=1)
        counts = np.bincount(pairs[:, 0], minlength=n_el)
        if counts.min() != counts.max() or counts[0] == 0:
            return None
        boundary = pairs[:, 1].reshape(n_el, counts[0])  # sorted per element
        nb = boundary.shape[1]

        ii_r, ii_c = np.broadcast_arrays(el[:, :, None], el[:, None, :])
        ib_r, ib_c = np.broadcast_arrays(el[:, :, None], boundary[:, None, :])
        at_r = np.concatenate([ii_r.ravel(), ib_r.ravel(), ib_c.ravel()])
        at_c = np.concatenate([ii_c.ravel(), ib_c.ravel(), ib_r.ravel()])
        ends = np.cumsum([ii_r.size, ib_r.size])

        def gather(a):             # the interior, interior-boundary and boundary-interior blocks
            ii, ib, bi = np.split(np.asarray(a[at_r, at_c]).ravel(), ends)
            return ii.reshape(n_el, p, p), ib.reshape(n_el, p, nb), bi.reshape(n_el, p, nb).transpose(0, 2, 1)

        blocks = {name: gather(a) for name, a in mats.items()}
        # identical elements: the same blocks to round-off (scaled by each matrix's largest entry)
        parts = []
        for name in mats:
            stack = np.concatenate([b.reshape(n_el, -1) for b in blocks[name]], axis=1)
            scale = np.max(np.abs(stack)) or 1.0
            parts.append(stack / scale)
        key = np.concatenate(parts, axis=1)
        rounded = np.round(key, 11)
        if np.all(rounded == rounded[0]):               # a uniform mesh: one kind (np.unique's answer, faster)
            first, group = np.zeros(1, dtype=np.intp), np.zeros(n_el, dtype=np.intp)
        else:
            _, first, group = np.unique(rounded, axis=0, return_index=True, return_inverse=True)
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

        def sub(a):                # the nodal rows and columns (entries copied, renumbered)
            a = a.tocoo()
            keep = ~is_interior[a.row] & ~is_interior[a.col]
            shape = (nodal_dofs.size, nodal_dofs.size)
            return sp.csr_matrix((a.data[keep], (new_index[a.row[keep]], new_index[a.col[keep]])), shape=shape)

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
