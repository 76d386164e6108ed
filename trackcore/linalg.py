"""The one sparse LU helper of trackcore.

``sparse_lu(matrix)`` factorises a (complex) symmetric sparse matrix with SuperLU and
returns ``solve(rhs)``.  Every factorisation in the package goes through it: frequency
responses, static compliances, the reductions and the Newmark reference.

Orderings: ``"MMD_AT_PLUS_A"`` (minimum degree on A^T + A, the default; good for the 1D
and 2D track meshes) or ``"NATURAL"`` for matrices whose dofs are already numbered along
the track (banded: Model 5's 3D mesh, or a reverse Cuthill-McKee permutation), where
minimum degree fills in badly (measured on Model 5, 34,516 dofs: 0.7 s natural, 3.3 s
COLAMD, 27 s minimum degree).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["sparse_lu", "ORDERINGS"]

#: SuperLU column orderings accepted by :func:`sparse_lu`.
ORDERINGS = ("MMD_AT_PLUS_A", "NATURAL")


def sparse_lu(matrix: sp.spmatrix, *, ordering: str = "MMD_AT_PLUS_A",
              pivot_threshold: float = 1.0) -> Callable[[np.ndarray], np.ndarray]:
    """Sparse LU of a (complex) symmetric matrix (SuperLU in symmetric mode: diagonal
    pivots preferred unless ``pivot_threshold`` x the column's largest entry is larger).

    Returns ``solve(rhs)`` for (n,) or (n, k) right-hand sides; a complex right-hand
    side is allowed for a real matrix (its real and imaginary parts are solved at once)."""
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
    a = sp.csc_matrix(matrix)
    lu = spla.splu(a, permc_spec=ordering,
                   options=dict(SymmetricMode=True, DiagPivotThresh=float(pivot_threshold)))
    real = not np.iscomplexobj(a.data)

    def solve(rhs):
        rhs = np.asarray(rhs)
        if real and np.iscomplexobj(rhs):
            shape = rhs.shape
            x = np.ascontiguousarray(rhs, dtype=complex).reshape(shape[0], -1)
            return np.ascontiguousarray(lu.solve(x.view(float))).view(complex).reshape(shape)
        return lu.solve(rhs)

    return solve
