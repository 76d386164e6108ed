"""Native (compiled C) FMU cost: export time, microseconds per co-simulation step in a C
host and through fmpy, real-time factor at h = 1e-5 s, and agreement with the library's
stepper.

    python benchmarks/native_fmu_benchmark.py [--steps 200000] [--fmpy-steps 20000]

For TwoDof (Model 1) and FE2D (Model 2, default parameters, reduced as its pythonfmu
FMU is): exports the FMI 2 and FMI 3 native FMUs with the system compiler (export time
= building the model + reduction + modal form + code generation + compile + zip, as a
user runs it), then
  * C host: tests/fmu/native_host/fmi{2,3}_stream_host.c compiled with cc -O2, in a
    process with no Python; per step setReal(force) + doStep(h) + getReal(2 outputs),
    median of 5 repetitions of --steps steps;
  * fmpy: a plain FMU2Slave / FMU3Slave loop, the same three calls per step;
  * agreement: max |y_FMU - y_ZohStepper| / max |y| over 2000 steps with random
    forces and a change of step size.
Real-time factor = h / (time per step).  Prints a table; asserts nothing.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "export"))

MODELS = {"two_dof": "TwoDofTrack", "fe2d": "FE2DTrack"}
H = 1e-5


def _variables(model):
    from export_helpers import pythonfmu_variables, units

    return pythonfmu_variables(model), units()


def _c_host_ns(fmu: Path, version: int, identifier: str, steps: int, folder: Path, host: Path) -> float:
    from fmpy import read_model_description

    unpacked = folder / f"{identifier}{version}"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unpacked)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    binary = unpacked / "binaries" / ("linux64" if version == 2 else "x86_64-linux") / f"{identifier}.so"
    run = subprocess.run([str(host), str(binary), md.guid, str(vr["wheel_force"]),
                          f"{vr['rail_displacement']},{vr['rail_velocity']}", "bench", str(steps), repr(H)],
                         capture_output=True, text=True, env={}, check=True)
    return float(run.stdout.split()[1])


def _fmpy_us(fmu: Path, steps: int) -> float:
    from native_session import NativeSession

    with NativeSession(str(fmu), logging=False) as s:
        s.initialise()
        vr_in = [s.vr["wheel_force"]]
        vr_out = [s.vr["rail_displacement"], s.vr["rail_velocity"]]
        f = s.fmu
        set_, get_ = (f.setReal, f.getReal) if s.version == 2 else (f.setFloat64, f.getFloat64)
        forces = (1e5 * np.sin(0.01 * np.arange(steps))).tolist()
        t = 0.0
        t0 = time.perf_counter()
        for u in forces:
            set_(vr_in, [u])
            f.doStep(t, H)
            get_(vr_out)
            t += H
        return 1e6 * (time.perf_counter() - t0) / steps


def _agreement(fmu: Path, ss) -> float:
    from export_helpers import zoh_reference
    from native_session import NativeSession

    rng = np.random.default_rng(5)
    n = 2000
    forces = 1e5 * rng.standard_normal(n)
    steps = np.where(np.arange(n) < n // 2, 1e-5, 5e-5)
    y_ref, _ = zoh_reference(ss, forces, steps)
    with NativeSession(str(fmu), logging=False) as s:
        s.initialise()
        y = s.run(forces, steps)
    return float((np.abs(y - y_ref).max(axis=0) / np.abs(y_ref).max(axis=0)).max())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="steps per C-host repetition")
    parser.add_argument("--fmpy-steps", type=int, default=20_000, help="steps of the fmpy loop")
    args = parser.parse_args(argv)

    from trackcore import registry
    from trackcore.export import export_fmu, export_model, find_c_compiler
    from trackcore.export.model import parameter_values, reduced_state_space
    from trackcore.parameters import TrackParameters

    cc = find_c_compiler()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        hosts = {}
        for version in (2, 3):
            hosts[version] = tmp / f"host{version}"
            subprocess.run(cc + ["-std=c99", "-O2", "-o", str(hosts[version]),
                                 str(ROOT / "tests" / "fmu" / "native_host" / f"fmi{version}_stream_host.c"),
                                 "-ldl", "-lm"], check=True)
        for model, identifier in MODELS.items():
            variables, units = _variables(model)
            for version in (2, 3):
                t0 = time.perf_counter()
                path, timing = export_model(model, out=tmp / f"{identifier}{version}.fmu", fmi_version=version,
                                            variables=variables, units=units, model_identifier=identifier)
                export_s = time.perf_counter() - t0
                ns = _c_host_ns(path, version, identifier, args.steps, tmp, hosts[version])
                us = _fmpy_us(path, args.fmpy_steps)
                # agreement: an FMU of the very state space the reference steps
                ss = reduced_state_space(model)
                same = export_fmu(ss, variables, model_identifier=identifier, description="", provenance={},
                                  units=units, fmi_version=version, out=tmp / f"{identifier}{version}-same.fmu",
                                  parameter_values=parameter_values(variables, TrackParameters(),
                                                                    registry.parse_options(model),
                                                                    f_max=2000.0, tolerance=0.01))
                rows.append((identifier, version, ss.n_states, export_s, timing["state_space_s"], ns / 1e3,
                             H / (ns * 1e-9), us, H / (us * 1e-6), _agreement(same, ss)))
    import os

    try:
        import threadpoolctl  # noqa: F401
        threads = "one BLAS thread during the export (threadpoolctl)"
    except ImportError:
        threads = "BLAS threads as the library starts them (threadpoolctl not installed)"
    print(f"native FMUs, h = {H:g} s, compiler {' '.join(cc)}, load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores, {threads}")
    print(f"{'FMU':<12} {'FMI':>3} {'states':>6} {'export [s]':>10} {'(model+red.)':>12} "
          f"{'C host [us]':>11} {'RTF':>7} {'fmpy [us]':>9} {'RTF':>6} {'max rel. diff':>13}")
    for name, version, n, export_s, model_s, c_us, c_rtf, f_us, f_rtf, agree in rows:
        print(f"{name:<12} {version:>3} {n:>6} {export_s:>10.2f} {model_s:>12.2f} {c_us:>11.3f} {c_rtf:>7.1f} "
              f"{f_us:>9.2f} {f_rtf:>6.2f} {agree:>13.2e}")
    print("export = model build + reduction + modal form + C generation + compile + zip; C host: setReal + "
          "doStep + getReal per step, no Python in the process; RTF = h / time per step; max rel. diff: against "
          "trackcore.statespace.ZohStepper, relative to the peak output")
    return 0


if __name__ == "__main__":
    sys.exit(main())
