"""Model 2: 2D FE half track (paper Section 2.2.1, Fig. 2).

One rail of IIE Timoshenko elements (:mod:`trackcore.elements`, consistent mass with
rotary inertia) on ``n_sleepers`` discrete supports at spacing L_s, meshed by
:class:`~trackcore.models.rail.RailMesh` (free, absorbing or semi-infinite ends, load above
a sleeper or at mid-span).  Each sleeper is a point mass M_s/2 joined to its rail node by the railpad
(k_p, c_p) and to rigid ground by the ballast (k_b, c_b).

dofs: rail node i -> (w_i, theta_i) at 2i, 2i+1 (w positive down [m], theta [rad]);
then the rail's interior element dofs (rail_element; RailMesh.n_dofs rail dofs in all);
sleeper j -> n_rail + j (positive down [m]).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..analytical import pinned_pinned_frequency
from ..end_networks import MAX_NETWORK_DOFS, fit_load_nodes, fit_model_end_network, network_facts, with_end_networks
from ..parameters import TrackParameters, table2_inputs
from ..system import SecondOrderSystem
from ..track_ends import model_ends
from .rail import END_DASHPOT_FACTORS, RAIL_OPTIONS, RailMesh

__all__ = ["OPTIONS", "build", "dof_count"]

#: Model options: the rail mesh options (name -> ModelOption).
OPTIONS = dict(RAIL_OPTIONS)


def dof_count(params: TrackParameters, **options) -> tuple[int, float]:
    """(dofs, LU fill per dof) of Model 2 with these options, counted without building
    (size estimates; options unvalidated).  Fill: nonzeros of the sparse LU per dof
    (measured 7; 30 kept as a margin)."""
    n_sleepers = int(options.get("n_sleepers", 67))
    n_rail = RailMesh.dof_count(n_sleepers, options.get("elements_per_span", 8),
                                options.get("rail_element", RAIL_OPTIONS["rail_element"].default))
    extra = 2 * MAX_NETWORK_DOFS if options.get("ends") == "semi_infinite_network" else 0
    return n_rail + n_sleepers + extra, 30.0


def build(params: TrackParameters, *, absorbing_end_factors=END_DASHPOT_FACTORS, **options) -> SecondOrderSystem:
    """Second-order system of Model 2 (one input: wheel force [N]; one output: rail
    displacement under it [m]).  Options: :data:`OPTIONS`; ``absorbing_end_factors``
    (Python only) scales the end dashpots of :func:`~trackcore.models.rail.end_dashpots`
    (ends='absorbing').  ``ends="semi_infinite_network"``: the fitted passive end networks
    (:mod:`trackcore.end_networks`) appended as extra dofs after the sleepers."""
    p = params
    if options.get("ends") == "semi_infinite_network":
        return _with_end_networks(p, absorbing_end_factors, options)
    mesh = RailMesh.from_options(p, **options)
    t = table2_inputs(p, "fe2d")
    n_sleepers, n_rail = mesh.n_sleepers, mesh.n_dofs
    n = n_rail + n_sleepers
    k_rail, kh_rail, m_rail = mesh.matrices(p)

    seat = 2 * mesh.seat_nodes                      # w dof of the rail node above sleeper j
    slp = n_rail + np.arange(n_sleepers)            # sleeper dofs

    def springs(k_pad, k_bal):
        r = np.concatenate([seat, seat, slp, slp, slp])
        c = np.concatenate([seat, slp, seat, slp, slp])
        v = np.concatenate([np.full(n_sleepers, k_pad), np.full(n_sleepers, -k_pad),
                            np.full(n_sleepers, -k_pad), np.full(n_sleepers, k_pad), np.full(n_sleepers, k_bal)])
        return sp.coo_matrix((v, (r, c)), shape=(n, n)).tocsr()

    def grow(rail):
        return sp.block_diag([rail, sp.csr_matrix((n_sleepers, n_sleepers))]).tocsr()

    kp, cp, ep = t.railpad
    kb, cb, eb = t.ballast
    stiffness = grow(k_rail) + springs(kp, kb)
    hysteretic = grow(kh_rail) + springs(kp * ep, kb * eb)
    damping = springs(cp, cb)
    c_rail = mesh.end_damping(p, absorbing_end_factors)
    if c_rail is not None:
        damping = damping + sp.diags(np.concatenate([c_rail, np.zeros(n_sleepers)]))
    mass = grow(m_rail) + sp.diags(np.concatenate([np.zeros(n_rail), np.full(n_sleepers, t.sleeper_mass)]))

    b = np.zeros((n, 1))
    b[2 * mesh.load_node, 0] = 1.0
    ends = model_ends(p, mesh)       # the support of each bay beyond: Model 2's (pad, M_s/2, ballast)
    return SecondOrderSystem(
        mass=mass, damping=damping.tocsr(), stiffness=stiffness, hysteretic_stiffness=hysteretic,
        input_matrix=b, output_matrix=b.T, info=dict(model="fe2d", **mesh.info()),
        boundary=() if ends is None else (ends,),
        element_interior=mesh.interior_dofs,
    )


def _with_end_networks(params: TrackParameters, absorbing_end_factors, options) -> SecondOrderSystem:
    """Model 2 with a fitted passive network at each end (the left one mirrored, theta
    reversed): fitted to the semi-infinite FE track of the same mesh, weighted by the
    receptance error at the model's sleeper and mid-span load nodes."""
    exact = build(params, absorbing_end_factors=absorbing_end_factors, **dict(options, ends="semi_infinite"))
    mesh = RailMesh.from_options(params, **dict(options, ends="semi_infinite"))
    (l0, l1), (r0, r1) = mesh.end_dofs
    loads = [2 * node for node in fit_load_nodes(mesh)]
    key = dict(model="fe2d", params=params.resolved(), n_sleepers=mesh.n_sleepers,
               elements_per_span=mesh.elements_per_span, rail_element=mesh.rail_element, loads=loads)
    net = fit_model_end_network(exact, loads, (l0, l1, r0, r1), port_scale=params.sleeper_spacing, key=key,
                                pinned_pinned_hz=pinned_pinned_frequency(params))
    return with_end_networks(exact, net, (l0, l1, r0, r1), dict(end_network_key=key, end_network=network_facts(net)),
                             check_modes=net.info.get("cache") == "miss")
