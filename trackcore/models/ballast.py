"""Model 5: flexible-sleeper track on a brick-element ballast layer (paper Sections
2.2.2 and 3.2.3, Fig. 4), as a half model about the track centre line.

One rail (:class:`~trackcore.models.rail.RailMesh`) on railpads, half of every sleeper
(Model 4's Timoshenko beam) tied to the top of half a ballast layer of eight-node bricks
(:mod:`trackcore.brick`; trapezoidal section, free ends and slopes, rigid ground;
Young's modulus E_b of eq. (3), stiffness-proportional damping beta = c_b / k_b).  Exact
for symmetric loading: input ``wheel_force`` [N] on each rail, output
``rail_displacement`` [m] under it, the receptance of Models 3-4 under their
"symmetric" load case.  The dofs are sorted along the track (a banded system).

    system = build(TrackParameters(), n_sleepers=21)     # options: OPTIONS

The model (geometry, symmetry, the sleeper-ballast tie, the damping) is described in
``docs/models.md``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .. import brick
from ..linalg import small_pages
from ..parameters import ModelOption, ParameterError, TrackParameters, table2_inputs
from ..system import SecondOrderSystem
from . import fe3d
from .rail import RAIL_OPTIONS, RailMesh

__all__ = ["OPTIONS", "dof_count", "BallastMesh", "ballast_mesh", "sleeper_half_node_positions", "build",
           "ballast_damping_coefficient"]

#: Absorbing ends of Model 5 (ends='absorbing'): a longer, stronger, quadratic graded zone
#: than Model 2's (4 m, 4e5 N s/m^2, p = 2, besides the same end dashpots).  These are the
#: zone values Model 2 had before its end dashpots were designed; Model 5 kept them
#: because its reductions are too costly to repeat that optimisation, and they were
#: never re-tuned (``docs/absorbing_ends.md``).  Model 5's studies use free ends.
MODEL5_ABSORBING_LENGTH = 4.0
MODEL5_ABSORBING_DAMPING = 4.0e5
MODEL5_ABSORBING_EXPONENT = 2.0

_MESH_REASON = ("the default mesh is converged (benchmarks/model5_mesh_convergence.py); finer than this is "
                "past any refinement study, and the size estimate refuses what does not fit in memory")

#: Model 5 options (name -> ModelOption): the rail mesh options (its own absorbing zone)
#: and the sleeper and ballast mesh.
OPTIONS = dict(
    RAIL_OPTIONS,
    absorbing_length=RAIL_OPTIONS["absorbing_length"]._replace(default=MODEL5_ABSORBING_LENGTH),
    absorbing_damping=RAIL_OPTIONS["absorbing_damping"]._replace(default=MODEL5_ABSORBING_DAMPING),
    absorbing_exponent=RAIL_OPTIONS["absorbing_exponent"]._replace(default=MODEL5_ABSORBING_EXPONENT),
    ends=RAIL_OPTIONS["ends"]._replace(description=(
        "'free' rail ends or 'absorbing' ends (wave-resistance end dashpots + graded dashpot zone); the "
        "semi-infinite ends of Models 2-4 are not available: the continuous ballast crosses the cut")),
    sleeper_element_length=ModelOption(
        0.1, "target sleeper (and lateral ballast) element length [m] (0.1: converged, "
        "benchmarks/model5_mesh_convergence.py)", "m", 0.01, 1.0, _MESH_REASON),
    footprint_elements=ModelOption(2, "ballast elements along x under each sleeper footprint (L_sw)", None, 1, 32,
                                   _MESH_REASON),
    gap_elements=ModelOption(4, "ballast elements along x across each gap between footprints (even)", None, 2, 64,
                             _MESH_REASON),
    ballast_layers=ModelOption(4, "ballast elements over the layer height h_b", None, 1, 32, _MESH_REASON),
    interface=ModelOption("bonded", "sleeper-ballast tie: 'bonded' (u_x, u_y, u_z of a rigid section) or "
                          "'smooth' (u_z)"),
)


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
    le = OPTIONS["sleeper_element_length"].check("sleeper_element_length", element_length)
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
        OPTIONS[name].check(name, v)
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


def dof_count(params: TrackParameters, *, sleeper_element_length: float = 0.1, footprint_elements: int = 2,
              gap_elements: int = 4, ballast_layers: int = 4, **rail_options) -> tuple[int, float]:
    """(dofs, LU fill per dof) of Model 5 with these options, estimated without building
    (size estimates; options unvalidated; within a few % of the built model).  The banded
    LU fills about 2.2 x the ballast dofs of one cross-section per dof (measured: 398
    at the default mesh)."""
    n_sleepers = int(rail_options.get("n_sleepers", 67))
    n_rail = RailMesh.dof_count(n_sleepers, rail_options.get("elements_per_span", 8),
                                rail_options.get("rail_element", RAIL_OPTIONS["rail_element"].default))
    n_ys = sleeper_half_node_positions(params, sleeper_element_length).size
    n_y = n_ys + max(0, int(np.ceil((params.ballast_top_half_width - 0.5 * params.sleeper_length)
                                    / max(sleeper_element_length, 1e-3))))
    n_x = n_sleepers * (int(footprint_elements) + int(gap_elements)) + 1
    per_slice = 3 * n_y * int(ballast_layers)
    return n_rail + n_sleepers * (2 * n_ys - 1) + n_x * per_slice, 2.2 * per_slice


def _check_interface(interface):
    if interface not in ("bonded", "smooth"):
        raise ParameterError(f"interface must be 'bonded' or 'smooth', got {interface!r}")


def _assemble_ballast(mesh, target, coef, ke_cell, me_cell, n):
    """Ballast stiffness and mass T^T K_e T, T^T M_e T summed over the hexahedra
    (sparse CSR, n x n).  The elements are translates of one cell (cell c's nodes are
    the first cell's shifted by c x its nodes), so the first cell is assembled once and
    its entries are repeated for every cell; fixed dofs (coefficient 0) go to a dummy
    index n that is cut off; K and M share one index sort as the real and imaginary
    parts of one complex matrix."""
    ce = mesh.cell_elements
    n_el = mesh.elements.shape[0]
    n_cells = n_el // ce
    first = mesh.elements[:ce]
    shift = 3 * int(mesh.elements[ce, 0] - mesh.elements[0, 0]) if n_cells > 1 else 0
    if n_cells * ce != n_el or not np.array_equal(mesh.elements.reshape(n_cells, ce, 8),
                                                  first[None] + (shift // 3) * np.arange(n_cells)[:, None, None]):
        raise ValueError("the ballast mesh is not a chain of translated cells")
    dm = brick.hexahedron_dof_map(first)                          # (ce, 24) dofs of the first cell
    dofs, local = np.unique(dm, return_inverse=True)
    local = local.reshape(dm.shape)
    rows = np.broadcast_to(local[:, :, None], (ce, 24, 24)).ravel()
    cols = np.broadcast_to(local[:, None, :], (ce, 24, 24)).ravel()
    cell = sp.coo_matrix(((ke_cell + 1j * me_cell).ravel(), (rows, cols)), shape=(dofs.size, dofs.size)).tocsr()
    cell.sum_duplicates()
    cell = cell.tocoo()
    full_r = dofs[cell.row][None, :] + shift * np.arange(n_cells)[:, None]   # (n_cells, nnz of a cell)
    full_c = dofs[cell.col][None, :] + shift * np.arange(n_cells)[:, None]
    cf_r, cf_c = coef[full_r], coef[full_c]
    data = cell.data[None, :] * (cf_r * cf_c)
    tr = np.where(cf_r != 0, target[full_r], n).astype(np.int32)
    tc = np.where(cf_c != 0, target[full_c], n).astype(np.int32)
    a = sp.coo_matrix((data.ravel(), (tr.ravel(), tc.ravel())), shape=(n + 1, n + 1)).tocsr()[:n, :n]
    a.sum_duplicates()
    k = sp.csr_matrix((a.data.real.copy(), a.indices, a.indptr), shape=(n, n))
    m = sp.csr_matrix((a.data.imag.copy(), a.indices, a.indptr), shape=(n, n))
    return k, m


@small_pages
def build(params: TrackParameters, *, absorbing_length: float = MODEL5_ABSORBING_LENGTH,
          absorbing_damping: float = MODEL5_ABSORBING_DAMPING, absorbing_exponent: float = MODEL5_ABSORBING_EXPONENT,
          sleeper_element_length: float = 0.1, footprint_elements: int = 2, gap_elements: int = 4,
          ballast_layers: int = 4, interface: str = "bonded", **rail_options) -> SecondOrderSystem:
    """Second-order system of Model 5 (half track, symmetric load; one input
    ``wheel_force`` [N] on the rail, one output ``rail_displacement`` [m] under it),
    banded (dofs sorted along the track).  Options: :data:`OPTIONS`.  The model is
    described in ``docs/models.md``."""
    p = params
    _check_interface(interface)
    rail = RailMesh.from_options(p, absorbing_length=absorbing_length, absorbing_damping=absorbing_damping,
                                 absorbing_exponent=absorbing_exponent, **rail_options)
    if rail.semi_infinite is not None or rail.ends == "semi_infinite_network":
        raise ParameterError(
            f"ends={rail.ends!r} is not available for Model 5: its continuous ballast crosses the cut, so the "
            "semi-infinite track beyond an end is not a chain of rail-only cuts (docs/track_ends.md); "
            "use ends='free' or 'absorbing'")
    n_sleepers = rail.n_sleepers
    if 0.5 * p.sleeper_length > p.ballast_top_half_width + 1e-12:
        raise ParameterError(
            f"sleeper_length={p.sleeper_length!r} m is longer than the ballast top "
            f"(2 * ballast_top_half_width = {2 * p.ballast_top_half_width!r} m): the sleeper ends would hang free")
    t = table2_inputs(p, "fe3d_ballast")
    e_b = t.ballast_youngs_modulus
    beta = ballast_damping_coefficient(p)
    eta_b = p.ballast.loss_factor

    # ---------------------------------------------------------------- rail
    k_rail, kh_rail, m_rail = rail.matrices(p)
    n_rail = rail.n_dofs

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

    # ---------------------------------------------------------------- band order along x
    n_b = free_dofs.size
    x_dof = np.concatenate([rail.dof_x, np.repeat(p.sleeper_spacing * np.arange(n_sleepers), nl),
                            x_nodes[free_dofs // 3]])
    category = np.concatenate([np.zeros(n_rail), np.ones(n_sleeper_dofs), np.full(n_b, 2.0)])
    order = np.lexsort((np.arange(n), category, np.round(x_dof, 9)))
    inv = np.empty(n, dtype=np.int64)
    inv[order] = np.arange(n)

    def perm(a):
        return a.tocsr()[order][:, order].tocsr()

    # ---------------------------------------------------------------- ballast matrices (T^T K T), in band order
    cell_el = mesh.elements[:mesh.cell_elements]
    xyz = mesh.nodes[cell_el]                       # one cell; the others are translates
    ke_cell = brick.hexahedron_stiffness(xyz, e_b, p.ballast_poisson_ratio)
    me_cell = brick.hexahedron_mass(xyz, p.ballast_density)
    n_el = mesh.elements.shape[0]
    k_bal, m_bal = _assemble_ballast(mesh, np.where(coef != 0, inv[np.maximum(target, 0)], -1), coef,
                                     ke_cell, me_cell, n)

    # ---------------------------------------------------------------- track part (permuted to band order)
    eye = sp.identity(n_sleepers, format="csr")
    pad_r = np.arange(n_sleepers)
    seat_dofs = off_s + pad_r * nl + w_local[seat_node]
    rail_seat = 2 * rail.seat_nodes
    g = sp.coo_matrix((np.concatenate([np.ones(n_sleepers), -np.ones(n_sleepers)]),
                       (np.concatenate([pad_r, pad_r]), np.concatenate([rail_seat, seat_dofs]))),
                      shape=(n_sleepers, n)).tocsr()
    pad = (g.T @ g).tocsr()
    kp, cp, ep = t.railpad

    def track(rail, sleeper_local):
        return sp.block_diag([rail, sp.kron(eye, sp.csr_matrix(sleeper_local)),
                              sp.csr_matrix((n_b, n_b))], format="csr")

    zero_local = np.zeros((nl, nl))
    stiffness = perm(track(k_rail, k_beam) + kp * pad) + k_bal
    mass = perm(track(m_rail, m_beam)) + m_bal
    damping = perm(cp * pad) + beta * k_bal
    hysteretic = perm(track(kh_rail, zero_local) + (kp * ep) * pad) + eta_b * k_bal
    c_rail = rail.end_damping(p)
    if c_rail is not None:
        damping = damping + sp.diags(np.concatenate([c_rail, np.zeros(n - n_rail)])[order])

    load_node = rail.load_node
    b = np.zeros(n)
    b[2 * load_node] = 1.0

    kind = np.concatenate([np.zeros(n_rail, dtype=np.int8), np.ones(n_sleeper_dofs, dtype=np.int8),
                           np.full(n_b, 2, dtype=np.int8)])[order]
    info = dict(model="fe3d_ballast", **rail.info(), symmetric_half_model=True,
                interface=interface, ballast_youngs_modulus=e_b, ballast_damping_coefficient=beta,
                ballast_loss_factor=eta_b, ballast_mesh_shape=mesh.shape, ballast_elements=n_el,
                ballast_mass=float(brick.hexahedron_volume(xyz).sum() * (n_el // mesh.cell_elements)
                                   * p.ballast_density),                 # translated cells
                footprint_elements=int(footprint_elements), gap_elements=int(gap_elements),
                ballast_layers=int(ballast_layers), sleeper_node_y=y_s, sleeper_dofs_each=nl,
                sleeper_dof_names=tuple(local_names), seat_node=seat_node, n_rail_dofs=n_rail,
                n_sleeper_dofs=n_sleeper_dofs, n_ballast_dofs=n_b, dof_kind=kind, dof_x=x_dof[order],
                load_dof=int(inv[2 * load_node]), sleeper_beam=beam_info,
                bay_cuts=p.sleeper_spacing * (np.arange(n_sleepers - 1) + 0.5))   # mid-gap planes [m]
    return SecondOrderSystem(
        mass=mass.tocsr(), damping=damping.tocsr(), stiffness=stiffness.tocsr(),
        hysteretic_stiffness=hysteretic.tocsr(), input_matrix=b[order][:, None],
        output_matrix=b[order][None, :], input_names=("wheel_force",), output_names=("rail_displacement",),
        info=info, banded=True, element_interior=None if rail.interior_dofs is None else inv[rail.interior_dofs])
