"""Functions the FMU tests run in spawned child processes (``conftest.run_in_child``).

Each drives FMUs through fmpy with logging on and returns plain data (statuses, log
messages, output arrays) for the parent test to judge."""
from __future__ import annotations

import sys

import numpy as np


def _session(path, messages, name="child"):
    from trackcore.fmu_host import FmuSession

    return FmuSession(path, logger=lambda status, msg: messages.append((status, msg)), instance_name=name)


def bad_start_value(fmu_path: str, name: str, value) -> dict:
    """Set one start value, try to initialise; report the failing call, its status and the
    log, and whether the instance could be freed."""
    from fmpy.fmi1 import FMICallException

    messages = []
    s = _session(fmu_path, messages)
    failed, status = None, None
    try:
        s.fmu.setupExperiment(startTime=0.0)
        try:
            s.set({name: value})
            s.fmu.enterInitializationMode()
            s.fmu.exitInitializationMode()
        except FMICallException as exc:
            failed, status = exc.function, exc.status
    finally:
        s.close()
    return dict(failed=failed, status=status, messages=messages, freed=True)


def non_finite_force(fmu_path: str, bad_value: float, step_size: float = 1e-4, *, input_name: str = "wheel_force",
                     outputs=("rail_displacement", "rail_velocity"), mean: float = 0.0, scale: float = 1e5) -> dict:
    """Steps with a valid input (``mean`` + ``scale`` x normal), one with ``bad_value``
    on ``input_name``, then valid again; compared with an uninterrupted run with the same
    valid inputs."""
    from fmpy.fmi1 import FMICallException

    rng = np.random.default_rng(1)
    force = mean + scale * rng.standard_normal(60)
    messages = []
    with _session(fmu_path, messages, "reference") as ref:
        ref.initialise()
        y_ref = ref.run(force, step_size, input_name=input_name, outputs=outputs)
    with _session(fmu_path, messages := [], "faulty") as s:
        s.initialise()
        y1 = s.run(force[:30], step_size, input_name=input_name, outputs=outputs)
        before = s.get(list(outputs))
        s.set({input_name: bad_value})
        status = None
        try:
            s.fmu.doStep(s.time, step_size)
        except FMICallException as exc:
            status = exc.status
        after = s.get(list(outputs))
        y2 = s.run(force[30:], step_size, input_name=input_name, outputs=outputs)
    return dict(status=status, messages=messages, before=before, after=after,
                y=np.vstack([y1, y2]).tolist(), y_ref=y_ref.tolist())


def bad_step_size(fmu_path: str, step_size: float) -> dict:
    """One doStep with an invalid communication step size."""
    from fmpy.fmi1 import FMICallException

    messages = []
    with _session(fmu_path, messages) as s:
        s.initialise()
        s.run([1e5] * 5, 1e-4)
        before = s.get(["rail_displacement", "rail_velocity"])
        status = None
        try:
            s.fmu.doStep(s.time, step_size)
        except FMICallException as exc:
            status = exc.status
        after = s.get(["rail_displacement", "rail_velocity"])
    return dict(status=status, messages=messages, before=before, after=after)


def change_fixed_parameter(fmu_path: str, name: str, value: float) -> dict:
    """Set a fixed parameter after initialisation."""
    from fmpy.fmi1 import FMICallException

    messages = []
    s = _session(fmu_path, messages)
    status, step_status = None, None
    try:
        s.initialise()
        try:
            s.set({name: value})
        except FMICallException as exc:
            status = exc.status
        after = s.get([name])[0]
        try:
            s.fmu.doStep(0.0, 1e-4)
        except FMICallException as exc:
            step_status = exc.status
    finally:
        s.close()
    return dict(status=status, messages=messages, value_after=after, step_status=step_status)


def _first_force_and_outputs(s):
    """(first force input, first two outputs) of a session's FMU: wheel_force and the rail
    displacement and velocity of a force-in FMU; vehicle_force, contact_force and
    contact_force_max of a wheel-on-track FMU."""
    force = next(n for n, v in s.variables.items() if v.causality == "input" and v.unit == "N")
    outputs = [n for n, v in s.variables.items() if v.causality == "output"][:2]
    return force, outputs


def fmus_in_one_process(paths: dict, start_values: dict | None = None, steps: int = 400,
                        step_size: float = 1e-4) -> dict:
    """Instantiate every FMU in ``paths`` (label -> path) in this one process, step them
    interleaved with the same force on the first force input, then each alone again;
    report the first two outputs and which bundled trackcore packages got loaded from
    where."""
    start_values = start_values or {}
    rng = np.random.default_rng(7)
    force = 5e4 * (1 + rng.standard_normal(steps))
    messages = []
    sessions = {k: _session(p, messages, k) for k, p in paths.items()}
    names = {k: _first_force_and_outputs(s) for k, s in sessions.items()}
    try:
        for k, s in sessions.items():
            s.initialise(start_values.get(k))
        together = {k: [] for k in sessions}
        vr_in = {k: s.vr[names[k][0]] for k, s in sessions.items()}
        vr_out = {k: [s.vr[o] for o in names[k][1]] for k, s in sessions.items()}
        for i, u in enumerate(force):
            for k, s in sessions.items():
                s.fmu.setReal([vr_in[k]], [u])
                s.fmu.doStep(i * step_size, step_size)
                together[k].append(s.fmu.getReal(vr_out[k]))
    finally:
        for s in sessions.values():
            s.close()
    alone = {}
    for k, p in paths.items():
        with _session(p, messages, k) as s:
            s.initialise(start_values.get(k))
            alone[k] = s.run(force, step_size, input_name=names[k][0], outputs=names[k][1]).tolist()
    bundles = {m: getattr(sys.modules[m], "__file__", None) for m in sys.modules
               if m.startswith("trackcore_") and "." not in m}
    return dict(together=together, alone=alone, bundles=bundles, messages=messages)


def libcosim_run(fmu_path: str, force, step_size: float, start_values: dict | None = None) -> dict:
    """Run one FMU in libcosimpy (OSP libcosim) with ``force`` overridden before every
    step; return rail displacement and velocity after each step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=round(step_size * 1e9))  # libcosim: integer ns
    slave = CosimLocalSlave(fmu_path=fmu_path, instance_name="track")
    index = execution.add_local_slave(local_slave=slave)
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name, value in (start_values or {}).items():
        if isinstance(value, str):
            execution.string_initial_value(index, refs[name], value)
        elif isinstance(value, int):
            execution.integer_initial_value(index, refs[name], value)
        else:
            execution.real_initial_value(index, refs[name], float(value))
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    out_refs = [refs["rail_displacement"], refs["rail_velocity"]]
    out = []
    for u in force:
        manipulator.slave_real_values(index, [refs["wheel_force"]], [float(u)])
        execution.step()
        out.append(observer.last_real_values(index, out_refs))
    return dict(outputs=out, status=str(execution.status()))


def initialise_and_report(fmu_path: str, start_values: dict | None = None) -> dict:
    """Instantiate and initialise (with logging on); report the log, n_states and the
    seconds the initialisation took."""
    import time

    messages = []
    s = _session(fmu_path, messages)
    try:
        t0 = time.perf_counter()
        s.initialise(start_values)
        seconds = time.perf_counter() - t0
        n_states = s.fmu.getInteger([s.vr["n_states"]])[0]
    finally:
        s.close()
    return dict(messages=messages, n_states=int(n_states), seconds=seconds)


def try_initialise(fmu_path: str, start_values: dict) -> dict:
    """Set the start values and initialise (logging on); report the call that failed
    (None if none did), its status, the log, n_states (0 after a failure) and the seconds
    the initialisation took."""
    import time

    from fmpy.fmi1 import FMICallException

    messages = []
    s = _session(fmu_path, messages)
    failed, status, n_states = None, None, 0
    try:
        t0 = time.perf_counter()
        try:
            s.initialise(start_values)
            n_states = s.fmu.getInteger([s.vr["n_states"]])[0]
        except FMICallException as exc:
            failed, status = exc.function, exc.status
        seconds = time.perf_counter() - t0
    finally:
        s.close()
    return dict(failed=failed, status=status, messages=messages, n_states=int(n_states), seconds=seconds)


# ---------------------------------------------------------------------- hostile call sequences
#: Value reference that no trackcore FMU has.
UNKNOWN_VR = 987654


def _recording(s):
    """call(label, fmpy method, *args) -> the call's return value, with (label, status)
    appended to ``s.calls``: 0 (fmi2OK) when it returned, else the FMI status fmpy raised
    with (FMICallException)."""
    from fmpy.fmi1 import FMICallException

    s.calls = []

    def call(label, method, *args):
        try:
            value = method(*args)
        except FMICallException as exc:
            s.calls.append((label, int(exc.status)))
            return None
        s.calls.append((label, 0))
        return value

    return call


def hostile_sequence(fmu_path: str, sequence: str) -> dict:
    """Run one hostile call sequence (all in this process) on the FMU; return the status of
    every call, the log, and the outputs of a normal run done afterwards in the same
    process (a second instance) -- the child exiting normally is the survival check."""
    messages = []
    result = dict(sequence=sequence)
    s = _session(fmu_path, messages, "hostile")
    call = _recording(s)
    fmu, vr = s.fmu, s.vr
    inputs = [n for n, v in s.variables.items() if v.causality == "input" and v.unit == "N"]   # the forces
    outputs = [n for n, v in s.variables.items() if v.causality == "output"]
    try:
        if sequence.startswith("invalid_parameter"):
            call("setupExperiment", lambda: fmu.setupExperiment(startTime=0.0))
            call("setReal railpad_stiffness=-1", fmu.setReal, [vr["railpad_stiffness"]], [-1.0])
            call("enterInitializationMode", fmu.enterInitializationMode)
            call("exitInitializationMode", fmu.exitInitializationMode)
            if sequence == "invalid_parameter_then_more_calls":
                call("doStep", fmu.doStep, 0.0, 1e-4)
                result["after_failure"] = call("getReal outputs", fmu.getReal, [vr[o] for o in outputs])
                call("setReal railpad_stiffness", fmu.setReal, [vr["railpad_stiffness"]], [2e8])
                call("exitInitializationMode again", fmu.exitInitializationMode)
        else:
            s.initialise()
            y0 = fmu.getReal([vr[o] for o in outputs])
            if sequence == "fixed_parameter_twice":
                for k in range(2):
                    call(f"setReal railpad_stiffness #{k + 1}", fmu.setReal, [vr["railpad_stiffness"]], [3e8])
                result["value_after"] = fmu.getReal([vr["railpad_stiffness"]])[0]
                call("setInteger n_sleepers", fmu.setInteger, [vr["n_sleepers"]], [5]) if "n_sleepers" in vr \
                    else None
            elif sequence == "unknown_get_twice":
                result["got"] = [call(f"getReal unknown #{k + 1}", fmu.getReal, [UNKNOWN_VR]) for k in range(2)]
            elif sequence == "unknown_get_then_set":
                call("getReal unknown", fmu.getReal, [UNKNOWN_VR])
                call("setReal unknown", fmu.setReal, [UNKNOWN_VR], [1.0])
                call("getInteger unknown", fmu.getInteger, [UNKNOWN_VR])
                call("setString unknown", fmu.setString, [UNKNOWN_VR], ["x"])
            elif sequence == "wrong_types":
                call("getInteger of a Real", fmu.getInteger, [vr[outputs[0]]])
                call("setInteger of a Real", fmu.setInteger, [vr[inputs[0]]], [1])
                call("getBoolean of a Real", fmu.getBoolean, [vr[outputs[0]]])
                call("setString of a Real", fmu.setString, [vr[inputs[0]]], ["1e5"])
                call("getString of an Integer", fmu.getString, [vr["n_states"]])
                call("setReal of an Integer", fmu.setReal, [vr["n_states"]], [3.0])
                call("setReal of an output", fmu.setReal, [vr[outputs[0]]], [1.0])
            elif sequence == "printf_directives":
                call("setString of a Real with printf directives", fmu.setString, [vr[inputs[0]]],
                     ["%s%s%s%s%n%n%n"])
                call("getInteger of an unknown reference", fmu.getInteger, [UNKNOWN_VR])
            elif sequence == "garbage_states":
                for k, junk in enumerate([b"", b"garbage", b"{\"format\": 1}", b"\xff\xfe\x00", b"[1, 2, 3]"]):
                    state = call(f"deSerializeFMUstate #{k + 1}", fmu.deSerializeFMUstate, junk)
                    if state is not None:
                        call(f"setFMUstate #{k + 1}", fmu.setFMUstate, state)
                        call(f"freeFMUstate #{k + 1}", fmu.freeFMUstate, state)
            elif sequence in ("overflow_force", "huge_force"):
                value = 1.7e308 if sequence == "overflow_force" else 1e30
                s.run(np.full((5, len(inputs)), 1e5), 1e-4, input_name=inputs, outputs=outputs)
                before = fmu.getReal([vr[o] for o in outputs])
                fmu.setReal([vr[n] for n in inputs], [value] * len(inputs))
                call(f"doStep with {value:g} N", fmu.doStep, s.time, 1e-4)
                result["before"], result["after"] = before, fmu.getReal([vr[o] for o in outputs])
                fmu.setReal([vr[n] for n in inputs], [0.0] * len(inputs))
                call("doStep with 0 N", fmu.doStep, s.time, 1e-4)
            elif sequence != "normal":
                raise ValueError(f"unknown sequence {sequence!r}")
            call("doStep", fmu.doStep, s.time + 1e-4, 1e-4)
            result["y0"] = y0
            call("terminate", fmu.terminate)
    finally:
        s.close()
    result["calls"] = s.calls
    # a second instance in the same process must work normally
    with _session(fmu_path, messages, "second") as s2:
        s2.initialise()
        result["second_instance"] = s2.run(1e5 * np.ones((20, len(inputs))), 1e-4, input_name=inputs,
                                           outputs=outputs[:1]).ravel().tolist()
    result["messages"] = messages
    return result


def simulate_with_nan(fmu_path: str, n_rows: int = 501, nan_row: int = 250, step_size: float = 1e-4) -> dict:
    """fmpy.simulate_fmu with a wheel-force table whose row ``nan_row`` is NaN: how many
    result rows come back, and whether it raised (README: a discard stops fmpy)."""
    from fmpy import simulate_fmu

    t = np.arange(n_rows) * step_size
    force = np.full(n_rows, 1e5)
    force[nan_row] = np.nan
    table = np.array(list(zip(t, force)), dtype=[("time", float), ("wheel_force", float)])
    messages = []
    raised = None
    try:
        result = simulate_fmu(fmu_path, start_time=0.0, stop_time=t[-1], output_interval=step_size, input=table,
                              output=["rail_displacement"], logger=lambda *a: messages.append(a[-1]),
                              debug_logging=True)
        rows = len(result)
        last_time = float(result["time"][-1])
    except Exception as exc:
        raised, rows, last_time = f"{type(exc).__name__}: {exc}", 0, None
    return dict(rows=rows, last_time=last_time, raised=raised, n_rows=n_rows)

