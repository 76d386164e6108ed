"""Semi-infinite track ends (trackcore.track_ends, trackcore.floquet) and the
frequency-dependent boundary terms of SecondOrderSystem."""
from __future__ import annotations

import numpy as np
import pytest

from trackcore import analytical as an
from trackcore import floquet, registry
from trackcore.models import ballast, fe2d, fe3d
from trackcore.models.rail import RailMesh, rail_matrices
from trackcore.parameters import ParameterError, TrackParameters, table2_inputs
from trackcore.system import BoundaryStiffness, SecondOrderSystem, log_frequencies
from trackcore.track_ends import TrackEnds, analytical_end_stiffness, fe_end_stiffness, rail_span_face_stiffness

P = TrackParameters()


def _bloch_receptance(params, f_hz, elements_per_span, load_node, n_cells=4096, rail_element="iie"):
    """Receptance [m/N] at rail node ``load_node`` (0 = above a sleeper) of the infinite
    periodic Model 2 FE track by the Floquet-Bloch sum over n_cells wavenumbers of one
    bay's Bloch-reduced dynamic stiffness (the exact response of a closed ring of n_cells
    bays): no transfer matrix, no wave split, no end stiffness.  The bay's element
    interior dofs (``rail_element``) stay in the bay."""
    L, n = params.sleeper_spacing, elements_per_span
    k, kh, m = rail_matrices(params, np.linspace(0.0, L, n + 1), rail_element)
    k, m = (k + 1j * kh).toarray(), m.toarray()
    n_bay = k.shape[0]                  # 2 (n + 1) nodal dofs, then the interiors
    n_red = n_bay - 2                   # node n is node 0 of the next bay
    kappa_l = 2 * np.pi * np.arange(n_cells) / n_cells
    keep = np.r_[np.arange(2 * n), np.arange(2 * n + 2, n_bay)]
    out = []
    for f in np.atleast_1d(f_hz):
        w = 2 * np.pi * f
        d = k - w**2 * m
        d[0, 0] += an.support_dynamic_stiffness(params, w)
        t = np.zeros((n_cells, n_bay, n_red), complex)
        t[:, keep, np.arange(n_red)] = 1.0
        t[:, 2 * n, 0] = t[:, 2 * n + 1, 1] = np.exp(1j * kappa_l)
        db = np.conj(np.swapaxes(t, 1, 2)) @ d @ t
        e = np.zeros(n_red, complex)
        e[2 * load_node] = 1.0
        out.append(np.mean(np.linalg.solve(db, np.broadcast_to(e[:, None], (n_cells, n_red, 1)))[:, 2 * load_node, 0]))
    return np.array(out)


# ------------------------------------------------------------------ the end stiffness itself
@pytest.mark.parametrize("kind", ["fe", "analytical"])
def test_end_stiffness_reciprocal_mirror_symmetric_and_passive(kind):
    """Z is complex symmetric (reciprocity), the left end is the mirror image of the right
    (theta -> -theta: the bay is symmetric) and its resistive part (Z - Z^H)/2i is positive
    semi-definite (the semi-infinite track absorbs power), at 10 Hz - 2 kHz and at f_pp."""
    ends = TrackEnds(P, kind, elements_per_span=8)
    mirror = np.diag([1.0, -1.0])
    for f in [10.0, 100.0, 700.0, an.pinned_pinned_frequency(P), 951.0, 1500.0, 2000.0]:
        zl, zr = ends.pair(2 * np.pi * f)
        scale = np.abs(zr).max()
        assert np.abs(zr - zr.T).max() < 1e-9 * scale
        assert np.abs(zl - mirror @ zr @ mirror).max() < 1e-9 * scale
        resist = (zr - zr.conj().T) / 2j
        assert np.linalg.eigvalsh(resist).min() > -1e-9 * scale


def test_fe_end_stiffness_solves_the_semi_infinite_chain_equation():
    """Reference: the defining property of a semi-infinite chain -- adding one more bay in
    front leaves its end stiffness unchanged, Z = S11 - S12 (S22 + Z)^-1 S21 with S the
    bay (8 IIE elements + the Model 2 support at its far end) condensed onto its faces."""
    for f in [10.0, 400.0, 942.0, 2000.0]:
        w = 2 * np.pi * f
        s = rail_span_face_stiffness(P, w, elements_per_span=8)
        s[2, 2] += an.support_dynamic_stiffness(P, w)
        z = fe_end_stiffness(P, w, elements_per_span=8)
        again = s[:2, :2] - s[:2, 2:] @ np.linalg.solve(s[2:, 2:] + z, s[2:, :2])
        assert np.abs(again - z).max() < 1e-8 * np.abs(z).max()


def test_fe_end_stiffness_converges_to_the_analytical_one():
    """Reference: the exact Timoshenko rail's semi-infinite track (analytical_end_stiffness).
    Off the pinned-pinned band the FE end stiffness converges to it at second order in the
    element length (error ratio 8 -> 16 elements per span 3.5-4.5) and is within 3e-4 of it
    with 64 elements per span."""
    for f in [50.0, 500.0, 1500.0, 2000.0]:
        w = 2 * np.pi * f
        za = analytical_end_stiffness(P, w)
        err = [np.abs(fe_end_stiffness(P, w, elements_per_span=n) - za).max() / np.abs(za).max() for n in (8, 16, 64)]
        assert 3.5 < err[0] / err[1] < 4.5
        assert err[2] < 3e-4


def test_analytical_ends_at_one_sleeper_give_the_discrete_receptance():
    """Reference: analytical.discrete_receptance (exact, Floquet on the bay transfer
    matrix with the jump at the load).  Both semi-infinite tracks joined at one support
    (a sleeper load: Z_left + Z_right + k_d on w) give it to 1e-9 at every third grid
    frequency; at f_pp itself to 1e-6: there the undamped pinned-pinned wave has the
    double multiplier -1 on the unit circle, whose eigenvectors both methods get only to
    ~sqrt(machine epsilon)."""
    pp = an.pinned_pinned_frequency(P)
    f = np.append(log_frequencies()[::3], pp)
    ends = TrackEnds(P, "analytical")
    zl, zr = ends.pairs(2 * np.pi * f)
    z = zl + zr
    z[:, 0, 0] += an.support_dynamic_stiffness(P, 2 * np.pi * f)
    err = np.abs(np.linalg.inv(z)[:, 0, 0] / an.discrete_receptance(P, f, "sleeper") - 1)
    assert err[:-1].max() < 1e-9
    assert err[-1] < 1e-6


# ------------------------------------------------------------------ a short model is the infinite FE track
@pytest.mark.parametrize("rail_element", ["iie", "p2"])
@pytest.mark.parametrize("load_position,node", [("sleeper", 0), ("midspan", 4)])
def test_short_model_equals_infinite_fe_track_to_round_off(load_position, node, rail_element):
    """Reference: the infinite periodic FE track of the same mesh by an independent method,
    the Floquet-Bloch wavenumber sum over 4096 bays (_bloch_receptance).  Model 2 with 5
    sleepers and ends='semi_infinite' equals it to 1e-9 (relative), above a sleeper and at
    mid-span, including f_pp's neighbourhood, with the IIE and the p2 rail element.  At the
    p2 mesh's own pinned-pinned frequency (942 Hz, converged; the IIE's 951 Hz passes 1e-9)
    the undamped pinned-pinned wave has the double Floquet multiplier -1 and the ring of
    4096 bays converges slowly to the infinite track: 1e-6 there (measured 1.7e-7)."""
    f = np.array([10.0, 120.0, 600.0, 900.0, 942.0, 951.0, 1200.0, 2000.0])
    h = registry.receptance("fe2d", P, f, n_sleepers=5, elements_per_span=8, load_position=load_position,
                            ends="semi_infinite", rail_element=rail_element)
    ref = _bloch_receptance(P, f, 8, node, rail_element=rail_element)
    err = np.abs(h / ref - 1)
    if rail_element == "p2":            # 942 Hz: the p2 mesh's own pinned-pinned frequency
        assert err[4] < 1e-6
        err = np.delete(err, 4)
    assert err.max() < 1e-9


def test_round_off_at_the_clamped_span_resonance():
    """Reference: the Floquet-Bloch sum (_bloch_receptance).  At the first resonance of
    one rail span clamped at both ends (1363 Hz with 8 elements), where the span's face
    stiffness is singular for an undamped rail, the end stiffness (built from element
    transfer matrices) still gives the infinite FE track to 1e-9."""
    k, kh, m = rail_matrices(P, np.linspace(0.0, P.sleeper_spacing, 9))
    inner = np.arange(2, 16)
    import scipy.linalg as sla
    lam = sla.eigh(k.toarray()[np.ix_(inner, inner)], m.toarray()[np.ix_(inner, inner)], eigvals_only=True)
    f0 = np.sqrt(lam[0]) / (2 * np.pi)
    assert 1000 < f0 < 2000
    f = f0 + np.array([-1e-3, 0.0, 1e-9])
    h = fe2d.build(P, n_sleepers=3, elements_per_span=8, ends="semi_infinite",
                   rail_element="iie").receptance(f)[:, 0, 0]
    assert np.abs(h / _bloch_receptance(P, f, 8, 0) - 1).max() < 1e-9


def test_receptance_does_not_depend_on_model_length_or_load_bay():
    """Reference: the same infinite track modelled twice -- 3 and 9 sleepers with
    semi-infinite ends give the same receptance to round-off on the 400-point grid, and
    so does a load one bay off the middle of the 9-sleeper model (the track is infinite)."""
    f = log_frequencies()
    a = fe2d.build(P, n_sleepers=3, elements_per_span=8, ends="semi_infinite").receptance(f)[:, 0, 0]
    s9 = fe2d.build(P, n_sleepers=9, elements_per_span=8, ends="semi_infinite")
    b = s9.receptance(f)[:, 0, 0]
    assert np.abs(b / a - 1).max() < 1e-8
    shifted = s9.input_matrix.copy()
    shifted[:] = 0.0
    shifted[2 * (s9.info["load_node"] + 8), 0] = 1.0       # above the next sleeper
    s9b = SecondOrderSystem(s9.mass, s9.damping, s9.stiffness, shifted, shifted.T, s9.hysteretic_stiffness,
                            boundary=s9.boundary)
    assert np.abs(s9b.receptance(f)[:, 0, 0] / a - 1).max() < 1e-8


@pytest.mark.parametrize("build,name", [(fe3d.build_rigid_sleeper, "Model 3"), (fe3d.build_flexible_sleeper, "Model 4")])
def test_3d_short_model_equals_long_absorbing_model(build, name):
    """Reference: the same 3D model 201 sleepers long (130 m) with absorbing ends, an
    independent way to the infinite track where the waves decay over 65 m (below 700 Hz);
    5 sleepers with ends='semi_infinite' (4x4 end stiffness: both rails, coupled by the
    sleepers beyond) agree to 1e-6 for both inputs and outputs (direct and cross terms)."""
    f = np.array([10.0, 80.0, 300.0, 600.0])
    short = build(P, n_sleepers=5, elements_per_span=8, ends="semi_infinite").receptance(f)
    long_ = build(P, n_sleepers=201, elements_per_span=8, ends="absorbing").receptance(f)
    assert np.abs(short - long_).max() < 1e-6 * np.abs(long_).max(), name


@pytest.mark.parametrize("ends", ["semi_infinite", "semi_infinite_analytical"])
def test_model3_under_equal_loads_is_model2(ends):
    """Reference: Model 2 with the same ends (its own 1x1 support from
    analytical.support_dynamic_stiffness).  Under equal wheel loads Model 3's rigid
    sleeper does not roll, and each rail sees pad + M_s/2 + k_b as in Model 2, so the two
    agree to round-off on the grid (the 3D ends' 4x4 stiffness, rails coupled by the
    sleepers beyond the cut, reduces to Model 2's); with 'semi_infinite_analytical' and 32
    elements per span both are within 0.2 % of analytical_discrete outside 890-1030 Hz."""
    f = log_frequencies()[::4]
    h3 = registry.receptance("fe3d_rigid_sleeper", P, f, n_sleepers=3, elements_per_span=16, ends=ends)
    h2 = registry.receptance("fe2d", P, f, n_sleepers=3, elements_per_span=16, ends=ends)
    assert np.abs(h3 / h2 - 1).max() < 1e-10
    if ends == "semi_infinite_analytical":
        f = np.array([10.0, 100.0, 400.0, 800.0, 1500.0, 2000.0])
        h = registry.receptance("fe3d_rigid_sleeper", P, f, n_sleepers=3, elements_per_span=32, ends=ends)
        assert np.abs(np.abs(h) / np.abs(an.discrete_receptance(P, f, "sleeper")) - 1).max() < 2e-3


# ------------------------------------------------------------------ options and refusals
def test_semi_infinite_ends_are_frequency_domain_only():
    """A system with boundary terms refuses the time-domain paths (reduction, state space,
    Newmark) and the static compliance with a ParameterError naming the ends."""
    from trackcore.reduction import reduce
    from trackcore.statespace import state_space_model
    from trackcore.timestepping import NewmarkIntegrator
    s = fe2d.build(P, n_sleepers=3, ends="semi_infinite")
    assert not s.is_viscous
    for call in (lambda: reduce(s), lambda: state_space_model(s), lambda: NewmarkIntegrator(s),
                 s.static_compliance):
        with pytest.raises(ParameterError, match="frequency-domain only"):
            call()


def test_ends_option_validated_and_model5_refuses():
    with pytest.raises(ParameterError, match="or 'semi_infinite' or 'semi_infinite_analytical'"):
        RailMesh.from_options(P, ends="reflecting")
    with pytest.raises(ParameterError, match="not available for Model 5"):
        ballast.build(P, n_sleepers=3, ends="semi_infinite")
    for bad in (dict(side="up"), dict(n_rails=0)):
        with pytest.raises(ParameterError):
            fe_end_stiffness(P, 100.0, **bad)
    with pytest.raises(ParameterError, match="omega"):
        fe_end_stiffness(P, -1.0)


def test_boundary_term_outside_the_pattern_band_and_superlu_paths_agree():
    """Reference: the dense solve of Z(omega) = K + i K_h + i w C - w^2 M + Z_b formed by
    SecondOrderSystem.dynamic_stiffness.  The 3D model's end stiffness couples the two
    rails' end nodes, entries its K, M, C do not have: receptance adds them to the pattern,
    in the band solver (Model 3) and SuperLU (Model 4) paths alike."""
    for build in (fe3d.build_rigid_sleeper, fe3d.build_flexible_sleeper):
        s = build(P, n_sleepers=3, elements_per_span=4, ends="semi_infinite")
        (term,) = s.boundary
        assert len(term.dofs) == 8
        for f in (35.0, 942.0):
            z = s.dynamic_stiffness(2 * np.pi * f).toarray()
            ref = s.output_matrix @ np.linalg.solve(z, s.input_matrix)
            assert np.abs(s.receptance([f])[0] - ref).max() < 1e-10 * np.abs(ref).max()


def test_boundary_term_checks():
    s = fe2d.build(P, n_sleepers=3)
    with pytest.raises(ValueError, match="distinct"):
        SecondOrderSystem(s.mass, s.damping, s.stiffness, s.input_matrix, s.output_matrix,
                          boundary=(BoundaryStiffness((0, 0), lambda w: np.eye(2)),))
    bad = SecondOrderSystem(s.mass, s.damping, s.stiffness, s.input_matrix, s.output_matrix,
                            boundary=(BoundaryStiffness((0, 1), lambda w: np.eye(3)),))
    with pytest.raises(ValueError, match="shape"):
        bad.receptance([10.0])


def test_floquet_split_refuses_an_unbalanced_map():
    from trackcore.parameters import NumericalError
    with pytest.raises(NumericalError):
        floquet.split_floquet_waves(np.diag([0.5, 0.4, 0.3, 2.0]), lambda v: 0.0)


def test_model2_seat_matches_fe2d_support():
    """The default support of the end bays is Model 2's own: pad in series with M_s/2 on
    the ballast from table2_inputs(params, 'fe2d')."""
    t = table2_inputs(P, "fe2d")
    w = 2 * np.pi * 300.0
    zp = t.railpad.dynamic_stiffness(w)
    zs = t.ballast.dynamic_stiffness(w) - w**2 * t.sleeper_mass
    assert np.isclose(an.support_dynamic_stiffness(P, w), zp * zs / (zp + zs), rtol=1e-14)


def test_export_refuses_semi_infinite_ends(tmp_path, capsys):
    """The FMU export (a time-domain model) refuses frequency-domain-only ends: status 2,
    one line naming them, nothing written."""
    from trackcore.cli import main
    assert main(["export", "fe2d", "--option", "ends=semi_infinite", "--option", "n_sleepers=3",
                 "--out", str(tmp_path / "t.fmu")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "frequency-domain only" in err[0], err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("ends", ["semi_infinite", "semi_infinite_analytical"])
@pytest.mark.parametrize("n_sleepers", [3, 9])
@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_short_model_within_one_percent_of_the_infinite_track(ends, n_sleepers, load_position):
    """Reference: the exact receptance of the infinite discretely supported Timoshenko rail
    (analytical.discrete_receptance).  Model 2 with the default mesh and rail element (p2,
    n = 8) on 3 or 9 sleepers with semi-infinite ends is within 1 % of it in magnitude on
    the 400-point grid 10 Hz - 2 kHz, the pinned-pinned band included (measured: at most
    0.12 %, at mid-span)."""
    f = log_frequencies()
    ref = np.ravel(registry.receptance("analytical_discrete", P, f, load_position=load_position))
    h = np.ravel(registry.receptance("fe2d", P, f, n_sleepers=n_sleepers, ends=ends, load_position=load_position))
    assert np.max(np.abs(np.abs(h) / np.abs(ref) - 1)) < 0.01
