"""Passive end networks (trackcore.end_networks) and Model 2 with them
(ends='semi_infinite_network').

References: the dynamic stiffness of a network condensed from its own M, C, K matrices
(Schur complement, a dense solve independent of the branch formula); a known passive
network's closed form; the exact discrete analytical receptance
(trackcore.analytical.discrete_receptance) of the infinite track."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore import analytical, registry
from trackcore import end_networks as en
from trackcore.parameters import ParameterError, TrackParameters
from trackcore.statespace import ZohStepper

L_S = 0.65
#: The short Model 2 of the tests and docs: 9 sleepers (5.2 m), the default mesh (8 p2
#: elements per span); its networks are shipped with the package (no fit in the tests).
SHORT = dict(n_sleepers=9, elements_per_span=8, ends="semi_infinite_network")


def known_network(n_ports=2):
    """A passive network of 5 branches (resonances 50 Hz - 1.5 kHz) and port elements."""
    rng = np.random.default_rng(0)
    a = rng.uniform(0, np.pi, 5)
    r = np.stack([np.cos(a), L_S * np.sin(a)], 1)[:, :n_ports]
    fr = np.array([50.0, 200.0, 600.0, 950.0, 1500.0])
    m = np.array([50.0, 5.0, 1.0, 0.2, 0.5])
    k = m * (2 * np.pi * fr) ** 2
    ports = [np.diag([3e7, 3e7 * L_S**2])[:n_ports, :n_ports], np.diag([1e4, 1e2])[:n_ports, :n_ports], None]
    return en.EndNetwork(r, k, 0.01 * k / (2 * np.pi * fr), m, 0.5 * k, 0.2 * np.sqrt(k * m), *ports)


def condensed(net, omega):
    """Z at the ports from the network's matrices: Schur complement of the internal dofs."""
    M, C, K = net.matrices()
    k = net.n_ports
    out = []
    for w in np.atleast_1d(omega):
        d = K + 1j * w * C - w**2 * M
        out.append(d[:k, :k] - d[:k, k:] @ np.linalg.solve(d[k:, k:], d[k:, :k]))
    return np.array(out)


def test_branch_formula_matches_the_realization():
    """Closed-form Z of the branches = Z condensed from the appended M, C, K (both ports)."""
    net = known_network()
    w = 2 * np.pi * np.geomspace(5, 3000, 60)
    z = net.dynamic_stiffness(w)
    ref = condensed(net, w)
    assert np.max(np.abs(z - ref) / np.abs(ref).max(axis=(1, 2))[:, None, None]) < 1e-10


@pytest.mark.parametrize("n_ports, iterations", [pytest.param(1, 1000, marks=pytest.mark.slow), (2, 300)])
def test_fit_recovers_a_known_passive_network(n_ports, iterations):
    """The fit of the closed-form Z of a known 5-branch passive network (reference:
    its Schur complement) is within 0.1 % at every frequency, and passive."""
    net0 = known_network(n_ports)
    w = 2 * np.pi * np.geomspace(5, 3000, 150)
    z0 = condensed(net0, w)
    net = en.fit_end_network(w, z0, port_scale=L_S, impedance_weight=1.0, max_dofs=12,
                             max_iterations=iterations)
    err = np.linalg.norm(net.dynamic_stiffness(w) - z0, axis=(1, 2)) / np.linalg.norm(z0, axis=(1, 2))
    assert err.max() < 1e-3
    assert net.n_internal <= 12
    assert en.passivity_margin(net, w) > -1e-12


@pytest.fixture(scope="module")
def small_fit_data():
    """Fit data of a 3-sleeper IIE Model 2 (n = 4) on every third fit frequency."""
    from trackcore.models.rail import RailMesh

    p = TrackParameters()
    opts = dict(n_sleepers=3, elements_per_span=4, rail_element="iie", ends="semi_infinite")
    exact = registry.build_system("fe2d", p, **opts)
    (l0, l1), (r0, r1) = RailMesh.from_options(p, **opts).end_dofs
    w, z, sens, comp = en.model_fit_data(exact, [8], (l0, l1, r0, r1))
    pick = slice(None, None, 3)
    return w[pick], z[pick], [(g[pick], h[pick]) for g, h in sens], comp[pick]


def _fit_small(data, **kw):
    w, z, sens, comp = data
    return en.fit_end_network(w, z, port_scale=L_S, sensitivities=sens, compliance=comp, max_dofs=4,
                              max_iterations=60, round_iterations=60, dense_band=(880.0, 1060.0), **kw)


@pytest.mark.slow
def test_minimax_rounds_lower_the_largest_receptance_error(small_fit_data):
    """Lawson reweighting rounds (a 4-dof network cannot match the end exactly): the
    largest relative receptance error of the model with the network (against the model
    with the exact ends, the fit's own reference computed by the compliance solve) drops
    by at least 20 % from the plain least-squares fit with the same first run."""
    plain = _fit_small(small_fit_data)
    rounds = _fit_small(small_fit_data, minimax_rounds=4)
    assert rounds.info["best_round"] > 0
    assert rounds.info["largest_fit_error"] < 0.8 * plain.info["largest_fit_error"]


@pytest.mark.slow
def test_slowest_rate_bounds_every_branch_relaxation(small_fit_data):
    """With ``slowest_rate`` = 5000 rad/s every branch's (k + g)/(c + d) is within 1 % of
    it or above (a penalty, so not exactly); without it the same fit has a slower branch
    (2127 rad/s measured), so the bound is active."""
    rate = 5000.0
    net = _fit_small(small_fit_data, slowest_rate=rate)
    rates = (net.coupling_stiffness + net.ground_stiffness) / (net.coupling_damping + net.ground_damping)
    assert rates.min() > 0.99 * rate
    free = _fit_small(small_fit_data)
    free_rates = (free.coupling_stiffness + free.ground_stiffness) / (free.coupling_damping + free.ground_damping)
    assert free_rates.min() < 0.99 * rate


def test_saved_network_loads_identically(tmp_path):
    """save_network / load_network: the same arrays, the same Z."""
    net = known_network()
    en.save_network(net, tmp_path / "net.npz")
    back = en.load_network(tmp_path / "net.npz")
    w = 2 * np.pi * np.geomspace(5, 3000, 30)
    assert np.array_equal(back.dynamic_stiffness(w), net.dynamic_stiffness(w))


def test_network_is_passive_by_construction():
    """Im Z(omega) >= 0 (e^{i omega t}: the end absorbs power) and M, C, K symmetric PSD."""
    net = known_network()
    w = 2 * np.pi * np.geomspace(1, 1e4, 300)
    z = net.dynamic_stiffness(w)
    assert np.all(np.linalg.eigvalsh(z.imag) > -1e-9 * np.abs(z).max())
    for a in net.matrices():
        assert np.allclose(a, a.T)
        assert np.linalg.eigvalsh(a).min() > -1e-9 * np.abs(a).max()
    assert en.passivity_margin(net, w) > -1e-12


def test_mirrored_network_is_the_left_end():
    """mirrored((1, -1)) gives P Z P with P = diag(1, -1) (theta reversed)."""
    net = known_network()
    w = 2 * np.pi * np.array([30.0, 900.0])
    p = np.diag([1.0, -1.0])
    assert np.allclose(net.mirrored((1, -1)).dynamic_stiffness(w), p @ net.dynamic_stiffness(w) @ p)


def test_refusals():
    """Negative elements, a zero mass, bad fit inputs and the 3D/ballast models are refused."""
    net = known_network()
    with pytest.raises(ParameterError, match="mass"):
        en.EndNetwork(net.directions, net.coupling_stiffness, net.coupling_damping, 0 * net.mass,
                      net.ground_stiffness, net.ground_damping)
    with pytest.raises(ParameterError, match="coupling_stiffness"):
        en.EndNetwork(net.directions, -net.coupling_stiffness, net.coupling_damping, net.mass,
                      net.ground_stiffness, net.ground_damping)
    with pytest.raises(ParameterError, match="positive semidefinite"):
        en.EndNetwork(net.directions, net.coupling_stiffness, net.coupling_damping, net.mass,
                      net.ground_stiffness, net.ground_damping, port_stiffness=-np.eye(2))
    w = 2 * np.pi * np.geomspace(5, 3000, 20)
    with pytest.raises(ParameterError, match="max_dofs"):
        en.fit_end_network(w, condensed(net, w), max_dofs=0)
    with pytest.raises(ParameterError, match="minimax_rounds"):
        en.fit_end_network(w, condensed(net, w), minimax_rounds=2)
    with pytest.raises(ParameterError, match="slowest_rate"):
        en.fit_end_network(w, condensed(net, w), slowest_rate=-1.0)
    with pytest.raises(ParameterError, match="z_target"):
        en.fit_end_network(w, np.ones((20, 3, 3)))
    for model in ("fe3d_rigid_sleeper", "fe3d_ballast"):
        with pytest.raises(ParameterError, match="semi_infinite_network|not available"):
            registry.build_system(model, TrackParameters(), n_sleepers=5, ends="semi_infinite_network")


def test_unfitted_margin_detects_an_active_end():
    """passivity_margin is negative for a network with a negative dashpot (built past the
    constructor's checks), so the check can fail."""
    net = known_network()
    object.__setattr__(net, "ground_damping", -net.ground_damping)
    assert en.passivity_margin(net, 2 * np.pi * np.geomspace(5, 3000, 100)) < -1e-6


# ---------------------------------------------------------------------- Model 2 with the networks
@pytest.fixture(scope="module")
def short_model():
    return registry.build_system("fe2d", TrackParameters(), **SHORT)


def test_short_model_uses_the_shipped_network(short_model):
    """The short model's networks come with the package (no fit at build time) and pass
    the passivity check on loading."""
    info = short_model.info["end_network"]
    assert info["cache"] == "shipped"
    assert info["passivity_margin"] > -1e-9
    assert short_model.info["n_network_dofs"] <= 2 * (en.NETWORK_DOFS + en.BAND_BRANCHES)


@pytest.mark.slow
def test_short_model_matches_the_infinite_track(short_model, paper_grid):
    """9 sleepers, the default mesh, fitted passive ends: |H| against the exact discrete
    analytical receptance (analytical.discrete_receptance) on the paper's grid 10 Hz -
    2 kHz, load above a sleeper and at mid-span: within the 3 % goal everywhere, the
    890-1030 Hz pinned-pinned band included."""
    p = TrackParameters()
    for position in ("sleeper", "midspan"):
        sys_ = short_model if position == "sleeper" else registry.build_system(
            "fe2d", p, load_position=position, **SHORT)
        h = sys_.receptance(paper_grid)[:, 0, 0]
        ref = analytical.discrete_receptance(p, paper_grid, position)
        err = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
        assert err.max() < 0.03, (position, paper_grid[err.argmax()], err.max())


@pytest.mark.slow
def test_short_model_state_space_is_stable_and_finite(short_model):
    """registry.state_space of the short model with fitted ends: within the reduction's
    1 % of the full model's frequency response (direct solves), poles in the left half
    plane, a 0.2 s response to a 10 kN step finite and settling to the static deflection
    of the model's own K (a static solve, independent of the stepper)."""
    p = TrackParameters()
    ss = registry.state_space("fe2d", p, **SHORT)
    assert ss.poles().real.max() < 0
    f = np.geomspace(10.0, 2000.0, 200)              # the reduction's 1 % against the full model's solve
    h_full = short_model.receptance(f)[:, 0, 0]
    assert np.max(np.abs(ss.frequency_response(f)[:, 0, 0] - h_full) / np.abs(h_full)) < 0.01
    stepper = ZohStepper(ss)
    h = 5e-5
    y = [stepper.step([1e4], h)[0] for _ in range(4000)]
    assert np.all(np.isfinite(y))
    static = 1e4 * short_model.static_compliance()[0, 0]
    assert abs(y[-1] - static) < 0.02 * abs(static)
