"""Element matrices and sparse assembly helpers (pure functions, SI units).

Timoshenko beam: the two-node *interdependent interpolation element* (IIE) of
Reddy (1997) / Friedman & Kosmatka (1993).  Its cubic deflection and quadratic
rotation fields are linked through the shear parameter

    Phi = 12 E I / (kappa G A l^2),

so that the element solves the static homogeneous Timoshenko equations exactly:
it is free of shear locking and exact in statics for nodal loads.  The mass
matrix is the consistent one from the same shape functions, translational
(rho A) plus rotary inertia (rho I).  Element dofs: (w1, theta1, w2, theta2) with
w the transverse displacement [m] and theta the cross-section rotation [rad],
theta ~ dw/dx (the sign convention is the same for w up or down).

Hierarchical Timoshenko element (:func:`timoshenko_hierarchical_element`): the IIE
nodal shape functions plus interior "bubble" modes (integrated Legendre polynomials,
zero at both nodes) for w and for theta.  With w bubbles of degree 2 .. p+1 and theta
bubbles of degree 2 .. p its fields span all of (w, theta) in P_{p+1} x P_p: it contains
the IIE (so it is as locking-free and keeps its exact statics for nodal loads) and its
frequencies converge as h^(2p).  Matrices by Gauss quadrature; the derivation and
measurements are in ``docs/models.md``.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .parameters import ParameterError

__all__ = ["timoshenko_beam_stiffness", "timoshenko_beam_mass", "timoshenko_hierarchical_element",
           "assemble", "beam_dof_map"]


def _phi(length, bending_stiffness, shear_stiffness):
    return 12.0 * bending_stiffness / (shear_stiffness * length**2)


def timoshenko_beam_stiffness(length, bending_stiffness, shear_stiffness):
    """Stiffness matrix (4x4, or (n,4,4) for array arguments) of the IIE
    Timoshenko element.

    length l [m]; bending_stiffness EI [N m^2]; shear_stiffness kappa G A [N].
    Complex EI and kappa G A (a loss factor) are allowed."""
    l, ei, gs = np.broadcast_arrays(np.asarray(length, dtype=float), bending_stiffness, shear_stiffness)
    ph = _phi(l, ei, gs)
    c = ei / (l**3 * (1.0 + ph))
    rows = [
        [12, 6 * l, -12, 6 * l],
        [6 * l, (4 + ph) * l**2, -6 * l, (2 - ph) * l**2],
        [-12, -6 * l, 12, -6 * l],
        [6 * l, (2 - ph) * l**2, -6 * l, (4 + ph) * l**2],
    ]
    k = np.empty(l.shape + (4, 4), dtype=np.result_type(c, float))
    for i in range(4):
        for j in range(4):
            k[..., i, j] = c * rows[i][j]
    return k


def timoshenko_beam_mass(length, mass_per_length, rotary_inertia_per_length, bending_stiffness, shear_stiffness):
    """Consistent mass matrix (4x4 or (n,4,4)) of the IIE Timoshenko element.

    mass_per_length rho A [kg/m]; rotary_inertia_per_length rho I [kg m];
    EI [N m^2] and kappa G A [N] enter through Phi (real parts used)."""
    l = np.asarray(length, dtype=float)
    ph = np.real(_phi(l, bending_stiffness, shear_stiffness))
    d = (1.0 + ph) ** 2
    m = np.empty(np.shape(l) + (4, 4))
    # translational inertia
    ct = mass_per_length * l / (210.0 * d)
    a = 70 * ph**2 + 147 * ph + 78
    b = (35 * ph**2 + 77 * ph + 44) * l / 4
    c = 35 * ph**2 + 63 * ph + 27
    e = (35 * ph**2 + 63 * ph + 26) * l / 4
    f = (7 * ph**2 + 14 * ph + 8) * l**2 / 4
    g = (7 * ph**2 + 14 * ph + 6) * l**2 / 4
    mt = [[a, b, c, -e], [b, f, e, -g], [c, e, a, -b], [-e, -g, -b, f]]
    # rotary inertia
    cr = rotary_inertia_per_length / (30.0 * d * l)
    h = (3 - 15 * ph) * l
    q = (10 * ph**2 + 5 * ph + 4) * l**2
    r = (5 * ph**2 - 5 * ph - 1) * l**2
    mr = [[36, h, -36, h], [h, q, -h, r], [-36, -h, 36, -h], [h, r, -h, q]]
    for i in range(4):
        for j in range(4):
            m[..., i, j] = ct * mt[i][j] + cr * mr[i][j]
    return m


def _iie_fields(x, length, bending_stiffness, shear_stiffness):
    """IIE shape functions at points x (n_el, n_pt) [m] of elements of ``length`` (n_el,):
    (N_w, N_w', N_theta, N_theta'), each (n_el, n_pt, 4).  The fields solve the static
    homogeneous Timoshenko equations: theta = b0 + b1 x + b2 x^2,
    w = c + b0 x + b1 x^2/2 + b2 (x^3/3 - 2 EI x / (kappa G A))."""
    l = np.asarray(length, dtype=float)
    s = np.broadcast_to(np.asarray(bending_stiffness / shear_stiffness, dtype=float), l.shape)
    z, o = np.zeros_like(l), np.ones_like(l)
    # nodal values (w1, theta1, w2, theta2) of the coefficients (c, b0, b1, b2)
    a = np.stack([np.stack([o, z, z, z], -1),
                  np.stack([z, o, z, z], -1),
                  np.stack([o, l, l**2 / 2, l**3 / 3 - 2 * s * l], -1),
                  np.stack([z, o, l, l**2], -1)], axis=-2)
    coef = np.linalg.inv(a)                                   # (n_el, 4 coefficients, 4 dofs)
    x = np.asarray(x, dtype=float)
    one, zer = np.ones_like(x), np.zeros_like(x)
    sx = s[:, None]
    w = np.stack([one, x, x**2 / 2, x**3 / 3 - 2 * sx * x], -1)
    dw = np.stack([zer, one, x, x**2 - 2 * sx], -1)
    th = np.stack([zer, one, x, x**2], -1)
    dth = np.stack([zer, zer, one, 2 * x], -1)
    return tuple(f @ coef for f in (w, dw, th, dth))


def _bubbles(s, degrees):
    """Integrated Legendre bubbles phi_k(s) = (P_k - P_{k-2}) / sqrt(2 (2k - 1)) on
    s in [-1, 1] (zero at both ends) and their derivatives d/ds, for k in ``degrees``;
    each (..., len(degrees))."""
    from numpy.polynomial import legendre as leg
    v, d = [], []
    for k in degrees:
        c = np.zeros(k + 1)
        c[k], c[k - 2] = 1.0, -1.0
        c /= np.sqrt(2.0 * (2 * k - 1))
        v.append(leg.legval(s, c))
        d.append(leg.legval(s, leg.legder(c)))
    return np.stack(v, -1), np.stack(d, -1)


def timoshenko_hierarchical_element(length, bending_stiffness, shear_stiffness, mass_per_length,
                                    rotary_inertia_per_length, order: int = 2):
    """Stiffness [N/m] and consistent mass [kg] matrices, each (n_el, 2 order + 3,
    2 order + 3), of the hierarchical Timoshenko element of ``order`` p >= 1: the IIE
    nodal dofs (w1, theta1, w2, theta2) then p interior w-bubble amplitudes [m] (degrees
    2 .. p+1) and p - 1 interior theta-bubble amplitudes [rad] (degrees 2 .. p).

    length l [m] (array over elements); EI [N m^2], kappa G A [N] (real); rho A [kg/m];
    rho I [kg m].  p = 1 adds one quadratic w bubble to the IIE.  The stiffness coupling
    of bubbles and nodal dofs, zero in exact arithmetic (the IIE fields are static
    solutions), is stored as exact zeros.  ParameterError for an order outside 1 .. 8 or
    a stiffness that is not positive, finite and real."""
    k, m = _hierarchical_quadrature(length, bending_stiffness, shear_stiffness, mass_per_length,
                                    rotary_inertia_per_length, order)
    k[:, :4, 4:] = 0.0
    k[:, 4:, :4] = 0.0
    return k, m


def _hierarchical_quadrature(length, bending_stiffness, shear_stiffness, mass_per_length,
                             rotary_inertia_per_length, order: int = 2):
    """:func:`timoshenko_hierarchical_element`'s K and M as integrated by Gauss
    quadrature (K's nodal-bubble coupling at its round-off level)."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= 8:
        raise ParameterError(f"order must be an integer in 1 .. 8 (degree 9 is past any refinement), got {order!r}")
    order = int(order)
    for name, v in (("bending_stiffness", bending_stiffness), ("shear_stiffness", shear_stiffness)):
        if np.iscomplexobj(v) or not np.all(np.isfinite(v)) or not np.all(np.asarray(v) > 0):
            raise ParameterError(f"{name} must be positive, finite and real, got {v!r}")
    l = np.atleast_1d(np.asarray(length, dtype=float))
    wdeg, tdeg = range(2, order + 2), range(2, order + 1)
    n_gauss = order + 3                                       # exact: integrands of degree <= 2 p + 2
    g, gw = np.polynomial.legendre.leggauss(n_gauss)
    x = 0.5 * (g + 1.0)[None, :] * l[:, None]                 # (n_el, n_gauss) [m]
    wt = 0.5 * gw[None, :] * l[:, None]
    nw, dnw, nt, dnt = _iie_fields(x, l, bending_stiffness, shear_stiffness)
    bw, dbw = _bubbles(g, wdeg)
    n_el, n_pt = x.shape
    jac = (2.0 / l)[:, None, None]                            # ds/dx
    zw = np.zeros((n_el, n_pt, len(wdeg)))
    zt = np.zeros((n_el, n_pt, len(tdeg)))
    bw_e = np.broadcast_to(bw, zw.shape)
    if len(tdeg):
        bt, dbt = _bubbles(g, tdeg)
        bt_e, dbt_e = np.broadcast_to(bt, zt.shape), dbt * jac
    else:
        bt_e = dbt_e = zt
    w = np.concatenate([nw, bw_e, zt], -1)
    dw = np.concatenate([dnw, dbw * jac, zt], -1)
    th = np.concatenate([nt, zw, bt_e], -1)
    dth = np.concatenate([dnt, zw, dbt_e], -1)
    gam = dw - th

    def integral(c, a, b):
        return np.einsum("ep,epi,epj->eij", wt * c, a, b)

    k = integral(bending_stiffness, dth, dth) + integral(shear_stiffness, gam, gam)
    m = integral(mass_per_length, w, w) + integral(rotary_inertia_per_length, th, th)
    return k, m


def beam_dof_map(first_node: np.ndarray, dofs_per_node: int = 2, offset: int = 0,
                 node_dof: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Global dof numbers (n_elements, 4) of two-node beam elements whose nodes are
    ``first_node`` and ``first_node + 1``; each node has ``dofs_per_node`` dofs
    starting at ``offset + node * dofs_per_node``, and (w, theta) are the local dofs
    ``node_dof`` of a node."""
    n0 = np.asarray(first_node)
    base0 = offset + n0 * dofs_per_node
    base1 = base0 + dofs_per_node
    return np.stack([base0 + node_dof[0], base0 + node_dof[1], base1 + node_dof[0], base1 + node_dof[1]], axis=1)


def assemble(element_matrices: np.ndarray, dof_map: np.ndarray, n_dofs: int) -> sp.csr_matrix:
    """Sparse global matrix from element matrices (n_el, k, k) scattered to the
    global dofs ``dof_map`` (n_el, k); duplicates are summed."""
    ke = np.asarray(element_matrices)
    dm = np.asarray(dof_map)
    rows = np.repeat(dm[:, :, None], dm.shape[1], axis=2)
    cols = np.repeat(dm[:, None, :], dm.shape[1], axis=1)
    return sp.coo_matrix((ke.ravel(), (rows.ravel(), cols.ravel())), shape=(n_dofs, n_dofs)).tocsr()
