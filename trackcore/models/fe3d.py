"""Models 3 and 4: 3D FE full track, both rails on rigid or flexible sleepers
(paper Section 2.2.2, Fig. 3).

x along the track, y across it (left rail seat at y = -g/2, right at +g/2), w positive
down [m].  Both rails are the Table 1 rail on the mesh of
:class:`~trackcore.models.rail.RailMesh` (the options of Model 2); each rail seat has a
railpad (k_p, c_p) to the sleeper under it.

* Model 3 (:func:`build_rigid_sleeper`): rigid sleepers, mass M_s and roll inertia
  M_s L_sl^2 / 12, on two ballast spring-dashpots (k_b, c_b) under the rail seats.
* Model 4 (:func:`build_flexible_sleeper`): Timoshenko-beam sleepers (L_sw x h_s,
  E_s, nu_s, kappa_s, M_s spread along L_sl) on n_s ballast springs 2 k_b / n_s, one at
  each sleeper node (14 by default, as in the paper).

Inputs ``wheel_force_left``, ``wheel_force_right`` [N]; outputs
``rail_displacement_left``, ``rail_displacement_right`` [m] at the load node of each
rail.  Vertical bending dofs only; why that is exact for vertical loads, and the dof
numbering: ``docs/models.md``.  ``ends="semi_infinite_network"``: a fitted passive network
per end for the symmetric and one for the antisymmetric motion of the rails
(``docs/end_networks.md``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..analytical import pinned_pinned_frequency
from ..elements import assemble, beam_dof_map, timoshenko_beam_mass, timoshenko_beam_stiffness
from ..end_networks import (MAX_NETWORK_DOFS, fit_load_nodes, fit_model_end_network, joined, network_facts,
                            rail_ports, with_end_networks)
from ..parameters import ModelOption, ParameterError, TrackParameters, table2_inputs
from ..system import SecondOrderSystem
from ..track_ends import model_ends
from .rail import RAIL_OPTIONS, RailMesh

__all__ = [
    "RIGID_OPTIONS",
    "FLEXIBLE_OPTIONS",
    "SleeperMatrices",
    "rigid_sleeper_matrices",
    "flexible_sleeper_matrices",
    "sleeper_node_positions",
    "sleeper_roll_inertia",
    "sleeper_modes",
    "seat_dynamic_stiffness",
    "seat_stiffness_matrix",
    "build_rigid_sleeper",
    "build_flexible_sleeper",
    "INPUT_NAMES",
    "OUTPUT_NAMES",
    "RAIL_COMBINATIONS",
    "dof_count",
]

#: The rail combinations (unit vectors over the left and right rail) of the two end networks
#: of Models 3-4 (ends='semi_infinite_network'): two identical rails on symmetric sleepers
#: keep the symmetric and the antisymmetric motion apart, so each has its own 2-port network.
RAIL_COMBINATIONS = (("symmetric", (np.sqrt(0.5), np.sqrt(0.5))), ("antisymmetric", (np.sqrt(0.5), -np.sqrt(0.5))))

INPUT_NAMES = ("wheel_force_left", "wheel_force_right")
OUTPUT_NAMES = ("rail_displacement_left", "rail_displacement_right")

#: Model 3 options: the rail mesh options (as Model 2).
RIGID_OPTIONS = dict(RAIL_OPTIONS)
#: Model 4 options: the rail mesh options plus the sleeper mesh.
FLEXIBLE_OPTIONS = dict(RAIL_OPTIONS, sleeper_element_length=ModelOption(
    0.2, "target sleeper element length [m]; nodes are placed at both rail seats (see sleeper_node_positions)",
    "m", 0.01, 1.0, "the paper's 0.2 m converge; below 1 cm the mesh out-resolves the beam model of the sleeper"))


@dataclass(frozen=True)
class SleeperMatrices:
    """One sleeper in its local dofs: stiffness [N/m] of the sleeper itself plus its
    ballast to ground, mass [kg], ballast damping [N s/m] and ballast hysteretic
    stiffness [N/m] (all (n_local, n_local)); ``seats`` (2, n_local) maps the local dofs
    to the vertical displacements of the left and right rail seats [m]; ``node_y``
    [m] are the sleeper node positions across the track (None for a rigid sleeper);
    ``n_ballast_springs`` and ``ballast_each`` (k, c, eta per spring) document the
    ballast."""

    stiffness: np.ndarray
    mass: np.ndarray
    damping: np.ndarray
    hysteretic_stiffness: np.ndarray
    seats: np.ndarray
    node_y: np.ndarray | None
    n_ballast_springs: int
    ballast_each: tuple
    dof_names: tuple

    @property
    def n_local(self) -> int:
        return self.mass.shape[0]


def sleeper_roll_inertia(params: TrackParameters) -> float:
    """Roll inertia of the rigid sleeper about the track axis through its centre,
    I_s = M_s L_sl^2 / 12 [kg m^2] (a uniform slender bar of length L_sl)."""
    return params.sleeper_mass * params.sleeper_length**2 / 12.0


def rigid_sleeper_matrices(params: TrackParameters) -> SleeperMatrices:
    """Model 3's sleeper: dofs (w_c [m], phi [rad]); mass diag(M_s, I_s); two ballast
    spring-dashpots (k_b, c_b; Table 2) under the rail seats y = -/+ g/2."""
    p = params
    t = table2_inputs(p, "fe3d_rigid_sleeper")
    a = 0.5 * p.rail_gauge_spacing
    seats = np.array([[1.0, -a], [1.0, a]])           # w(y) = w_c + y phi at y = -a, +a
    ggt = seats.T @ seats                               # sum over the two ballast springs
    kb, cb, eb = t.ballast
    return SleeperMatrices(
        stiffness=kb * ggt, mass=np.diag([t.sleeper_mass, sleeper_roll_inertia(p)]),
        damping=cb * ggt, hysteretic_stiffness=kb * eb * ggt, seats=seats, node_y=None,
        n_ballast_springs=2, ballast_each=tuple(t.ballast), dof_names=("w_centre", "roll"))


def sleeper_node_positions(params: TrackParameters, element_length: float = 0.2) -> np.ndarray:
    """Sleeper node positions y [m] from -L_sl/2 to +L_sl/2 with nodes at both rail
    seats (y = -/+ g/2).

    The paper asks for 0.2 m elements with nodes at the rail seats and 14 nodes
    (13 elements).  With L_sl = 2.6 m and g = 1.5 m a uniform 0.2 m mesh from the end
    puts nodes at -0.7 and -0.9 m, not at the seat (-0.75 m), so the smallest change
    that keeps both the seat nodes and the element count is used: the total count
    n = round(L_sl / l_e) (13) is kept, each end overhang (L_sl - g)/2 (0.55 m) gets
    n_o = round(overhang / l_e) elements (3 of 0.1833 m) and the span between the seats
    the rest, n - 2 n_o (7 of 0.2143 m), each segment uniform.  Elements then differ
    from 0.2 m by at most 8 %."""
    p = params
    le = FLEXIBLE_OPTIONS["sleeper_element_length"].check("sleeper_element_length", element_length)
    overhang = 0.5 * (p.sleeper_length - p.rail_gauge_spacing)
    n_total = max(3, int(round(p.sleeper_length / le)))
    n_out = max(1, int(round(overhang / le)))
    n_in = max(1, n_total - 2 * n_out)
    a = 0.5 * p.rail_gauge_spacing
    y = np.concatenate([np.linspace(-0.5 * p.sleeper_length, -a, n_out + 1),
                        np.linspace(-a, a, n_in + 1)[1:],
                        np.linspace(a, 0.5 * p.sleeper_length, n_out + 1)[1:]])
    return y


def sleeper_beam_matrices(params: TrackParameters, y: np.ndarray):
    """Stiffness [N/m] and mass [kg] (dense, 2 dofs per node) of the free-free
    Timoshenko sleeper with nodes at ``y`` [m]."""
    p = params
    area = p.sleeper_width * p.sleeper_height
    second_moment = p.sleeper_width * p.sleeper_height**3 / 12.0
    ei = p.sleeper_youngs_modulus * second_moment
    gs = p.sleeper_shear_coefficient * p.sleeper_youngs_modulus / (2.0 * (1.0 + p.sleeper_poisson_ratio)) * area
    m_per_length = table2_inputs(p, "fe3d_flexible_sleeper").sleeper_mass      # M_s / L_sl [kg/m]
    rho_i = m_per_length * second_moment / area                                # (M_s/L_sl) h_s^2/12 [kg m]
    le = np.diff(y)
    dm = beam_dof_map(np.arange(le.size))
    n = 2 * y.size
    k = assemble(timoshenko_beam_stiffness(le, ei, gs), dm, n).toarray()
    m = assemble(timoshenko_beam_mass(le, m_per_length, rho_i, ei, gs), dm, n).toarray()
    return k, m, dict(bending_stiffness=ei, shear_stiffness=gs, mass_per_length=m_per_length,
                      rotary_inertia_per_length=rho_i)


def flexible_sleeper_matrices(params: TrackParameters, element_length: float = 0.2) -> SleeperMatrices:
    """Model 4's sleeper: Timoshenko beam (dofs (w_k, phi_k) per node, nodes from
    :func:`sleeper_node_positions`) with one ballast spring-dashpot of 2 k_b / n_s and
    2 c_b / n_s (Table 2) at each of its n_s nodes."""
    p = params
    y = sleeper_node_positions(p, element_length)
    n_s = y.size
    k_beam, m_beam, _ = sleeper_beam_matrices(p, y)
    kb, cb, eb = table2_inputs(p, "fe3d_flexible_sleeper", n_ballast_springs=n_s).ballast
    w_dofs = 2 * np.arange(n_s)
    support = np.zeros(2 * n_s)
    support[w_dofs] = 1.0
    support = np.diag(support)
    a = 0.5 * p.rail_gauge_spacing
    seats = np.zeros((2, 2 * n_s))
    for row, ys in enumerate((-a, a)):
        node = int(np.argmin(np.abs(y - ys)))
        if not np.isclose(y[node], ys, rtol=0, atol=1e-12):
            raise ArithmeticError("no sleeper node at a rail seat")
        seats[row, 2 * node] = 1.0
    return SleeperMatrices(
        stiffness=k_beam + kb * support, mass=m_beam, damping=cb * support,
        hysteretic_stiffness=kb * eb * support, seats=seats, node_y=y, n_ballast_springs=n_s,
        ballast_each=(kb, cb, eb), dof_names=tuple(f"{q}_{i}" for i in range(n_s) for q in ("w", "phi")))


def sleeper_modes(params: TrackParameters, support: str = "free", element_length: float = 0.2):
    """Undamped modes of one flexible sleeper (Model 4's mesh and matrices).

    support:

    * "free": the free-free beam (two rigid-body modes at 0 Hz, then bending modes);
    * "ballast": on its n_s ballast springs 2 k_b / n_s (the sleeper without rails);
    * "ballast_and_pads": also a railpad k_p from each rail seat to a fixed point (the
      sleeper in track with the rails blocked);
    * "ballast_seats_fixed": on the ballast with the rail seats held (w = 0 there).
      These frequencies are the anti-resonances of the sleeper's rail-seat receptance:
      at them the sleeper does not move under the rail, whatever the pad force.

    Returns (frequencies [Hz] ascending, mode shapes (2 n_s, n_modes) mass-normalised in
    the dofs (w_k, phi_k), node positions y [m], symmetry labels "symmetric" /
    "antisymmetric" of w about the track centre line y = 0)."""
    p = params
    s = flexible_sleeper_matrices(p, element_length)
    k_beam, m, _ = sleeper_beam_matrices(p, s.node_y)
    keep = np.arange(s.n_local)
    if support == "free":
        k = k_beam
    elif support == "ballast":
        k = s.stiffness
    elif support == "ballast_and_pads":
        k = s.stiffness + p.railpad_stiffness * (s.seats.T @ s.seats)
    elif support == "ballast_seats_fixed":
        k = s.stiffness
        keep = np.flatnonzero(~s.seats.any(axis=0))
    else:
        raise ParameterError(
            f"support must be 'free', 'ballast', 'ballast_and_pads' or 'ballast_seats_fixed', got {support!r}")
    lam, sub = sla.eigh(k[np.ix_(keep, keep)], m[np.ix_(keep, keep)])
    vec = np.zeros((s.n_local, keep.size))
    vec[keep] = sub
    f = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    w = vec[0::2]
    sym = np.where(np.abs(w - w[::-1]).sum(axis=0) < np.abs(w + w[::-1]).sum(axis=0), "symmetric", "antisymmetric")
    return f, vec, s.node_y, tuple(str(x) for x in sym)


def seat_dynamic_stiffness(sleeper: SleeperMatrices, frequencies_hz, load: str = "symmetric") -> np.ndarray:
    """Dynamic stiffness [N/m] of one sleeper on its ballast seen at a rail seat: the
    force on each seat divided by the seat displacement, for equal ("symmetric") or
    opposite ("antisymmetric") seat forces, at ``frequencies_hz`` [Hz].  For Model 3's
    sleeper in symmetric load it is k_b (1 + i eta_b) + i omega c_b - omega^2 M_s / 2;
    the railpad in series with it is the support seen by each rail."""
    weights = {"symmetric": np.array([1.0, 1.0]), "antisymmetric": np.array([1.0, -1.0])}
    if load not in weights:
        raise ParameterError(f"load must be 'symmetric' or 'antisymmetric', got {load!r}")
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    out = np.empty(f.size, dtype=complex)
    k = sleeper.stiffness + 1j * sleeper.hysteretic_stiffness
    for i, w in enumerate(2 * np.pi * f):
        u = np.linalg.solve(k - w**2 * sleeper.mass + 1j * w * sleeper.damping, sleeper.seats.T @ weights[load])
        out[i] = 1.0 / (sleeper.seats[0] @ u)
    return out


def seat_stiffness_matrix(sleeper: SleeperMatrices, railpad, omega: float) -> np.ndarray:
    """Dynamic stiffness [N/m] (2x2) of one support seen by the two rails: the railpads
    ``railpad`` (SpringDashpot, one per seat) in series with the sleeper on its ballast,
    rail seat forces -> rail seat displacements (left, right), at ``omega`` [rad/s]."""
    zp = railpad.dynamic_stiffness(omega)
    g = sleeper.seats
    zs = (sleeper.stiffness + 1j * sleeper.hysteretic_stiffness - omega**2 * sleeper.mass
          + 1j * omega * sleeper.damping + zp * (g.T @ g))
    return zp * np.eye(2) - zp**2 * (g @ np.linalg.solve(zs, g.T))


def _build(params: TrackParameters, sleeper: SleeperMatrices, model: str, *, extra_info=None, **rail_options):
    p = params
    mesh = RailMesh.from_options(p, **rail_options)
    if mesh.ends == "semi_infinite_network":
        return _with_end_networks(params, sleeper, model, extra_info, rail_options)
    n_sleepers, n_one = mesh.n_sleepers, mesh.n_dofs     # dofs of one rail
    k_rail, kh_rail, m_rail = mesh.matrices(p)
    nl = sleeper.n_local
    n_rail = 2 * n_one
    n = n_rail + n_sleepers * nl
    eye = sp.identity(n_sleepers, format="csr")

    def block(rail, sleeper_local):
        return sp.block_diag([rail, rail, sp.kron(eye, sp.csr_matrix(sleeper_local))], format="csr")

    # railpads: relative displacement d = G q (rail node w minus the sleeper point under it)
    seat_node_w = 2 * mesh.seat_nodes
    rows, cols, vals = [], [], []
    for side in (0, 1):
        r = side * n_sleepers + np.arange(n_sleepers)
        rows.append(r)
        cols.append(side * n_one + seat_node_w)
        vals.append(np.ones(n_sleepers))
        t = sleeper.seats[side]
        nz = np.flatnonzero(t)
        rows.append(np.repeat(r, nz.size))
        cols.append((n_rail + nl * np.arange(n_sleepers)[:, None] + nz[None, :]).ravel())
        vals.append(np.tile(-t[nz], n_sleepers))
    g = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(2 * n_sleepers, n)).tocsr()
    pad = (g.T @ g).tocsr()
    kp, cp, ep = table2_inputs(p, model).railpad

    stiffness = block(k_rail, sleeper.stiffness) + kp * pad
    hysteretic = block(kh_rail, sleeper.hysteretic_stiffness) + (kp * ep) * pad
    damping = block(sp.csr_matrix(k_rail.shape), sleeper.damping) + cp * pad
    mass = block(m_rail, sleeper.mass)
    c_rail = mesh.end_damping(p)
    if c_rail is not None:
        damping = damping + sp.diags(np.concatenate([c_rail, c_rail, np.zeros(n_sleepers * nl)]))

    load_node = mesh.load_node
    b = np.zeros((n, 2))
    b[2 * load_node, 0] = 1.0
    b[n_one + 2 * load_node, 1] = 1.0
    info = dict(model=model, **mesh.info(), n_rail_dofs=n_rail,
                sleeper_dofs_each=nl, sleeper_dof_names=sleeper.dof_names, sleeper_node_y=sleeper.node_y,
                n_ballast_springs_per_sleeper=sleeper.n_ballast_springs, ballast_each=sleeper.ballast_each,
                rail_gauge_spacing=p.rail_gauge_spacing)
    info.update(extra_info or {})
    pad = table2_inputs(p, model).railpad
    ends = model_ends(p, mesh, rail_offsets=(0, n_one),
                      seat_stiffness=lambda omega: seat_stiffness_matrix(sleeper, pad, omega))
    return SecondOrderSystem(
        mass=mass, damping=damping.tocsr(), stiffness=stiffness, hysteretic_stiffness=hysteretic,
        input_matrix=b, output_matrix=b.T, input_names=INPUT_NAMES, output_names=OUTPUT_NAMES, info=info,
        boundary=() if ends is None else (ends,),
        element_interior=None if mesh.interior_dofs is None else np.vstack([mesh.interior_dofs,
                                                                           n_one + mesh.interior_dofs]))


def _end_fit_inputs(params: TrackParameters, sleeper: SleeperMatrices, model: str, extra_info, rail_options):
    """(the model with its exact ends, load dofs (n_loads, 2 rails), end dofs, fit key)
    of its end-network fits."""
    exact = _build(params, sleeper, model, extra_info=extra_info, **dict(rail_options, ends="semi_infinite"))
    mesh = RailMesh.from_options(params, **dict(rail_options, ends="semi_infinite"))
    loads = [[2 * node, mesh.n_dofs + 2 * node] for node in fit_load_nodes(mesh)]
    key = dict(model=model, params=params.resolved(), n_sleepers=mesh.n_sleepers,
               elements_per_span=mesh.elements_per_span, rail_element=mesh.rail_element, loads=loads,
               sleeper=dict(extra_info or {}))
    return exact, loads, np.asarray(exact.boundary[0].dofs), key


def _with_end_networks(params: TrackParameters, sleeper: SleeperMatrices, model: str, extra_info, rail_options):
    """Model 3 or 4 with a fitted passive network at each end (the left one mirrored,
    theta reversed): one network for the symmetric and one for the antisymmetric motion
    of the two rails (:data:`RAIL_COMBINATIONS`), each fitted to the semi-infinite FE
    track of the same model, weighted by the receptance error at the sleeper and
    mid-span load nodes under loads of that symmetry."""
    exact, loads, end_dofs, key = _end_fit_inputs(params, sleeper, model, extra_info, rail_options)
    parts, facts = [], {}
    f_pp = pinned_pinned_frequency(params)
    for name, combination in RAIL_COMBINATIONS:
        net = fit_model_end_network(exact, loads, end_dofs, port_scale=params.sleeper_spacing,
                                    key=dict(key, rail_combination=name), rail_combination=combination,
                                    pinned_pinned_hz=f_pp)
        parts.append(net.through(rail_ports(combination)))
        facts[name] = network_facts(net)
    return with_end_networks(exact, joined(parts), end_dofs, dict(end_network_key=key, end_networks=facts),
                             check_modes=any(f.get("cache") == "miss" for f in facts.values()))


def build_rigid_sleeper(params: TrackParameters, **options) -> SecondOrderSystem:
    """Second-order system of Model 3 (both rails, rigid sleepers).  Inputs: wheel
    forces on the left and right rail [N]; outputs: the rail displacements under them
    [m].  Options: :data:`RIGID_OPTIONS` (as Model 2)."""
    return _build(params, rigid_sleeper_matrices(params), "fe3d_rigid_sleeper",
                  extra_info=dict(sleeper_roll_inertia=sleeper_roll_inertia(params)), **options)


def dof_count(params: TrackParameters, *, flexible: bool, sleeper_element_length: float = 0.2,
              **rail_options) -> tuple[int, float]:
    """(dofs, LU fill per dof) of Model 3 (``flexible`` False) or 4 with these options,
    counted without building (size estimates before a build; options unvalidated).
    The fill, nonzeros of the sparse LU per dof, measured: 11-28."""
    n_sleepers = int(rail_options.get("n_sleepers", 67))
    n_one = RailMesh.dof_count(n_sleepers, rail_options.get("elements_per_span", 8),
                               rail_options.get("rail_element", RAIL_OPTIONS["rail_element"].default))
    extra = 4 * MAX_NETWORK_DOFS if rail_options.get("ends") == "semi_infinite_network" else 0   # 2 per end
    if flexible:
        n_s = sleeper_node_positions(params, sleeper_element_length).size
        return 2 * n_one + 2 * n_s * n_sleepers + extra, 30.0
    return 2 * n_one + 2 * n_sleepers + extra, 30.0


def build_flexible_sleeper(params: TrackParameters, *, sleeper_element_length: float = 0.2,
                           **options) -> SecondOrderSystem:
    """Second-order system of Model 4 (both rails, Timoshenko-beam sleepers on n_s
    ballast springs).  Inputs: wheel forces on the left and right rail [N]; outputs:
    the rail displacements under them [m].  Options: :data:`FLEXIBLE_OPTIONS`."""
    return _build(params, flexible_sleeper_matrices(params, sleeper_element_length), "fe3d_flexible_sleeper",
                  extra_info=dict(sleeper_element_length=sleeper_element_length), **options)
