"""Cost per communication step of the native wheel-on-track FMUs (``trackcore export
MODEL --wheel-on-track``) at h = 1e-3 s, through fmpy and in the C host of the tests
(no Python in the process), beside the pythonfmu wheel-on-track FMUs through fmpy and
the library's own loop (``InteractionStepper.advance``).  Prints a table; asserts nothing.

    python benchmarks/native_wheel_benchmark.py [--steps 300] [--c-steps 3000]

Every FMU is run from static equilibrium with the defaults (600 kg wheel, 100 kN, 50 mm
flat at 100 km/h, internal step 1e-5 s: 100 internal steps per communication step),
vehicle force 100 kN +- 20 kN on every wheel.  fmpy: a plain FMU2Slave loop (setReal of
the vehicle forces, doStep, getReal of every output), median of 5 runs; C host:
tests/fmu/native_host/fmi2_stream_host.c bench mode, median of 5 runs.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "fmu")]

H = 1e-3
MODELS = [("WheelOnTwoDofTrack", "two_dof"), ("WheelOnFE2DTrack", "fe2d"),
          ("WheelOnFE3DRigidSleeperTrack", "fe3d_rigid_sleeper"),
          ("WheelOnFE3DFlexibleSleeperTrack", "fe3d_flexible_sleeper"), ("WheelOnFE3DBallastTrack", "fe3d_ballast")]


def _io(md):
    """(vehicle force value references, output value references) of a model description."""
    inputs = [v.valueReference for v in md.modelVariables if v.name.startswith("vehicle_force")]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return inputs, outputs


def fmpy_seconds_per_step(path: Path, steps: int) -> float:
    import math

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    vr_in, out = _io(md)
    folder = extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="bench")
    fmu.instantiate()
    times = []
    for _ in range(5):
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t, t0 = 0.0, time.perf_counter()
        for k in range(steps):
            fmu.setReal(vr_in, [1e5 + 2e4 * math.sin(0.01 * k)] * len(vr_in))
            fmu.doStep(t, H)
            fmu.getReal(out)
            t += H
        times.append((time.perf_counter() - t0) / steps)
        fmu.reset()
    fmu.freeInstance()
    return statistics.median(times)


def c_host_seconds_per_step(host: Path, path: Path, folder: Path, steps: int) -> float:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    vr_in, out = _io(md)
    unpacked = folder / path.stem
    with zipfile.ZipFile(path) as z:
        z.extractall(unpacked)
    binary = unpacked / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    run = subprocess.run([str(host), str(binary), md.guid, ",".join(map(str, vr_in)), ",".join(map(str, out)),
                          "bench", str(steps), repr(H), "1e5", "2e4"], capture_output=True, text=True, env={},
                         check=True)
    return 1e-9 * float(run.stdout.split()[1])


def library_seconds_per_step(model: str, steps: int) -> float:
    import math

    from trackcore.export.wheel import wheel_stepper, wheel_values

    values = wheel_values(model)
    band = {} if model == "two_dof" else {"f_max": 2000.0 if model == "fe3d_ballast" else 5000.0, "tolerance": 0.01}
    stepper, _, _ = wheel_stepper(model, None, None, values, **band)
    n = stepper.n_contacts
    state = stepper.get_state()
    times = []
    for _ in range(5):
        stepper.set_state(state)
        t0 = time.perf_counter()
        for k in range(steps):
            stepper.advance(H, [1e5 + 2e4 * math.sin(0.01 * k)] * n, None, [0.0] * n, [0.0] * n, record=True)
        times.append((time.perf_counter() - t0) / steps)
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="fmpy / library steps per run (default 300)")
    parser.add_argument("--c-steps", type=int, default=3000, help="C host steps per run (default 3000)")
    parser.add_argument("--no-pythonfmu", action="store_true", help="leave out the pythonfmu FMUs")
    args = parser.parse_args(argv)

    from fmu_helpers import load_build_fmus

    from trackcore.export import export_model, find_c_compiler

    with tempfile.TemporaryDirectory(prefix="wheel-bench-") as tmp:
        tmp = Path(tmp)
        host = tmp / "fmi2_stream_host"
        subprocess.run(find_c_compiler() + ["-std=c99", "-O2", "-o", str(host),
                                            str(ROOT / "tests" / "fmu" / "native_host" / "fmi2_stream_host.c"),
                                            "-ldl", "-lm"], check=True)
        build_fmus = None if args.no_pythonfmu else load_build_fmus()
        rows = []
        for name, model in MODELS:
            print(f"{name}: exporting ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            native, _ = export_model(model, out=tmp / f"{name}.fmu", interface="wheel_on_track",
                                     model_identifier=name)
            export_s = time.perf_counter() - t0
            print(f"{name}: measuring ...", file=sys.stderr, flush=True)
            row = dict(name=name, export_s=export_s, fmpy=fmpy_seconds_per_step(native, args.steps),
                       c=c_host_seconds_per_step(host, native, tmp, args.c_steps),
                       lib=library_seconds_per_step(model, args.steps), py=None)
            if build_fmus is not None:
                (built,) = build_fmus.build(tmp / "py", [name])
                row["py"] = fmpy_seconds_per_step(built.path, args.steps)
            rows.append(row)
    load = os.getloadavg()[0]
    print(f"\nh = {H:g} s (100 internal steps of 1e-5 s per communication step); load average {load:.1f}; "
          f"median of 5 runs; us per communication step\n")
    head = (f"{'FMU':<31} {'export s':>8} | {'native C host':>13} {'native fmpy':>11} | {'pythonfmu fmpy':>14} "
            f"{'library loop':>12} | {'RTF native C':>12}")
    print(head)
    print("-" * len(head))
    for r in rows:
        py = f"{1e6 * r['py']:14.1f}" if r["py"] is not None else f"{'-':>14}"
        print(f"{r['name']:<31} {r['export_s']:8.2f} | {1e6 * r['c']:13.1f} {1e6 * r['fmpy']:11.1f} | {py} "
              f"{1e6 * r['lib']:12.1f} | {H / r['c']:12.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
