"""Passive end networks (trackcore.end_networks) and Model 2 with them
(ends='semi_infinite_network').

References: the dynamic stiffness of a network condensed from its own M, C, K matrices
(Schur complement, a dense solve independent of the branch formula); a known passive
network's closed form; the exact discrete analytical receptance
(trackcore.analytical.discrete_receptance) of the infinite track."""
from __future__ import annotations

import os
import warnings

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
#: The two-rail models with network ends (a symmetric and an antisymmetric network per end).
THREE_D = ["fe3d_rigid_sleeper", "fe3d_flexible_sleeper"]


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
def shipped_network_files():
    import glob
    import os
    files = sorted(glob.glob(os.path.join(en.SHIPPED_FITS, "*.npz")))
    assert files
    return files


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
    it or above (a penalty, so not exactly), and every branch's decay with its port held
    (the roots, computed apart) within 20 % of its bound or above (0.89 of it measured at
    worst); without it the same fit has a slower branch (2127 rad/s measured) and one
    decaying at 0.013 of the bound, so both bounds are active."""
    rate = 5000.0
    net = _fit_small(small_fit_data, slowest_rate=rate)
    rates = (net.coupling_stiffness + net.ground_stiffness) / (net.coupling_damping + net.ground_damping)
    assert rates.min() > 0.99 * rate
    assert np.all(_held_port_decay(net) > 0.8 * rate * _decay_allowance(net, rate))
    free = _fit_small(small_fit_data)
    free_rates = (free.coupling_stiffness + free.ground_stiffness) / (free.coupling_damping + free.ground_damping)
    assert free_rates.min() < 0.99 * rate
    assert np.any(_held_port_decay(free) < 0.1 * rate * _decay_allowance(free, rate))


def _held_port_decay(net):
    """Each branch's slowest decay rate [1/s] with its port held: the smallest -Re of
    the roots of m s^2 + (c + d) s + k + g (numpy's polynomial roots)."""
    return np.array([-np.roots([m, c + d, k + g]).real.max() for k, c, m, g, d in zip(
        net.coupling_stiffness, net.coupling_damping, net.mass, net.ground_stiffness, net.ground_damping)])


def _decay_allowance(net, band_low):
    """min(1, (band_low / omega_j)^2), omega_j = sqrt((k + g)/m): the decay bound's
    relaxation for a branch resonating above the fitted band's lower edge ``band_low``."""
    omega = np.sqrt((net.coupling_stiffness + net.ground_stiffness) / net.mass)
    return np.minimum(1.0, (band_low / omega) ** 2)


def test_shipped_networks_of_this_fit_decay_when_held(shipped_network_files):
    """Every branch of every shipped network that a fit version with the decay bound
    (DECAY_BOUND_VERSIONS) fitted decays, port held, at least at SLOWEST_RATE x min(1,
    (2 pi 5 Hz / omega_j)^2) [1/s] (to 1 %): no nearly free slow mode below the fitted band, which
    the frequency-domain fit cannot see.  (Model 2's network, and its copy for Model 3's
    symmetric motion, predate the bound: docs/end_networks.md.)"""
    band_low = 2 * np.pi * en.FIT_BAND[0]
    checked = 0
    for path in shipped_network_files:
        net = en.load_network(path)
        if any(f"FIT_VERSION {v}" in net.info.get("provenance", "") for v in en.DECAY_BOUND_VERSIONS):
            assert np.all(_held_port_decay(net) > 0.99 * en.SLOWEST_RATE * _decay_allowance(net, band_low)), path
            checked += 1
    assert checked >= 4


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


def test_networks_on_rail_combinations_side_by_side():
    """joined(network.through(P_i)) on four end dofs (two rails): Z = sum_i P_i Z_i P_i^T
    (each network's closed form), and equal to the Schur complement of the joined
    network's own M, C, K; passive."""
    a, b = known_network(), known_network()
    b = en.EndNetwork(b.directions[::-1], 2 * b.coupling_stiffness, b.coupling_damping, 0.5 * b.mass,
                      b.ground_stiffness, b.ground_damping, b.port_stiffness, b.port_damping, b.port_mass)
    sym, anti = en.rail_ports(np.sqrt([0.5, 0.5])), en.rail_ports((np.sqrt(0.5), -np.sqrt(0.5)))
    both = en.joined([a.through(sym), b.through(anti)])
    w = 2 * np.pi * np.geomspace(5, 3000, 40)
    ref = sym @ a.dynamic_stiffness(w) @ sym.T + anti @ b.dynamic_stiffness(w) @ anti.T
    scale = np.abs(ref).max(axis=(1, 2))[:, None, None]
    assert both.n_ports == 4 and both.n_internal == a.n_internal + b.n_internal
    assert np.max(np.abs(both.dynamic_stiffness(w) - ref) / scale) < 1e-12
    assert np.max(np.abs(condensed(both, w) - ref) / scale) < 1e-10
    assert en.passivity_margin(both, w) > -1e-12


@pytest.mark.parametrize("model", ["fe3d_rigid_sleeper", "fe3d_flexible_sleeper"])
def test_two_rail_fit_data_splits_into_symmetric_and_antisymmetric(model):
    """Models 3-4 with their exact ends (5 sleepers, n = 4): the right end stiffness has
    no symmetric-antisymmetric coupling (rebuilt from its two 2x2 blocks to 1e-12), and
    the receptance with the exact ends that model_fit_data computes in each rail
    combination equals the model's own (SecondOrderSystem.receptance with its boundary
    term) under equal or opposite loads, to 1e-10."""
    from trackcore.models.fe3d import RAIL_COMBINATIONS
    from trackcore.models.rail import RailMesh

    p = TrackParameters()
    opts = dict(n_sleepers=5, elements_per_span=4, ends="semi_infinite")
    exact = registry.build_system(model, p, **opts)
    n_one = RailMesh.from_options(p, **opts).n_dofs
    node = exact.info["load_node"]
    z = exact.boundary[0].at(2 * np.pi * 300.0)[4:, 4:]
    ports = [en.rail_ports(c) for _, c in RAIL_COMBINATIONS]
    rebuilt = sum(q @ q.T @ z @ q @ q.T for q in ports)
    assert np.abs(rebuilt - z).max() < 1e-12 * np.abs(z).max()
    pick = slice(None, None, 40)
    h = exact.receptance(en.fit_frequencies()[pick])
    own = {"symmetric": 0.5 * h.sum(axis=(1, 2)), "antisymmetric": 0.5 * (h[:, 0, 0] - h[:, 0, 1] - h[:, 1, 0] + h[:, 1, 1])}
    for name, combination in RAIL_COMBINATIONS:
        _, _, sens, _ = en.model_fit_data(exact, [[2 * node, n_one + 2 * node]], exact.boundary[0].dofs, combination)
        fitted = sens[0][1][pick]
        assert np.abs(fitted - own[name]).max() < 1e-10 * np.abs(own[name]).max(), name


def test_identify_refuses_an_unknown_load_case(tmp_path):
    """fmu_validation.identify refuses a load case the registry model does not have, and
    a load case without a model, before it opens the FMU (none exists at the path)."""
    from trackcore.fmu_validation import identify

    missing = tmp_path / "none.fmu"
    with pytest.raises(ParameterError, match="unknown load case 'right'.*symmetric, left"):
        identify(missing, model="fe3d_rigid_sleeper", load_case="right")
    with pytest.raises(ParameterError, match="needs the registry model"):
        identify(missing, load_case="left")


def test_refusals():
    """Negative elements, a zero mass, bad fit inputs, bad port maps and network ends on
    Model 5 are refused."""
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
    with pytest.raises(ParameterError, match="not available"):
        registry.build_system("fe3d_ballast", TrackParameters(), n_sleepers=5, ends="semi_infinite_network")
    with pytest.raises(ParameterError, match="orthonormal"):
        net.through(np.ones((4, 2)))
    with pytest.raises(ParameterError, match="rail_combination"):
        en.rail_ports((1.0, 1.0))


def test_fit_bands_follow_the_pinned_pinned_frequency():
    """The dense fit grid and the band branches sit on the track's own pinned-pinned band:
    for Table 1's track (942.3 Hz) the grid is the one the shipped networks were fitted on
    (2 Hz steps over 860-1100 Hz); with 0.6 m sleeper spacing the pinned-pinned frequency
    is 1070.6 Hz (the Timoshenko rail's closed form) and the same 120 points move with it."""
    table1 = analytical.pinned_pinned_frequency(TrackParameters())
    assert en.pinned_pinned_scale(table1) == 1.0
    expected = np.unique(np.concatenate([np.geomspace(5.0, 3000.0, 240), np.arange(860.0, 1100.0, 2.0)]))
    assert np.array_equal(en.fit_frequencies(table1), expected)
    assert np.array_equal(en.fit_frequencies(), expected)
    f_pp = analytical.pinned_pinned_frequency(TrackParameters().replace(sleeper_spacing=0.6))
    assert f_pp == pytest.approx(1070.6, abs=0.1)
    grid = en.fit_frequencies(f_pp)
    dense = grid[np.isin(grid, np.geomspace(5.0, 3000.0, 240), invert=True)]
    assert dense.size == 120
    assert dense.min() == pytest.approx(860.0 * f_pp / table1) and dense.max() == pytest.approx(1098.0 * f_pp / table1)
    net = en.with_band_branches(known_network(), 1e8, 0.6, f_pp)
    band = net.directions.shape[0] - known_network().directions.shape[0]
    om = np.sqrt((net.coupling_stiffness + net.ground_stiffness) / net.mass)[-band:] / (2 * np.pi)
    lo, hi = (x * f_pp / table1 for x in en.BAND_BRANCH_HZ)
    assert band == en.BAND_BRANCHES and np.all((om > 0.99 * lo) & (om < 1.01 * hi))
    with pytest.raises(ParameterError, match="pinned_pinned_hz"):
        en.fit_frequencies(-1.0)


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
    the passivity check on loading; so do the short Models 3-4's two per end, and Model
    2's with 0.6 m sleeper spacing."""
    info = short_model.info["end_network"]
    assert info["cache"] == "shipped"
    assert info["passivity_margin"] > -1e-9
    assert short_model.info["n_network_dofs"] <= 2 * (en.NETWORK_DOFS + en.BAND_BRANCHES)
    spaced = registry.build_system("fe2d", TrackParameters().replace(sleeper_spacing=0.6), **SHORT)
    assert spaced.info["end_network"]["cache"] == "shipped"          # Model 2 with 0.6 m sleeper spacing
    for model in THREE_D:
        system = registry.build_system(model, TrackParameters(), **SHORT)
        nets = system.info["end_networks"]
        assert sorted(nets) == ["antisymmetric", "symmetric"]
        assert all(v["cache"] == "shipped" and v["passivity_margin"] > -1e-9 for v in nets.values())
        assert system.info["n_network_dofs"] <= 4 * (en.NETWORK_DOFS + en.BAND_BRANCHES)


def test_nearly_undamped_mode_after_a_fit_is_reported():
    """slowest_band_mode of the short Model 2 with its shipped networks is an eigenvalue of
    K + s C + s^2 M (its smallest singular value there < 1e-10 of the largest) and agrees
    with the eigenvalues of the mass-normalised first-order form (Cholesky of the scaled
    M, an independent route) to 1e-8; it lies near 933 Hz, decaying at about 1 1/s.
    with_end_networks(check_modes=True) stores it without a warning; with one more branch
    of 1e-9 N s/m dashpots, weakly coupled (1e3 N/m at 500 Hz), it warns and names the
    mode's frequency."""
    exact = registry.build_system("fe2d", TrackParameters(), **dict(SHORT, ends="semi_infinite"))
    shipped = registry.build_system("fe2d", TrackParameters(), **SHORT)
    hz, decay = en.slowest_band_mode(shipped)
    m, c, k = (a.toarray() for a in (shipped.mass, shipped.damping, shipped.stiffness))
    lam = -decay + 2j * np.pi * hz
    sv = np.linalg.svd(k + lam * c + lam**2 * m, compute_uv=False)
    assert sv[-1] < 1e-10 * sv[0]
    d = 1 / np.sqrt(np.diag(m))
    li = np.linalg.inv(np.linalg.cholesky(d[:, None] * m * d[None, :]))
    kn, cn = (li @ (d[:, None] * a * d[None, :]) @ li.T for a in (k, c))
    n = m.shape[0]
    mu = np.linalg.eigvals(np.block([[np.zeros((n, n)), np.eye(n)], [-kn, -cn]]))
    f = mu.imag / (2 * np.pi)
    band = (f >= en.FIT_BAND[0]) & (f <= en.FIT_BAND[1])
    assert decay == pytest.approx(-mu.real[band].max(), rel=1e-8)
    assert hz == pytest.approx(f[band][np.argmax(mu.real[band])], rel=1e-9)
    assert 900.0 < hz < 960.0 and 0.1 < decay < 10.0
    right = en.load_network(os.path.join(en.SHIPPED_FITS, en.fit_file_name(shipped.info["end_network_key"],
                                                                            shipped=True)))
    ends = exact.boundary[0].dofs
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = en.with_end_networks(exact, right, ends, {}, check_modes=True)
    assert ok.info["slowest_band_mode"] == pytest.approx((hz, decay))
    ka, om = 1e3, 2 * np.pi * 500.0
    ringing = en.EndNetwork(np.vstack([right.directions, [1.0, 0.0]]), np.r_[right.coupling_stiffness, ka],
                            np.r_[right.coupling_damping, 1e-9], np.r_[right.mass, ka / om**2],
                            np.r_[right.ground_stiffness, 0.0], np.r_[right.ground_damping, 1e-9],
                            right.port_stiffness, right.port_damping, right.port_mass)
    with pytest.warns(RuntimeWarning, match="nearly undamped mode at 50"):
        bad = en.with_end_networks(exact, ringing, ends, {}, check_modes=True)
    assert bad.info["slowest_band_mode"][1] < en.UNDAMPED_DECAY


def test_a_network_fitted_earlier_in_this_process_is_not_checked_again():
    """A network this process fitted ('miss', whose build checked its modes) comes back from
    the process cache marked 'process', so a second build does not repeat the mode check."""
    exact = registry.build_system("fe2d", TrackParameters(), **dict(SHORT, ends="semi_infinite"))
    shipped = registry.build_system("fe2d", TrackParameters(), **SHORT)
    key = dict(shipped.info["end_network_key"], test="process cache")
    net = en.load_network(os.path.join(en.SHIPPED_FITS, en.fit_file_name(shipped.info["end_network_key"],
                                                                          shipped=True)))
    net.info["cache"] = "miss"
    name = en.fit_file_name(key)
    en._FITTED[name] = net
    try:
        again = en.fit_model_end_network(exact, [0], exact.boundary[0].dofs, port_scale=0.65, key=key)
    finally:
        del en._FITTED[name]
    assert again is net and again.info["cache"] == "process"


def test_a_fit_refused_here_names_what_is_missing(tmp_path, monkeypatch):
    """Inside fits_refused (the FMUs' initialisation) a network found nowhere raises
    NetworkNotFittedError at once, naming the changed parameter, the cache folder and the
    caller's advice; a shipped network still loads there; outside it nothing is refused."""
    monkeypatch.setenv("TRACKCORE_CACHE", str(tmp_path))
    p = TrackParameters(railpad_stiffness=3.0e8)
    with en.fits_refused("ADVICE"):
        assert registry.build_system("fe2d", TrackParameters(), **SHORT).info["end_network"]["cache"] == "shipped"
        with pytest.raises(en.NetworkNotFittedError) as err:
            registry.build_system("fe2d", p, **SHORT)
    text = str(err.value)
    assert "railpad_stiffness=300000000.0" in text and str(tmp_path) in text and text.endswith("ADVICE")
    assert isinstance(err.value, ParameterError) and en._REFUSAL.get() is None
    assert not list(tmp_path.iterdir())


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


def test_short_model_with_other_sleeper_spacing_matches_outside_its_band(paper_grid):
    """Model 2 with 0.6 m sleeper spacing (its shipped network, fitted by
    fit_model_end_network with the pinned-pinned bands moved to its 1070.6 Hz), 9 sleepers:
    |H| against the exact discrete analytical receptance on the paper's grid within 3 %
    outside its pinned-pinned band (890-1030 Hz x 1070.6 / 942.3), above a sleeper and at
    mid-span.  Inside it the network misses 3 % (5.5 % at 1071 Hz, docs/end_networks.md)."""
    p = TrackParameters().replace(sleeper_spacing=0.6)
    scale = en.pinned_pinned_scale(analytical.pinned_pinned_frequency(p))
    outside = (paper_grid < 890.0 * scale) | (paper_grid > 1030.0 * scale)
    for position in ("sleeper", "midspan"):
        sys_ = registry.build_system("fe2d", p, load_position=position, **SHORT)
        assert sys_.info["end_network"]["cache"] == "shipped"
        h = sys_.receptance(paper_grid)[:, 0, 0]
        ref = analytical.discrete_receptance(p, paper_grid, position)
        err = (np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref))[outside]
        assert err.max() < 0.03, (position, paper_grid[outside][err.argmax()], err.max())


@pytest.mark.slow
@pytest.mark.parametrize("model", ["fe2d", *THREE_D])
def test_short_model_state_space_is_stable_and_finite(model):
    """registry.state_space of the short Models 2-4 with fitted ends: within the
    reduction's 1 % of the full model's frequency response (direct solves, every
    input-output pair), poles in the left half plane, a 0.2 s response to a 10 kN step on
    every input finite and settling to the static deflection of the model's own K (a
    static solve, independent of the stepper)."""
    p = TrackParameters()
    full = registry.build_system(model, p, **SHORT)
    ss = registry.state_space(model, p, **SHORT)
    assert ss.poles().real.max() < 0
    f = np.geomspace(10.0, 2000.0, 200)              # the reduction's 1 % against the full model's solve
    h_full = full.receptance(f)
    n_out = h_full.shape[1]                          # the state space adds the rail velocities after them
    assert np.max(np.abs(ss.frequency_response(f)[:, :n_out] - h_full) / np.abs(h_full[:, :1, :1])) < 0.01
    stepper = ZohStepper(ss)
    force = np.full(full.input_matrix.shape[1], 1e4)
    y = np.array([stepper.step(force, 5e-5)[:n_out] for _ in range(4000)])
    assert np.all(np.isfinite(y))
    static = full.static_compliance() @ force
    assert np.all(np.abs(y[-1] - static) < 0.02 * np.abs(static))


@pytest.mark.slow
@pytest.mark.parametrize("model", THREE_D)
def test_short_two_rail_model_matches_the_infinite_track(model, paper_grid):
    """Models 3-4, 9 sleepers, the default mesh, a shipped symmetric and antisymmetric
    network at each end: the driving-point |H| under equal wheel loads and under a
    left-rail load, above a sleeper and at mid-span, against the infinite FE track of
    the same model (ends='semi_infinite', the exact Floquet ends, docs/track_ends.md), on
    the paper's grid 10 Hz - 2 kHz: within the 3 % goal, the pinned-pinned band included."""
    p = TrackParameters()
    for position in ("sleeper", "midspan"):
        opts = dict(SHORT, load_position=position)
        sys_ = registry.build_system(model, p, **opts)
        assert {v["cache"] for v in sys_.info["end_networks"].values()} == {"shipped"}
        h = sys_.receptance(paper_grid)
        for case, of in (("symmetric", h[:, 0].sum(axis=1)), ("left", h[:, 0, 0])):
            ref = registry.receptance(model, p, paper_grid, load_case=case, **dict(opts, ends="semi_infinite"))
            err = np.abs(np.abs(of) - np.abs(ref)) / np.abs(ref)
            assert err.max() < 0.03, (position, case, paper_grid[err.argmax()], err.max())
