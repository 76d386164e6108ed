"""The paper-reproduction studies (Tables 3-4, Figure 5, the 2-dof sleeper mass).

Every physics assertion compares a model with the exact discrete-support analytical
receptance (``analytical_discrete``, Floquet transfer matrix, verified elsewhere against
a truncated superposition to 1e-13) or with a closed form; none compares the code
with numbers it produced itself.  The tolerances are the paper's own 5 % accuracy
criterion unless a test says otherwise.
"""
from __future__ import annotations

import numpy as np
import pytest

from trackcore.cli import main
from trackcore.parameters import ParameterError, TrackParameters
from trackcore.studies import STUDIES, get_study, run_study, study_names, table3, table4, two_dof_mass
from trackcore.studies.common import PINNED_PINNED_BAND_HZ, Study


ISSUE2_STUDIES = ("table3", "table4", "figure5", "two_dof_mass")


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("studies")


@pytest.fixture(scope="module")
def study(out_dir):
    """study(name) -> StudyOutput: each study run at most once per module, into out_dir
    (table4, the longest, takes about 5 s on one core)."""
    done = {}

    def get(name):
        if name not in done:
            done[name] = run_study(name, out_dir)
        return done[name]
    return get


# ---------------------------------------------------------------- the study registry
def test_registry_has_the_issue_2_studies():
    assert set(ISSUE2_STUDIES) <= set(study_names())
    assert all(isinstance(s, Study) and s.name == n and callable(s.run) for n, s in STUDIES.items())
    with pytest.raises(ParameterError, match="table99"):
        get_study("table99")


@pytest.mark.slow
def test_every_study_writes_csv_png_markdown(study, out_dir):
    """Each issue-2 study writes NAME.csv (header + rows), NAME.png (PNG signature) and
    NAME.md (a Markdown table) and reports those files.  (Later studies test their own.)"""
    out = out_dir
    for name in ISSUE2_STUDIES:
        res = study(name)
        files = {p.name for p in res.files}
        assert {f"{name}.csv", f"{name}.png", f"{name}.md"} <= files
        csv = (out / f"{name}.csv").read_text().splitlines()
        assert len(csv) >= 3 and "," in csv[0]
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        md = (out / f"{name}.md").read_text()
        assert md.startswith("# ") and "|:---|" in md and md == res.markdown.rstrip("\n") + "\n"


def test_cli_study_writes_files_and_shows_progress(tmp_path, capsys):
    """`trackcore study table3 --out DIR` writes the three files and reports progress on stderr."""
    assert main(["study", "table3", "--out", str(tmp_path / "new")]) == 0
    for ext in ("csv", "png", "md"):
        assert (tmp_path / "new" / f"table3.{ext}").is_file()
    err = capsys.readouterr().err
    assert "elements_per_span=8" in err and "wrote" in err


# ---------------------------------------------------------------- Table 3
def test_table3_wavelength_row_matches_paper():
    """Eq. (4) with N = 1 gives the paper's wavelength row (printed to 0.1 m)."""
    lam = table3.bending_wavelength(TrackParameters(), table3.FREQUENCIES_HZ)
    np.testing.assert_allclose(lam, table3.PAPER_WAVELENGTH_M, atol=0.05 + 1e-9)


def test_table3_n8_within_5_percent_up_to_800_hz(study):
    """Paper, Sec. 3.1.2: with n = 8 the difference from the analytical solution is
    below 5 % up to 800 Hz (and, in trackcore, at 2 kHz as well), with the default rail
    element and with the IIE."""
    data = study("table3").data
    for main_res in (data[0], data[2]):
        f = main_res.frequencies_hz
        err = np.abs(main_res.row(8))
        assert np.all(err[f <= 800] < 5.0)
        assert err[f == 2000.0][0] < 5.0


def test_table3_static_exactness_at_low_frequency(study):
    """The IIE element (and the default, which contains it) is exact in statics and
    locking-free, so even n = 1 (one element per 0.65 m span) is within 0.1 % of the exact
    analytical solution at 50 and 100 Hz, where inertia of the rail over one span is small
    (wavelength 6.4 m, 4.5 m).  0.1 % is the accuracy the issue demands of the reference
    itself; the paper's element has 3.6 % and 4.5 % there."""
    data = study("table3").data
    assert data[0].rail_element == "p2" and data[2].rail_element == "iie"
    for main_res in (data[0], data[2]):
        f = main_res.frequencies_hz
        assert np.all(np.abs(main_res.row(1)[f <= 100]) < 0.1)


def test_table3_mesh_convergence(study):
    """IIE rail element: the error falls with n at 300, 500 and 800 Hz (n = 1, 2, 4, 8, 16),
    and at 1000 Hz (n = 4, 8, 12, 16) where the steep pinned-pinned feature magnifies a
    small shift of the FE rail's dispersion.  (The default element reaches the floor of
    the end reflections by n = 8 below 800 Hz; its test is the next.)"""
    main_res = study("table3").data[2]
    assert main_res.rail_element == "iie"
    f = list(main_res.frequencies_hz)
    for freq, ns in ((300.0, (1, 2, 4, 8, 16)), (500.0, (1, 2, 4, 8, 16)), (800.0, (1, 2, 4, 8, 16)),
                     (1000.0, (4, 8, 12, 16))):
        e = [abs(main_res.row(n)[f.index(freq)]) for n in ns]
        assert all(a > b for a, b in zip(e, e[1:])), (freq, e)


def test_table3_default_element_at_1000_hz(study):
    """Reference: the analytical discrete receptance.  The default rail element at 1000 Hz
    (inside the pinned-pinned band): n = 4 within 1 %, n = 8 within 0.1 % (measured 0.49 %,
    0.038 %; the IIE 24.6 %, 6.4 %), falling with n = 4, 8, 12 (h^4: 0.49, 0.038, 0.014 %)."""
    main_res = study("table3").data[0]
    i = list(main_res.frequencies_hz).index(1000.0)
    e = [abs(main_res.row(n)[i]) for n in (4, 8, 12)]
    assert e[0] < 1.0 and e[1] < 0.1 and e[0] > e[1] > e[2], e


def test_table3_1000_hz_error_is_discretisation_not_reflection(study):
    """IIE rail element: at 1000 Hz the n = 8 and n = 12 differences are the same on 67
    and 135 sleepers (within 0.5 percentage points, against several % for the differences
    themselves): they are mesh errors, not end reflections (those change with length; see
    800 Hz)."""
    _, _, main_res, check = study("table3").data
    assert main_res.rail_element == check.rail_element == "iie"
    f = list(main_res.frequencies_hz)
    i = f.index(1000.0)
    for n in check.elements_per_span:
        assert abs(main_res.row(n)[i]) > 2.0
        assert abs(main_res.row(n)[i] - check.row(n)[i]) < 0.5


# ---------------------------------------------------------------- Table 4
def test_highest_frequency_within_definition():
    """Hand-worked cases of the f_5 definition (grid 1..6 Hz)."""
    f = np.arange(1.0, 7.0)
    assert table4.highest_frequency_within(f, [1, 2, 3, 4, 4.9, 4.99]) == 6.0
    assert table4.highest_frequency_within(f, [1, 2, 6, 1, 1, 1]) == 2.0          # first failure at 3 Hz
    assert table4.highest_frequency_within(f, [1, -5, 1, 1, 1, 1]) == 1.0
    assert table4.highest_frequency_within(f, [7, 1, 1, 1, 1, 1]) is None
    assert table4.highest_frequency_within(f, [1, 1, 9, 9, 1, 1], exclude_hz=(3, 4)) == 6.0
    assert table4.highest_frequency_within(f, [1, 1, 9, 9, 1, 8], exclude_hz=(3, 4)) == 5.0
    assert table4.failing_ranges(f, [1, 6, 6, 1, 7, 7]) == [(2.0, 3.0), (5.0, 6.0)]
    assert table4.failing_ranges(f, [1] * 6) == []


def test_table4_longer_free_model_is_good_to_higher_frequency(study):
    """Paper, Sec. 3.1.3: the longer the model, the higher the frequency up to which it
    is within 5 % of the infinite track (free ends, n = 8)."""
    res = study("table4").data
    f5 = [res.f5(res.case(n, "free")) or 0.0 for n in table4.N_SLEEPERS]
    assert all(a <= b for a, b in zip(f5, f5[1:])), f5
    assert f5[0] < 1000.0


def test_table4_42m_free_within_5_percent_outside_pinned_pinned_band(study):
    """Model 2 (n = 8, 42.9 m, free ends) is within 5 % of the analytical
    solution at every grid frequency 10 Hz-2 kHz outside 890-1030 Hz."""
    res = study("table4").data
    assert res.f5(res.case(67, "free"), exclude_band=True) == 2000.0


@pytest.mark.parametrize("n", [8, 16])
def test_table4_pinned_pinned_band_does_not_converge_with_free_ends(n):
    """With free ends of an undamped rail, the error inside 890-1030 Hz stays above
    5 % at 42.9 m whatever the mesh (n = 8 and 16): the waves near the pinned-pinned
    frequency barely decay, so the end reflections reach the load point.  This guards
    the explanation in docs/results.md; reference: the exact analytical solution."""
    res = table4.compute(n_sleepers=(67,), configs=(("free", n),))
    assert res.max_in_band(res.case(67, "free", n)) > 5.0


def test_table4_absorbing_ends_not_worse_than_free(study):
    """Where the absorbing end zones fit, they raise (never lower) the frequency up to
    which the model is within 5 % of the infinite track, band excluded or not."""
    res = study("table4").data
    for n in table4.N_SLEEPERS:
        free, absorbing = res.case(n, "free"), res.case(n, "absorbing")
        if absorbing.error_pct is None:
            continue
        for band in (False, True):
            assert (res.f5(absorbing, band) or 0.0) >= (res.f5(free, band) or 0.0), (n, band)


def test_table4_in_band_error_with_absorbing_ends_is_partly_mesh_error(study):
    """IIE rail element: with the end reflections damped (absorbing ends, 42.9 m), refining
    the rail mesh from n = 8 to n = 16 lowers the largest error inside 890-1030 Hz: there,
    part of the n = 8 error is the rail discretisation (see the Table 3 length check)."""
    res = study("table4").data
    coarse, fine = res.case(67, "absorbing", 8, "iie"), res.case(67, "absorbing", 16, "iie")
    assert res.max_in_band(fine) < res.max_in_band(coarse)


def test_table4_default_element_42m_absorbing_n8_within_5_percent_everywhere(study):
    """Reference: the analytical discrete receptance.  With the default rail element the
    n = 8 mesh error is gone from the pinned-pinned band: at 42.9 m with absorbing ends
    n = 8 is within 5 % at every grid frequency 10 Hz - 2 kHz (measured 3.1 %; the IIE
    13.5 %), and n = 16 changes the in-band maximum by less than 0.1 percentage point."""
    res = study("table4").data
    coarse, fine = res.case(67, "absorbing", 8), res.case(67, "absorbing", 16)
    assert coarse.rail_element == "p2"
    assert res.f5(coarse) == 2000.0
    assert abs(res.max_in_band(fine) - res.max_in_band(coarse)) < 0.1
    assert res.max_in_band(res.case(67, "absorbing", 8, "iie")) > 5.0


# ---------------------------------------------------------------- Figure 5
def test_figure5_model2_n12_matches_analytical_outside_band(study):
    """Paper, Sec. 3.1.1: Model 2 with n = 12 is virtually identical to the analytical
    solution; here: within 5 % at every plotted frequency outside 890-1030 Hz."""
    res = study("figure5").data
    f = res.frequencies_hz
    outside = (f < PINNED_PINNED_BAND_HZ[0]) | (f > PINNED_PINNED_BAND_HZ[1])
    assert np.all(np.abs(res.difference_pct("fe2d_n12")[outside]) < 5.0)


def test_figure5_two_dof_good_when_stiffness_controlled_poor_at_high_frequency(study):
    """Paper, Sec. 3.1.1: Model 1 approximates the receptance well where it is stiffness
    controlled (within 5 % up to 50 Hz) and poorly at high frequency (at 2 kHz its
    lumped rail mass gives less than half the analytical |H|)."""
    res = study("figure5").data
    f = res.frequencies_hz
    d = res.difference_pct("two_dof")
    assert np.all(np.abs(d[f <= 50.0]) < 5.0)
    assert abs(res.receptance["two_dof"][-1]) < 0.5 * abs(res.receptance["analytical_discrete"][-1])


def test_figure5_passive_phase(study):
    """Every curve is a passive driving-point receptance: phase in [-180, 0] deg."""
    res = study("figure5").data
    for h in res.receptance.values():
        assert np.all(h.imag <= 0.0)


# ---------------------------------------------------------------- 2-dof sleeper mass
def test_first_peak_of_damped_oscillator():
    """first_peak finds the peak of |H| of a single-dof oscillator, whose closed form is
    omega_peak = sqrt(k/m - c^2/(2 m^2)); tolerance 1e-3 Hz = the search's xatol."""
    m, k, c = 100.0, 4e7, 2e4
    mag = lambda f: 1.0 / np.abs(k - m * (2 * np.pi * f) ** 2 + 1j * c * 2 * np.pi * f)  # noqa: E731
    expected = np.sqrt(k / m - c**2 / (2 * m**2)) / (2 * np.pi)
    assert two_dof_mass.first_peak(mag, 10.0, 300.0) == pytest.approx(expected, abs=2e-3)


def test_two_dof_half_sleeper_reading_matches_analytical_first_resonance(study):
    """Table 2: with the half-sleeper mass (M_s/2) L_eff/L_s the 2-dof first
    resonance is within 1 % of the exact discrete analytical one at both damping levels;
    with Table 2's printed M_s L_eff/L_s it is 5-15 % low with Table 1 damping ("about
    10 % low") and more than 5 % low with light damping."""
    res = study("two_dof_mass").data
    for damping in res.peaks:
        assert abs(res.difference_pct(damping, "two_dof_half")) < 1.0
        assert res.difference_pct(damping, "two_dof_total") < -5.0
    assert -15.0 < res.difference_pct("Table 1 damping", "two_dof_total") < -5.0
