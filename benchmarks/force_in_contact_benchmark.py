"""How large a communication step a force-in track FMU (FE2DTrack.fmu) tolerates when the
wheel and the stiff Hertz contact are integrated outside it, by co-simulation with fmpy.

    python benchmarks/force_in_contact_benchmark.py [--fmu FE2DTrack.fmu] [--speed 27.78]

The loop (the obvious explicit coupling): at t_k the contact force
F_k = C_H max(z_w - u_r + r, 0)^1.5 from the wheel displacement z_w (integrated here, in
closed form for the held forces), the FMU's rail displacement u_r and the flat's
wheel-centre trajectory r; F_k is the FMU's wheel_force over [t_k, t_k + h] and pushes
the wheel up over the same step (with the static load W down).  The track is first
brought to its static deflection under W (0.3 s of held W, the slowest track pole decays
as e^-41t), then the wheel is put on it at the static compression, at rest.

Printed per h: whether the loop chatters (the contact opens in the last 20 ms of the run,
or the force departs from the monolithic run's there by more than 10 % of W, or before
the flat arrives, t < 10 ms, from W by more than 1 %), the peak force of a 50 mm flat at the
given speed, and its error against the monolithic solution of the same reduced track
(the library's ``simulate_impact`` on the FMU's own 2 kHz Krylov reduction, internal
step 1e-6 s).  Speed is measured here, never asserted in tests.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trackcore.fmi.variables import REDUCTION_DEFAULTS
from trackcore.fmu_host import FmuSession
from trackcore.interaction import (
    HertzContact,
    Vehicle,
    WheelFlat,
    build_track,
    simulate_impact,
    static_compression,
)

ROOT = Path(__file__).resolve().parents[1]
STEPS = (1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 3e-5, 4e-5, 5e-5, 7e-5, 1e-4, 2e-4)
LEAD_IN = 0.010             # [s] static phase before the flat (chatter check)
AFTER = 0.04                # [s] run after the flat
TAIL = 0.02                 # [s] the last part of the run, checked for chatter
SETTLE = 0.3                # [s] the track under the held static load before the wheel is put on


def built_fmu(name: str) -> str:
    """Path of FMU ``name`` (slave class, e.g. 'FE2DTrack') built by build_fmus.py into a
    temporary folder."""
    sys.path.insert(0, str(ROOT / "tests" / "fmu"))
    from fmu_helpers import load_build_fmus

    (built,) = load_build_fmus().build(Path(tempfile.mkdtemp(prefix="trackcore_fmu_")), [name])
    return str(built.path)


def _duration(speed, flat) -> float:
    """Run length [s]: until the flat has passed, plus AFTER."""
    return (flat.position + flat.length) / speed + AFTER


def cosimulate(fmu_path: str, h: float, speed: float, flat: WheelFlat) -> dict:
    """The explicit wheel-contact-FMU loop at communication step h [s]; returns the
    contact force [N] after every step, times [s], wall time [s]."""
    vehicle, contact = Vehicle(), HertzContact()
    m, w = vehicle.wheel_mass, vehicle.static_wheel_load
    c_h = contact.constant(vehicle.wheel_radius)
    n_lead = round(LEAD_IN / h)
    n = round(_duration(speed, flat) / h)
    with FmuSession(fmu_path) as s:
        s.initialise()
        s.run(np.full(round(SETTLE / 1e-4), w), 1e-4)                   # static deflection under W
        fmu, vr_in, vr_out = s.fmu, [s.vr["wheel_force"]], [s.vr["rail_displacement"]]
        t0s = s.time
        u = fmu.getReal(vr_out)[0]
        z, v = u + static_compression(w, c_h) - float(flat(0.0)), 0.0
        forces = np.empty(n)
        t_wall = time.perf_counter()
        for k in range(n):
            delta = z - u + float(flat(speed * k * h))
            f = c_h * delta ** 1.5 if delta > 0 else 0.0
            fmu.setReal(vr_in, [f])
            fmu.doStep(t0s + k * h, h)
            a = (w - f) / m
            z, v = z + v * h + 0.5 * a * h * h, v + a * h
            u = fmu.getReal(vr_out)[0]
            forces[k] = f
        wall = time.perf_counter() - t_wall
    return dict(force=forces, time=h * np.arange(n), wall=wall, steps=n, lead=forces[1:n_lead] / w - 1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu", help="FE2DTrack.fmu (default: built here into a temporary folder)")
    p.add_argument("--speed", type=float, default=100 / 3.6, help="speed [m/s] (default 100 km/h)")
    args = p.parse_args(argv)
    flat = WheelFlat(0.05, position=LEAD_IN * args.speed)
    path = args.fmu or built_fmu("FE2DTrack")
    track = build_track("fe2d", f_max=REDUCTION_DEFAULTS["reduction_f_max"],
                        tolerance=REDUCTION_DEFAULTS["reduction_tolerance"], reduction="krylov")
    ref = simulate_impact("fe2d", track=track, irregularity=flat, speed=args.speed, time_step=1e-6,
                          duration=_duration(args.speed, flat) + 1e-4)
    peak_ref = ref.peak_force()
    print(f"FE2DTrack.fmu (Model 2, {track.n_states} states, its own 2 kHz Krylov reduction) with the wheel "
          f"(600 kg, 100 kN) and Hertz contact outside; 50 mm flat at {3.6 * args.speed:.0f} km/h")
    print(f"monolithic reference (simulate_impact on the same reduced track, h = 1e-6 s): peak {peak_ref / 1e3:.2f} kN\n")
    w = Vehicle().static_wheel_load
    print(f"{'h [s]':>8s} {'chatter':>8s} {'lead-in max|F/W-1|':>19s} {'tail max|F-F_ref|/W':>20s} "
          f"{'tail zero-force steps':>22s} {'peak [kN]':>10s} {'peak error':>11s} {'steps':>7s} {'wall [s]':>9s}")
    for h in STEPS:
        r = cosimulate(path, h, args.speed, flat)
        every = round(h / 1e-6)
        f_ref = ref.contact_force[::every, 0][: r["steps"]]
        tail = slice(r["steps"] - round(TAIL / h), r["steps"])
        tail_dev = float(np.abs(r["force"][tail] - f_ref[tail]).max() / w)
        zeros = int(np.count_nonzero(r["force"][tail] == 0.0))
        lead = float(np.abs(r["lead"]).max())
        # chatter: the contact opens again and again, or the force leaves W, where the monolithic run stays in
        # contact near W (the lead-in before the flat, the last 20 ms after it)
        chatter = zeros > 0 or lead > 0.01 or tail_dev > 0.1
        peak = r["force"].max()
        err = peak / peak_ref - 1
        print(f"{h:8.0e} {'yes' if chatter else 'no':>8s} {lead:19.2e} {tail_dev:20.3f} {zeros:22d} "
              f"{peak / 1e3:10.2f} {100 * err:+10.2f}% {r['steps']:7d} {r['wall']:9.2f}", flush=True)
    tail_ref = ref.contact_force[-round(TAIL / 1e-6):, 0]
    print(f"\nmonolithic, last {1e3 * TAIL:g} ms: |F/W - 1| <= {np.abs(tail_ref / w - 1).max():.3f}, "
          f"contact never opens: {bool(np.all(tail_ref > 0))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
