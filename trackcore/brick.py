"""Eight-node hexahedral (brick) elements for linear isotropic elasticity, vectorised.

The trilinear isoparametric hexahedron (the paper's C3D8) with 2 x 2 x 2 Gauss
quadrature for stiffness and consistent mass.  Node order: the bottom face (zeta = -1)
counter-clockwise seen from +zeta, then the top face in the same order
(:data:`REFERENCE_CORNERS`).  Element dofs: (u_x, u_y, u_z) of node 0, then node 1, ...
[m]; global dof of node k, component c is 3 k + c.  Why hand-written rather than
scikit-fem, and how it is checked: ``docs/models.md``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["REFERENCE_CORNERS", "elasticity_matrix", "hexahedron_stiffness", "hexahedron_mass",
           "hexahedron_dof_map", "hexahedron_volume"]

#: Reference coordinates (xi, eta, zeta) of the eight nodes.
REFERENCE_CORNERS = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                              [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float)
_GAUSS = REFERENCE_CORNERS / np.sqrt(3.0)       # 2x2x2 Gauss points, weights 1


def _shape(point):
    """N (8,) and dN/dxi (8, 3) at a reference point (3,)."""
    s = REFERENCE_CORNERS
    f = 1.0 + s * point                          # (8, 3) factors (1 + xi_a xi)
    n = f.prod(axis=1) / 8.0
    d = np.empty((8, 3))
    d[:, 0] = s[:, 0] * f[:, 1] * f[:, 2] / 8.0
    d[:, 1] = s[:, 1] * f[:, 0] * f[:, 2] / 8.0
    d[:, 2] = s[:, 2] * f[:, 0] * f[:, 1] / 8.0
    return n, d


def elasticity_matrix(youngs_modulus: float, poisson_ratio: float) -> np.ndarray:
    """Isotropic elasticity matrix D (6 x 6) [Pa] for Voigt stress/strain order
    (xx, yy, zz, xy, yz, zx) with engineering shear strains; E [Pa] may be complex
    (a loss factor)."""
    nu = float(poisson_ratio)
    e = youngs_modulus
    lam = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = e / (2.0 * (1.0 + nu))
    d = np.zeros((6, 6), dtype=np.result_type(e, float))
    d[:3, :3] = lam
    d[[0, 1, 2], [0, 1, 2]] += 2.0 * mu
    d[[3, 4, 5], [3, 4, 5]] = mu
    return d


def _jacobians(coords, dn):
    """J (n, 3, 3) with J[e, i, j] = d x_j / d xi_i, its determinant and inverse."""
    j = np.einsum("ai,eaj->eij", dn, coords)
    det = np.linalg.det(j)
    if np.any(det <= 0):
        bad = int(np.flatnonzero(det <= 0)[0])
        raise ValueError(f"hexahedron {bad} is inverted or degenerate (det J = {det[bad]:.3g} at a Gauss point); "
                         "check the node order")
    return j, det, np.linalg.inv(j)


def hexahedron_stiffness(coords, youngs_modulus: float, poisson_ratio: float) -> np.ndarray:
    """Stiffness matrices (n, 24, 24) [N/m] of n trilinear hexahedra.

    coords: node coordinates (n, 8, 3) [m] in :data:`REFERENCE_CORNERS` order;
    youngs_modulus E [Pa]; poisson_ratio nu [-]."""
    x = np.asarray(coords, dtype=float).reshape(-1, 8, 3)
    d = elasticity_matrix(youngs_modulus, poisson_ratio)
    k = np.zeros((x.shape[0], 24, 24), dtype=d.dtype)
    b = np.zeros((x.shape[0], 6, 24))
    for g in _GAUSS:
        _, dn = _shape(g)
        _, det, jinv = _jacobians(x, dn)
        dx = np.einsum("eij,aj->eai", jinv, dn)          # dN_a/dx_i (n, 8, 3)
        b[:, 0, 0::3] = dx[:, :, 0]
        b[:, 1, 1::3] = dx[:, :, 1]
        b[:, 2, 2::3] = dx[:, :, 2]
        b[:, 3, 0::3] = dx[:, :, 1]
        b[:, 3, 1::3] = dx[:, :, 0]
        b[:, 4, 1::3] = dx[:, :, 2]
        b[:, 4, 2::3] = dx[:, :, 1]
        b[:, 5, 0::3] = dx[:, :, 2]
        b[:, 5, 2::3] = dx[:, :, 0]
        db = np.einsum("ij,ejb->eib", d, b)
        k += np.einsum("eia,eib->eab", b, db) * det[:, None, None]
    return k


def hexahedron_mass(coords, density: float) -> np.ndarray:
    """Consistent mass matrices (n, 24, 24) [kg] of n trilinear hexahedra of density
    rho [kg/m^3] (2x2x2 Gauss: exact for parallelepipeds and for prisms of a
    trapezoid, whose det J is linear)."""
    x = np.asarray(coords, dtype=float).reshape(-1, 8, 3)
    m8 = np.zeros((x.shape[0], 8, 8))
    for g in _GAUSS:
        n, dn = _shape(g)
        _, det, _ = _jacobians(x, dn)
        m8 += density * det[:, None, None] * np.outer(n, n)[None]
    m = np.zeros((x.shape[0], 24, 24))
    for c in range(3):
        m[:, c::3, c::3] = m8
    return m


def hexahedron_volume(coords) -> np.ndarray:
    """Volumes (n,) [m^3] of n trilinear hexahedra."""
    x = np.asarray(coords, dtype=float).reshape(-1, 8, 3)
    v = np.zeros(x.shape[0])
    for g in _GAUSS:
        _, dn = _shape(g)
        v += _jacobians(x, dn)[1]
    return v


def hexahedron_dof_map(connectivity) -> np.ndarray:
    """Global dofs (n, 24) of hexahedra with node numbers ``connectivity`` (n, 8):
    node k has dofs 3k, 3k+1, 3k+2 = (u_x, u_y, u_z)."""
    c = np.asarray(connectivity)
    return (3 * c[:, :, None] + np.arange(3)).reshape(c.shape[0], 24)
