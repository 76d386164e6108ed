"""Receptance identified from time-domain fmpy runs of the FMUs, compared with
frequency-domain references (the user-facing contract of the FMUs).  Every test runs
for the pythonfmu FMU and for its native (compiled C) twin with the same tolerances;
the native FMU of a non-default parameter set is exported with it.

Excitation: periodic Schroeder multisine (trackcore.identification), wheel force held
over each communication step by an fmpy FMU2Slave loop; transient periods discarded,
the last period analysed.  At its lines the periodic steady state gives the
zero-order-hold equivalent response exactly; the hold factor sinc(fh) exp(+i pi f h)
is divided out, the aliases H(f + n/h) remain (bounded in the identification module's
docstring: < 0.05 % at h = 2e-5 s, ~0.2-0.5 % at 5e-5 s, ~2-3 % at 1e-4 s near 2 kHz).

References (all independent of the time-domain path):
* Model 1: its closed-form receptance (trackcore.models.two_dof.receptance);
* Model 2: the sparse frequency response of the full, unreduced FE model, and the
  exact Floquet solution for an infinite rail on discrete supports
  (trackcore.analytical.discrete_receptance).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import find_peaks

from trackcore import fmu_host
from trackcore import identification as ident
from trackcore import registry
from trackcore.models import two_dof
from trackcore.parameters import TrackParameters

from fmu_helpers import KINDS

#: Every test here runs FMUs in child processes (seconds to minutes each): not in the quick run.
pytestmark = pytest.mark.slow

PP_BAND = (890.0, 1030.0)


def identify(path, *, step_size, frequency_resolution, transient_periods, start_values=None,
             correct_hold=True, f_min=20.0, f_max=2000.0):
    ms = ident.design_multisine(f_min, f_max, step_size, frequency_resolution=frequency_resolution)
    force = ms.signal(transient_periods + 2)
    y = fmu_host.simulate_fmu_held_input(path, force, step_size, start_values=start_values,
                                      outputs=("rail_displacement",))[:, 0]
    f, h = ident.receptance_from_multisine(ms, force, y, correct_hold=correct_hold)
    return f, h, ident.periodicity_error(ms, y)


def rel(a, b):
    return np.abs(a - b) / np.abs(b)


# ---------------------------------------------------------------------- Model 1
@pytest.fixture(scope="module", params=KINDS)
def two_dof_id(request, track_fmu):
    """TwoDofTrack (pythonfmu, then native) at h = 5e-5 s (its default step), lines every
    2 Hz, 1 transient period (0.5 s; slowest pole 280 1/s)."""
    path, _ = track_fmu(request.param, "TwoDofTrack")
    return identify(path, step_size=5e-5, frequency_resolution=2.0, transient_periods=1)


def test_two_dof_fmu_matches_its_closed_form_receptance(two_dof_id):
    """Within 1 % from 20 Hz to 2 kHz (the aliases at h = 5e-5 s are about 0.2 % at 2 kHz
    for a response falling as f^-2; measured max 0.065 %, at 2 kHz) and within 0.05 %
    below 500 Hz (measured 1e-6)."""
    f, h, periodic = two_dof_id
    assert periodic < 1e-10
    err = rel(h, two_dof.receptance(TrackParameters(), f))
    assert err.max() < 0.01
    assert err[f <= 500].max() < 5e-4


def test_two_dof_fmu_vs_analytical_where_the_paper_says_it_is_good(two_dof_id):
    """Model 1 vs the exact discrete-support solution, where Shih et al. (Sec. 3.1.1) call
    the agreement good: the stiffness-controlled region and the two resonances.

    * 20-50 Hz: magnitude within 5 %.  Model 1's static stiffness is K_st of eq. (2),
      an Euler-Bernoulli rail on a continuous Winkler support; the discrete Timoshenko
      track above a sleeper is 4.3 % softer statically (measured: ratio 0.957).
    * first resonance (~59 Hz): peak frequency within 2 Hz, peak magnitude within 5 %;
    * second resonance (~385 Hz): peak frequency within 5 %, magnitude within 15 %
      (measured: 392 vs 381 Hz, -13 %).
    Complex errors are larger (phase differences of 10-25 deg around 100-400 Hz): the
    model is only a fit of the static stiffness."""
    f, h, _ = two_dof_id
    ref = registry.receptance("analytical_discrete", TrackParameters(), f)
    low = f <= 50
    assert np.abs(np.abs(h[low]) / np.abs(ref[low]) - 1).max() < 0.05

    def peak(x, lo, hi):
        sel = np.flatnonzero((f >= lo) & (f <= hi))
        i = sel[find_peaks(np.abs(x[sel]))[0]]
        assert i.size == 1
        return f[i[0]], np.abs(x[i[0]])

    for lo, hi, df_tol, mag_tol in ((30, 90, 2.0, 0.05), (300, 500, 0.05, 0.15)):
        (f1, m1), (f2, m2) = peak(h, lo, hi), peak(ref, lo, hi)
        assert abs(f1 - f2) <= (df_tol if df_tol > 1 else df_tol * f2)
        assert abs(m1 / m2 - 1) < mag_tol


@pytest.mark.parametrize("kind", KINDS)
def test_hold_correction_is_what_makes_h_1e4_usable(track_fmu, kind):
    """At h = 1e-4 s the raw identified response is off by the hold itself (|1 -
    sinc(fh) e^{i pi f h}| ~ 0.6 at 2 kHz); divided by the hold factor it is within the
    alias bound (< 3 % up to 2 kHz, < 0.5 % up to 500 Hz) of the closed form."""
    path, _ = track_fmu(kind, "TwoDofTrack")
    f, h_raw, _ = identify(path, step_size=1e-4, frequency_resolution=5.0, transient_periods=1, correct_hold=False)
    ref = two_dof.receptance(TrackParameters(), f)
    h = h_raw / ident.zero_order_hold_factor(f, 1e-4, "end")
    assert rel(h_raw, ref)[-1] > 0.3
    assert rel(h, ref).max() < 0.03
    assert rel(h, ref)[f <= 500].max() < 5e-3


# ---------------------------------------------------------------------- Model 2
@pytest.mark.parametrize("kind", KINDS)
def test_fe2d_fmu_matches_the_full_fe_model(track_fmu, kind):
    """FE2DTrack with its defaults (the paper's Model 2: 67 sleepers, 8 elements per
    span, free ends) vs the unreduced FE receptance: within 1 % at every line from 20 Hz
    to 2 kHz, the pinned-pinned band included (the reduction target is 1 %;
    h = 2e-5 s keeps aliases below 0.05 %).  Slowest pole of the reduced model ~ -41 1/s:
    4 transient periods (0.8 s) leave < 1e-12 of the transient."""
    path, _ = track_fmu(kind, "FE2DTrack")
    f, h, periodic = identify(path, step_size=2e-5, frequency_resolution=5.0, transient_periods=4)
    assert periodic < 1e-8
    full = registry.receptance("fe2d", TrackParameters(), f)
    assert rel(h, full).max() < 0.01


@pytest.mark.parametrize("kind", KINDS)
def test_fe2d_fmu_matches_the_analytical_discrete_solution(track_fmu, kind):
    """FE2DTrack vs the exact infinite-track solution: within 3 % from 20 Hz to 2 kHz
    outside the pinned-pinned band 890-1030 Hz, with the paper's discretisation for
    "virtually identical" results (12 rail elements per span, Sec. 3.1.1) and absorbing
    ends (a finite free-ended rail adds standing waves the infinite track has not).

    Measured in the frequency domain (complex error, not asserted here), default rail
    element p2: the default 8 elements per span with free ends reach 3.70 % (at 881 Hz, a
    free-end reflection); with absorbing ends and 12 elements per span 0.67 % outside the
    band and 9.8 % inside it, so the 5 % target inside it is not reached with the current
    absorbing-end defaults.  (IIE rail: 3.9 % at 1036 Hz, where its coarser dispersion
    shifts the pinned-pinned resonance; 1.8 % and 11.0 % with absorbing ends.)"""
    options = {"ends": "absorbing", "elements_per_span": 12}
    path, start = track_fmu(kind, "FE2DTrack", options)
    f, h, periodic = identify(path, step_size=2e-5, frequency_resolution=5.0, transient_periods=4,
                              start_values=start)
    assert periodic < 1e-8
    ref = registry.receptance("analytical_discrete", TrackParameters(), f, load_position="sleeper")
    outside = (f < PP_BAND[0]) | (f > PP_BAND[1])
    err = rel(h, ref)
    assert err[outside].max() < 0.03
    # below 500 Hz: FE vs analytical ~0.1 % (frequency domain) plus the reduction's 1 %
    assert err[f <= 500].max() < 0.011
