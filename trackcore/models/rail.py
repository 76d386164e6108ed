"""The rail and its mesh, shared by the FE models 2-5: one place for the rail options and
their defaults, the node positions, the rail seats over the sleepers, the load node and
the absorbing ends.

    mesh = RailMesh.from_options(params, **options)      # validated; options: RAIL_OPTIONS
    k, kh, m = mesh.matrices(params)                      # rail dofs (w_i, theta_i) at 2i, 2i+1
    mesh.seat_nodes, mesh.load_node, mesh.end_damping(params)
    mesh.n_dofs                                           # nodal dofs, then interior dofs

The rail element (``rail_element``) is the two-node IIE Timoshenko element or a
hierarchical one of order p (:mod:`trackcore.elements`), whose interior (bubble) dofs
follow the nodal ones in the rail block (element e's at 2 n_nodes + e n_int ..), so the
nodal dofs stay at 2i, 2i+1.

The rail runs from the first sleeper to the last (length (n_sleepers - 1) L_s: the default
67 sleepers give the paper's 42.9 m) in ``elements_per_span`` Timoshenko elements per
span (``rail_element``, :mod:`trackcore.elements`); the load acts above the middle sleeper ("sleeper") or at
mid-span of the bay to its right ("midspan").  Absorbing ends (``ends="absorbing"``) are
viscous dashpots from the rail to rigid ground, so they work in the time domain too: end
dashpots from the free rail's wave resistance at the pinned-pinned frequency plus a graded
zone; their design and measured performance are in ``docs/absorbing_ends.md``.
Non-reflecting ends (``ends="semi_infinite"`` or ``"semi_infinite_analytical"``) attach
the dynamic stiffness of the semi-infinite periodic track beyond each end sleeper
(:mod:`trackcore.track_ends`, ``docs/track_ends.md``): the model is then the infinite
track in the frequency domain, and frequency-domain only.  Fitted ends
(``ends="semi_infinite_network"``, Models 2-4) attach a passive mass-spring-dashpot network
fitted to that end stiffness (:mod:`trackcore.end_networks`): extra dofs, so they work in
the time domain too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analytical import pinned_pinned_frequency
from ..elements import (assemble, beam_dof_map, timoshenko_beam_mass, timoshenko_beam_stiffness,
                        timoshenko_hierarchical_element)
from ..parameters import ModelOption, ParameterError, TrackParameters

__all__ = ["RailMesh", "RAIL_OPTIONS", "END_DASHPOT_FACTORS", "ABSORBING_LENGTH", "ABSORBING_DAMPING",
           "ABSORBING_EXPONENT", "absorbing_dashpots", "rail_wave_resistance", "end_dashpots",
           "absorbing_rail_damping", "rail_matrices", "END_OPTIONS", "SEMI_INFINITE_ENDS", "RAIL_ELEMENTS",
           "DEFAULT_RAIL_ELEMENT", "interior_dofs_per_element"]

#: The values of the ``ends`` option.
END_OPTIONS = ("free", "absorbing", "semi_infinite", "semi_infinite_analytical", "semi_infinite_network")
#: ``ends`` values that attach the semi-infinite track (frequency domain only) -> the kind
#: of :class:`trackcore.track_ends.TrackEnds`: the model's own FE track, or the exact rail.
SEMI_INFINITE_ENDS = {"semi_infinite": "fe", "semi_infinite_analytical": "analytical"}

#: End dashpots (c_w, c_theta) = these factors x the free rail's wave resistance
#: (R_w, R_theta) at the pinned-pinned frequency (``docs/absorbing_ends.md``).
END_DASHPOT_FACTORS = (1.1, 0.8)
#: Graded zone of the absorbing ends: length [m], peak dashpot per metre c'_max
#: [N s/m^2] and grading exponent p of c'(xi) = c'_max xi^p; with the end dashpots, the
#: optimum found on the 19.5 m Model 2 (``docs/absorbing_ends.md``).
ABSORBING_LENGTH = 2.0
ABSORBING_DAMPING = 4.0e4
ABSORBING_EXPONENT = 6.0

#: Rail elements: name -> hierarchical order p (0: the two-node IIE, no interior dofs).
RAIL_ELEMENTS = {"iie": 0, "p1": 1, "p2": 2, "p3": 3}
#: The rail element of the FE models unless chosen (``docs/models.md``: the most accurate per dof).
DEFAULT_RAIL_ELEMENT = "p2"


def interior_dofs_per_element(rail_element: str) -> int:
    """Interior (bubble) dofs of one rail element: 2 p - 1 for order p, 0 for the IIE;
    ParameterError for an unknown element."""
    if not isinstance(rail_element, str) or rail_element not in RAIL_ELEMENTS:
        raise ParameterError(f"rail_element must be one of {', '.join(map(repr, RAIL_ELEMENTS))}, "
                             f"got {rail_element!r}")
    p = RAIL_ELEMENTS[rail_element]
    return 2 * p - 1 if p else 0


#: Rail mesh options of the FE models (name -> ModelOption), with their ranges.
RAIL_OPTIONS = {
    "n_sleepers": ModelOption(
        67, "number of sleepers (odd, >= 3); rail length (n_sleepers - 1) L_s", None, 3, 1001,
        "1001 sleepers are 650 m of track: rail vibration decays within ~100 m, and absorbing ends make "
        "67 enough"),
    "elements_per_span": ModelOption(
        8, "rail elements per sleeper span (>= 1; even for a mid-span load)", None, 1, 2000,
        "8 converge within 0.2 % below 2 kHz; 2000 (0.3 mm elements) is past any refinement study"),
    "rail_element": ModelOption(
        DEFAULT_RAIL_ELEMENT, "rail element: 'iie' (two-node interdependent interpolation, 2 dofs per node) or "
        "'p1', 'p2', 'p3' (hierarchical: the IIE plus interior bubbles, w of degree p+1 and theta of degree p; "
        "2 p - 1 interior dofs per element)"),
    "load_position": ModelOption(
        "sleeper", "'sleeper' (above the middle sleeper) or 'midspan' (middle of the bay right of it)"),
    "ends": ModelOption(
        "free", "'free' rail ends, 'absorbing' ends (wave-resistance end dashpots + graded dashpot zone), "
        "'semi_infinite' (the semi-infinite FE track of the same mesh attached at both end sleepers: the "
        "infinite FE track; frequency domain only) or 'semi_infinite_analytical' (the same with the exact "
        "Timoshenko rail beyond the ends; frequency domain only) or 'semi_infinite_network' (Models 2-4: a passive "
        "mass-spring-dashpot network fitted to the semi-infinite FE track's end stiffness at each end; extra "
        "dofs, time domain too)"),
    "absorbing_length": ModelOption(
        ABSORBING_LENGTH, "length of each graded dashpot zone [m] (ends='absorbing')", "m", 0.01, 1000.0,
        "a zone of 2-4 m absorbs; it must also leave undamped track in the model (checked)"),
    "absorbing_damping": ModelOption(
        ABSORBING_DAMPING, "peak graded rail dashpot per unit length c'_max [N s/m^2], 0 = no zone (ends='absorbing')",
        "N.s/m^2", 0.0, 1e9, "4e4 (Model 2) and 4e5 (Model 5) absorb; 1e9 N s/m^2 already clamps the rail"),
    "absorbing_exponent": ModelOption(
        ABSORBING_EXPONENT, "grading exponent p of c'(xi) = c'_max xi^p (ends='absorbing')", None, 0.1, 20.0,
        "p = 2-6 grade the zone; above 20 it is a step, below 0.1 a uniform dashpot"),
}


def absorbing_dashpots(x: np.ndarray, length: float, zone: float, peak: float, exponent: float) -> np.ndarray:
    """Nodal rail dashpots [N s/m] of the graded absorbing end zones at node positions
    ``x`` [m] on a rail of ``length`` [m]: c'(xi) = peak * xi^exponent per metre, xi the
    depth into a zone of length ``zone``, lumped with each node's tributary length."""
    depth = np.maximum(zone - x, 0.0) + np.maximum(x - (length - zone), 0.0)
    c_per_m = peak * (depth / zone) ** exponent
    trib = np.zeros_like(x)
    dx = np.diff(x)
    trib[:-1] += dx / 2
    trib[1:] += dx / 2
    return c_per_m * trib


def rail_wave_resistance(params: TrackParameters, frequency_hz: float) -> np.ndarray:
    """Wave resistance of the free Timoshenko rail: Im(Z)/omega [[N s/m, N s], [N s, N s m]]
    of the end dynamic stiffness Z (applied force and moment -> (w, theta)) of a
    semi-infinite unsupported rail, at ``frequency_hz`` [Hz] (rail loss factor ignored).
    Rank one: only the propagating wave carries power (``docs/absorbing_ends.md``)."""
    w = 2 * np.pi * float(frequency_hz)
    ei, gs = params.rail_bending_stiffness, params.rail_shear_stiffness
    m, rho_i = params.rail_mass_per_length, params.rail_density * params.rail_second_moment
    L = params.sleeper_spacing
    # s = (w, psi, M, Q): w' = psi + Q/(kappa G A), psi' = M/EI, M' = -Q - rho I omega^2 psi,
    # Q' = -m' omega^2 w, scaled to length units (w, psi L, M L^2/EI, Q L^3/EI) for the eig
    scale = np.array([1.0, L, L**2 / ei, L**3 / ei])
    a = np.array([[0, 1, 0, 1 / gs], [0, 0, 1 / ei, 0], [0, -rho_i * w**2, 0, -1], [-m * w**2, 0, 0, 0]])
    lam, vec = np.linalg.eig(scale[:, None] * a / scale[None, :])
    vec = vec / scale[:, None]
    out = []
    for j in range(4):
        if abs(lam[j].real) > 1e-9 * abs(lam[j]):
            out.append(lam[j].real < 0)                    # decays to +x
        else:                                             # propagates: power flows to +x
            ww, psi, mom, q = vec[:, j]
            out.append(-0.5 * np.real(mom * np.conj(1j * w * psi) + q * np.conj(1j * w * ww)) > 0)
    v = vec[:, np.array(out)]
    z = np.vstack([-v[3], -v[2]]) @ np.linalg.inv(v[:2])  # applied force -Q(0), moment -M(0)
    return z.imag / w


def end_dashpots(params: TrackParameters, factors=END_DASHPOT_FACTORS) -> tuple[float, float]:
    """Absorbing-end dashpots (c_w [N s/m], c_theta [N s m]) at a rail end on a sleeper:
    ``factors`` x the diagonal of :func:`rail_wave_resistance` at the pinned-pinned
    frequency (k = pi / L_s).  Table 1: (1.07e5 N s/m, 2.17e3 N s m)."""
    r = rail_wave_resistance(params, pinned_pinned_frequency(params))
    return float(factors[0] * r[0, 0]), float(factors[1] * r[1, 1])


def absorbing_rail_damping(params: TrackParameters, x: np.ndarray, length: float, zone: float, peak: float,
                           exponent: float, end_factors=END_DASHPOT_FACTORS) -> np.ndarray:
    """Diagonal of the rail's absorbing-end damping [N s/m on w, N s m on theta], in the
    rail dof order (w_0, theta_0, w_1, theta_1, ...) of nodes at ``x`` [m]: the graded zone
    (:func:`absorbing_dashpots`) plus the end dashpots (:func:`end_dashpots`) at the first
    and last node."""
    d = np.zeros(2 * x.size)
    if peak > 0:
        d[0::2] = absorbing_dashpots(x, length, zone, peak, exponent)
    c_w, c_theta = end_dashpots(params, end_factors)
    d[[0, -2]] += c_w
    d[[1, -1]] += c_theta
    return d


def rail_matrices(params: TrackParameters, x: np.ndarray, rail_element: str = "iie"):
    """Rail stiffness, hysteretic stiffness and mass [N/m, kg] (sparse) of a Timoshenko
    rail with nodes at ``x`` [m]: dofs (w_i, theta_i) at 2i, 2i+1, then the interior dofs
    of each ``rail_element`` (:data:`RAIL_ELEMENTS`) element in turn."""
    p = params
    le = np.diff(x)
    ei, gs = p.rail_bending_stiffness, p.rail_shear_stiffness
    rho_i = p.rail_density * p.rail_second_moment
    dm = beam_dof_map(np.arange(le.size))
    n = 2 * x.size
    n_int = interior_dofs_per_element(rail_element)        # validates the name
    order = RAIL_ELEMENTS[rail_element]
    if order == 0:
        ke = timoshenko_beam_stiffness(le, ei, gs)
        me = timoshenko_beam_mass(le, p.rail_mass_per_length, rho_i, ei, gs)
    else:
        ke, me = timoshenko_hierarchical_element(le, ei, gs, p.rail_mass_per_length, rho_i, order)
        dm = np.concatenate([dm, n + np.arange(le.size * n_int).reshape(le.size, n_int)], axis=1)
        n += le.size * n_int
    k = assemble(ke, dm, n)
    return k, p.rail_loss_factor * k, assemble(me, dm, n)


def _check_number(name: str, value, positive: bool) -> float:
    try:
        v = float(value)
        ok = not isinstance(value, bool) and np.isfinite(v) and (v > 0 or (not positive and v == 0))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ParameterError(f"{name} must be {'positive' if positive else 'zero or positive'} and finite, "
                             f"got {value!r}")
    return v


@dataclass(frozen=True)
class RailMesh:
    """The validated rail mesh of an FE track model: sleeper spacing L_s [m], the
    :data:`RAIL_OPTIONS` values, and what follows from them (node positions, seats,
    load node).  Build it with :meth:`from_options`."""

    sleeper_spacing: float
    n_sleepers: int
    elements_per_span: int
    load_position: str
    ends: str
    absorbing_length: float
    absorbing_damping: float
    absorbing_exponent: float
    rail_element: str = DEFAULT_RAIL_ELEMENT

    @classmethod
    def from_options(cls, params: TrackParameters, *, n_sleepers=67, elements_per_span=8, load_position="sleeper",
                     ends="free", absorbing_length=ABSORBING_LENGTH, absorbing_damping=ABSORBING_DAMPING,
                     absorbing_exponent=ABSORBING_EXPONENT, rail_element=DEFAULT_RAIL_ELEMENT) -> "RailMesh":
        """The mesh for ``params`` (L_s) and the rail options; ParameterError naming a
        bad option and its value (outside its range in :data:`RAIL_OPTIONS`, too)."""
        for name, value in (("n_sleepers", n_sleepers), ("elements_per_span", elements_per_span),
                            ("absorbing_length", absorbing_length), ("absorbing_damping", absorbing_damping),
                            ("absorbing_exponent", absorbing_exponent)):
            RAIL_OPTIONS[name].check(name, value)
        if isinstance(n_sleepers, bool) or int(n_sleepers) != n_sleepers or n_sleepers < 3 or n_sleepers % 2 == 0:
            raise ParameterError(f"n_sleepers must be an odd integer >= 3, got {n_sleepers!r}")
        if isinstance(elements_per_span, bool) or int(elements_per_span) != elements_per_span or elements_per_span < 1:
            raise ParameterError(f"elements_per_span must be an integer >= 1, got {elements_per_span!r}")
        if load_position not in ("sleeper", "midspan"):
            raise ParameterError(f"load_position must be 'sleeper' or 'midspan', got {load_position!r}")
        if load_position == "midspan" and elements_per_span % 2:
            raise ParameterError(
                f"elements_per_span must be even for a mid-span load (a node at mid-span), got {elements_per_span!r}")
        if ends not in END_OPTIONS:
            raise ParameterError(f"ends must be 'free' or 'absorbing' or 'semi_infinite_network' (time domain too), or "
                                 f"'semi_infinite' or 'semi_infinite_analytical' (frequency domain only), got {ends!r}")
        interior_dofs_per_element(rail_element)               # ParameterError for an unknown element
        mesh = cls(sleeper_spacing=params.sleeper_spacing, n_sleepers=int(n_sleepers),
                   elements_per_span=int(elements_per_span), load_position=load_position, ends=ends,
                   absorbing_length=_check_number("absorbing_length", absorbing_length, True),
                   absorbing_damping=_check_number("absorbing_damping", absorbing_damping, False),
                   absorbing_exponent=_check_number("absorbing_exponent", absorbing_exponent, True),
                   rail_element=rail_element)
        if ends == "absorbing" and 2 * mesh.absorbing_length >= mesh.length - mesh.sleeper_spacing:
            raise ParameterError(
                f"absorbing_length={absorbing_length!r} m leaves no undamped track in a model of "
                f"{mesh.length:g} m (n_sleepers={mesh.n_sleepers}); need 2 * absorbing_length < "
                f"{mesh.length - mesh.sleeper_spacing:g} m")
        return mesh

    @property
    def length(self) -> float:
        """Rail length (n_sleepers - 1) L_s [m]."""
        return (self.n_sleepers - 1) * self.sleeper_spacing

    @property
    def n_nodes(self) -> int:
        """Number of rail nodes (2 dofs each: w [m], theta [rad])."""
        return (self.n_sleepers - 1) * self.elements_per_span + 1

    @property
    def node_x(self) -> np.ndarray:
        """Rail node positions x [m], 0 at the first sleeper."""
        return np.linspace(0.0, self.length, self.n_nodes)

    @property
    def n_dofs(self) -> int:
        """Rail dofs: 2 per node, then the interior dofs of the elements."""
        return self.dof_count(self.n_sleepers, self.elements_per_span, self.rail_element)

    @property
    def interior_dofs(self) -> np.ndarray | None:
        """Rail dofs of each element's interior (bubble) modes, (n_elements, 2p - 1), or
        None for the IIE (no interior dofs)."""
        n_int = interior_dofs_per_element(self.rail_element)
        if n_int == 0:
            return None
        n_el = self.n_nodes - 1
        return 2 * self.n_nodes + np.arange(n_el * n_int).reshape(n_el, n_int)

    @property
    def dof_x(self) -> np.ndarray:
        """Position x [m] of each rail dof: its node's, or an interior dof's element midpoint."""
        x = self.node_x
        n_int = interior_dofs_per_element(self.rail_element)
        return np.concatenate([np.repeat(x, 2), np.repeat(0.5 * (x[:-1] + x[1:]), n_int)])

    @property
    def seat_nodes(self) -> np.ndarray:
        """Rail node above each sleeper j (the rail seat), j = 0 .. n_sleepers - 1."""
        return self.elements_per_span * np.arange(self.n_sleepers)

    @property
    def load_node(self) -> int:
        """Rail node of the load: above the middle sleeper, or mid-span of the bay right of it."""
        mid = (self.n_sleepers - 1) // 2
        return mid * self.elements_per_span + (self.elements_per_span // 2 if self.load_position == "midspan" else 0)

    def matrices(self, params: TrackParameters):
        """(K, K_h, M) of the rail [N/m, kg], sparse (n_dofs x n_dofs), dofs (w_i, theta_i)
        at 2i, 2i+1, then the interior dofs (:func:`rail_matrices`)."""
        return rail_matrices(params, self.node_x, self.rail_element)

    def end_damping(self, params: TrackParameters, end_factors=END_DASHPOT_FACTORS) -> np.ndarray | None:
        """Diagonal of the absorbing-end rail damping in the rail dof order
        (:func:`absorbing_rail_damping`; zero on interior dofs), length n_dofs, or None
        for free ends."""
        if self.ends != "absorbing":
            return None
        d = absorbing_rail_damping(params, self.node_x, self.length, self.absorbing_length,
                                   self.absorbing_damping, self.absorbing_exponent, end_factors)
        return np.concatenate([d, np.zeros(self.n_dofs - d.size)])

    @property
    def end_dofs(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """Rail dofs (w, theta) of the first and the last node (both above an end sleeper)."""
        last = 2 * (self.n_nodes - 1)
        return (0, 1), (last, last + 1)

    @property
    def semi_infinite(self) -> str | None:
        """The :class:`~trackcore.track_ends.TrackEnds` kind of these ends ("fe" or
        "analytical"), or None for free and absorbing ends."""
        return SEMI_INFINITE_ENDS.get(self.ends)

    @staticmethod
    def node_count(n_sleepers, elements_per_span) -> int:
        """Rail nodes of a mesh with these options (unvalidated: for size estimates)."""
        return (int(n_sleepers) - 1) * int(elements_per_span) + 1

    @staticmethod
    def dof_count(n_sleepers, elements_per_span, rail_element=DEFAULT_RAIL_ELEMENT) -> int:
        """Rail dofs of a mesh with these options (unvalidated: for size estimates; an
        unknown element counts as the default)."""
        n_el = (int(n_sleepers) - 1) * int(elements_per_span)
        el = rail_element if rail_element in RAIL_ELEMENTS else DEFAULT_RAIL_ELEMENT
        return 2 * (n_el + 1) + n_el * interior_dofs_per_element(el)

    def info(self) -> dict:
        """Mesh facts for the system's ``info``: length, node_x, load_node, load_x,
        n_sleepers, elements_per_span, ends, rail_element, rail_dofs (of one rail)."""
        x = self.node_x
        return dict(length=self.length, node_x=x, load_node=self.load_node, load_x=x[self.load_node],
                    n_sleepers=self.n_sleepers, elements_per_span=self.elements_per_span, ends=self.ends,
                    rail_element=self.rail_element, rail_dofs=self.n_dofs)
