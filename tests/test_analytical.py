"""Analytical receptances: the references every model is compared with.

Independent references used here:
* the truncated support-reaction sum (free-rail Green's function + 2N+1 supports, a
  Toeplitz solve) for the exact Floquet solution of the discretely supported rail;
* a numerical Fourier-wavenumber integral, built in this file, for the closed-form
  continuous-support receptance;
* K_st of eq. (2) (Euler-Bernoulli rail on a Winkler layer) for the static limit;
* the continuous model as the limit of the discrete one when the supports get dense;
* periodic-structure facts: lossless stop bands carry no power (Im H = 0), pass bands do.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from trackcore import analytical as an
from trackcore.parameters import TrackParameters


def rel(h, ref):
    return np.abs(np.asarray(h) - ref) / np.abs(ref)


PP = an.pinned_pinned_frequency(TrackParameters())          # 942.31 Hz


# ----------------------------------------------------------------------------- Floquet vs truncated

@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_floquet_equals_truncated_sum_with_rail_loss(load_position):
    """Reference: discrete_receptance_truncated (N = 200 supports each side), an independent
    superposition method.  With a rail loss factor of 0.05 every wave decays over a few
    bays, so the truncated sum is converged far below round-off of the comparison; both
    methods are exact, so they must agree to 1e-8 (measured ~1e-13) at 10 Hz - 3 kHz,
    pinned-pinned frequency included.  (The issue's requirement is 0.1 %.)"""
    p = TrackParameters(rail_loss_factor=0.05)
    f = np.sort(np.concatenate([np.geomspace(10, 3000, 60), [PP, 938.2, 950.8]]))
    h = an.discrete_receptance(p, f, load_position)
    t = an.discrete_receptance_truncated(p, f, load_position, n_supports_each_side=200)
    assert rel(h, t).max() < 1e-8


@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
@pytest.mark.slow
def test_floquet_equals_truncated_sum_undamped_rail(load_position):
    """Reference: the truncated sum for the Table 1 track (undamped rail, damped pads and
    ballast).  Near the pinned-pinned frequency the supports hardly move, so waves hardly
    decay (0.009 dB/m at 942.3 Hz) and the sum needs thousands of supports: its error at
    942.0 Hz falls as N grows from 100 to 3200, and with N = 3200 it agrees with the Floquet
    result to 0.1 % at every frequency here, 930-945 Hz included (measured < 1e-9)."""
    p = TrackParameters()
    f = np.array([10, 50, 100, 200, 400, 600, 800, 900, 930, 938.2, 940, 942.0, 943.0, 945, 950.8,
                  963.5, 1000, 1500, 2000, 3000])
    h = an.discrete_receptance(p, f, load_position)
    i_near = int(np.argmin(abs(f - 942.0)))
    band = (f > 850) & (f < 1100)
    errors = {n: rel(an.discrete_receptance_truncated(p, f, load_position, n_supports_each_side=n), h)
              for n in (100, 800)}
    errors[3200] = np.zeros_like(f)   # the O(N^2) long sum only where it is needed
    errors[3200][band] = rel(an.discrete_receptance_truncated(p, f[band], load_position, 3200), h[band])
    assert errors[100][i_near] > errors[800][i_near] > errors[3200][i_near]
    assert errors[100][i_near] > 1e-3           # the short sum is genuinely unconverged there
    assert errors[3200][band].max() < 1e-3
    # away from the pinned-pinned band a modest sum is already converged (waves decay fast)
    assert errors[100][~band].max() < 1e-6 and errors[800][~band].max() < 1e-6


@pytest.mark.slow
def test_truncated_sum_at_the_pinned_pinned_frequency():
    """Exactly at the pinned-pinned frequency (load above a sleeper) the bay's Floquet pair
    is degenerate and the truncated sum converges only like 1/N: its error halves from
    N = 1600 to 3200 to 6400 (measured 3.8e-3, 1.9e-3, 9.6e-4), is below 0.1 % at N = 6400, and
    the Richardson extrapolation 2 H(6400) - H(3200) meets the Floquet value to 1e-5
    (measured 1e-6)."""
    p = TrackParameters()
    h = an.discrete_receptance(p, [PP])[0]
    t = {n: an.discrete_receptance_truncated(p, [PP], n_supports_each_side=n)[0] for n in (1600, 3200, 6400)}
    e = {n: abs(v - h) / abs(h) for n, v in t.items()}
    assert 1.7 < e[1600] / e[3200] < 2.3 and 1.7 < e[3200] / e[6400] < 2.3
    assert e[6400] < 1e-3
    assert abs(2 * t[6400] - t[3200] - h) / abs(h) < 1e-5


def test_midspan_receptance_diverges_at_pinned_pinned_frequency():
    """Physics of the Table 1 track (undamped rail): the pinned-pinned wave does not move the
    supports, so nothing damps it, and at the band edge its group velocity is zero, so the
    mid-span receptance has the 1-D band-edge singularity |H| ~ |f - f_pp|^(-1/2) on both
    sides (x10 for x1/100 in distance), while above a sleeper (a node of that wave) it stays
    finite.  Checked on 1e-3 .. 1e-1 Hz from f_pp: the slope of log|H| is -1/2 within 0.02."""
    p = TrackParameters()
    d = np.array([1e-3, 1e-2, 1e-1])
    for side in (-1, 1):
        hm = np.abs(an.discrete_receptance(p, PP + side * d, "midspan"))
        slope = np.diff(np.log(hm)) / np.diff(np.log(d))
        assert np.all(abs(slope + 0.5) < 0.02), slope
        hs = np.abs(an.discrete_receptance(p, PP + side * d, "sleeper"))
        assert hs.max() < 1.1 * hs.min()


# ----------------------------------------------------------------------------- continuous model

def _fourier_receptance(p: TrackParameters, f_hz: float) -> complex:
    """Point receptance of the Timoshenko rail on the continuous two-layer support by the
    wavenumber integral w(0) = (1/pi) int_0^inf dk / D(k), with (w ~ e^{ikx}, e^{i omega t})
    D(k) = s_f - rho A w^2 + kGA k^2 (EI k^2 - rho I w^2) / (EI k^2 + kGA - rho I w^2),
    s_f = pad in series with (ballast - w^2 sleeper mass), all per unit length (Table 2)."""
    w = 2 * np.pi * f_hz
    eta = p.rail_loss_factor
    ei, ga = p.rail_bending_stiffness * (1 + 1j * eta), p.rail_shear_stiffness * (1 + 1j * eta)
    ra, ri, ls = p.rail_mass_per_length, p.rail_density * p.rail_second_moment, p.sleeper_spacing
    zp = p.railpad.dynamic_stiffness(w) / ls
    zb = p.ballast.dynamic_stiffness(w) / ls - w**2 * p.sleeper_mass / (2 * ls)
    sf = zp * zb / (zp + zb)

    def g(k):
        return 1.0 / (sf - ra * w**2 + ga * k**2 * (ei * k**2 - ri * w**2) / (ei * k**2 + ga - ri * w**2))

    kk = np.linspace(0, 60, 60001)
    k_peak = kk[np.argmax(np.abs(g(kk)))]           # split the range at the (damped) wave pole
    pts = [k_peak * s for s in (0.95, 0.99, 1.0, 1.01, 1.05) if 0 < k_peak * s < 60]
    total = 0j
    for part in (np.real, np.imag):
        v = quad(lambda k: part(g(k)), 0, 60, points=pts or None, limit=1000, epsabs=0, epsrel=1e-11)[0]
        v += quad(lambda k: part(g(k)), 60, np.inf, limit=500, epsabs=0, epsrel=1e-11)[0]
        total += v if part is np.real else 1j * v
    return total / np.pi


@pytest.mark.parametrize("rail_loss", [0.0, 0.05])
def test_continuous_equals_wavenumber_integral(rail_loss):
    """Reference: numerical wavenumber (Fourier) integral, independent of the closed-form
    residue sum.  Quadrature to 1e-11 relative; agreement required 1e-8 (measured ~1e-15)."""
    p = TrackParameters(rail_loss_factor=rail_loss)
    f = [1e-3, 10, 100, 400, 900, 2000, 3000]
    h = an.continuous_receptance(p, f)
    ref = np.array([_fourier_receptance(p, x) for x in f])
    assert rel(h, ref).max() < 1e-8


def test_continuous_static_limit_is_K_st():
    """Reference: eq. (2), K_st = 2 sqrt(2) EI^(1/4) k_s^(3/4), the static point stiffness of an
    Euler-Bernoulli rail on a Winkler layer k_s.  Taking kappa -> 1e6 (shear flexibility
    ~1e-8 of the bending) and f = 0.01 Hz (inertia (omega/omega_1)^2 ~ 1e-8), 1/H must equal
    K_st: real part to 1e-6; the imaginary part is the dashpots' omega c / k ~ 6e-5, so |H K_st - 1|
    < 1e-4.  With the Table 1 kappa = 0.4 the Timoshenko rail is softer than K_st (shear)."""
    p = TrackParameters()
    eb = p.replace(rail_shear_coefficient=1e6)
    h = an.continuous_receptance(eb, [0.01])[0]
    assert abs(h.real * p.static_track_stiffness - 1) < 1e-6
    assert abs(h * p.static_track_stiffness - 1) < 1e-4
    assert abs(an.continuous_receptance(eb, [0.01])[0]) == pytest.approx(
        abs(an.continuous_receptance(eb.replace(rail_density=1.0), [0.01])[0]), rel=1e-6)
    h_timo = an.continuous_receptance(p, [0.01])[0]
    assert 1.03 < h_timo.real * p.static_track_stiffness < 1.10      # 6.5 % softer (shear)


def _scaled_spacing(p: TrackParameters, div: int) -> TrackParameters:
    """Sleepers div times denser with the per-length support held (k, c and mass / div)."""
    return p.replace(sleeper_spacing=p.sleeper_spacing / div,
                     railpad_stiffness=p.railpad_stiffness / div, railpad_damping=p.railpad.damping / div,
                     ballast_stiffness=p.ballast_stiffness / div, ballast_damping=p.ballast.damping / div,
                     sleeper_mass=p.sleeper_mass / div)


@pytest.mark.parametrize("load_position", ["sleeper", "midspan"])
def test_discrete_tends_to_continuous_for_dense_supports(load_position):
    """Reference: the continuous model is the dense-support limit of the discrete one (same
    per-length support).  Smearing the supports is a second-order (midpoint-type)
    approximation, error ~ (k L_s)^2: at L_s/8 (pinned-pinned frequency ~60 kHz) the two
    agree within 0.5 % from 10 Hz to 3 kHz (measured 0.28 %), at L_s/16 within 0.15 %
    (measured 0.067 %), the ratio being ~4.  At the real L_s they differ by up to ~90 %."""
    p = TrackParameters()
    f = np.geomspace(10, 3000, 80)
    c = an.continuous_receptance(p, f)
    e = {div: rel(an.discrete_receptance(_scaled_spacing(p, div), f, load_position), c).max()
         for div in (1, 8, 16)}
    assert e[8] < 5e-3 and e[16] < 1.5e-3
    assert 3.0 < e[8] / e[16] < 5.0
    assert e[1] > 0.5


# ----------------------------------------------------------------------------- passivity, no damping

CASES = {
    "table1": {},
    "undamped": dict(railpad_damping=0.0, ballast_damping=0.0),
    "loss_factors": dict(railpad_loss_factor=0.2, ballast_loss_factor=1.0, rail_loss_factor=0.01),
    "soft_pad": dict(railpad_stiffness=65e6),
    "stiff_pad": dict(railpad_stiffness=585e6),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.slow
def test_passivity_of_analytical_models(case):
    """A passive driving-point receptance has Im(H) <= 0 (power flows in), phase in
    [-180, 0] deg.  Tolerance 1e-12 |H| (round-off of a real-valued result)."""
    p = TrackParameters(**CASES[case])
    f = np.geomspace(1, 3000, 300)
    for h in (an.continuous_receptance(p, f), an.discrete_receptance(p, f, "sleeper"),
              an.discrete_receptance(p, f, "midspan")):
        assert np.all(np.isfinite(h))
        assert np.all(h.imag <= 1e-12 * np.abs(h))


def test_fully_undamped_track_power_flow_branch():
    """railpad_damping = ballast_damping = 0, no loss factor: no wave decays, and the
    Floquet split relies on the direction of power flow.  Checks: finite and passive;
    lossless stop bands give a purely reactive receptance (|Im H| < 1e-10 |H|: at 20 Hz
    below the first cut-on, and at 963.5 Hz in the stop band above the pinned-pinned
    frequency) and pass bands a radiating one (Im H < -0.5 |H| at 100 and 2000 Hz); and the
    result is the limit of the damped one: with a rail loss factor eta the difference is
    linear in eta (ratio ~10 from eta = 1e-4 to 1e-5) and below 1e-3 at eta = 1e-5."""
    p = TrackParameters(railpad_damping=0.0, ballast_damping=0.0)
    for lp in ("sleeper", "midspan"):
        f = np.array([20.0, 100.0, 963.5, 2000.0])
        h = an.discrete_receptance(p, f, lp)
        assert np.all(np.isfinite(h))
        assert abs(h[0].imag) < 1e-10 * abs(h[0]) and abs(h[2].imag) < 1e-10 * abs(h[2])
        assert h[1].imag < -0.5 * abs(h[1]) and h[3].imag < -0.5 * abs(h[3])
    f = np.geomspace(10, 3000, 60)
    h0 = an.discrete_receptance(p, f)
    e4 = rel(an.discrete_receptance(p.replace(rail_loss_factor=1e-4), f), h0)
    e5 = rel(an.discrete_receptance(p.replace(rail_loss_factor=1e-5), f), h0)
    assert e5.max() < 1e-3
    assert 5 < e4.max() / e5.max() < 20
    hc = an.continuous_receptance(p, f)
    assert np.all(np.isfinite(hc)) and np.all(hc.imag <= 1e-12 * np.abs(hc))


# ----------------------------------------------------------------------------- other facts

def test_pinned_pinned_frequency():
    """Reference: the simply supported Timoshenko span L_s, w = sin(pi x / L_s):
    (kGA k^2 - rho A W)(EI k^2 + kGA - rho I W) = (kGA k)^2, W = omega^2, smaller root
    (942.309 Hz for Table 1; the Euler-Bernoulli value would be 1217 Hz).  Also for a short,
    deep span (L_s = 0.1625 m), where the bending root lies far below the Euler-Bernoulli one."""
    for ls in (0.65, 0.1625, 1.0):
        p = TrackParameters(sleeper_spacing=ls)
        k = np.pi / ls
        ei, ga, ra, ri = (p.rail_bending_stiffness, p.rail_shear_stiffness, p.rail_mass_per_length,
                          p.rail_density * p.rail_second_moment)
        w2 = np.sort(np.roots([ra * ri, -(ra * (ei * k**2 + ga) + ri * ga * k**2), ga * ei * k**4]).real)[0]
        assert an.pinned_pinned_frequency(p) == pytest.approx(np.sqrt(w2) / (2 * np.pi), rel=1e-10)
    assert PP == pytest.approx(942.309, abs=1e-3)
    eb = (np.pi / 0.65) ** 2 * np.sqrt(TrackParameters().rail_bending_stiffness / 59.8955) / (2 * np.pi)
    assert eb == pytest.approx(1217, abs=1)


def test_support_dynamic_stiffness_closed_form():
    """Pad in series with (ballast - w^2 M_s/2), by hand at 0 Hz limit and at 100 Hz."""
    p = TrackParameters()
    assert an.support_dynamic_stiffness(p, 1e-9).real == pytest.approx(195e6 * 65e6 / 260e6, rel=1e-12)
    w = 2 * np.pi * 100
    zp = 195e6 + 1j * w * 17.44e3
    zs = 65e6 + 1j * w * 114.5e3 - w**2 * 162.5
    assert an.support_dynamic_stiffness(p, w) == pytest.approx(zp * zs / (zp + zs), rel=1e-13)


def test_bad_arguments():
    """Frequencies must be finite and > 0; the load position must be known."""
    p = TrackParameters()
    for bad in ([0.0], [-1.0], [np.nan], [np.inf]):
        with pytest.raises(ValueError):
            an.discrete_receptance(p, bad)
        with pytest.raises(ValueError):
            an.continuous_receptance(p, bad)
    with pytest.raises(ValueError, match="load_position"):
        an.discrete_receptance(p, [100.0], "middle")
    with pytest.raises(ValueError, match="load_position"):
        an.discrete_receptance_truncated(p, [100.0], "middle")
