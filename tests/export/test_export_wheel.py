"""The native wheel-on-track FMUs (``export_model(..., interface="wheel_on_track")``,
``trackcore export MODEL --wheel-on-track``).

References, each named in its test: the interaction library's ``InteractionStepper``
(built here from the library's own classes: same reduced track, wheel, contact, speed,
internal step and inputs, the built-in flat sampled by the test at the table's nodes
given in the FMU's provenance and interpolated with ``numpy.interp``) driven as the
pythonfmu wheel-on-track FMU drives it; ``simulate_impact`` with the exact flat; the
FMU's own uninterrupted runs for the failure paths (in child processes); fmpy's
validation and fmutool; the ELF reader for the binary's dependencies.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

import wheel_children as children
from export_helpers import run_abuse_sequence, unpack_fmu
from fmu_helpers import assert_fmutool_check_passes, run_in_child
from native_session import NativeSession
from trackcore.export.binaries import inspect_binary

DISCARD, ERROR = 2, 3
W = 1.0e5                 # the FMU's default static wheel load [N]
SPEED = 100 / 3.6         # its default speed [m/s]
TIME_STEP = 1.0e-5        # its default internal step [s]
BAND = {"two_dof": {}, "fe2d": {"f_max": 5000.0, "tolerance": 0.01},    # the wheel-on-track FMUs' defaults
        "fe3d_rigid_sleeper": {"f_max": 5000.0, "tolerance": 0.01},
        "fe3d_flexible_sleeper": {"f_max": 5000.0, "tolerance": 0.01},
        "fe3d_ballast": {"f_max": 2000.0, "tolerance": 0.01}}
SIDES = ("_left", "_right")
OUT = children.OUT


@pytest.fixture(scope="module")
def wheel_fmus(tmp_path_factory):
    """(model, FMI version) -> path of the native wheel-on-track FMU with the defaults
    (50 mm flat at 0.05 m, 600 kg wheel, 100 kN, 100 km/h), exported on first use."""
    from trackcore.export import export_model

    folder = tmp_path_factory.mktemp("wheel-fmus")
    cache = {}

    def get(model, version=2):
        if (model, version) not in cache:
            cache[model, version], _ = export_model(model, out=folder / f"{model}_fmi{version}.fmu",
                                                    fmi_version=version, interface="wheel_on_track")
        return str(cache[model, version])

    return get


def _provenance(path):
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read("resources/provenance.json"))


def _library_stepper(model, path):
    """The library's InteractionStepper of the FMU's defaults, with the built-in flat
    sampled at the FMU's table nodes (from its provenance) and linearly interpolated."""
    from trackcore.interaction import HertzContact, Vehicle, WheelFlat, build_track, make_stepper

    table = _provenance(path)["export"]["irregularity_table"]
    nodes = table["start_m"] + table["step_m"] * np.arange(table["points"])
    values = WheelFlat(0.05)(nodes)

    def flat(s):
        return np.interp(s, nodes, values, left=0.0, right=0.0)

    track = build_track(model, **BAND[model])
    return make_stepper(track, Vehicle(), HertzContact(), flat, speed=SPEED, time_step=TIME_STEP)


def _library_run(stepper, u, steps):
    """The stepper driven as the wheel-on-track FMU drives it: vehicle force held over
    each step, extra irregularity ramped from the last value; outputs in OUT order."""
    out, last = [], 0.0
    for (force, irr), h in zip(u, steps):
        rec = stepper.advance(float(h), [force], None, [last], [irr], record=True)
        last = irr
        o = stepper.outputs()
        out.append([o["contact_force"][0], rec["contact_force"].max(), rec["contact_force"].min(),
                    o["wheel_displacement"][0], o["wheel_velocity"][0], o["rail_displacement"][0],
                    o["rail_velocity"][0]])
    return np.array(out)


def _inputs_and_steps():
    """80 communication steps: 1 ms (the flat passes in the first 4 ms), then 0.37 ms and
    20 us (not multiples of the internal step), then 1 ms; vehicle force 100 kN +- 20 %,
    extra irregularity up to 0.2 mm."""
    k = np.arange(80)
    steps = np.where(k < 30, 1e-3, np.where(k < 40, 3.7e-4, np.where(k < 50, 2e-5, 1e-3)))
    u = np.column_stack([W * (1 + 0.2 * np.sin(k / 4.0)), 2e-4 * np.sin(k / 6.0)])
    return u, steps


def _response_case(wheel_fmus, model, version):
    path = wheel_fmus(model, version)
    u, steps = _inputs_and_steps()
    with NativeSession(path, "run") as s:
        s.initialise()
        start = np.array(s.get(OUT))
        y = s.run(u, steps, inputs=children.INPUTS, outputs=OUT)
    stepper = _library_stepper(model, path)
    o = stepper.outputs()
    start_ref = np.array([o["contact_force"][0], W, W, o["wheel_displacement"][0], o["wheel_velocity"][0],
                          o["rail_displacement"][0], o["rail_velocity"][0]])
    y_ref = _library_run(stepper, u, steps)
    scale = np.abs(y_ref).max(axis=0)
    error = np.abs(y - y_ref).max(axis=0) / scale
    # the run has an impact and contact loss: the comparison covers both branches
    assert y_ref[:, 1].max() > 2.5 * W and y_ref[:, 2].min() == 0.0
    # round-off: measured <= 3e-14 of each output's largest value (Models 1, 2, 5)
    assert np.all(error <= 1e-11), dict(zip(OUT, error))
    assert np.all(np.abs(start - start_ref) <= 1e-12 * scale), (start, start_ref)


@pytest.mark.parametrize("version", [2, 3])
def test_time_response_equals_the_interaction_stepper_model1(wheel_fmus, version):
    _response_case(wheel_fmus, "two_dof", version)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["fe2d", "fe3d_ballast"])
def test_time_response_equals_the_interaction_stepper_models_2_and_5(wheel_fmus, model):
    _response_case(wheel_fmus, model, 2)


def _flat_case(wheel_fmus, model):
    """FMU at h = 1 ms with the static load held over the built-in 50 mm flat, against
    simulate_impact with the exact flat (WheelFlat, not a table) at the FMU's internal
    step: contact force at the communication points and its maximum and minimum per
    step."""
    from trackcore.interaction import WheelFlat, simulate_impact

    path = wheel_fmus(model)
    n = 60
    with NativeSession(path, "flat") as s:
        s.initialise()
        y = s.run(np.tile([W, 0.0], (n, 1)), [1e-3] * n, inputs=children.INPUTS, outputs=OUT)
    res = simulate_impact(model, irregularity=WheelFlat(0.05), speed=SPEED, duration=n * 1e-3, time_step=TIME_STEP,
                          **BAND[model])
    f = res.contact_force[:, 0]
    per_step = f[1:].reshape(n, 100)
    ref = np.column_stack([per_step[:, -1], per_step.max(axis=1), per_step.min(axis=1)])
    peak = f.max()
    assert peak > 2.5 * W
    error = np.abs(y[:, :3] - ref).max() / peak
    table = _provenance(path)["export"]["irregularity_table"]
    # the table's interpolation error (measured at export, ~3e-11 m) times the stiffest
    # linearised Hertz spring of the run, 1.5 C_H^(2/3) F_peak^(1/3), over the peak; x10
    stiffness = 1.5 * _provenance(path)["wheel_on_track"]["hertz_constant"] ** (2 / 3) * peak ** (1 / 3)
    bound = 10 * table["max_interpolation_error_m"] * stiffness / peak
    assert table["max_interpolation_error_m"] < 1e-10
    assert error <= max(bound, 1e-12), (error, bound)


def test_wheel_flat_through_fmpy_matches_simulate_impact_model1(wheel_fmus):
    _flat_case(wheel_fmus, "two_dof")


@pytest.mark.slow
def test_wheel_flat_through_fmpy_matches_simulate_impact_model2(wheel_fmus):
    _flat_case(wheel_fmus, "fe2d")


def test_static_equilibrium_holds_under_the_static_load_without_irregularity(tmp_path):
    """Reference: the closed form -- contact force = the load, at rest, for ever."""
    from trackcore.export import export_model

    path, _ = export_model("two_dof", out=tmp_path / "none.fmu", interface="wheel_on_track",
                           wheel={"irregularity_kind": "none"})
    with NativeSession(str(path), "rest") as s:
        s.initialise()
        y = s.run(np.tile([W, 0.0], (50, 1)), [1e-3] * 50, inputs=children.INPUTS, outputs=OUT)
    assert np.abs(y[:, :3] - W).max() <= 1e-9 * W
    assert np.abs(y[:, 4]).max() <= 1e-12


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validation_and_fmutool(wheel_fmus, version):
    path = wheel_fmus("two_dof", version)
    assert validate_fmu(path) == []
    if version == 2:
        assert_fmutool_check_passes(path)


def test_linux_binary_needs_libc_and_libm_only(wheel_fmus, tmp_path):
    binary, _, _ = unpack_fmu(wheel_fmus("two_dof"), tmp_path)
    info = inspect_binary(binary)
    assert set(info.needed) <= {"libc.so.6", "libm.so.6"} and "libc.so.6" in info.needed, info.needed


def test_c_host_without_python_gives_the_fmpy_response(wheel_fmus, hosts, tmp_path):
    """Reference: the same FMU through fmpy (the C host prints %.17g: bitwise equal)."""
    path = wheel_fmus("two_dof")
    binary, guid, vr = unpack_fmu(path, tmp_path)
    host = hosts[2]
    forces = W * (1 + 0.3 * np.sin(np.arange(40) / 3.0))
    lines = "".join(f"{1e-3!r} {float(f)!r}\n" for f in forces)
    run = subprocess.run([str(host), str(binary), guid, str(vr["vehicle_force"]),
                          ",".join(str(vr[n]) for n in OUT), "run"], input=lines, capture_output=True, text=True,
                         env={}, timeout=60)
    assert run.returncode == 0, run.stderr
    y = np.array([[float(x) for x in line.split()] for line in run.stdout.splitlines()])
    with NativeSession(path, "fmpy") as s:
        s.initialise()
        y_fmpy = s.run(np.column_stack([forces, np.zeros(40)]), [1e-3] * 40, inputs=children.INPUTS, outputs=OUT)
    assert np.array_equal(y, y_fmpy)


def test_c_host_survives_wrong_calls_two_instances_unfreed_states(wheel_fmus, hosts, tmp_path):
    """The C host's 'abuse' sequence (tests/fmu/native_host) on the wheel-on-track FMU:
    every status as expected (exit 0), rollback identical; under valgrind also no leak
    and no invalid memory access."""
    binary, guid, vr = unpack_fmu(wheel_fmus("two_dof"), tmp_path)
    host = hosts[2]
    args = [str(host), str(binary), guid, str(vr["vehicle_force"]),
            f"{vr['contact_force']},{vr['wheel_displacement']}", "abuse", str(vr["wheel_mass"]), "600"]
    run = run_abuse_sequence(args)
    assert "checksum mismatch" in run.stderr


# ---------------------------------------------------------------------- failure paths (children)
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name,bad,unit,limit", [
    ("vehicle_force", math.nan, "N", None), ("vehicle_force", -math.inf, "N", None),
    ("vehicle_force", 1.5e7, "N", "1e+07 N"), ("irregularity", math.inf, "m", None),
    ("irregularity", 0.03, "m", "0.02 m"), ("irregularity", -0.021, "m", "0.02 m")])
def test_refused_input_discards_the_step_and_keeps_the_state(wheel_fmus, version, name, bad, unit, limit):
    r = run_in_child(children.bad_input, wheel_fmus("two_dof", version), name, bad)
    assert r["status"] == DISCARD
    assert r["after"] == r["before"]
    assert np.array_equal(r["y"], r["y_ref"])   # the refused step changed nothing
    text = [m for s, m in r["messages"] if s == DISCARD]
    assert len(text) == 1 and name in text[0] and "state unchanged" in text[0]
    if limit:
        assert "exceeds the physical bound" in text[0] and limit in text[0]
    else:
        assert "not finite" in text[0]


@pytest.mark.parametrize("version", [2, 3])
def test_bad_step_sizes_are_discarded(wheel_fmus, version):
    r = run_in_child(children.bad_step_sizes, wheel_fmus("two_dof", version))
    assert set(r["statuses"].values()) == {DISCARD}, r["statuses"]
    assert r["after"] == r["before"] and r["ok"] == 0
    assert any("internal steps" in m for s, m in r["messages"] if s == DISCARD)


@pytest.mark.parametrize("version", [2, 3])
def test_fixed_parameters_are_refused(wheel_fmus, version):
    r = run_in_child(children.fixed_parameters, wheel_fmus("two_dof", version))
    assert r["statuses"] == [ERROR, ERROR, ERROR] and r["same"] == 0
    assert any("speed is fixed at export" in m for s, m in r["messages"])
    assert np.array_equal(r["y"], r["y_ref"])


@pytest.mark.parametrize("version", [2, 3])
def test_state_round_trip_is_exact_and_garbage_is_refused(wheel_fmus, version):
    r = run_in_child(children.state_round_trip, wheel_fmus("two_dof", version))
    assert np.array_equal(r["again"], r["first"]) and np.array_equal(r["other"], r["first"])
    assert r["garbage"] == [ERROR] * 4 and r["after"] == r["before"]


@pytest.mark.parametrize("version", [2, 3])
def test_reset_returns_to_static_equilibrium(wheel_fmus, version):
    r = run_in_child(children.reset_run, wheel_fmus("two_dof", version))
    assert r["reset_outputs"] == r["start"] and r["start"][0] == W
    assert np.array_equal(r["second"], r["first"])


def test_instances_in_one_process_are_independent(wheel_fmus):
    r = run_in_child(children.many_instances, wheel_fmus("two_dof"))
    assert np.array_equal(r["interleaved"], r["solo"])


# ---------------------------------------------------------------------- export refusals
@pytest.mark.parametrize("model,wheel,match", [
    ("two_dof", {"wheel_mas": 600.0}, "unknown parameter 'wheel_mas'"),
    ("two_dof", {"wheel_mass": -1.0}, r"wheel_mass=-1.0 \[kg\] lies outside"),
    ("two_dof", {"irregularity_kind": "sine"}, "sine"),
    ("two_dof", {"irregularity_kind": "bump"}, "irregularity_kind must be one of"),
    ("two_dof", {"time_step": 9e-4}, "time_step=0.0009 s is too large"),
])
def test_bad_wheel_export_is_refused_naming_the_culprit(tmp_path, model, wheel, match):
    from trackcore.export import ExportError, export_model

    with pytest.raises(ExportError, match=match):
        export_model(model, out=tmp_path / "x.fmu", interface="wheel_on_track", wheel=wheel)
    assert not (tmp_path / "x.fmu").exists()


def test_cli_wheel_on_track_export(tmp_path):
    """``trackcore export two_dof --wheel-on-track`` with wheel, speed and flat given:
    the values are the FMU's fixed parameters; a force-in export refuses --irregularity."""
    from fmpy import read_model_description

    out = tmp_path / "w.fmu"
    cmd = [sys.executable, "-m", "trackcore", "export", "two_dof", "--wheel-on-track", "--param", "wheel_mass=700",
           "speed=30", "railpad_stiffness=5e8", "--irregularity", "flat", "--irr", "length=0.04", "position=0.1",
           "--out", str(out)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    starts = {v.name: v.start for v in read_model_description(str(out)).modelVariables}
    assert [float(starts[k]) for k in ("wheel_mass", "speed", "railpad_stiffness", "irregularity_length",
                                       "irregularity_position")] == [700.0, 30.0, 5e8, 0.04, 0.1]
    assert starts["irregularity_kind"] == "flat"
    bad = subprocess.run([sys.executable, "-m", "trackcore", "export", "two_dof", "--irregularity", "flat", "--out",
                          str(tmp_path / "f.fmu")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "need --wheel-on-track" in bad.stderr


# ---------------------------------------------------------------------- wheelsets (Models 3, 4)
def _wheelset_case(tmp_path, model, roll_inertia, side):
    """A rigid wheelset (roll inertia ``roll_inertia`` [kg m^2]) with the flat on
    ``side``: 60 communication steps of 1 ms and 0.37 ms, different vehicle forces and
    extra irregularities left and right, against the library's InteractionStepper with
    the same wheelset (reference built here from the library's classes, the flat sampled
    at the FMU's table nodes)."""
    from trackcore.export import export_model
    from trackcore.interaction import HertzContact, Vehicle, WheelFlat, build_track, make_stepper

    path, _ = export_model(model, out=tmp_path / "ws.fmu", interface="wheel_on_track",
                           wheel={"wheelset_roll_inertia": roll_inertia, "irregularity_side": side})
    table = _provenance(path)["export"]["irregularity_table"]
    nodes = table["start_m"] + table["step_m"] * np.arange(table["points"])
    values = WheelFlat(0.05)(nodes)

    def flat(s):
        return np.interp(s, nodes, values, left=0.0, right=0.0)

    irregularity = {"both": flat, "left": [flat, None], "right": [None, flat]}[side]
    stepper = make_stepper(build_track(model, **BAND[model]), Vehicle(wheelset_roll_inertia=roll_inertia or None),
                           HertzContact(), irregularity, speed=SPEED, time_step=TIME_STEP)
    inputs = [f"vehicle_force{s}" for s in SIDES] + [f"irregularity{s}" for s in SIDES]
    outputs = [n + s for n in OUT for s in SIDES]
    k = np.arange(60)
    steps = np.where(k < 30, 1e-3, np.where(k < 40, 3.7e-4, 1e-3))
    u = np.column_stack([W * (1 + 0.2 * np.sin(k / 4)), W * (1 + 0.2 * np.cos(k / 5)), 2e-4 * np.sin(k / 6),
                         1e-4 * np.cos(k / 3)])
    with NativeSession(str(path), "wheelset") as s:
        s.initialise()
        y = s.run(u, steps, inputs=inputs, outputs=outputs)
    y_ref, last = [], np.zeros(2)
    for row, h in zip(u, steps):
        rec = stepper.advance(float(h), row[:2], None, last, row[2:], record=True)
        last = row[2:]
        o = stepper.outputs()
        f = rec["contact_force"]
        d = dict(contact_force=o["contact_force"], contact_force_max=f.max(axis=0), contact_force_min=f.min(axis=0),
                 wheel_displacement=o["wheel_displacement"], wheel_velocity=o["wheel_velocity"],
                 rail_displacement=o["rail_displacement"], rail_velocity=o["rail_velocity"])
        y_ref.append([d[n][i] for n in OUT for i in range(2)])
    y_ref = np.array(y_ref)
    assert y_ref[:, 2:4].max() > 2.5 * W and y_ref[:, 4:6].min() == 0.0   # impact and loss of contact
    error = np.abs(y - y_ref).max(axis=0) / np.abs(y_ref).max(axis=0)
    # round-off: measured <= 7e-14 of each output's largest value (Models 3, 4)
    assert np.all(error <= 1e-11), dict(zip(outputs, error))


@pytest.mark.slow
def test_wheelset_time_response_equals_the_interaction_stepper_model3(tmp_path):
    _wheelset_case(tmp_path, "fe3d_rigid_sleeper", 80.0, "left")


@pytest.mark.slow
def test_wheelset_time_response_equals_the_interaction_stepper_model4(tmp_path):
    _wheelset_case(tmp_path, "fe3d_flexible_sleeper", 0.0, "right")


@pytest.mark.slow
def test_wheelset_refuses_a_bad_right_input_in_a_child(tmp_path):
    """Model 3: NaN on vehicle_force_right -> Discard naming it, state unchanged."""
    from trackcore.export import export_model

    path, _ = export_model("fe3d_rigid_sleeper", out=tmp_path / "ws.fmu", interface="wheel_on_track")
    r = run_in_child(children.bad_input_wheelset, str(path), "vehicle_force_right", math.nan)
    assert r["status"] == DISCARD and r["after"] == r["before"]
    assert np.array_equal(r["y"], r["y_ref"])
    text = [m for s, m in r["messages"] if s == DISCARD]
    assert len(text) == 1 and "vehicle_force_right" in text[0] and "not finite" in text[0]
