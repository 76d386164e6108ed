"""The impact study (``trackcore study impact_models``): a fast variant on a small mesh,
the Jenkins P2 formula against its own derivation, and the full study (slow)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from trackcore.studies import impact_models, run_study, study_names
from trackcore.studies.impact_models import jenkins_model_exact, jenkins_p2


def test_study_is_registered():
    assert "impact_models" in study_names()


def test_jenkins_formula_without_damping_is_the_momentum_exchange():
    """Undamped, the formula is the track-spring force of wheel (M_u) and track (M_t)
    moving together on K_t after the joint turns the wheel's vertical velocity by 2a V:
    the pair's common velocity is u = 2a V M_u / (M_u + M_t) (momentum), so the spring
    force amplitude is u sqrt(K_t (M_u + M_t)).  Damping lowers it."""
    for mu, mt, kt in ((600.0, 245.0, 150e6), (900.0, 120.0, 80e6)):
        v, angle = 30.0, 0.01
        u = angle * v * mu / (mu + mt)
        assert jenkins_p2(v, angle, 0.0, mu, mt, kt, 0.0) == pytest.approx(u * math.sqrt(kt * (mu + mt)), rel=1e-12)
        assert jenkins_p2(v, angle, 1e5, mu, mt, kt, 2e4) < 1e5 + u * math.sqrt(kt * (mu + mt))


def test_jenkins_model_exact_against_numerical_integration():
    """The damped single-dof solution (wheel and track mass on K_t, C_t, started with the
    momentum-exchange velocity) against scipy's Runge-Kutta integration of
    (M_u + M_t) y'' + C_t y' + K_t y = 0: peaks of the contact force -M_u y'' and of the
    track force K_t y + C_t y' within 1e-5 (the sampling of the peak).  Undamped, the
    track-force peak is Jenkins' formula."""
    from scipy.integrate import solve_ivp

    mu, mt, kt, ct, v, angle = 600.0, 126.0, 1.08e8, 1.53e5, 27.8, 0.01
    contact, track = jenkins_model_exact(v, angle, 0.0, mu, mt, kt, ct)
    m = mu + mt
    u = angle * v * mu / m
    sol = solve_ivp(lambda t, x: [x[1], -(ct * x[1] + kt * x[0]) / m], (0, 0.03), [0.0, u], method="DOP853",
                    rtol=1e-12, atol=1e-15, dense_output=True)
    t = np.linspace(0, 0.03, 300001)
    y, yd = sol.sol(t)
    ydd = -(ct * yd + kt * y) / m
    assert contact == pytest.approx(np.max(-mu * ydd), rel=1e-5)
    assert track == pytest.approx(np.max(kt * y + ct * yd), rel=1e-5)
    undamped = jenkins_model_exact(v, angle, 0.0, mu, mt, kt, 0.0)
    assert undamped[1] == pytest.approx(jenkins_p2(v, angle, 0.0, mu, mt, kt, 0.0), rel=1e-8)
    assert undamped[0] == pytest.approx(undamped[1] * mu / m, rel=1e-8)


def test_fast_variant_on_a_small_mesh():
    """Models 1 and 2 on a 9-sleeper mesh at 20 and 60 km/h: finite results, static load
    exceeded, and the flat's loss of contact where a rigid wheel on a rigid rail loses it:
    not at 20 km/h, at 60 km/h, either side of the speed sqrt(W R / m_w) = 31.5 km/h at
    which the centre's path about the flat's first edge (radius R) needs more downward
    acceleration, v^2 / R, than the static load gives the wheel, W / m_w (closed form)."""
    res = impact_models.compute(models={"two_dof": "M1", "fe2d": "M2"}, speeds_kmh=(20.0, 60.0),
                                options=dict(n_sleepers=9, elements_per_span=4), include_model5=False,
                                f_max=3000.0)
    v_c = 3.6 * math.sqrt(1e5 * 0.46 / 600.0)
    assert 20.0 < v_c < 60.0
    for (case, label), peak in res.peak.items():
        assert np.all(np.isfinite(peak)) and np.all(peak > 1e5)
        if case == "flat":
            loss = res.loss[(case, label)]
            assert loss[0] == 0.0 and loss[1] > 0.0
    assert ("flat_profile", "M2") in res.peak
    text = impact_models.markdown(res)
    assert text.startswith("# ") and "Jenkins" in text


@pytest.mark.slow
def test_full_study_writes_its_files(tmp_path):
    """The whole study (Models 1-5, 12 speeds; a few minutes on an empty cache): CSV,
    two PNGs and the Markdown; every force finite and above the static load."""
    out = run_study("impact_models", tmp_path)
    names = {p.name for p in out.files}
    assert {"impact_models.csv", "impact_models.png", "impact_models_histories.png", "impact_models.md"} <= names
    assert (tmp_path / "impact_models.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = out.data
    assert len(res.peak) == 4 * 2 + 1 + 2 * 2
    for peak in res.peak.values():
        assert np.all(np.isfinite(peak)) and np.all(peak > 1e5)
