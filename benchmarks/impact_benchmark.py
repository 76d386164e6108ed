"""Impact simulation benchmark: wall time and real-time factor of a converged 0.1 s
impact run (50 mm wheel flat at 100 km/h, 600 kg wheel, 100 kN) per model on its
reduced state space, and of the full FE model with Newmark for Model 2 at the same
accuracy, with the ratio.

    python benchmarks/impact_benchmark.py             # the timing table
    python benchmarks/impact_benchmark.py --accuracy  # also the accuracy tables

The accuracy tables (``--accuracy``, ~15 minutes): the peak force against the
reduction band (and the FMUs' own 2 kHz reduction) and the time step, the reduced against the full FE model (Models 2-4),
and the linear limit against the analytical receptance.  Speed is measured here, never
asserted in tests.  Rows are :class:`Case` entries; the wheel-on-track FMU row runs
WheelOnFE2DTrack.fmu (built here) with fmpy at a 1 ms communication step (its internal
step is the library's 1e-5 s; "build" is its initialisation, "step" the communication
step).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from trackcore import analytical
from trackcore.interaction import (HertzContact, Sine, Vehicle, WheelFlat, build_track, linearised_stiffness,
                                   simulate_impact)
from trackcore.parameters import TrackParameters

DURATION = 0.1
SPEED = 100 / 3.6
FLAT = WheelFlat(0.05)


@dataclass
class Case:
    """One row: ``label``, and ``run()`` -> dict(run_s, build_s, states, peak_n, step_s)."""

    label: str
    run: Callable[[], dict]


def _reduced(model: str, f_max: float | None = None) -> Callable[[], dict]:
    def run():
        kw = {} if f_max is None else {"f_max": f_max}
        t0 = time.perf_counter()
        track = build_track(model, **kw)
        build = time.perf_counter() - t0
        res = simulate_impact(model, irregularity=FLAT, speed=SPEED, duration=DURATION, track=track)
        return dict(run_s=res.meta["run_time_s"], build_s=build, states=track.n_states, peak_n=res.peak_force(),
                    step_s=res.meta["time_step_s"], cache=track.info.get("cache", "-"))
    return run


def _full(model: str, step: float) -> Callable[[], dict]:
    def run():
        track = build_track(model)
        res = simulate_impact(model, irregularity=FLAT, speed=SPEED, duration=DURATION, track=track,
                              method="full", time_step=step)
        return dict(run_s=res.meta["run_time_s"], build_s=0.0, states=2 * track.system.n_dofs,
                    peak_n=res.peak_force(), step_s=step, cache="-")
    return run


def _wheel_on_track_fmu(name: str, step: float = 1e-3) -> Callable[[], dict]:
    """The wheel-on-track FMU ``name`` through fmpy at communication step ``step`` [s],
    the vehicle force held at the static load: build_s is its initialisation (the
    reduced model from the disk cache), run_s the 0.1 s run."""
    def run():
        from force_in_contact_benchmark import built_fmu

        from trackcore.fmu_host import FmuSession

        path = built_fmu(name)
        with FmuSession(path) as s:
            t0 = time.perf_counter()
            s.initialise()
            build = time.perf_counter() - t0
            states = s.fmu.getInteger([s.vr["n_states"]])[0]
            t0 = time.perf_counter()
            y = s.run(np.full(round(DURATION / step), Vehicle().static_wheel_load), step, input_name="vehicle_force",
                      outputs=("contact_force_max",))
            run_s = time.perf_counter() - t0
        return dict(run_s=run_s, build_s=build, states=int(states), peak_n=float(y.max()), step_s=step,
                    cache="-")
    return run


def newmark_reference() -> float:
    """Peak force [N] of Model 2 (flat at 100 km/h) on the full FE model: Richardson
    extrapolation of Newmark at 1e-6 and 5e-7 s."""
    track = build_track("fe2d")
    peak = [simulate_impact("fe2d", irregularity=FLAT, speed=SPEED, track=track, method="full",
                            time_step=h).peak_force() for h in (1e-6, 5e-7)]
    return peak[1] + (peak[1] - peak[0]) / 3


def full_step_for_accuracy(reference: float, error: float) -> tuple[float, dict]:
    """The largest Newmark step (1e-5 s, halved) whose peak-force error for Model 2 is at
    most ``error`` (relative to ``reference``); returns (step, errors by step)."""
    track = build_track("fe2d")
    errors = {}
    h = 1e-5
    while True:
        p = simulate_impact("fe2d", irregularity=FLAT, speed=SPEED, track=track, method="full",
                            time_step=h).peak_force()
        errors[h] = abs(p / reference - 1)
        if errors[h] <= error or h < 1e-6:
            return h, errors
        h /= 2


def timing_cases(full_step: float) -> list[Case]:
    """The rows of the timing table."""
    return [Case("Model 1 two_dof (exact)", _reduced("two_dof")),
            Case("Model 2 fe2d reduced", _reduced("fe2d")),
            Case("Model 3 fe3d_rigid_sleeper reduced", _reduced("fe3d_rigid_sleeper")),
            Case("Model 4 fe3d_flexible_sleeper reduced", _reduced("fe3d_flexible_sleeper")),
            Case("Model 5 fe3d_ballast reduced (2 kHz)", _reduced("fe3d_ballast", 2000.0)),
            Case("Model 2 fe2d full FE, Newmark", _full("fe2d", full_step)),
            Case("WheelOnFE2DTrack.fmu, fmpy, h = 1e-3 s", _wheel_on_track_fmu("WheelOnFE2DTrack"))]


def timing_table() -> None:
    track = build_track("fe2d")
    red = simulate_impact("fe2d", irregularity=FLAT, speed=SPEED, track=track).peak_force()
    ref = newmark_reference()
    red_err = abs(red / ref - 1)
    step, errors = full_step_for_accuracy(ref, red_err)
    print(f"Model 2, flat 50 mm at 100 km/h: reference peak (Newmark 1e-6/5e-7 s, Richardson) {ref:.1f} N; "
          f"reduced model (default band and step) error {100 * red_err:.4f} %")
    print("Newmark peak error by step: " + ", ".join(f"{h:.3g} s {100 * e:.4f} %" for h, e in errors.items()))
    print(f"-> full FE at the same accuracy: Newmark step {step:.3g} s\n")
    print(f"{'case':42s} {'states':>7s} {'step [s]':>9s} {'build [s]':>10s} {'cache':>6s} {'run 0.1 s [s]':>14s} "
          f"{'x real time':>12s} {'peak [kN]':>10s}")
    rows = {}
    for case in timing_cases(step):
        r = case.run()
        rows[case.label] = r
        print(f"{case.label:42s} {r['states']:7d} {r['step_s']:9.3g} {r['build_s']:10.2f} {r['cache']:>6s} "
              f"{r['run_s']:14.3f} {r['run_s'] / DURATION:12.2f} {r['peak_n'] / 1e3:10.2f}", flush=True)
    ratio = rows["Model 2 fe2d full FE, Newmark"]["run_s"] / rows["Model 2 fe2d reduced"]["run_s"]
    print(f"\nModel 2: full FE Newmark / reduced run time = {ratio:.1f} (goal >= 20)")


def accuracy_tables() -> None:
    print("\n## Peak force of Model 2 against the reduction band (flat 50 mm), against full FE Newmark h = 1e-6 s")
    ref = {}
    for kmh in (50.0, 100.0):
        track = build_track("fe2d")
        ref[kmh] = simulate_impact("fe2d", irregularity=FLAT, speed=kmh / 3.6, track=track, method="full",
                                   time_step=1e-6)
    print(f"{'f_max [Hz]':>10s} {'reduction':>9s} {'states':>7s} {'build [s]':>10s} {'peak err 50 km/h':>17s} "
          f"{'hist 50':>8s} {'peak err 100 km/h':>18s} {'hist 100':>9s}")
    for f_max, reduction in ((2000.0, "krylov"), (2000.0, "arnoldi"), (3000.0, "arnoldi"), (4000.0, "arnoldi"),
                             (5000.0, "arnoldi"), (6000.0, "arnoldi")):
        t0 = time.perf_counter()
        track = build_track("fe2d", f_max=f_max, reduction=reduction)
        build = time.perf_counter() - t0
        cells = []
        for kmh in (50.0, 100.0):
            full = ref[kmh]
            red = simulate_impact("fe2d", irregularity=FLAT, speed=kmh / 3.6, track=track)
            ratio = int(round(red.meta["time_step_s"] / 1e-6))
            hist = np.max(np.abs(red.contact_force[:, 0] - full.contact_force[::ratio, 0][: red.time.size]))
            cells += [f"{100 * (red.peak_force() / full.peak_force() - 1):+.3f} %",
                      f"{100 * hist / full.peak_force():.3f} %"]
        print(f"{f_max:10.0f} {reduction:>9s} {track.n_states:7d} {build:10.1f} {cells[0]:>17s} {cells[1]:>8s} "
              f"{cells[2]:>18s} {cells[3]:>9s}", flush=True)

    print("\n## Peak force of Model 2 (5 kHz) against the time step, relative to h = 1e-6 s")
    track = build_track("fe2d")
    cases = (("flat 50 mm", FLAT, 100.0), ("flat 50 mm", FLAT, 200.0),
             ("joint 20 mrad/0.5 m", None, 100.0), ("joint 20 mrad/0.5 m", None, 200.0))
    from trackcore.interaction import DippedJoint
    steps = (1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 4e-5, 8e-5)
    print(f"{'case':28s} " + " ".join(f"{h:>9.0e}" for h in steps[1:]))
    for name, irr, kmh in cases:
        irr = irr or DippedJoint(0.02, 0.5)
        peaks = [simulate_impact("fe2d", irregularity=irr, speed=kmh / 3.6, time_step=h, track=track).peak_force()
                 for h in steps]
        print(f"{name + f' {kmh:g} km/h':28s} " + " ".join(f"{100 * (p / peaks[0] - 1):+8.4f}%" for p in peaks[1:]),
              flush=True)

    print("\n## Reduced (5 kHz, h = 1e-5 s) against full FE (Newmark, h = 2e-6 s), flat 50 mm at 100 km/h")
    for model in ("fe2d", "fe3d_rigid_sleeper", "fe3d_flexible_sleeper"):
        track = build_track(model)
        red = simulate_impact(model, irregularity=FLAT, speed=SPEED, track=track)
        full = simulate_impact(model, irregularity=FLAT, speed=SPEED, track=track, method="full", time_step=2e-6)
        hist = np.max(np.abs(red.contact_force - full.contact_force[::5][: red.time.size]))
        print(f"{model:24s} peak {red.peak_force() / 1e3:8.2f} kN vs {full.peak_force() / 1e3:8.2f} kN "
              f"({100 * (red.peak_force() / full.peak_force() - 1):+.3f} %), history {100 * hist / full.peak_force():.3f} "
              f"% of peak, loss of contact {1e3 * red.summary()['loss_of_contact_s']:.4f} vs "
              f"{1e3 * full.summary()['loss_of_contact_s']:.4f} ms", flush=True)

    print("\n## Linear limit: Model 2 (67 sleepers, 16 elements/span, absorbing ends, 2.5 kHz), roughness 0.1 um")
    params = TrackParameters()
    opts = dict(elements_per_span=16, ends="absorbing")
    track = build_track("fe2d", params, opts, f_max=2500.0)
    veh = Vehicle()
    k_h = linearised_stiffness(veh.static_wheel_load, HertzContact().constant(veh.wheel_radius))
    print(f"{'f [Hz]':>7s} {'amplitude [N]':>14s} {'vs analytical':>14s} {'vs full FE':>11s}")
    for f in (20.0, 50.0, 100.0, 200.0, 400.0, 700.0, 850.0, 950.0, 1200.0, 1600.0, 2000.0):
        w = 2 * math.pi * f
        duration = 0.35 if 890 <= f <= 1030 else (0.25 + 4 / f if f < 50 else 0.1 + 6 / f)
        res = simulate_impact("fe2d", params, opts, irregularity=Sine(20.0 / f, 1e-7), speed=20.0,
                              duration=duration, track=track)
        t, F = res.time, res.contact_force[:, 0]
        m = t >= t[-1] - 4 / f
        x = np.column_stack([np.cos(w * t[m]), np.sin(w * t[m]), np.ones(m.sum())])
        c, *_ = np.linalg.lstsq(x, F[m], rcond=None)
        amp = math.hypot(c[0], c[1])
        out = []
        for alpha in (analytical.discrete_receptance(params, [f], "sleeper")[0], track.system.receptance([f])[0, 0, 0]):
            out.append(amp / (1e-7 / abs(-1 / (veh.wheel_mass * w**2) + 1 / k_h + alpha)) - 1)
        print(f"{f:7.0f} {amp:14.4f} {100 * out[0]:+13.3f}% {100 * out[1]:+10.3f}%", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--accuracy", action="store_true", help="also print the accuracy tables (several minutes)")
    args = p.parse_args(argv)
    timing_table()
    if args.accuracy:
        accuracy_tables()
    return 0


if __name__ == "__main__":
    sys.exit(main())
