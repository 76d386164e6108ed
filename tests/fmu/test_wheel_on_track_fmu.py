"""The wheel-on-track FMUs (wheel, Hertz contact, irregularity and track inside), through fmpy.

References, each named in its test: the static equilibrium in closed form (contact force
= the static load); the library's monolithic solution (``simulate_impact``: the same
wheel, contact, irregularity and reduced track stepped by the interaction library in
one loop, with the primary suspension inside it for the quarter car); the FMU's own
uninterrupted trajectory for rollback.  Failure paths run in child processes.

The quarter-car co-simulation is written here: a sprung mass on a primary suspension,
integrated outside the FMU (exact for the wheel motion linear over each communication
step), coupled to the FMU through the suspension force only.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu_children import (
    bad_start_value,
    fmus_in_one_process,
    hostile_sequence,
    non_finite_force,
)
from fmu_helpers import assert_fmutool_check_passes, run_in_child

from trackcore.fmu_host import FmuSession
from trackcore.interaction import Vehicle, WheelFlat, simulate_impact
from trackcore.interaction.vehicle import BOUNDS as VEHICLE_BOUNDS
from trackcore.parameters import PARAMETERS

FMI_OK, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 2, 3, 4
W = 1.0e5                      # static wheel load [N] (the FMUs' default)
SPEED = 100 / 3.6              # [m/s]
FLAT = WheelFlat(0.05)         # the FMUs' default built-in irregularity: a 50 mm flat at 0.05 m

#: Quarter car of a freight wagon, per wheel: 22.5 t axle load less the wheelset gives a
#: sprung share of 9600 kg on a 600 kg half wheelset (W = 100 kN); primary suspension
#: 1.2 MN/m and 20 kN s/m (equivalent viscous damping of a freight bogie's axle box, sprung
#: mode 1.8 Hz, 16 % of critical damping).
SPRUNG_MASS, PRIMARY_STIFFNESS, PRIMARY_DAMPING = 9600.0, 1.2e6, 2.0e4


def _sprung_mass_step(h):
    """(Phi, G0, G1) of the sprung mass x = (z_s, v_s) [m, m/s] over a step h [s] for
    inputs u = (z_w, v_w, W) linear over the step: m_s z_s'' = W - k_1 (z_s - z_w) -
    c_1 (v_s - v_w); x_{k+1} = Phi x_k + G0 u_k + G1 (u_{k+1} - u_k) (augmented
    matrix exponential, exact for that input)."""
    m, k, c = SPRUNG_MASS, PRIMARY_STIFFNESS, PRIMARY_DAMPING
    a = np.array([[0.0, 1.0], [-k / m, -c / m]])
    b = np.array([[0.0, 0.0, 0.0], [k / m, c / m, 1.0 / m]])
    big = np.zeros((8, 8))
    big[:2, :2], big[:2, 2:5], big[2:5, 5:8] = a * h, b * h, np.eye(3)
    e = sla.expm(big)
    return e[:2, :2], e[:2, 2:5], e[:2, 5:8]


def quarter_car_cosimulation(fmu_path, h: float, duration: float, start_values=None) -> dict:
    """fmpy co-simulation of the quarter car on a wheel-on-track FMU at communication step
    h [s], one sprung mass per wheel (a wheelset: left and right, as the library's
    vehicle).  Gauss-Seidel: the suspension force from the outputs at t_k, held over the
    step by the FMU; then the sprung mass over the step with the FMU's new wheel motion.
    Returns the peak contact force over the run and wheels (``contact_force_max``) [N]."""
    phi, g0, g1 = _sprung_mass_step(h)
    with FmuSession(fmu_path) as s:
        s.initialise(start_values)
        sides = [n[len("vehicle_force"):] for n in s.vr if n.startswith("vehicle_force")]
        vr_in = [s.vr["vehicle_force" + side] for side in sides]
        vr_out = [[s.vr[n + side] for n in ("contact_force_max", "wheel_displacement", "wheel_velocity")]
                  for side in sides]
        wheel = [s.fmu.getReal(vr[1:]) for vr in vr_out]                       # (z_w, v_w) per wheel
        x = [np.array([zw + W / PRIMARY_STIFFNESS, 0.0]) for zw, _ in wheel]  # at rest, spring carrying W
        peak = 0.0
        for k in range(round(duration / h)):
            force = [PRIMARY_STIFFNESS * (xs[0] - zw) + PRIMARY_DAMPING * (xs[1] - vw) for xs, (zw, vw) in zip(x, wheel)]
            s.fmu.setReal(vr_in, force)
            s.fmu.doStep(k * h, h)
            for i, vr in enumerate(vr_out):
                f_max, zw1, vw1 = s.fmu.getReal(vr)
                u0, u1 = np.array([*wheel[i], W]), np.array([zw1, vw1, W])
                x[i] = phi @ x[i] + g0 @ u0 + g1 @ (u1 - u0)
                wheel[i] = (zw1, vw1)
                peak = max(peak, f_max)
    return dict(peak=peak)


def _monolithic_quarter_car(model, **kw):
    vehicle = Vehicle(primary_stiffness=PRIMARY_STIFFNESS, primary_damping=PRIMARY_DAMPING, sprung_mass=SPRUNG_MASS)
    return simulate_impact(model, vehicle=vehicle, irregularity=FLAT, speed=SPEED, duration=0.1, **kw)


# ---------------------------------------------------------------------- model description
def test_model_description_validates_and_declares_the_variables(fmus):
    """fmpy validation: 0 messages; fmutool -check passes; inputs, outputs, units and the
    parameters (every track parameter of Model 1 with the library's bounds, the wheel and
    contact parameters under the library's names and bounds)."""
    path = fmus["WheelOnTwoDofTrack"]
    assert validate_fmu(path) == []
    assert_fmutool_check_passes(path)
    md = read_model_description(path)
    v = {x.name: x for x in md.modelVariables}
    assert [n for n, x in v.items() if x.causality == "input"] == ["vehicle_force", "irregularity"]
    assert [n for n, x in v.items() if x.causality == "output"] == [
        "contact_force", "contact_force_max", "contact_force_min", "wheel_displacement", "wheel_velocity",
        "rail_displacement", "rail_velocity"]
    assert (v["vehicle_force"].unit, v["irregularity"].unit, v["wheel_velocity"].unit) == ("N", "m", "m/s")
    assert float(v["vehicle_force"].start) == W
    for name in ("railpad_stiffness", "sleeper_mass", "ballast_damping"):
        lo, hi = PARAMETERS[name].bounds
        assert (float(v[name].min), float(v[name].max)) == (lo, hi)
    for name in ("wheel_mass", "static_wheel_load", "wheel_radius"):
        assert float(v[name].max) == VEHICLE_BOUNDS[name][2] and v[name].unit == VEHICLE_BOUNDS[name][0]
    for name in ("speed", "time_step", "irregularity_kind", "irregularity_length", "hertz_constant",
                 "rail_head_radius", "n_states"):
        assert name in v
    assert md.defaultExperiment.stepSize == "0.001" or float(md.defaultExperiment.stepSize) == 1e-3


@pytest.mark.slow
def test_wheelset_fmu_declares_both_sides(fmus):
    """Model 4's wheelset FMU: inputs and outputs per rail (_left, _right), the sleeper
    parameters, fmpy 0 messages and fmutool ok."""
    path = fmus["WheelOnFE3DFlexibleSleeperTrack"]
    assert validate_fmu(path) == []
    assert_fmutool_check_passes(path)
    v = {x.name: x for x in read_model_description(path).modelVariables}
    for name in ("vehicle_force", "irregularity", "contact_force", "contact_force_max", "wheel_displacement",
                 "wheel_velocity", "rail_displacement", "rail_velocity"):
        assert {name + "_left", name + "_right"} <= set(v), name
    assert {"sleeper_youngs_modulus", "wheelset_roll_inertia", "reduction_f_max"} <= set(v)


# ---------------------------------------------------------------------- against the library
def test_static_equilibrium_at_the_start(fmus):
    """No irregularity, the static load through vehicle_force: the contact force is the
    static load (closed form) at every communication step, to 1e-9, over 50 ms."""
    with FmuSession(fmus["WheelOnTwoDofTrack"]) as s:
        s.initialise({"irregularity_kind": "none", "static_wheel_load": 8.0e4})
        y = s.run(np.full(50, 8.0e4), 1e-3, input_name="vehicle_force",
                  outputs=("contact_force", "contact_force_max", "contact_force_min", "wheel_velocity"))
    assert np.abs(y[:, :3] / 8.0e4 - 1).max() < 1e-9
    assert np.abs(y[:, 3]).max() < 1e-9


@pytest.mark.parametrize("name,model,f_max", [
    ("WheelOnTwoDofTrack", "two_dof", None),
    pytest.param("WheelOnFE2DTrack", "fe2d", 5000.0, marks=pytest.mark.slow),
    pytest.param("WheelOnFE3DBallastTrack", "fe3d_ballast", 2000.0, marks=pytest.mark.slow)])
def test_run_matches_the_library_impact_simulation(fmus, name, model, f_max):
    """Vehicle force held at the static load, the default flat at 100 km/h, h = 1e-3 s:
    the FMU's contact force after each step and its peak (contact_force_max) match the
    library's monolithic ``simulate_impact`` (wheel without suspension, the static load
    on it; internal step 1e-5 s; the FMU's default band) to 1e-6 of the peak."""
    h, n = 1e-3, 60
    with FmuSession(fmus[name]) as s:
        s.initialise()
        y = s.run(np.full(n, W), h, input_name="vehicle_force", outputs=("contact_force", "contact_force_max"))
        if f_max is not None:
            assert s.get(["reduction_f_max"]) == [f_max]
    ref = simulate_impact(model, irregularity=FLAT, speed=SPEED, duration=n * h,
                          **({} if f_max is None else {"f_max": f_max}))
    f_ref = ref.contact_force[:, 0]
    peak = ref.peak_force()
    np.testing.assert_allclose(y[:, 0], f_ref[100::100], rtol=0, atol=1e-6 * peak)
    assert abs(y[:, 1].max() - peak) <= 1e-6 * peak
    assert peak > 2 * W                                        # an impact did happen


def test_irregularity_input_equals_the_built_in_one(fmus):
    """The flat fed through the ``irregularity`` input (its value at t + h set before each
    step, h = the internal step 1e-5 s) with no built-in irregularity gives the library
    run with the built-in flat, to 1e-6 of the peak over 10 ms."""
    h, n = 1e-5, 1000
    t_end = h * np.arange(1, n + 1)
    with FmuSession(fmus["WheelOnTwoDofTrack"]) as s:
        s.initialise({"irregularity_kind": "none"})
        vr = [s.vr["vehicle_force"], s.vr["irregularity"]]
        out = []
        for k in range(n):
            s.fmu.setReal(vr, [W, float(FLAT(SPEED * t_end[k]))])
            s.fmu.doStep(k * h, h)
            out.append(s.get(["contact_force"])[0])
    ref = simulate_impact("two_dof", irregularity=FLAT, speed=SPEED, duration=n * h)
    np.testing.assert_allclose(out, ref.contact_force[1:, 0], rtol=0, atol=1e-6 * ref.peak_force())
    assert ref.peak_force() > 2 * W


@pytest.mark.parametrize("name,model,start", [
    ("WheelOnTwoDofTrack", "two_dof", {}),
    pytest.param("WheelOnFE2DTrack", "fe2d", {}, marks=pytest.mark.slow),
    pytest.param("WheelOnFE3DFlexibleSleeperTrack", "fe3d_flexible_sleeper", {"reduction_f_max": 2000.0},
                 marks=pytest.mark.slow),
    pytest.param("WheelOnFE3DBallastTrack", "fe3d_ballast", {"reduction_f_max": 2000.0}, marks=pytest.mark.slow)])
def test_quarter_car_cosimulation_at_1ms_matches_the_monolithic_peak(fmus, name, model, start):
    """Quarter car (sprung mass on the primary suspension, integrated outside; one per
    wheel of a wheelset) coupled to the wheel-on-track FMU at h = 1e-3 s, 50 mm flat at
    100 km/h: the peak contact force is within 1 % of the monolithic solution (library,
    the same suspension and sprung mass inside; internal step 1e-5 s; Models 4 and 5 on
    a 2 kHz band, the FMU and the library alike)."""
    kw = {"f_max": start["reduction_f_max"]} if start else {}
    ref = _monolithic_quarter_car(model, **kw).peak_force()
    got = quarter_car_cosimulation(fmus[name], 1e-3, 0.1, start)["peak"]
    assert abs(got / ref - 1) < 0.01, (got, ref)
    assert ref > 2 * W


@pytest.mark.slow
@pytest.mark.parametrize("side", ["both", "left"])
def test_wheelset_on_model_4_matches_the_library(fmus, side):
    """Model 4 (2 kHz band to keep the reduction short), the flat on both wheels or on the
    left one only (``irregularity_side``), vehicle forces held at the static load,
    h = 1e-3 s: contact forces left and right match the library's ``simulate_impact``
    (the same flat on the same wheels) to 1e-6 of the peak."""
    h, n = 1e-3, 40
    opts = {"reduction_f_max": 2000.0, "irregularity_side": side}
    with FmuSession(fmus["WheelOnFE3DFlexibleSleeperTrack"]) as s:
        s.initialise(opts)
        y = s.run(np.full((n, 2), W), h, input_name=["vehicle_force_left", "vehicle_force_right"],
                  outputs=("contact_force_left", "contact_force_right", "contact_force_max_left"))
    flats = FLAT if side == "both" else [FLAT, None]
    ref = simulate_impact("fe3d_flexible_sleeper", irregularity=flats, speed=SPEED, duration=n * h, f_max=2000.0)
    peak = ref.peak_force()
    np.testing.assert_allclose(y[:, :2], ref.contact_force[100::100], rtol=0, atol=1e-6 * peak)
    assert abs(y[:, 2].max() - ref.contact_force[:, 0].max()) <= 1e-6 * peak
    assert peak > 2 * W
    if side == "left":                      # the right wheel feels the impact through the track and wheelset only
        assert ref.contact_force[:, 1].max() < 0.8 * peak


# ---------------------------------------------------------------------- FMU state
def test_rollback_and_serialised_state_are_exact(fmus):
    """Save the state mid-impact, step on, restore, step again with the same inputs:
    identical outputs; a serialised state continues exactly in a fresh instance."""
    outputs = ("contact_force", "contact_force_max", "wheel_displacement", "rail_displacement")
    force = W + 2e4 * np.random.default_rng(3).standard_normal(30)
    with FmuSession(fmus["WheelOnTwoDofTrack"]) as s:
        s.initialise()
        s.run(np.full(2, W), 1e-3, input_name="vehicle_force", outputs=outputs)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        t0 = s.time
        a = s.run(force, 1e-3, input_name="vehicle_force", outputs=outputs)
        s.fmu.setFMUstate(state)
        s.time = t0
        s.run(force[::-1], 1e-3, input_name="vehicle_force", outputs=outputs)
        s.fmu.setFMUstate(state)
        s.time = t0
        b = s.run(force, 1e-3, input_name="vehicle_force", outputs=outputs)
        s.fmu.freeFMUstate(state)
    np.testing.assert_array_equal(a, b)
    assert a[:, 1].max() > 2 * W
    with FmuSession(fmus["WheelOnTwoDofTrack"], instance_name="restored") as r:
        r.fmu.setupExperiment(startTime=0.0)
        state = r.fmu.deSerializeFMUstate(blob)
        r.fmu.setFMUstate(state)
        r.fmu.freeFMUstate(state)
        r.time = t0
        c = r.run(force, 1e-3, input_name="vehicle_force", outputs=outputs)
    np.testing.assert_array_equal(c, a)


def test_reset_returns_to_the_start(fmus):
    """fmi2Reset: parameters back to their start values; initialised again the FMU
    reproduces a fresh instance's trajectory exactly."""
    force = np.full(20, W)
    kw = dict(input_name="vehicle_force", outputs=("contact_force", "wheel_displacement"))
    with FmuSession(fmus["WheelOnTwoDofTrack"]) as fresh:
        fresh.initialise()
        expected = fresh.run(force, 1e-3, **kw)
    with FmuSession(fmus["WheelOnTwoDofTrack"]) as s:
        s.initialise({"speed": 20.0, "wheel_mass": 800.0})
        s.run(force, 1e-3, **kw)
        s.fmu.reset()
        assert s.get(["speed", "wheel_mass"]) == [SPEED, 600.0]
        s.initialise()
        got = s.run(force, 1e-3, **kw)
    np.testing.assert_array_equal(got, expected)


# ---------------------------------------------------------------------- failure paths (child processes)
BAD = [("speed", 0.0, "speed", "0.0"), ("irregularity_kind", "bogus", "irregularity_kind", "bogus"),
       ("irregularity_length", 1.0, "length", "1.0"), ("time_step", 1e-4, "time_step", "0.0001"),
       ("wheel_mass", -1.0, "wheel_mass", "-1.0"), ("railpad_stiffness", -1.0, "railpad_stiffness", "-1.0"),
       ("irregularity_input", "sideways", "irregularity_input", "sideways")]


@pytest.mark.parametrize("name,value,named,shown", BAD, ids=[b[0] for b in BAD])
@pytest.mark.slow
def test_bad_parameter_fails_initialisation_and_is_survived(fmus, name, value, named, shown):
    """An invalid parameter ends initialisation with fmi2Fatal (pythonfmu's only non-OK
    status there) and an error naming the parameter and the value; the instance is
    freed and the child exits normally."""
    r = run_in_child(bad_start_value, fmus["WheelOnTwoDofTrack"], name, value)
    assert r["failed"] == "fmi2ExitInitializationMode" and r["status"] == FMI_FATAL
    assert any(named in m and shown in m for s, m in r["messages"] if s >= FMI_ERROR), r["messages"]


@pytest.mark.parametrize("input_name,bad", [("vehicle_force", float("nan")), ("vehicle_force", float("inf")),
                                            ("irregularity", float("nan")), ("vehicle_force", 2e7),
                                            ("irregularity", 0.05)])
@pytest.mark.slow
def test_bad_input_is_a_discard_with_the_state_unchanged(fmus, input_name, bad):
    """NaN/inf or beyond its bound (1e7 N, 0.02 m) on an input: fmi2Discard with a message,
    outputs unchanged, and the run then continues exactly like one that never saw it."""
    mean, scale = (W, 2e4) if input_name == "vehicle_force" else (0.0, 1e-5)
    outputs = ("contact_force", "wheel_displacement", "rail_displacement")
    r = run_in_child(non_finite_force, fmus["WheelOnTwoDofTrack"], bad, 1e-3, input_name=input_name,
                     outputs=outputs, mean=mean, scale=scale)
    assert r["status"] == FMI_DISCARD
    assert any(input_name in m and ("not finite" in m or "beyond the physical bound" in m)
               for s, m in r["messages"] if s == FMI_DISCARD), r["messages"]
    assert r["after"] == r["before"]
    np.testing.assert_array_equal(np.array(r["y"]), np.array(r["y_ref"]))


@pytest.mark.parametrize("sequence", ["garbage_states", "huge_force", "fixed_parameter_twice", "wrong_types",
                                      "invalid_parameter_then_more_calls"])
@pytest.mark.slow
def test_hostile_sequences_are_survived(fmus, sequence):
    """The hostile call sequences of the force-in FMUs, on the wheel-on-track FMU, each
    in a child: the statuses the contract gives, and a second instance in the same
    process afterwards simulates exactly like one in a clean process."""
    path = fmus["WheelOnTwoDofTrack"]
    r = run_in_child(hostile_sequence, path, sequence)
    normal = run_in_child(hostile_sequence, path, "normal")
    assert r["second_instance"] == normal["second_instance"]
    # 20 steps of 0.1 ms: the static load until the flat (at 0.05 m) arrives after 1.8 ms
    assert np.allclose(r["second_instance"][:15], W, rtol=1e-9) and max(r["second_instance"]) != W
    calls = {c[0]: c[1] for c in r["calls"]}
    if sequence == "garbage_states":
        assert calls["doStep"] == FMI_DISCARD
    elif sequence == "huge_force":
        assert r["calls"][0][1] == FMI_DISCARD and r["after"] == r["before"]
    elif sequence == "invalid_parameter_then_more_calls":
        assert calls["exitInitializationMode"] == FMI_FATAL and calls["doStep"] == FMI_DISCARD
        assert calls["exitInitializationMode again"] == FMI_OK
    else:
        assert all(status == FMI_OK for _, status in r["calls"]), r["calls"]


@pytest.mark.slow
def test_several_instances_in_one_process(fmus):
    """Two wheel-on-track instances with different speeds and a force-in FMU, stepped
    interleaved in one process (a random force around 50 kN, the wheel leaving the rail
    at times): each gives exactly its trajectory alone."""
    paths = {"wheel_100": fmus["WheelOnTwoDofTrack"], "wheel_50": fmus["WheelOnTwoDofTrack"],
             "force_in": fmus["TwoDofTrack"]}
    r = run_in_child(fmus_in_one_process, paths, {"wheel_50": {"speed": 50 / 3.6}}, steps=100, step_size=1e-3)
    for k in paths:
        np.testing.assert_array_equal(np.array(r["together"][k]), np.array(r["alone"][k]))
    assert not np.allclose(r["alone"]["wheel_100"], r["alone"]["wheel_50"])
    assert len(r["bundles"]) == 1
