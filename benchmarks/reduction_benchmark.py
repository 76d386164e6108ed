"""Benchmark: state-space models for the FMUs -- reduction order, build time, accuracy,
and the cost of one exact zero-order-hold step.

    OMP_NUM_THREADS=1 python benchmarks/reduction_benchmark.py [--steps 20000] [--large]
                                                               [--only NAME ...]

For each case: full dofs, reduced states, the time to build the state space
(``statespace.state_space_model``: reduction + conversion; wall clock, best of
``--repeat``), the largest complex relative error of the reduced receptance against the
full FE receptance (direct sparse solves) on the 400-point log grid 10 Hz - 2 kHz, the
reduction's own estimate of it, and the microseconds per ``ZohStepper.step`` in a plain
Python loop (input as a list, as the FMU passes it) at h = 1e-5 s and 1e-4 s.

``--large`` adds Model 2 meshed with 1300 elements per span (171,669 dof, the size of
the paper's Model 5 but banded 2D): its error is checked at 20 frequencies only, and its
build uses the big-model settings (moments=3, search_points=30, check_points=100).
"""
from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from trackcore import registry
from trackcore.models import fe2d
from trackcore.parameters import TrackParameters
from trackcore.reduction import receptance_error, reduce_system
from trackcore.statespace import state_space_model
from trackcore.statespace import ZohStepper
from trackcore.system import SecondOrderSystem, log_frequencies


def two_input_fe2d() -> SecondOrderSystem:
    """Model 2 with a second wheel force two spans (1.3 m) from the first (MIMO case)."""
    s = fe2d.build(TrackParameters())
    b = np.zeros((s.n_dofs, 2))
    b[2 * s.info["load_node"], 0] = 1.0
    b[2 * (s.info["load_node"] + 2 * s.info["elements_per_span"]), 1] = 1.0
    return SecondOrderSystem(s.mass, s.damping, s.stiffness, b, b.T, input_names=("wheel_force_1", "wheel_force_2"),
                             output_names=("rail_displacement_1", "rail_displacement_2"), info=dict(model="fe2d_2in"))


def cases(large: bool):
    """(name, system builder, reduce options, error-check frequencies)."""
    grid = log_frequencies()
    out = [
        ("two_dof (Model 1)", lambda: registry.build_system("two_dof"), {}, grid),
        ("fe2d free, sleeper", lambda: registry.build_system("fe2d"), {}, grid),
        ("fe2d free, moments=3", lambda: registry.build_system("fe2d"), dict(moments=3), grid),
        ("fe2d free, midspan", lambda: registry.build_system("fe2d", load_position="midspan"), {}, grid),
        ("fe2d absorbing", lambda: registry.build_system("fe2d", ends="absorbing"), {}, grid),
        ("fe2d 2 inputs", two_input_fe2d, {}, grid),
    ]
    for name in ("fe3d_rigid_sleeper", "fe3d_flexible_sleeper"):
        if name in registry.MODELS:
            out.append((f"{name} (2 in)", lambda name=name: registry.build_system(name), {}, grid))
    if large:
        out.append(("fe2d n=1300/span", lambda: fe2d.build(TrackParameters(), elements_per_span=1300),
                    dict(moments=3, search_points=30, check_points=100), grid[::20]))
    return out


def us_per_step(stepper: ZohStepper, h: float, steps: int) -> float:
    """Best of 3 plain-loop runs, microseconds per step."""
    u = [1.0e4] * len(stepper.ss.input_names)
    stepper.step(u, h)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(steps):
            stepper.step(u, h)
        best = min(best, (time.perf_counter() - t0) / steps)
    stepper.reset()
    return best * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per timing loop")
    ap.add_argument("--repeat", type=int, default=2, help="builds per case (best time reported)")
    ap.add_argument("--large", action="store_true", help="add the 171,669-dof Model 2 mesh")
    ap.add_argument("--only", nargs="*", help="only cases whose name contains one of these")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python {platform.python_version()}, "
          f"numpy {np.__version__}")
    head = (f"{'model':30s} {'dofs':>7s} {'states':>6s} {'LUs':>4s} {'build [s]':>9s} {'max err':>8s} "
            f"{'estimate':>8s} {'us/step 1e-5':>12s} {'us/step 1e-4':>12s}")
    print(head)
    print("-" * len(head))
    for name, build, options, f_check in cases(args.large):
        if args.only and not any(o in name for o in args.only):
            continue
        system = build()
        best, ss = np.inf, None
        for _ in range(1 if system.n_dofs > 20000 else args.repeat):
            t0 = time.perf_counter()
            if options:
                ss = state_space_model(reduce_system(system, **options))
            else:
                ss = state_space_model(system)
            best = min(best, time.perf_counter() - t0)
        h_full = system.receptance(f_check)
        h_ss = ss.frequency_response(f_check)[:, :system.output_matrix.shape[0], :]
        err = receptance_error(h_ss, h_full).max()
        stepper = ZohStepper(ss)
        t5, t4 = (us_per_step(stepper, h, args.steps) for h in (1e-5, 1e-4))
        n_lu = ss.info.get("n_factorizations", 0)
        print(f"{name:30s} {system.n_dofs:7d} {ss.n_states:6d} {n_lu:4d} {best:9.3f} {err:8.2e} "
              f"{ss.info['max_error_estimate']:8.2e} {t5:12.2f} {t4:12.2f}", flush=True)


if __name__ == "__main__":
    main()
