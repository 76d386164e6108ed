"""FE3DRigidSleeperTrack.fmu and FE3DFlexibleSleeperTrack.fmu (Models 3 and 4)
through fmpy: model description, identification of the 2x2 receptance with independent
left and right excitation, statics, state, errors and a second master (libcosim).

References (independent of the time-domain path):
* the sparse frequency response of the full, unreduced FE models
  (SecondOrderSystem.receptance) and their static compliance (sparse LU of K);
* for Model 3 under equal loads, the exact Floquet solution for an infinite rail on
  discrete supports (trackcore.analytical.discrete_receptance);
* reciprocity and mirror symmetry of the track;
* the FMU's own uninterrupted trajectory (rollback) and fmpy's FMU2Slave loop (libcosim).
The identification and the libcosim run are repeated, with the same tolerances, for the
native (compiled C, ``trackcore export``) twin of each FMU, default parameters.
Identification as in test_identification.py: periodic Schroeder multisine held per
step, h = 2e-5 s (aliases < 0.05 %), zero-order hold divided out.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmu_children import bad_start_value
from fmu_helpers import KINDS, assert_fmutool_check_passes, assert_parameter_as_in_library, run_in_child
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from trackcore import identification as ident
from trackcore import registry
from trackcore.parameters import TABLE1_PARAMETERS
from trackcore.fmu_host import FmuSession
from trackcore.parameters import TrackParameters

#: Every test here runs FMUs in child processes (seconds to minutes each): not in the quick run.
pytestmark = pytest.mark.slow

P0 = TrackParameters()
FMUS = {"FE3DRigidSleeperTrack": "fe3d_rigid_sleeper", "FE3DFlexibleSleeperTrack": "fe3d_flexible_sleeper"}
SLEEPER_PARAMETERS = {
    "FE3DRigidSleeperTrack": ("rail_gauge_spacing", "sleeper_length"),
    "FE3DFlexibleSleeperTrack": ("rail_gauge_spacing", "sleeper_length", "sleeper_width", "sleeper_height",
                                 "sleeper_youngs_modulus", "sleeper_poisson_ratio", "sleeper_shear_coefficient"),
}
INPUTS = ("wheel_force_left", "wheel_force_right")
DISPLACEMENTS = ("rail_displacement_left", "rail_displacement_right")
OUTPUTS = DISPLACEMENTS + ("rail_velocity_left", "rail_velocity_right")
PP_BAND = (890.0, 1030.0)
FMI_DISCARD, FMI_ERROR, FMI_FATAL = 2, 3, 4


# ---------------------------------------------------------------------- model description
@pytest.mark.parametrize("name", FMUS)
def test_fmpy_validate_and_fmutool_report_nothing(fmus, name):
    """fmpy.validation.validate_fmu: zero messages; fmutool -check: compliant, no error
    or warning."""
    assert validate_fmu(fmus[name]) == []
    assert_fmutool_check_passes(fmus[name])


@pytest.mark.parametrize("name", FMUS)
def test_variables_and_model_structure(fmus, name):
    """Inputs wheel_force_left/right [N]; outputs rail_displacement_left/right [m] and
    rail_velocity_left/right [m/s], calculated, no direct feedthrough; the Table 1
    parameters plus the 3D ones (gauge, sleeper geometry and material) as fixed
    parameters with the library's units and defaults; the registry options."""
    md = read_model_description(fmus[name])
    v = {x.name: x for x in md.modelVariables}
    for i in INPUTS:
        assert (v[i].causality, v[i].variability, v[i].unit, float(v[i].start)) == ("input", "continuous", "N", 0.0)
    for o in OUTPUTS:
        unit = "m/s" if "velocity" in o else "m"
        assert (v[o].causality, v[o].initial, v[o].unit) == ("output", "calculated", unit)
        assert ("left" if o.endswith("left") else "right") in v[o].description
    assert {u.variable.name: u.dependencies for u in md.outputs} == {o: [] for o in OUTPUTS}
    assert {u.variable.name for u in md.initialUnknowns} == set(OUTPUTS) | {"n_states"}
    for p in TABLE1_PARAMETERS + SLEEPER_PARAMETERS[name]:
        x = v[p]
        assert (x.causality, x.variability, x.initial) == ("parameter", "fixed", "exact")
        assert_parameter_as_in_library(x, p)
    for option, (default, *_) in registry.get_model(FMUS[name]).options.items():
        assert type(default)(v[option].start) == default
    assert float(v["reduction_f_max"].start) == 2000.0


# ---------------------------------------------------------------------- identification
def identify_2x2(path, *, step_size=2e-5, frequency_resolution=5.0, transient_periods=4, start_values=None):
    """2x2 receptance [m/N] (n_f, outputs (left, right), inputs (left, right)) from two
    runs from rest: the multisine on the left wheel force (right zero), then, after
    fmi2Reset, on the right one (left zero).  Returns f, H, the worst periodicity error
    and the seconds per step of the runs."""
    import time

    ms = ident.design_multisine(20.0, 2000.0, step_size, frequency_resolution=frequency_resolution)
    force = ms.signal(transient_periods + 2)
    columns, periodic, seconds = [], [], 0.0
    with FmuSession(path) as s:
        for j, name in enumerate(INPUTS):
            if j:
                s.fmu.reset()
            s.initialise(start_values)
            t0 = time.perf_counter()
            y = s.run(force, step_size, input_name=name, outputs=DISPLACEMENTS)
            seconds += time.perf_counter() - t0
            col = []
            for i in range(2):
                f, h = ident.receptance_from_multisine(ms, force, y[:, i])
                col.append(h)
                periodic.append(ident.periodicity_error(ms, y[:, i]))
            columns.append(np.array(col).T)
    return f, np.stack(columns, axis=2), max(periodic), seconds / (2 * force.size)


@pytest.fixture(scope="module")
def identified(track_fmu):
    """(name, kind) -> (f, H, periodicity, s/step) for both FMUs, pythonfmu and native,
    default parameters (67 sleepers, 8 elements per span, free ends).  Slowest reduced
    pole ~ -41 1/s: 4 transient periods (0.8 s) leave < 1e-12 of the transient."""
    return {(name, kind): identify_2x2(track_fmu(kind, name)[0]) for name in FMUS for kind in KINDS}


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", FMUS)
def test_identified_2x2_receptance_matches_the_full_fe_model(identified, name, kind):
    """All four entries within 1 % of max_ij |H_ij(f)| at every line 20 Hz - 2 kHz (the
    reduction target is 1 %; measured 0.07 % / 0.09 %).  Model 4's transfer
    receptance, where it is at least 2 % of the point receptance, also within 2 % of
    itself (measured 0.8 %); Model 3's is ~1e-4 of the point receptance (the seats are
    nearly conjugate points, see docs/results_3d.md) and only the normalised bound
    applies."""
    f, h, periodic, _ = identified[name, kind]
    assert periodic < 1e-8
    full = registry.build_system(FMUS[name], P0).receptance(f)
    scale = np.abs(full).max(axis=(1, 2))
    assert np.max(np.abs(h - full) / scale[:, None, None]) < 0.01
    if name == "FE3DFlexibleSleeperTrack":
        big = np.abs(full[:, 1, 0]) >= 0.02 * scale
        assert big.sum() > 100
        assert np.max(np.abs(h[big, 1, 0] / full[big, 1, 0] - 1)) < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", FMUS)
def test_identified_receptance_is_reciprocal_and_mirror_symmetric(identified, name, kind):
    """Two independent runs give H_LR (right force, left rail) and H_RL (left force,
    right rail): equal by reciprocity, and H_LL = H_RR by the track's left-right
    symmetry, to 1e-8 of max |H| (round-off of the stepping; measured ~1e-11)."""
    f, h, _, _ = identified[name, kind]
    scale = np.abs(h).max()
    assert np.max(np.abs(h[:, 0, 1] - h[:, 1, 0])) < 1e-8 * scale
    assert np.max(np.abs(h[:, 0, 0] - h[:, 1, 1])) < 1e-8 * scale


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_rigid_sleeper_fmu_symmetric_load_vs_analytical(identified, kind):
    """Model 3 under equal loads (H_LL + H_LR from the identified matrix) vs the exact
    infinite discrete-support track: complex error within 0.5 % below 500 Hz (measured
    0.21 %) and within the paper's 5 % outside the pinned-pinned band (measured 3.9 % with
    the IIE rail, whose free-ended 42.9 m model itself is 3.4 % off in magnitude at
    1043 Hz; with the p2 default the model is 3.4 % off at 890 Hz, a free-end reflection)."""
    f, h, _, _ = identified["FE3DRigidSleeperTrack", kind]
    ref = registry.receptance("analytical_discrete", P0, f)
    err = np.abs(h[:, 0, 0] + h[:, 0, 1] - ref) / np.abs(ref)
    outside = (f < PP_BAND[0]) | (f > PP_BAND[1])
    assert err[f < 500].max() < 5e-3
    assert err[outside].max() < 0.05


# ---------------------------------------------------------------------- statics, state
@pytest.mark.slow
@pytest.mark.parametrize("name", FMUS)
def test_static_deflection_under_one_loaded_rail(fmus, name):
    """1e5 N held on the left rail over one step of 1 s (exp(lambda h) ~ 0 for every
    pole) lands on the static deflections: both rails equal the full model's static
    compliance column L K^-1 B e_left to 1e-6 of the loaded rail's (the reduction basis
    holds K^-1 B); velocities zero."""
    force = 1e5
    with FmuSession(fmus[name]) as s:
        s.initialise()
        s.set({"wheel_force_left": force})
        s.fmu.doStep(0.0, 1.0)
        y = s.get(OUTPUTS)
    c = registry.build_system(FMUS[name], P0).static_compliance()[:, 0] * force
    assert np.all(np.abs(np.array(y[:2]) - c) <= 1e-6 * abs(c[0]))
    assert max(abs(y[2]), abs(y[3])) < 1e-9


@pytest.mark.slow
def test_rollback_and_serialised_state_with_two_inputs(fmus):
    """Model 4: save the state, step, restore, step with other forces, restore, repeat
    the first forces: identical outputs; the serialised state continues exactly in a
    fresh instance."""
    path = fmus["FE3DFlexibleSleeperTrack"]
    rng = np.random.default_rng(11)
    forces = 1e5 * rng.standard_normal((3, 120, 2))
    h = 1e-4

    def run(s, f):
        out = []
        vr_in = [s.vr[n] for n in INPUTS]
        vr_out = [s.vr[n] for n in OUTPUTS]
        for k, u in enumerate(f):
            s.fmu.setReal(vr_in, list(u))
            s.fmu.doStep(s.time + k * h, h)
            out.append(s.fmu.getReal(vr_out))
        s.time += len(f) * h
        return np.array(out)

    with FmuSession(path) as s:
        s.initialise()
        run(s, forces[0])
        t_saved, state = s.time, s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        a = run(s, forces[1])
        s.fmu.setFMUstate(state)
        s.time = t_saved
        run(s, forces[2])
        s.fmu.setFMUstate(state)
        s.time = t_saved
        b = run(s, forces[1])
        s.fmu.freeFMUstate(state)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a).max() > 0
    with FmuSession(path, instance_name="restored") as r:
        r.initialise()
        state = r.fmu.deSerializeFMUstate(blob)
        r.fmu.setFMUstate(state)
        r.fmu.freeFMUstate(state)
        r.time = t_saved
        np.testing.assert_array_equal(run(r, forces[1]), a)


# ---------------------------------------------------------------------- errors (child processes)
BAD_PARAMETERS = [
    ("FE3DRigidSleeperTrack", "sleeper_length", 1.2, "1.2"),
    ("FE3DRigidSleeperTrack", "rail_gauge_spacing", -1.5, "-1.5"),
    ("FE3DFlexibleSleeperTrack", "sleeper_youngs_modulus", 0.0, "0.0"),
    ("FE3DFlexibleSleeperTrack", "sleeper_poisson_ratio", 0.6, "0.6"),
    ("FE3DFlexibleSleeperTrack", "sleeper_element_length", 0.0, "0.0"),
]


@pytest.mark.parametrize("fmu_name,name,value,shown", BAD_PARAMETERS, ids=[f"{c[0]}-{c[1]}" for c in BAD_PARAMETERS])
def test_invalid_parameter_fails_initialisation_with_message(fmus, fmu_name, name, value, shown):
    """Initialisation fails (non-OK status), a log message names the parameter and the
    value, and the instance can be freed (the child exits normally)."""
    r = run_in_child(bad_start_value, fmus[fmu_name], name, value)
    assert r["failed"] == "fmi2ExitInitializationMode"
    assert r["status"] in (FMI_ERROR, FMI_FATAL)
    assert any(name in m and shown in m for s, m in r["messages"] if s >= FMI_ERROR), r["messages"]


def non_finite_right_force(fmu_path: str, step_size: float = 1e-4) -> dict:
    """Child: steps with valid forces on both rails, one with a NaN right force, then
    valid again; and an uninterrupted run with the same valid forces."""
    from fmpy.fmi1 import FMICallException

    rng = np.random.default_rng(2)
    force = 1e5 * rng.standard_normal((40, 2))
    messages = []

    def run(s, f):
        out = []
        for u in f:
            s.set(dict(zip(INPUTS, u)))
            s.fmu.doStep(s.time, step_size)
            s.time += step_size
            out.append(s.get(OUTPUTS))
        return out

    with FmuSession(fmu_path) as ref:
        ref.initialise()
        y_ref = run(ref, force)
    with FmuSession(fmu_path, logger=lambda status, m: messages.append((status, m))) as s:
        s.initialise()
        y1 = run(s, force[:20])
        before = s.get(OUTPUTS)
        s.set({"wheel_force_left": 1e5, "wheel_force_right": float("nan")})
        status = None
        try:
            s.fmu.doStep(s.time, step_size)
        except FMICallException as exc:
            status = exc.status
        after = s.get(OUTPUTS)
        y2 = run(s, force[20:])
    return dict(status=status, messages=messages, before=before, after=after, y=y1 + y2, y_ref=y_ref)


@pytest.mark.slow
def test_non_finite_right_force_discards_the_step(fmus):
    """A NaN right wheel force: fmi2Discard with a message naming wheel_force_right, the
    outputs and state as before, and the continued run identical to one that never saw
    the NaN."""
    r = run_in_child(non_finite_right_force, fmus["FE3DRigidSleeperTrack"], timeout=300)
    assert r["status"] == FMI_DISCARD
    assert any("wheel_force_right" in m and "not finite" in m for s, m in r["messages"]), r["messages"]
    assert r["after"] == r["before"]
    np.testing.assert_array_equal(np.array(r["y"]), np.array(r["y_ref"]))


# ---------------------------------------------------------------------- second master
def libcosim_two_inputs(fmu_path: str, force, step_size: float) -> dict:
    """Child: run the FMU in libcosimpy (OSP libcosim) with both wheel forces overridden
    before every step; return the four outputs after each step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=round(step_size * 1e9))
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu_path, instance_name="track"))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    out = []
    for u in force:
        manipulator.slave_real_values(index, [refs[n] for n in INPUTS], [float(x) for x in u])
        execution.step()
        out.append(observer.last_real_values(index, [refs[n] for n in OUTPUTS]))
    return dict(outputs=out, status=str(execution.status()))


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_libcosim_runs_the_3d_fmu_like_fmpy(track_fmu, kind):
    """libcosimpy and fmpy's FMU2Slave loop, independent forces on the two rails: the
    same four outputs to 1e-12 of the largest value (pythonfmu FMU and native twin)."""
    rng = np.random.default_rng(5)
    force = 1e5 * rng.standard_normal((200, 2))
    path, _ = track_fmu(kind, "FE3DRigidSleeperTrack")
    r = run_in_child(libcosim_two_inputs, path, force.tolist(), 1e-4, timeout=300)
    got = np.array(r["outputs"])
    with FmuSession(path) as s:
        s.initialise()
        ref = []
        for u in force:
            s.set(dict(zip(INPUTS, u)))
            s.fmu.doStep(s.time, 1e-4)
            s.time += 1e-4
            ref.append(s.get(OUTPUTS))
    ref = np.array(ref)
    assert "ERROR" not in r["status"]
    assert np.all(np.abs(got - ref) <= 1e-12 * np.abs(ref).max(axis=0))
