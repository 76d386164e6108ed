"""Scenarios the failure-path tests run in spawned child processes (fmu_helpers.run_in_child):
each drives native FMUs through fmpy and returns plain data (statuses, messages,
outputs) for the parent test to judge; a crash of the host shows as a crashed child."""
from __future__ import annotations

import numpy as np

from native_session import NativeSession

OUT = ["rail_displacement", "rail_velocity"]


def _forces(n, seed=3):
    return 1e5 * np.random.default_rng(seed).standard_normal(n)


def bad_input(path: str, bad_value: float, h: float = 1e-4) -> dict:
    """30 good steps, one step with ``bad_value``, 30 good steps; against an
    uninterrupted run with the good forces."""
    f = _forces(60)
    with NativeSession(path, "reference") as ref:
        ref.initialise()
        y_ref = ref.run(f, [h] * 60)
    messages = []
    with NativeSession(path, "faulty", messages) as s:
        s.initialise()
        y1 = s.run(f[:30], [h] * 30)
        before = s.get(OUT)
        s.set({"wheel_force": bad_value})
        status = s.status_of(s.fmu.doStep, s.time, h)
        after = s.get(OUT)
        y2 = s.run(f[30:], [h] * 30)
    return dict(status=status, messages=messages, before=before, after=after,
                y=np.vstack([y1, y2]).tolist(), y_ref=y_ref.tolist())


def bad_step_sizes(path: str) -> dict:
    messages = []
    statuses = {}
    with NativeSession(path, "steps", messages) as s:
        s.initialise()
        s.run([1e5] * 5, [1e-4] * 5)
        before = s.get(OUT)
        for h in (0.0, -1e-4, float("nan"), float("inf")):
            statuses[repr(h)] = s.status_of(s.fmu.doStep, s.time, h)
        after = s.get(OUT)
        ok = s.status_of(s.fmu.doStep, s.time, 1e-4)
    return dict(statuses=statuses, before=before, after=after, ok=ok, messages=messages)


def structural_parameter(path: str, name: str, other, same) -> dict:
    """Set a fixed parameter to another value (before and after initialisation), then to
    its exported value; then run: the instance must still work as a fresh one."""
    f = _forces(40)
    with NativeSession(path, "reference") as ref:
        ref.initialise()
        y_ref = ref.run(f, [1e-4] * 40)
    messages = []
    with NativeSession(path, "param", messages) as s:
        before_init = s.status_of(s.set, {name: other})
        same_status = s.status_of(s.set, {name: same})
        s.initialise()
        after_init = s.status_of(s.set, {name: other})
        value = s.get([name])[0]
        y = s.run(f, [1e-4] * 40)
    return dict(before_init=before_init, same=same_status, after_init=after_init, value=value,
                messages=messages, y=y.tolist(), y_ref=y_ref.tolist())


def garbage_state(path: str) -> dict:
    """Deserialise garbage, a truncated state and a corrupted one: each an error, the
    instance's state unchanged (same outputs, same next steps as without the attempts)."""
    f = _forces(40)
    with NativeSession(path, "reference") as ref:
        ref.initialise()
        y_ref = ref.run(f, [1e-4] * 40)
    messages = []
    with NativeSession(path, "state", messages) as s:
        s.initialise()
        s.run(f[:20], [1e-4] * 20)
        before = s.get(OUT)
        state = s.get_state()
        good = s.serialize(state)
        s.free_state(state)
        corrupted = bytearray(good)
        corrupted[60] ^= 0x10
        statuses = [s.status_of(s.deserialize, data) for data in
                    (b"\x00" * 17, bytes(range(256)) * 4, good[:-1], bytes(corrupted), b"")]
        after = s.get(OUT)
        y = np.vstack([s.run(f[20:], [1e-4] * 20)])
    return dict(statuses=statuses, before=before, after=after, messages=messages, y=y.tolist(),
                y_ref=y_ref[20:].tolist())


def failures_then_second_instance(path: str) -> dict:
    """Two failing calls in a row (unknown value reference, fixed parameter set to
    another value; then a doStep in the wrong phase and a getReal before initialisation),
    then a second instance: everything runs, nothing crashes."""
    from fmpy.fmi1 import FMICallException

    messages = []
    s = NativeSession(path, "first", messages)
    statuses = []
    for call in (lambda: s._setter("Real")([99999], [1.0]), lambda: s._setter("Real")([99999], [1.0]),
                 lambda: s.set({"rail_density": 1.0}), lambda: s.set({"rail_density": 2.0}),
                 lambda: s.fmu.doStep(0.0, 1e-4), lambda: s.get(OUT)):
        try:
            call()
            statuses.append(0)
        except FMICallException as exc:
            statuses.append(exc.status)
    t = NativeSession(path, "second", messages)
    t.initialise()
    y_second = t.run(_forces(10), [1e-4] * 10)
    s.initialise()
    y_first = s.run(_forces(10), [1e-4] * 10)
    t.close()
    s.close()
    return dict(statuses=statuses, messages=messages, y_first=y_first.tolist(), y_second=y_second.tolist())


def state_round_trip(path: str) -> dict:
    """Get the state after 20 steps, run 20 more, restore, run the same 20 again; and
    serialise it, deserialise it into a second instance and run the same 20 there."""
    f = _forces(40)
    with NativeSession(path, "a") as a:
        a.initialise()
        a.run(f[:20], [1e-4] * 20)
        state = a.get_state()
        t_saved = a.time
        first = a.run(f[20:], [1e-4] * 20)
        a.set_state(state)
        a.time = t_saved
        again = a.run(f[20:], [1e-4] * 20)
        data = a.serialize(state)
        a.free_state(state)
        with NativeSession(path, "b", unzip_dir=a.dir) as b:
            b.initialise()
            restored = b.deserialize(data)
            b.set_state(restored)
            b.time = t_saved
            other = b.run(f[20:], [1e-4] * 20)
            b.free_state(restored)
    return dict(first=first.tolist(), again=again.tolist(), other=other.tolist())


def reset_run(path: str) -> dict:
    f = _forces(30)
    with NativeSession(path, "reset") as s:
        s.initialise()
        first = s.run(f, [1e-4] * 30)
        s.reset()
        reset_outputs = None
        s.initialise()
        reset_outputs = s.get(OUT)
        second = s.run(f, [1e-4] * 30)
    return dict(first=first.tolist(), second=second.tolist(), reset_outputs=reset_outputs)


def many_instances(path: str, n: int = 6) -> dict:
    """n instances in one process, stepped interleaved with different forces: each
    equals its own solo run (no shared mutable state)."""
    sessions = [NativeSession(path, f"i{k}") for k in range(n)]
    for s in sessions:
        s.initialise()
    forces = [_forces(25, seed=k) for k in range(n)]
    interleaved = [[] for _ in range(n)]
    for step in range(25):
        for k, s in enumerate(sessions):
            s.set({"wheel_force": forces[k][step]})
            s.step(1e-4)
            interleaved[k].append(s.get(OUT))
    for s in sessions:
        s.close()
    solo = []
    for k in range(n):
        with NativeSession(path, f"solo{k}") as s:
            s.initialise()
            solo.append(s.run(forces[k], [1e-4] * 25).tolist())
    return dict(interleaved=[np.array(y).tolist() for y in interleaved], solo=solo)
