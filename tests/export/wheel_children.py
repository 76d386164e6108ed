"""Scenarios of the native wheel-on-track FMU failure-path tests, run in spawned child
processes (fmu_helpers.run_in_child): each drives the FMU through fmpy and returns
plain data for the parent test to judge; a crash of the host shows as a crashed child."""
from __future__ import annotations

import numpy as np

from native_session import NativeSession

INPUTS = ("vehicle_force", "irregularity")
OUT = ["contact_force", "contact_force_max", "contact_force_min", "wheel_displacement", "wheel_velocity",
       "rail_displacement", "rail_velocity"]
H = 1e-3


def inputs(n, seed=3):
    """(n, 2): vehicle force around the 100 kN static load [N], extra irregularity [m]."""
    rng = np.random.default_rng(seed)
    return np.column_stack([1e5 + 2e4 * rng.standard_normal(n), 1e-4 * rng.standard_normal(n)])


def run(s, u, h=H):
    return s.run(u, [h] * len(u), inputs=INPUTS, outputs=OUT)


def _interrupted_run(path: str, name: str, bad_value: float, u, input_names, outputs) -> dict:
    """The first half of the steps ``u``, one step with ``name`` = ``bad_value``, the input
    restored, the second half; against an uninterrupted run with the good inputs."""
    def go(s, rows):
        return s.run(rows, [H] * len(rows), inputs=input_names, outputs=outputs)

    with NativeSession(path, "reference") as ref:
        ref.initialise()
        y_ref = go(ref, u)
    messages = []
    half = len(u) // 2
    with NativeSession(path, "faulty", messages) as s:
        s.initialise()
        y1 = go(s, u[:half])
        before = s.get(outputs)
        s.set({name: bad_value})
        status = s.status_of(s.fmu.doStep, s.time, H)
        after = s.get(outputs)
        y2 = go(s, u[half:])
    return dict(status=status, messages=messages, before=before, after=after,
                y=np.vstack([y1, y2]).tolist(), y_ref=y_ref.tolist())


def bad_input(path: str, name: str, bad_value: float) -> dict:
    """20 good steps, one step with ``name`` = ``bad_value``, the input restored, 20 good
    steps; against an uninterrupted run with the good inputs."""
    return _interrupted_run(path, name, bad_value, inputs(40), INPUTS, OUT)


def bad_step_sizes(path: str) -> dict:
    """Zero, negative, NaN, infinite and too long (1e7 internal steps) step sizes."""
    messages = []
    statuses = {}
    with NativeSession(path, "steps", messages) as s:
        s.initialise()
        run(s, inputs(5))
        before = s.get(OUT)
        for h in (0.0, -1e-3, float("nan"), float("inf"), 1e3):
            statuses[repr(h)] = s.status_of(s.fmu.doStep, s.time, h)
        after = s.get(OUT)
        ok = s.status_of(s.fmu.doStep, s.time, H)
    return dict(statuses=statuses, before=before, after=after, ok=ok, messages=messages)


def fixed_parameters(path: str) -> dict:
    """Set speed, wheel_mass and irregularity_kind to other values: refused; the run is
    the fresh one's."""
    u = inputs(20)
    with NativeSession(path, "reference") as ref:
        ref.initialise()
        y_ref = run(ref, u)
    messages = []
    with NativeSession(path, "param", messages) as s:
        statuses = [s.status_of(s.set, {"speed": 10.0}), s.status_of(s.set, {"wheel_mass": 1000.0}),
                    s.status_of(s.set, {"irregularity_kind": "none"})]
        same = s.status_of(s.set, {"speed": 100 / 3.6})  # the exported value
        s.initialise()
        y = run(s, u)
    return dict(statuses=statuses, same=same, messages=messages, y=y.tolist(), y_ref=y_ref.tolist())


def state_round_trip(path: str) -> dict:
    """State after 20 steps; 20 more; restore; the same 20 again; and through
    serialisation into a second instance.  Also garbage and corrupted states."""
    u = inputs(40)
    messages = []
    with NativeSession(path, "a", messages) as a:
        a.initialise()
        run(a, u[:20])
        state = a.get_state()
        t_saved = a.time
        first = run(a, u[20:])
        a.set_state(state)
        a.time = t_saved
        again = run(a, u[20:])
        data = a.serialize(state)
        corrupted = bytearray(data)
        corrupted[60] ^= 0x10
        before = a.get(OUT)
        garbage = [a.status_of(a.deserialize, d) for d in (b"\x00" * 17, data[:-1], bytes(corrupted), b"")]
        after = a.get(OUT)
        a.free_state(state)
        with NativeSession(path, "b", unzip_dir=a.dir) as b:
            b.initialise()
            restored = b.deserialize(data)
            b.set_state(restored)
            b.time = t_saved
            other = run(b, u[20:])
            b.free_state(restored)
    return dict(first=first.tolist(), again=again.tolist(), other=other.tolist(), garbage=garbage,
                before=before, after=after, messages=messages)


def reset_run(path: str) -> dict:
    u = inputs(30)
    with NativeSession(path, "reset") as s:
        s.initialise()
        start = s.get(OUT)
        first = run(s, u)
        s.reset()
        s.initialise()
        reset_outputs = s.get(OUT)
        second = run(s, u)
    return dict(first=first.tolist(), second=second.tolist(), start=start, reset_outputs=reset_outputs)


def many_instances(path: str, n: int = 4) -> dict:
    """n instances in one process stepped interleaved with different inputs: each equals
    its own solo run (no shared mutable state)."""
    sessions = [NativeSession(path, f"i{k}") for k in range(n)]
    for s in sessions:
        s.initialise()
    u = [inputs(15, seed=k) for k in range(n)]
    interleaved = [[] for _ in range(n)]
    for step in range(15):
        for k, s in enumerate(sessions):
            interleaved[k].append(run(s, u[k][step:step + 1])[0].tolist())
    for s in sessions:
        s.close()
    solo = []
    for k in range(n):
        with NativeSession(path, f"solo{k}") as s:
            s.initialise()
            solo.append(run(s, u[k]).tolist())
    return dict(interleaved=interleaved, solo=solo)


def bad_input_wheelset(path: str, name: str, bad_value: float) -> dict:
    """:func:`bad_input` for a wheelset FMU (inputs and outputs per side)."""
    sides = ("_left", "_right")
    names = [f"vehicle_force{s}" for s in sides] + [f"irregularity{s}" for s in sides]
    out = [n + s for n in OUT for s in sides]
    u = np.column_stack([inputs(20)[:, :1], inputs(20, seed=4)[:, :1], inputs(20)[:, 1:], inputs(20, seed=4)[:, 1:]])
    return _interrupted_run(path, name, bad_value, u, names, out)
