"""The one sparse LU helper of trackcore, and a band solver for narrow-band matrices.

``sparse_lu(matrix)`` factorises a (complex) symmetric sparse matrix with SuperLU and
returns ``solve(rhs)``.  Every factorisation in the package goes through it: frequency
responses, static compliances, the reductions and the Newmark reference.

Orderings: ``"MMD_AT_PLUS_A"`` (minimum degree on A^T + A, the default; good for the 1D
and 2D track meshes) or ``"NATURAL"`` for matrices whose dofs are already numbered along
the track (banded: Model 5's 3D mesh, or a reverse Cuthill-McKee permutation), where
minimum degree fills in badly (measured on Model 5, 34,516 dofs: 0.7 s natural, 3.3 s
COLAMD, 27 s minimum degree).

``BandSolver(rows, cols, n)`` solves matrices of one sparsity pattern with a narrow
band (LAPACK gbsv, partial pivoting): for the 2D track's band of 13 (Model 2) it is
several times faster per frequency than SuperLU (``docs/table5.md``).
"""
from __future__ import annotations

import contextlib
import functools
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee
from threadpoolctl import ThreadpoolController

from .parameters import NumericalError, ResourceError

__all__ = ["sparse_lu", "ORDERINGS", "single_blas_thread", "BLAS_THREADS", "BandSolver", "small_pages"]

#: BLAS threads trackcore's factorisations and dense eigen-solves run with.  One: the
#: matrices are banded or small, so a second thread gains little on an idle machine, and
#: on a busy one OpenBLAS's spinning threads made FMU initialisations 10-20 times slower
#: (measurements: docs/threads.md).  The host's own setting is restored afterwards.
BLAS_THREADS = 1

_CONTROLLER: ThreadpoolController | None = None


def _controller() -> ThreadpoolController:
    global _CONTROLLER
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


def _outermost(context: Callable):
    """Decorator factory: the decorated function runs inside ``context()`` on its
    outermost call only (nested decorated calls, of any function, run as they are)."""
    depth = [0]

    def decorator(func):
        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            if depth[0]:
                return func(*args, **kwargs)
            depth[0] += 1
            try:
                with context():
                    return func(*args, **kwargs)
            finally:
                depth[0] -= 1

        return wrapper

    return decorator


_in_one_blas_thread = _outermost(lambda: _controller().limit(limits=BLAS_THREADS, user_api="blas"))


def single_blas_thread(func):
    """Decorator: run ``func`` with the BLAS thread pools at :data:`BLAS_THREADS`
    (threadpoolctl; nested calls do not re-enter the limit)."""
    return _in_one_blas_thread(func)


def _madvise_switch():
    """numpy's switch of its huge-page advice for big arrays (Linux), or None."""
    try:
        from numpy._core import multiarray
    except ImportError:                                  # pragma: no cover - older numpy
        from numpy.core import multiarray
    get = getattr(multiarray, "_get_madvise_hugepage", None)
    put = getattr(multiarray, "_set_madvise_hugepage", None)
    return (get, put) if get is not None and put is not None else None


@contextlib.contextmanager
def _huge_page_advice_off():
    switch = _madvise_switch()
    if switch is None:
        yield
        return
    before = bool(switch[0]())
    switch[1](False)
    try:
        yield
    finally:
        switch[1](before)


_with_small_pages = _outermost(_huge_page_advice_off)


def small_pages(func):
    """Decorator: run ``func`` with numpy's huge-page advice for big arrays off (what
    ``NUMPY_MADVISE_HUGEPAGE=0`` does at start-up), restored afterwards.  For the big
    reductions, whose n x k work arrays are first touched once each: where transparent
    huge pages are given on advice with synchronous compaction (Linux 'madvise'), a
    first touch could take ~10 x as long as with small pages (``docs/table5.md``)."""
    return _with_small_pages(func)

#: Orderings accepted by :func:`sparse_lu`: SuperLU's minimum degree or natural column
#: order, or "RCM": the reverse Cuthill-McKee band order of the matrix, then natural order
#: with threshold pivoting (the track models are long and thin: their band fills in least;
#: measured in ``docs/table5.md``).
ORDERINGS = ("MMD_AT_PLUS_A", "NATURAL", "RCM")
#: Diagonal pivot threshold of the "RCM" ordering: a diagonal pivot is kept unless 10 x
#: smaller than its column's largest entry (stable; keeps the band).
RCM_PIVOT_THRESHOLD = 0.1


def sparse_lu(matrix: sp.spmatrix, *, ordering: str = "MMD_AT_PLUS_A",
              pivot_threshold: float | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """Sparse LU of a (complex) symmetric matrix (SuperLU in symmetric mode: diagonal
    pivots preferred unless ``pivot_threshold`` x the column's largest entry is larger;
    default 1.0, or :data:`RCM_PIVOT_THRESHOLD` for ``ordering="RCM"``).

    Returns ``solve(rhs)`` for (n,) or (n, k) right-hand sides; a complex right-hand
    side is allowed for a real matrix (its real and imaginary parts are solved at once)."""
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
    a = sp.csc_matrix(matrix)
    perm = None
    if ordering == "RCM":
        perm = reverse_cuthill_mckee(abs(a).tocsr(), symmetric_mode=True)
        a = a[perm][:, perm].tocsc()
        ordering = "NATURAL"
        pivot_threshold = RCM_PIVOT_THRESHOLD if pivot_threshold is None else pivot_threshold
    pivot_threshold = 1.0 if pivot_threshold is None else pivot_threshold
    try:
        lu = spla.splu(a, permc_spec=ordering,
                       options=dict(SymmetricMode=True, DiagPivotThresh=float(pivot_threshold)))
    except RuntimeError as exc:          # SuperLU: "Factor is exactly singular", ...
        raise NumericalError(
            f"sparse LU of the {a.shape[0]}-dof dynamic stiffness failed ({exc}): the matrix is singular in "
            f"double precision -- a frequency or a parameter far outside the model's range (stiffness, mass "
            f"or spacing ratios beyond ~1e15)") from None
    except MemoryError:
        raise ResourceError(f"sparse LU of a {a.shape[0]}-dof matrix ran out of memory") from None
    real = not np.iscomplexobj(a.data)

    def solve_ordered(rhs):
        if real and np.iscomplexobj(rhs):
            shape = rhs.shape
            x = np.ascontiguousarray(rhs, dtype=complex).reshape(shape[0], -1)
            return np.ascontiguousarray(lu.solve(x.view(float))).view(complex).reshape(shape)
        return lu.solve(rhs)

    def solve(rhs):
        rhs = np.asarray(rhs)
        if perm is None:
            return solve_ordered(rhs)
        y = solve_ordered(np.ascontiguousarray(rhs[perm]))
        x = np.empty_like(y)
        x[perm] = y
        return x

    return solve


class BandSolver:
    """Solves of n x n matrices with the sparsity pattern (``rows``, ``cols``) by LAPACK's
    band LU with partial pivoting (gbsv), the entries given in the pattern's order.
    ``lower`` and ``upper`` are the pattern's half bandwidths.  The band storage and the
    LAPACK routine of each dtype are kept between solves (one solver, one thread)."""

    def __init__(self, rows, cols, n: int):
        rows = np.asarray(rows, dtype=np.int64)
        cols = np.asarray(cols, dtype=np.int64)
        self.n = int(n)
        self.lower = int(max(0, np.max(rows - cols, initial=0)))
        self.upper = int(max(0, np.max(cols - rows, initial=0)))
        # gbsv's storage: row lower + upper + i - j of column j (Fortran order), with
        # ``lower`` extra rows on top for the fill-in of the pivoting
        self._ldab = 2 * self.lower + self.upper + 1
        self._flat = cols * self._ldab + (self.lower + self.upper + rows - cols)
        self._work = {}

    def _storage(self, dtype):
        if dtype not in self._work:
            ab = np.zeros((self._ldab, self.n), dtype=dtype, order="F")
            flat = ab.reshape(-1, order="F")                 # a view: writes go into ab
            assert np.shares_memory(flat, ab)
            self._work[dtype] = (ab, flat, sla.get_lapack_funcs("gbsv", (ab,)))
        return self._work[dtype]

    def solve(self, values, rhs) -> np.ndarray:
        """x with A x = rhs, A the pattern's matrix with entries ``values``; rhs (n,) or (n, k)."""
        values = np.asarray(values)
        rhs = np.asarray(rhs)
        dtype = np.result_type(values, rhs, np.float64)
        ab, flat, gbsv = self._storage(dtype)
        ab.fill(0)                     # gbsv overwrote the last matrix with its factors
        flat[self._flat] = values
        return self._solve(ab, gbsv, rhs, dtype)

    def storage_index(self, labels, empty: int) -> np.ndarray:
        """Index of the band storage: ``labels[j]`` at the place of pattern entry j,
        ``empty`` everywhere else (for :meth:`solve_gathered`)."""
        index = np.full(self._ldab * self.n, empty, dtype=np.intp)
        index[self._flat] = labels
        return index

    def solve_gathered(self, table, index, rhs) -> np.ndarray:
        """x with A x = rhs, A's band storage ``table[index]`` (``index`` from
        :meth:`storage_index`, ``table[empty]`` = 0): the same as ``solve(table[labels], rhs)``."""
        table = np.asarray(table)
        rhs = np.asarray(rhs)
        dtype = np.result_type(table, rhs, np.float64)
        ab, flat, gbsv = self._storage(dtype)
        np.take(table.astype(dtype, copy=False), index, out=flat, mode="clip")   # clip: unbuffered
        return self._solve(ab, gbsv, rhs, dtype)

    def _solve(self, ab, gbsv, rhs, dtype) -> np.ndarray:
        b = np.array(rhs.reshape(self.n, -1), dtype=dtype, order="F")   # a copy: gbsv overwrites it
        _, _, x, info = gbsv(self.lower, self.upper, ab, b, overwrite_ab=True, overwrite_b=True)
        if info > 0:
            raise NumericalError(f"band LU of the {self.n}-dof dynamic stiffness failed: the matrix is singular "
                                 f"(zero pivot at row {info}) -- a frequency or a parameter far outside the "
                                 f"model's range")
        if info < 0:
            raise ValueError(f"gbsv: argument {-info} is invalid")
        return x.reshape(rhs.shape)
