"""Model 5: flexible-sleeper track on a brick-element ballast layer (paper Sections
2.2.2 and 3.2.3, Fig. 4), as a half model about the track centre line.

Geometry (SI units): x along the track [m], y across it from the track centre line
(y = 0) outwards [m], z up from the rigid ground [m] for the ballast; rail and sleeper
deflections w are positive *down* [m] as in every other model.

* Symmetry.  Like the paper's simplified Model 5, only one half of the track is built:
  one rail, half of every sleeper (0 <= y <= L_sl/2) and half of the ballast layer
  (0 <= y <= its side slope).  It is exact for *symmetric* loading (equal wheel forces
  on both rails).  On the centre line the sleeper beam has zero rotation (phi = 0: its
  slope is zero at a symmetry plane) and the ballast has zero normal displacement
  (u_y = 0), shear-free.  Input ``wheel_force`` [N] is the force on each rail, output
  ``rail_displacement`` [m] the rail deflection under it: the same receptance as Models
  3-4 under their "symmetric" load case (unit force on each rail).
* Rail and railpads: as Models 2-4 (:func:`trackcore.models.fe2d.rail_matrices`: IIE
  Timoshenko rail, ``elements_per_span`` elements per span, 67 sleepers, free or
  absorbing ends); one railpad (k_p, c_p, eta_p) per sleeper between the rail node above
  the sleeper and the sleeper node at the rail seat y = g/2.
* Sleepers: Model 4's IIE Timoshenko beam (:func:`trackcore.models.fe3d.sleeper_beam_matrices`:
  L_sw x h_s section, E_s, nu_s, kappa_s, M_s / L_sl per metre, Table 2) from y = 0 to
  L_sl/2, nodes at about ``sleeper_element_length`` with one at the rail seat and one at
  the centre line (8 elements of 0.09375 m inside the seat, 6 of 0.0917 m outside, by
  default; Model 4 uses 0.2 m, but the ballast's lateral grid follows these nodes and
  needs 0.1 m: with 0.2 m the receptance near the second resonance, ~300 Hz, is 13 %
  off the finest mesh, with 0.1 m 1.3 %).  The sleeper has no ballast springs: it rests on the ballast layer.
* Ballast: a layer of trapezoidal cross-section, half-width w_b1 = 1.3 m at the top and
  w_b2 = 1.6 m at the ground, height h_b = 0.3 m, continuous along the whole model, from
  half a sleeper spacing before the first sleeper to half a spacing after the last (each
  sleeper has its own L_s of ballast), ends and side slopes free, base fixed (rigid
  ground, paper Section 1).  Eight-node bricks (:mod:`trackcore.brick`), Young's modulus
  E_b of eq. (3) with the correction factor c (``ballast_correction_factor``), Poisson
  ratio ``ballast_poisson_ratio``, density ``ballast_density`` (typical values; see
  :class:`trackcore.parameters.TrackParameters`).  Structured mesh: in x,
  ``footprint_elements`` under each sleeper (0.25 m) and ``gap_elements`` across each
  0.40 m gap; across, the top nodes are the sleeper nodes (the sleeper covers the whole
  top, L_sl/2 = w_b1), each lateral line running straight down to the ground with the
  slope, y(eta, z) = eta (w_b2 + (w_b1 - w_b2) z / h_b); ``ballast_layers`` elements
  over the height.
* Sleeper-ballast coupling (multi-point constraint by transformation).  Each sleeper
  beam node k (at y_k) is tied to the ballast top nodes of its footprint strip (all
  nodes with y = y_k and |x - x_j| <= L_sw/2) with the sleeper cross-section rigid:
  ``interface="bonded"`` (default) gives those nodes the displacement of the sleeper's
  bottom face, u_z = -w_k, u_y = -(h_s/2) phi_k (the bottom fibre of a bending beam,
  phi ~ dw/dy) and u_x = 0 (the sleeper does not slide or pitch, the ballast is bonded
  to it); ``interface="smooth"`` ties u_z only (frictionless contact that never opens).
  The slave dofs are eliminated, q_full = T q (each slave a multiple of one beam dof,
  T has one entry per row): exact, no penalty number to choose, and fewer dofs -- a
  penalty spring would need a stiffness many decades above the ballast's, which
  spoils the conditioning of the shifted solves the Krylov reduction relies on.
* Damping equivalent to Model 4's ballast dashpots.  Model 4's ballast is n_s
  spring-dashpots k (1 + i w beta) with beta = c_b / k_b (each spring 2k_b/n_s and
  2c_b/n_s has the same ratio).  The continuum with the Kelvin-Voigt law
  sigma = D (eps + beta eps') has C_ballast = beta K_ballast (stiffness-proportional
  Rayleigh damping), so *every* deformation of the layer has the impedance
  K (1 + i w beta): without ballast mass, whatever the load spreading, the layer's
  dynamic stiffness under the sleeper is its static stiffness times (1 + i w beta),
  exactly the dashpot's ratio.  beta = 114.5e3 / 65e6 = 1.76e-3 s for Table 1.  With a
  ballast loss factor eta_b (``ballast_loss_factor``, frequency domain only) the layer
  gets K (1 + i eta_b) instead (hysteretic stiffness eta_b K_ballast), as Model 4's
  springs do.

dof order: all dofs sorted by their x position (rail node, then sleeper dofs, then
ballast nodes at equal x), so the matrices are banded along the track; ``info`` names
which dofs are which.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .. import brick
from ..parameters import ParameterError, TrackParameters, table2_inputs
from ..system import SecondOrderSystem
from . import fe2d, fe3d

__all__ = ["OPTIONS", "BallastMesh", "ballast_mesh", "sleeper_half_node_positions", "build",
           "ballast_damping_coefficient", "BallastTrackSystem", "reduced_model", "add_cache_directory", "splu_banded",
           "cache_directory"]

#: Model 5 options: name -> (default, description).
OPTIONS = {
    "n_sleepers": (67, "number of sleepers (odd, >= 3); rail length (n_sleepers - 1) L_s"),
    "elements_per_span": (8, "rail elements per sleeper span (>= 1; even for a mid-span load)"),
    "load_position": ("sleeper", "'sleeper' (above the middle sleeper) or 'midspan'"),
    "ends": ("free", "rail ends: 'free' or 'absorbing' (graded dashpots as Model 2)"),
    "absorbing_length": (4.0, "length of each absorbing rail end zone [m] (ends='absorbing')"),
    "absorbing_damping": (4.0e5, "peak rail dashpot per unit length [N s/m^2] (ends='absorbing')"),
    "absorbing_exponent": (2.0, "grading exponent of the absorbing zone (ends='absorbing')"),
    "sleeper_element_length": (0.1, "target sleeper (and lateral ballast) element length [m] (0.1: converged, "
                               "benchmarks/model5_mesh_convergence.py)"),
    "footprint_elements": (2, "ballast elements along x under each sleeper footprint (L_sw)"),
    "gap_elements": (4, "ballast elements along x across each gap between footprints (even)"),
    "ballast_layers": (4, "ballast elements over the layer height h_b"),
    "interface": ("bonded", "sleeper-ballast tie: 'bonded' (u_x, u_y, u_z of a rigid section) or 'smooth' (u_z)"),
}


def ballast_damping_coefficient(params: TrackParameters) -> float:
    """Stiffness-proportional ballast damping beta = c_b / k_b [s] (C_ballast = beta
    K_ballast), the ratio of Model 4's ballast dashpots to their springs."""
    b = params.ballast
    return b.damping / b.stiffness


def sleeper_half_node_positions(params: TrackParameters, element_length: float = 0.1) -> np.ndarray:
    """Sleeper node positions y [m] of the half sleeper, 0 .. L_sl/2, with nodes at the
    centre line and the rail seat g/2: round((g/2)/l_e) uniform elements inside the seat
    and round((L_sl - g)/(2 l_e)) outside (at least one each)."""
    p = params
    le = float(element_length)
    if not (np.isfinite(le) and le > 0):
        raise ParameterError(f"sleeper_element_length must be positive and finite, got {element_length!r}")
    a = 0.5 * p.rail_gauge_spacing
    half = 0.5 * p.sleeper_length
    n_in = max(1, int(round(a / le)))
    n_out = max(1, int(round((half - a) / le)))
    return np.concatenate([np.linspace(0.0, a, n_in + 1), np.linspace(a, half, n_out + 1)[1:]])


@dataclass(frozen=True)
class BallastMesh:
    """Structured hexahedral mesh of the half ballast layer.

    x [m] (n_x,), eta (n_y,) lateral parameter in [0, 1] (y = eta * half-width at that
    height), z [m] (n_z,) node coordinates of the grid lines; node (i, j, k) has number
    (i * n_y + j) * n_z + k; ``nodes`` (n_nodes, 3) [m]; ``elements`` (n_el, 8) in
    :data:`trackcore.brick.REFERENCE_CORNERS` order; ``cell_elements``: elements per
    sleeper cell (all cells are translates of the first)."""

    x: np.ndarray
    eta: np.ndarray
    z: np.ndarray
    nodes: np.ndarray
    elements: np.ndarray
    cell_elements: int

    @property
    def shape(self):
        return self.x.size, self.eta.size, self.z.size

    def node_index(self, i, j, k):
        n_x, n_y, n_z = self.shape
        return (np.asarray(i) * n_y + np.asarray(j)) * n_z + np.asarray(k)


def ballast_mesh(params: TrackParameters, *, n_sleepers: int = 67, footprint_elements: int = 2,
                 gap_elements: int = 4, ballast_layers: int = 4, top_y=None) -> BallastMesh:
    """The half ballast layer's mesh: sleeper j at x = j L_s, ballast from -L_s/2 to
    (n_sleepers - 1/2) L_s; lateral grid lines through the top nodes ``top_y`` [m]
    (default: the sleeper nodes, extended to w_b1 if the sleeper is shorter)."""
    p = params
    for name, v, lo in (("footprint_elements", footprint_elements, 1), ("gap_elements", gap_elements, 2),
                        ("ballast_layers", ballast_layers, 1)):
        if isinstance(v, bool) or int(v) != v or v < lo:
            raise ParameterError(f"{name} must be an integer >= {lo}, got {v!r}")
    if gap_elements % 2:
        raise ParameterError(f"gap_elements must be even (a node line at mid-gap, the cell boundary), "
                             f"got {gap_elements!r}")
    ls, lw = p.sleeper_spacing, p.sleeper_width
    if lw >= ls:
        raise ParameterError(f"sleeper_width={lw!r} m must be below sleeper_spacing={ls!r} m for a ballast gap")
    wb1, wb2, hb = p.ballast_top_half_width, p.ballast_bottom_half_width, p.ballast_height
    if top_y is None:
        top_y = sleeper_half_node_positions(p)
    top_y = np.asarray(top_y, dtype=float)
    if top_y[-1] < wb1 - 1e-12:
        n_extra = max(1, int(round((wb1 - top_y[-1]) / max(np.diff(top_y).mean(), 1e-3))))
        top_y = np.concatenate([top_y, np.linspace(top_y[-1], wb1, n_extra + 1)[1:]])
    g2 = gap_elements // 2
    cell = np.concatenate([np.linspace(-ls / 2, -lw / 2, g2 + 1)[:-1], np.linspace(-lw / 2, lw / 2,
                           footprint_elements + 1)[:-1], np.linspace(lw / 2, ls / 2, g2 + 1)[:-1]])
    x = np.concatenate([(ls * np.arange(n_sleepers)[:, None] + cell[None, :]).ravel(),
                        [(n_sleepers - 0.5) * ls]])
    eta = top_y / wb1
    zeta = np.linspace(0.0, 1.0, int(ballast_layers) + 1)
    X, E, Z = np.meshgrid(x, eta, zeta, indexing="ij")
    nodes = np.stack([X.ravel(), (E * (wb2 + (wb1 - wb2) * Z)).ravel(), (Z * hb).ravel()], axis=1)
    n_x, n_y, n_z = x.size, eta.size, zeta.size
    idx = np.arange(n_x * n_y * n_z).reshape(n_x, n_y, n_z)
    corners = [idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
               idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]]
    elements = np.stack([c.ravel() for c in corners], axis=1)
    return BallastMesh(x=x, eta=eta, z=zeta * hb, nodes=nodes, elements=elements,
                       cell_elements=cell.size * (n_y - 1) * (n_z - 1))


def _check_interface(interface):
    if interface not in ("bonded", "smooth"):
        raise ParameterError(f"interface must be 'bonded' or 'smooth', got {interface!r}")


def _assemble_ballast(mesh, target, coef, ke_cell, me_cell, n):
    """Ballast stiffness and mass T^T K_e T, T^T M_e T summed over the hexahedra
    (sparse CSR, n x n).  The elements are translates of one cell, so the element
    matrices are those of the cell repeated; fixed dofs (coefficient 0) go to a dummy
    index n that is cut off; K and M share one index sort as the real and imaginary
    parts of one complex matrix."""
    ce = mesh.cell_elements
    n_el = mesh.elements.shape[0]
    dm = brick.hexahedron_dof_map(mesh.elements)
    cf = coef[dm]                                   # (n_el, 24)
    tg = np.where(cf != 0, target[dm], n).astype(np.int32)
    cell = np.arange(n_el) % ce
    data = (ke_cell + 1j * me_cell)[cell] * (cf[:, :, None] * cf[:, None, :])
    rows = np.broadcast_to(tg[:, :, None], data.shape).ravel()
    cols = np.broadcast_to(tg[:, None, :], data.shape).ravel()
    a = sp.coo_matrix((data.ravel(), (rows, cols)), shape=(n + 1, n + 1)).tocsr()[:n, :n]
    a.sum_duplicates()
    k = sp.csr_matrix((a.data.real.copy(), a.indices, a.indptr), shape=(n, n))
    m = sp.csr_matrix((a.data.imag.copy(), a.indices, a.indptr), shape=(n, n))
    return k, m


def build(params: TrackParameters, *, n_sleepers: int = 67, elements_per_span: int = 8,
          load_position: str = "sleeper", ends: str = "free", absorbing_length: float = 4.0,
          absorbing_damping: float = 4.0e5, absorbing_exponent: float = 2.0,
          sleeper_element_length: float = 0.1, footprint_elements: int = 2, gap_elements: int = 4,
          ballast_layers: int = 4, interface: str = "bonded") -> SecondOrderSystem:
    """Second-order system of Model 5 (half track, symmetric load; one input
    ``wheel_force`` [N] on the rail, one output ``rail_displacement`` [m] under it).
    Options: :data:`OPTIONS`.  See the module docstring for the model."""
    p = params
    _check_interface(interface)
    n_sleepers, nel = fe2d.check_rail_options(n_sleepers, elements_per_span, load_position, ends,
                                              absorbing_length, absorbing_damping, absorbing_exponent,
                                              p.sleeper_spacing)
    if 0.5 * p.sleeper_length > p.ballast_top_half_width + 1e-12:
        raise ParameterError(
            f"sleeper_length={p.sleeper_length!r} m is longer than the ballast top "
            f"(2 * ballast_top_half_width = {2 * p.ballast_top_half_width!r} m): the sleeper ends would hang free")
    t = table2_inputs(p, "fe3d_ballast")
    e_b = t.ballast_youngs_modulus
    beta = ballast_damping_coefficient(p)
    eta_b = p.ballast.loss_factor

    # ---------------------------------------------------------------- rail
    length = (n_sleepers - 1) * p.sleeper_spacing
    n_rail_nodes = (n_sleepers - 1) * nel + 1
    x_rail = np.linspace(0.0, length, n_rail_nodes)
    k_rail, kh_rail, m_rail = fe2d.rail_matrices(p, x_rail)
    n_rail = 2 * n_rail_nodes

    # ---------------------------------------------------------------- sleepers (half beams)
    y_s = sleeper_half_node_positions(p, sleeper_element_length)
    n_ys = y_s.size
    k_beam, m_beam, beam_info = fe3d.sleeper_beam_matrices(p, y_s)
    keep = np.arange(1, 2 * n_ys)                  # drop phi_0: symmetry at the centre line
    local_names = ["w_0"] + [f"{q}_{i}" for i in range(1, n_ys) for q in ("w", "phi")]
    k_beam, m_beam = k_beam[np.ix_(keep, keep)], m_beam[np.ix_(keep, keep)]
    nl = keep.size
    # local index of w_k and phi_k (phi_0 -> -1: fixed)
    w_local = np.array([0] + [2 * i - 1 for i in range(1, n_ys)])
    phi_local = np.array([-1] + [2 * i for i in range(1, n_ys)])
    seat_node = int(np.argmin(np.abs(y_s - 0.5 * p.rail_gauge_spacing)))
    n_sleeper_dofs = n_sleepers * nl
    off_s = n_rail

    # ---------------------------------------------------------------- ballast mesh and dof map
    mesh = ballast_mesh(p, n_sleepers=n_sleepers, footprint_elements=footprint_elements,
                        gap_elements=gap_elements, ballast_layers=ballast_layers, top_y=y_s)
    n_x, n_y, n_z = mesh.shape
    n_nodes = mesh.nodes.shape[0]
    ii, jj, kk = np.unravel_index(np.arange(n_nodes), (n_x, n_y, n_z))
    # each full ballast dof -> (reduced dof, coefficient); coefficient 0: fixed
    target = np.full(3 * n_nodes, -1, dtype=np.int64)
    coef = np.zeros(3 * n_nodes)
    free = np.ones((n_nodes, 3), dtype=bool)
    free[kk == 0, :] = False                        # rigid ground
    free[jj == 0, 1] = False                        # symmetry plane: u_y = 0
    top = kk == n_z - 1
    x_nodes = mesh.nodes[:, 0]
    j_sleeper = np.rint(x_nodes / p.sleeper_spacing).astype(int)
    in_foot = top & (jj < n_ys) & (np.abs(x_nodes - j_sleeper * p.sleeper_spacing)
                                   <= 0.5 * p.sleeper_width + 1e-9)
    foot = np.flatnonzero(in_foot)
    js, ks = j_sleeper[foot], jj[foot]
    base_s = off_s + js * nl
    target[3 * foot + 2] = base_s + w_local[ks]     # u_z = -w_k
    coef[3 * foot + 2] = -1.0
    free[foot, 2] = False
    if interface == "bonded":
        free[foot, 0] = False                       # u_x = 0
        has_phi = phi_local[ks] >= 0
        f2 = foot[has_phi]
        target[3 * f2 + 1] = base_s[has_phi] + phi_local[ks[has_phi]]
        coef[3 * f2 + 1] = -0.5 * p.sleeper_height  # u_y = -(h_s/2) phi_k
        free[foot, 1] = False
    free_dofs = np.flatnonzero(free.ravel())
    off_b = n_rail + n_sleeper_dofs
    target[free_dofs] = off_b + np.arange(free_dofs.size)
    coef[free_dofs] = 1.0
    n = off_b + free_dofs.size

    # ---------------------------------------------------------------- ballast matrices (T^T K T)
    cell_el = mesh.elements[:mesh.cell_elements]
    xyz = mesh.nodes[cell_el]                       # one cell; the others are translates
    ke_cell = brick.hexahedron_stiffness(xyz, e_b, p.ballast_poisson_ratio)
    me_cell = brick.hexahedron_mass(xyz, p.ballast_density)
    n_el = mesh.elements.shape[0]
    k_bal, m_bal = _assemble_ballast(mesh, target, coef, ke_cell, me_cell, n)

    # ---------------------------------------------------------------- track part
    eye = sp.identity(n_sleepers, format="csr")
    pad_r = np.arange(n_sleepers)
    seat_dofs = off_s + pad_r * nl + w_local[seat_node]
    rail_seat = 2 * nel * pad_r
    g = sp.coo_matrix((np.concatenate([np.ones(n_sleepers), -np.ones(n_sleepers)]),
                       (np.concatenate([pad_r, pad_r]), np.concatenate([rail_seat, seat_dofs]))),
                      shape=(n_sleepers, n)).tocsr()
    pad = (g.T @ g).tocsr()
    kp, cp, ep = t.railpad
    n_b = free_dofs.size

    def track(rail, sleeper_local):
        return sp.block_diag([rail, sp.kron(eye, sp.csr_matrix(sleeper_local)),
                              sp.csr_matrix((n_b, n_b))], format="csr")

    zero_local = np.zeros((nl, nl))
    stiffness = track(k_rail, k_beam) + kp * pad + k_bal
    mass = track(m_rail, m_beam) + m_bal
    damping = cp * pad + beta * k_bal
    hysteretic = track(kh_rail, zero_local) + (kp * ep) * pad + eta_b * k_bal
    if ends == "absorbing":
        c_rail = fe2d.absorbing_rail_damping(p, x_rail, length, absorbing_length, absorbing_damping,
                                             absorbing_exponent)
        damping = damping + sp.diags(np.concatenate([c_rail, np.zeros(n - n_rail)]))

    mid = (n_sleepers - 1) // 2
    load_node = mid * nel + (nel // 2 if load_position == "midspan" else 0)
    b = np.zeros(n)
    b[2 * load_node] = 1.0

    # ---------------------------------------------------------------- band order along x
    x_dof = np.concatenate([np.repeat(x_rail, 2), np.repeat(p.sleeper_spacing * np.arange(n_sleepers), nl),
                            x_nodes[free_dofs // 3]])
    category = np.concatenate([np.zeros(n_rail), np.ones(n_sleeper_dofs), np.full(n_b, 2.0)])
    order = np.lexsort((np.arange(n), category, np.round(x_dof, 9)))
    inv = np.empty(n, dtype=np.int64)
    inv[order] = np.arange(n)

    def perm(a):
        return a[order][:, order].tocsr()

    kind = np.concatenate([np.zeros(n_rail, dtype=np.int8), np.ones(n_sleeper_dofs, dtype=np.int8),
                           np.full(n_b, 2, dtype=np.int8)])[order]
    info = dict(model="fe3d_ballast", length=length, node_x=x_rail, load_node=load_node, load_x=x_rail[load_node],
                n_sleepers=n_sleepers, elements_per_span=nel, ends=ends, symmetric_half_model=True,
                interface=interface, ballast_youngs_modulus=e_b, ballast_damping_coefficient=beta,
                ballast_loss_factor=eta_b, ballast_mesh_shape=mesh.shape, ballast_elements=n_el,
                ballast_mass=float(brick.hexahedron_volume(mesh.nodes[mesh.elements]).sum() * p.ballast_density),
                footprint_elements=int(footprint_elements), gap_elements=int(gap_elements),
                ballast_layers=int(ballast_layers), sleeper_node_y=y_s, sleeper_dofs_each=nl,
                sleeper_dof_names=tuple(local_names), seat_node=seat_node, n_rail_dofs=n_rail,
                n_sleeper_dofs=n_sleeper_dofs, n_ballast_dofs=n_b, dof_kind=kind, dof_x=x_dof[order],
                load_dof=int(inv[2 * load_node]), sleeper_beam=beam_info)
    info["params"] = p.as_dict()
    info["options"] = dict(n_sleepers=n_sleepers, elements_per_span=nel, load_position=load_position, ends=ends,
                           absorbing_length=absorbing_length, absorbing_damping=absorbing_damping,
                           absorbing_exponent=absorbing_exponent, sleeper_element_length=sleeper_element_length,
                           footprint_elements=int(footprint_elements), gap_elements=int(gap_elements),
                           ballast_layers=int(ballast_layers), interface=interface)
    return BallastTrackSystem(
        mass=perm(mass), damping=perm(damping.tocsr()), stiffness=perm(stiffness),
        hysteretic_stiffness=perm(hysteretic.tocsr()), input_matrix=b[order][:, None],
        output_matrix=b[order][None, :], input_names=("wheel_force",), output_names=("rail_displacement",),
        info=info)


# ====================================================================== fast frequency response
#: Version of the reduction recipe below; part of the cache key.
REDUCTION_VERSION = "ballast-arnoldi-1"


def splu_banded(matrix):
    """Sparse LU (SuperLU) of a (complex) symmetric matrix already in band order along
    the track (as :func:`build` returns it): natural column order, diagonal pivots
    preferred.  Measured on the default 34,516-dof Model 5: 0.7 s, against 3.3 s with
    COLAMD and 27 s with minimum degree on A^T + A (3D meshes fill in badly under
    minimum degree; along a long thin layer the band order is near optimal).  Returns
    ``solve(rhs)``."""
    import scipy.sparse.linalg as spla

    a = sp.csc_matrix(matrix)
    lu = spla.splu(a, permc_spec="NATURAL", options=dict(SymmetricMode=True))
    real = not np.iscomplexobj(a.data)

    def solve(rhs):
        rhs = np.asarray(rhs)
        if real and np.iscomplexobj(rhs):
            return lu.solve(np.ascontiguousarray(rhs.real)) + 1j * lu.solve(np.ascontiguousarray(rhs.imag))
        return lu.solve(rhs)

    return solve


# ---------------------------------------------------------------------- cache and the system class
#: Read-only directories searched for cached reduced models after :func:`cache_directory`
#: (an FMU adds the reduced models it ships in its resources: :func:`add_cache_directory`).
_EXTRA_CACHE_DIRECTORIES: list = []


def cache_directory():
    """Directory of cached reduced models: ``$TRACKCORE_CACHE`` or ~/.cache/trackcore
    (created if missing; None if it cannot be created, e.g. a read-only home in a
    simulation host: reduced models are then not written)."""
    import os
    from pathlib import Path

    d = Path(os.environ.get("TRACKCORE_CACHE") or Path.home() / ".cache" / "trackcore")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return d


def add_cache_directory(path) -> None:
    """Also look for cached reduced models in ``path`` (read-only; searched after
    :func:`cache_directory`, in the order added)."""
    from pathlib import Path

    p = Path(path)
    if p not in _EXTRA_CACHE_DIRECTORIES:
        _EXTRA_CACHE_DIRECTORIES.append(p)


def _find_cached(name: str):
    home = cache_directory()
    for d in ([home] if home is not None else []) + _EXTRA_CACHE_DIRECTORIES:
        if (d / name).is_file():
            return d / name
    return None


def _cache_key(params: TrackParameters, options: dict, settings: dict) -> str:
    import hashlib
    import json

    text = json.dumps(dict(version=REDUCTION_VERSION, params=params.as_dict(), options=options,
                           settings=settings), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def reduced_model(params: TrackParameters, *, f_min: float = 10.0, f_max: float = 2000.0,
                  tolerance: float = 1e-3, steps: int = 46, cache: bool = True, progress=None,
                  system: SecondOrderSystem | None = None, workers: int | None = None, **options):
    """Model 5 reduced by :func:`trackcore.reduction.arnoldi_reduce` (band LUs,
    :func:`splu_banded`) over f_min..f_max [Hz] to ``tolerance``, with ``steps``
    Arnoldi steps per expansion point, cached on disk (:func:`cache_directory`, one
    .npz per hash of the parameters, model options, band, tolerance, steps and
    :data:`REDUCTION_VERSION`), so a second call costs a file read.  ``system``: the
    built full model, if at hand; ``workers``: processes factorising in parallel
    (default :func:`trackcore.reduction.default_workers`; the result does not depend on
    it).  Returns a :class:`trackcore.reduction.ReducedSystem`; ``info["cache"]`` says
    'hit' or 'miss'."""
    import json
    import os

    from ..reduction import ReducedSystem

    opts = {k: v[0] for k, v in OPTIONS.items()}
    unknown = set(options) - set(opts)
    if unknown:
        raise ParameterError(f"unknown option {sorted(unknown)[0]!r} for fe3d_ballast; known: {', '.join(opts)}")
    opts.update(options)
    settings = dict(f_min=float(f_min), f_max=float(f_max), tolerance=float(tolerance), steps=int(steps))
    name = f"fe3d_ballast-{_cache_key(params, opts, settings)}.npz"
    found = _find_cached(name) if cache else None
    if found is not None:
        d = np.load(found, allow_pickle=False)
        info = json.loads(str(d["info"]))
        info.update(cache="hit", cache_path=str(found))
        kh = d["hysteretic"] if d["hysteretic"].size else None
        return ReducedSystem(mass=d["mass"], damping=d["damping"], stiffness=d["stiffness"],
                             input_matrix=d["input"], output_matrix=d["output"], hysteretic_stiffness=kh,
                             input_names=("wheel_force",), output_names=("rail_displacement",), info=info)
    import time

    t0 = time.perf_counter()
    full = system if system is not None else build(params, **opts)
    t_build = time.perf_counter() - t0
    from ..reduction import arnoldi_reduce, default_workers

    red = arnoldi_reduce(full, f_min=f_min, f_max=f_max, tolerance=tolerance, steps=steps, factorize=splu_banded,
                         workers=default_workers() if workers is None else workers, progress=progress)
    red.info.update(full_build_time_s=t_build, cache="miss", options=opts,
                    ballast_youngs_modulus=full.info["ballast_youngs_modulus"])
    home = cache_directory() if cache else None
    if home is not None:
        path = home / name
        kh = red.hysteretic_stiffness.toarray() if red.hysteretic_stiffness is not None else np.zeros(0)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        try:
            np.savez(tmp, mass=red.mass.toarray(), damping=red.damping.toarray(),
                     stiffness=red.stiffness.toarray(), hysteretic=kh, input=red.input_matrix,
                     output=red.output_matrix, info=json.dumps(red.info, default=str))
            tmp.replace(path)
            red.info["cache_path"] = str(path)
        except OSError:                                            # unwritable cache: just not cached
            tmp.unlink(missing_ok=True)
    return red


def progress_text(state: dict) -> str:
    """One line describing a progress report of :func:`trackcore.reduction.arnoldi_reduce`."""
    stage = state.get("stage")
    if stage == "factorising":
        what = "factorising at " + ", ".join(f"{f:.0f}" for f in state["shifts_hz"]) + " Hz"
    elif stage == "estimate":
        what = f"error estimate {state['change']:.2g}"
    else:
        what = f"expansion point {state['n_factorizations']} at {state['shift_hz']:.0f} Hz"
    return f"fe3d_ballast reduction: {what}, order {state['order']}, {state['elapsed_s']:.1f} s"


def stderr_progress(state: dict) -> None:
    """Progress line (:func:`progress_text`) on standard error."""
    import sys

    print(progress_text(state), file=sys.stderr, flush=True)


class BallastTrackSystem(SecondOrderSystem):
    """Model 5's second-order system.  Its :meth:`receptance` goes through the cached
    Arnoldi-reduced model (:func:`reduced_model`, tolerance 1e-3 over the band of the
    requested frequencies; the error against direct solves is 1e-6-1e-5 in practice),
    because one sparse LU of the 3D model per frequency costs ~3 s; :meth:`direct_receptance`
    gives the exact one by a factorisation per frequency."""

    def direct_receptance(self, frequencies_hz) -> np.ndarray:
        """Exact receptance [m/N] (n_freq, 1, 1) by one band LU per frequency."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        out = np.empty((f.size, 1, 1), dtype=complex)
        for i, fi in enumerate(f):
            solve = splu_banded(self.dynamic_stiffness(2 * np.pi * fi))
            out[i] = self.output_matrix @ np.asarray(solve(self.input_matrix.astype(complex)))
        return out

    def receptance(self, frequencies_hz) -> np.ndarray:
        """Receptance [m/N] (n_freq, 1, 1) at ``frequencies_hz`` [Hz] from the reduced model
        built (or read from the cache) for the band min(f)..max(f)."""
        f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
        if np.any(~np.isfinite(f)) or np.any(f < 0):
            raise ValueError("frequencies must be finite and >= 0 Hz")
        if f.size <= 3:
            return self.direct_receptance(f)
        pos = f[f > 0]
        f_min = float(pos.min()) if pos.size else 1.0
        f_max = max(float(f.max()), 1.0001 * f_min)
        red = reduced_model(TrackParameters(**self.info["params"]), f_min=f_min, f_max=f_max, system=self,
                            progress=stderr_progress, **self.info["options"])
        return red.receptance(f)

    def reduce(self, *, f_max: float = 2000.0, tolerance: float = 0.01, callback=None, **options):
        """Model 5's own reduction for the time domain (used by
        :func:`trackcore.reduction.state_space_model`, hence the FMU): the cached
        Arnoldi model of :func:`reduced_model` over 10 Hz..``f_max`` [Hz], converged to
        min(tolerance, 1e-3).  ``callback(dict)`` sees the progress reports of
        :func:`trackcore.reduction.arnoldi_reduce` (keys stage, n_factorizations, order,
        elapsed_s, ...)."""
        if options:
            raise ParameterError(f"unknown reduction option {sorted(options)[0]!r} for fe3d_ballast")
        return reduced_model(TrackParameters(**self.info["params"]), f_max=f_max, tolerance=min(tolerance, 1e-3),
                             system=self, progress=callback, **self.info["options"])

    def static_compliance(self) -> np.ndarray:
        """Static receptance L K^{-1} B [m/N] (1, 1), one band LU of the elastic K."""
        x = splu_banded(self.stiffness)(self.input_matrix)
        return self.output_matrix @ np.asarray(x).reshape(self.n_dofs, -1)
