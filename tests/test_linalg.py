"""trackcore.linalg's band solver against a dense LAPACK solve (numpy.linalg.solve) of
the same matrix, its refusal of a singular matrix, and that it leaves its inputs alone."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore.linalg import BandSolver
from trackcore.parameters import NumericalError


def banded_matrix(n, lower, upper, seed=0, dtype=complex):
    rng = np.random.default_rng(seed)
    a = np.zeros((n, n), dtype=dtype)
    for k in range(-lower, upper + 1):
        d = rng.standard_normal(n - abs(k))
        if dtype is complex:
            d = d + 1j * rng.standard_normal(n - abs(k))
        a += np.diag(d, k)
    return a


@pytest.mark.parametrize("lower, upper, dtype", [(3, 3, complex), (1, 4, complex), (2, 0, float), (0, 0, float)])
def test_band_solve_equals_dense_solve(lower, upper, dtype):
    n = 40
    a = banded_matrix(n, lower, upper, dtype=dtype)
    rows, cols = np.nonzero(a)
    solver = BandSolver(rows, cols, n)
    assert (solver.lower, solver.upper) == (lower, upper)
    rhs = np.random.default_rng(1).standard_normal((n, 2))
    kept = rhs.copy()
    values = a[rows, cols]
    x = solver.solve(values, rhs)
    np.testing.assert_allclose(x, np.linalg.solve(a, rhs), rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(rhs, kept)                 # gbsv overwrites its copy only
    x1 = solver.solve(values, rhs[:, 0])                      # a vector right-hand side keeps its shape
    assert x1.shape == (n,)
    np.testing.assert_allclose(x1, x[:, 0], rtol=1e-12)


def test_singular_band_matrix_is_refused():
    a = banded_matrix(10, 1, 1, dtype=float)
    a[4, :] = 0.0                                              # a zero row: singular
    a[:, 4] = 0.0
    a[4, 4] = 0.0
    rows, cols = np.nonzero(banded_matrix(10, 1, 1, dtype=float))
    with pytest.raises(NumericalError, match="singular"):
        BandSolver(rows, cols, 10).solve(a[rows, cols], np.ones(10))


def test_gathered_band_solve_equals_dense_solve():
    """A band matrix given as a table of its distinct entries and an index into the band
    storage (``BandSolver.solve_gathered``) against numpy.linalg.solve of the same matrix,
    solved twice in a row (the storage kept between solves holds the last factors)."""
    n, lower, upper = 30, 2, 3
    rng = np.random.default_rng(2)
    table = np.concatenate([rng.standard_normal(6) + 1j * rng.standard_normal(6), [10.0 + 1.0j, 0.0]])
    rows, cols = np.nonzero(banded_matrix(n, lower, upper))
    labels = np.where(rows == cols, 6, rng.integers(0, 6, rows.size))     # a strong diagonal: entry 6
    a = np.zeros((n, n), dtype=complex)
    a[rows, cols] = table[labels]
    solver = BandSolver(rows, cols, n)
    index = solver.storage_index(labels, empty=7)                         # table[7] = 0
    rhs = rng.standard_normal((n, 2))
    for _ in range(2):
        x = solver.solve_gathered(table, index, rhs)
        np.testing.assert_allclose(x, np.linalg.solve(a, rhs), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(solver.solve(a[rows, cols], rhs), x, rtol=1e-12)


def test_small_pages_switches_numpy_huge_page_advice_off_and_back():
    """small_pages runs its function with numpy's huge-page advice off (numpy's own
    switch, the run-time form of NUMPY_MADVISE_HUGEPAGE=0), also when nested, and puts
    back what was set before, on return and on an exception; results are untouched."""
    from trackcore.linalg import _madvise_switch, small_pages

    switch = _madvise_switch()
    if switch is None:
        pytest.skip("this numpy has no switch for its huge-page advice")
    get, put = switch

    seen = []

    @small_pages
    def inner():
        seen.append(get())
        return np.arange(3.0)

    @small_pages
    def outer():
        seen.append(get())
        return inner()

    @small_pages
    def fails():
        raise RuntimeError("inside")

    before = put(True)
    try:
        np.testing.assert_array_equal(outer(), [0.0, 1.0, 2.0])
        assert seen == [False, False]
        assert get() is True
        with pytest.raises(RuntimeError, match="inside"):
            fails()
        assert get() is True
    finally:
        put(before)
