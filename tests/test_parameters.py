"""TrackParameters: Table 1 defaults, validation, derived quantities (eqs. 1-3) and the
Table 2 transformation.

References: the paper's Table 1 and Table 2 and eqs. (1)-(3) (Shih et al., ICSV24 2017), with the derived values worked out by hand (decimal arithmetic,
30 digits) and written here as literals.
"""
from __future__ import annotations

import dataclasses
import math

import pytest

from trackcore.parameters import ParameterError, SpringDashpot, TrackParameters, table2_inputs

# ----------------------------------------------------------------------------- Table 1

TABLE1 = {  # name: value [SI], copied from the paper's Table 1
    "rail_density": 7850.0,
    "rail_youngs_modulus": 2.1e11,
    "rail_area": 0.00763,
    "rail_second_moment": 3.055e-5,
    "rail_shear_coefficient": 0.4,
    "railpad_stiffness": 195e6,
    "sleeper_mass": 325.0,
    "sleeper_spacing": 0.65,
    "ballast_stiffness": 65e6,
}


def test_defaults_equal_table1(table1):
    """Reference: paper Table 1 (values typed from the table).  Exact equality: the
    defaults are the same decimal literals."""
    for name, value in TABLE1.items():
        assert getattr(table1, name) == value, name
    assert table1.railpad == SpringDashpot(195e6, 17.44e3, 0.0)
    assert table1.ballast == SpringDashpot(65e6, 114.5e3, 0.0)
    assert table1.rail_loss_factor == 0.0
    assert table1.is_viscous


def test_shear_modulus_is_E_over_2_6(table1):
    """Poisson ratio 0.3 (not in Table 1) gives G = E / 2.6; relative 1e-15 (round-off)."""
    assert table1.rail_poisson_ratio == 0.3
    assert table1.rail_shear_modulus == pytest.approx(2.1e11 / 2.6, rel=1e-15)
    assert table1.rail_shear_stiffness == pytest.approx(0.4 * 2.1e11 / 2.6 * 0.00763, rel=1e-15)


def test_keyword_only_frozen_and_replace(table1):
    """The object is keyword-only, immutable, and ``replace`` validates again."""
    with pytest.raises(TypeError):
        TrackParameters(7850.0)  # noqa
    with pytest.raises(dataclasses.FrozenInstanceError):
        table1.rail_area = 1.0
    q = table1.replace(railpad_stiffness=585e6)
    assert q.railpad_stiffness == 585e6 and table1.railpad_stiffness == 195e6
    with pytest.raises(ParameterError, match="rail_aera"):
        table1.replace(rail_aera=1.0)
    with pytest.raises(ParameterError, match="railpad_stiffness"):
        table1.replace(railpad_stiffness=-1.0)


# ----------------------------------------------------------------------------- validation

POSITIVE = ["rail_density", "rail_youngs_modulus", "rail_area", "rail_second_moment",
            "rail_shear_coefficient", "railpad_stiffness", "sleeper_mass", "sleeper_spacing",
            "ballast_stiffness"]
NONNEGATIVE = ["railpad_damping", "ballast_damping", "railpad_loss_factor", "ballast_loss_factor",
               "rail_loss_factor"]


def _names_value(message: str, value) -> bool:
    candidates = {repr(value), str(value)}
    try:
        candidates |= {repr(float(value)), str(float(value))}
    except (TypeError, ValueError):
        pass
    return any(c in message for c in candidates)


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0, 0.0, -1.0, -325, float("nan"), float("inf"), float("-inf"),
                                   "abc", None, True, [1.0], 1 + 2j])
def test_invalid_positive_parameter_raises_naming_it(name, value):
    """Zero/negative stiffness, mass, spacing, area; NaN, inf, strings, None, bools, lists
    and complex numbers all raise ParameterError naming the parameter and the value."""
    with pytest.raises(ParameterError) as err:
        TrackParameters(**{name: value})
    msg = str(err.value)
    assert name in msg
    assert _names_value(msg, value), msg


@pytest.mark.parametrize("name", NONNEGATIVE)
@pytest.mark.parametrize("value", [-1e-9, -17.44e3, float("nan"), float("inf"), "0.1x"])
def test_invalid_damping_raises_naming_it(name, value):
    """Negative or non-finite damping / loss factors raise ParameterError naming them."""
    with pytest.raises(ParameterError) as err:
        TrackParameters(**{name: value})
    assert name in str(err.value)
    assert _names_value(str(err.value), value), str(err.value)


@pytest.mark.parametrize("value", [0.5, 0.7, -1.0, float("nan")])
def test_invalid_poisson_ratio(value):
    """A Poisson ratio outside (-1, 0.5) is rejected with its name and value."""
    with pytest.raises(ParameterError) as err:
        TrackParameters(rail_poisson_ratio=value)
    assert "rail_poisson_ratio" in str(err.value) and _names_value(str(err.value), value)


def test_valid_edge_values_accepted():
    """Zero damping is physical (an undamped layer); numeric strings and ints are converted."""
    p = TrackParameters(railpad_damping=0, ballast_damping=0.0, rail_area="0.00763", sleeper_mass=325)
    assert p.railpad.damping == 0.0 and p.ballast.damping == 0.0
    assert p.rail_area == 0.00763 and isinstance(p.sleeper_mass, float)


@pytest.mark.parametrize("layer", ["railpad", "ballast"])
def test_both_dashpot_and_loss_factor_is_an_error(layer):
    """Giving a layer both a viscous dashpot and a loss factor is ambiguous: ParameterError
    naming both parameters."""
    with pytest.raises(ParameterError) as err:
        TrackParameters(**{f"{layer}_damping": 1e4, f"{layer}_loss_factor": 0.1})
    assert f"{layer}_damping" in str(err.value) and f"{layer}_loss_factor" in str(err.value)


def test_loss_factor_replaces_default_dashpot():
    """Setting a loss factor sets that layer's dashpot to 0 (not Table 1's value); the other
    layer keeps its Table 1 dashpot."""
    p = TrackParameters(railpad_loss_factor=0.25)
    assert p.railpad == SpringDashpot(195e6, 0.0, 0.25)
    assert p.ballast == SpringDashpot(65e6, 114.5e3, 0.0)
    q = TrackParameters(ballast_loss_factor=1.0)
    assert q.ballast == SpringDashpot(65e6, 0.0, 1.0) and q.railpad.damping == 17.44e3
    assert not p.is_viscous and not TrackParameters(rail_loss_factor=0.01).is_viscous


def test_require_viscous_names_the_loss_factor():
    """Time-domain work refuses hysteretic damping, naming the parameter."""
    TrackParameters().require_viscous()
    for name in ("railpad_loss_factor", "ballast_loss_factor", "rail_loss_factor"):
        with pytest.raises(ParameterError, match=name):
            TrackParameters(**{name: 0.1}).require_viscous()


def test_spring_dashpot_dynamic_stiffness():
    """k(1 + i eta) + i omega c (e^{i omega t}); by hand at omega = 100 rad/s."""
    sd = SpringDashpot(2.0e6, 1.0e3, 0.1)
    assert sd.dynamic_stiffness(100.0) == pytest.approx(2.0e6 + 1j * (0.2e6 + 1.0e5), rel=1e-15)
    assert sd.scaled(2.0) == SpringDashpot(4.0e6, 2.0e3, 0.1)


# ----------------------------------------------------------------------------- eqs. 1-3

def test_derived_quantities_eqs_1_2(table1):
    """Hand-computed (30-digit decimal) from Table 1 with eqs. (1)-(2):
    EI = 2.1e11 * 3.055e-5 = 6.4155e6 N m^2;
    k_s = k_p k_b / (L_s (k_p + k_b)) = 195e6 * 65e6 / (0.65 * 260e6) = 7.5e7 N/m^2;
    K_st = 2 sqrt(2) EI^(1/4) k_s^(3/4) = 114 722 490.997 N/m;  L_eff = K_st / k_s = 1.529 633 213 m;
    m'_r = 7850 * 0.00763 = 59.8955 kg/m.  Tolerance 1e-12 relative (double round-off)."""
    assert table1.rail_bending_stiffness == pytest.approx(6.4155e6, rel=1e-12)
    assert table1.support_stiffness_per_length == pytest.approx(7.5e7, rel=1e-12)
    assert table1.static_track_stiffness == pytest.approx(114722490.997363, rel=1e-12)
    assert table1.effective_length == pytest.approx(1.52963321329818, rel=1e-12)
    assert table1.rail_mass_per_length == pytest.approx(59.8955, rel=1e-12)


def test_ballast_youngs_modulus_eq_3(table1):
    """Eq. (3) by hand: E_b = 2 k_b h_b / ((L_sw + c)(w_b1 + w_b2))
    = 2 * 65e6 * 0.3 / ((0.25 + 0.4) * 2.9) = 20 689 655.17 Pa for c = 0.4 m (default),
    and 53 793 103.45 Pa for c = 0.  Relative 1e-12."""
    assert table1.ballast_youngs_modulus() == pytest.approx(20689655.1724138, rel=1e-12)
    assert table1.ballast_youngs_modulus(0.0) == pytest.approx(53793103.4482759, rel=1e-12)
    assert table1.replace(ballast_correction_factor=0.0).ballast_youngs_modulus() == pytest.approx(
        53793103.4482759, rel=1e-12)
    with pytest.raises(ParameterError, match="ballast_correction_factor"):
        table1.ballast_youngs_modulus(-0.1)


# ----------------------------------------------------------------------------- Table 2

def test_table2_rows(table1):
    """Each row of the paper's Table 2 (and its note: damping transforms like stiffness),
    evaluated by hand from Table 1.  The 2-dof sleeper mass is the half-sleeper reading
    (M_s/2) L_eff / L_s (documented deviation from the printed M_s L_eff / L_s; the evidence
    is the first resonance, tested in test_models_1_2).  Relative 1e-12."""
    p = table1
    Ls, Leff, kp, kb, cp, cb, Ms = 0.65, 1.52963321329818, 195e6, 65e6, 17.44e3, 114.5e3, 325.0
    approx = lambda v: pytest.approx(v, rel=1e-12)  # noqa: E731

    a = table2_inputs(p, "analytical")
    assert a.rail_mass == approx(59.8955)
    assert a.railpad.stiffness == approx(kp / Ls) and a.railpad.damping == approx(cp / Ls)
    assert a.ballast.stiffness == approx(kb / Ls) and a.ballast.damping == approx(cb / Ls)
    assert a.sleeper_mass == approx(Ms / (2 * Ls))

    m1 = table2_inputs(p, "two_dof")
    assert m1.rail_mass == approx(59.8955 * Leff)
    assert m1.railpad.stiffness == approx(kp * Leff / Ls) and m1.railpad.damping == approx(cp * Leff / Ls)
    assert m1.ballast.stiffness == approx(kb * Leff / Ls) and m1.ballast.damping == approx(cb * Leff / Ls)
    assert m1.sleeper_mass == approx(0.5 * Ms * Leff / Ls)

    m2 = table2_inputs(p, "fe2d")
    assert (m2.railpad, m2.ballast) == ((kp, cp, 0.0), (kb, cb, 0.0))
    assert m2.sleeper_mass == Ms / 2 and m2.rail_mass == approx(59.8955)

    m3 = table2_inputs(p, "fe3d_rigid_sleeper")
    assert (m3.railpad, m3.ballast, m3.sleeper_mass) == ((kp, cp, 0.0), (kb, cb, 0.0), Ms)

    m4 = table2_inputs(p, "fe3d_flexible_sleeper", n_ballast_springs=14)
    assert m4.ballast.stiffness == approx(2 * kb / 14) and m4.ballast.damping == approx(2 * cb / 14)
    assert m4.sleeper_mass == approx(Ms / 2.6) and m4.railpad.stiffness == kp

    m5 = table2_inputs(p, "fe3d_ballast")
    assert m5.ballast is None and m5.ballast_youngs_modulus == approx(20689655.1724138)
    assert m5.sleeper_mass == approx(Ms / 2.6)


def test_table2_loss_factor_unscaled():
    """A loss factor is dimensionless: Table 2 scales k and c but never eta."""
    p = TrackParameters(railpad_loss_factor=0.2, ballast_loss_factor=1.0)
    for model in ("analytical", "two_dof", "fe2d"):
        t = table2_inputs(p, model)
        assert t.railpad.loss_factor == 0.2 and t.ballast.loss_factor == 1.0


def test_table2_bad_inputs(table1):
    """Unknown model or a bad spring count raise ParameterError naming them."""
    with pytest.raises(ParameterError, match="model_9"):
        table2_inputs(table1, "model_9")
    with pytest.raises(ParameterError, match="n_ballast_springs"):
        table2_inputs(table1, "fe3d_flexible_sleeper", n_ballast_springs=1)


# ----------------------------------------------------------------------------- damping ratio

def _zeta(c, k, m):
    """Damping ratio of a single mass m on a spring k with dashpot c."""
    return c / (2.0 * math.sqrt(k * m))


@pytest.mark.parametrize("layer,new", [("railpad", 65e6), ("railpad", 585e6),
                                       ("ballast", 32.5e6), ("ballast", 130e6)])
def test_with_same_damping_ratio(table1, layer, new):
    """Reference: zeta = c / (2 sqrt(k m)) of a mass on that spring-dashpot (the paper's
    Figs. 7-8 keep the damping ratio while changing k_p or k_b).  For any mass m the ratio
    is unchanged; relative 1e-12."""
    q = table1.with_same_damping_ratio(**{f"{layer}_stiffness": new})
    old, cur = getattr(table1, layer), getattr(q, layer)
    assert cur.stiffness == new
    for m in (10.0, 162.5, 1000.0):
        assert _zeta(cur.damping, cur.stiffness, m) == pytest.approx(_zeta(old.damping, old.stiffness, m), rel=1e-12)
    other = "ballast" if layer == "railpad" else "railpad"
    assert getattr(q, other) == getattr(table1, other)


def test_with_same_damping_ratio_keeps_loss_factor():
    """With a loss factor (already a damping ratio, eta = 2 zeta at resonance) only k changes."""
    p = TrackParameters(railpad_loss_factor=0.2)
    q = p.with_same_damping_ratio(railpad_stiffness=585e6)
    assert q.railpad == SpringDashpot(585e6, 0.0, 0.2)
    with pytest.raises(ParameterError, match="ballast_stiffness"):
        p.with_same_damping_ratio(ballast_stiffness=0.0)
