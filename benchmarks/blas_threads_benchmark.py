"""BLAS threads: how long the FMUs' model builds take with one BLAS thread (trackcore's
choice, ``trackcore.linalg.BLAS_THREADS``) and with OpenBLAS's default (one per core), on
an idle machine and with other processes keeping the cores busy.

    python benchmarks/blas_threads_benchmark.py [--models fe2d fe3d_rigid_sleeper] [--runs 3] [--load 1]

Each measurement is a fresh Python process that builds ``registry.state_space(model)``
(system, reduction, state space) and the modal ``ZohStepper`` -- what an FMU's
initialisation does, Model 5 with an empty reduced-model cache (a new parameter set) --
with no thread environment variable set; the cases are
interleaved so that both thread settings see the same conditions.  Prints medians and
ratios; asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

WORKER = """
import json, os, sys, tempfile, time
os.environ["TRACKCORE_CACHE"] = tempfile.mkdtemp(prefix="blas_bench_")   # reduce every time (Model 5)
import trackcore.linalg as linalg
linalg.BLAS_THREADS = {threads}
from trackcore import registry, TrackParameters
from trackcore.statespace import ZohStepper
t0 = time.perf_counter()
ss = registry.state_space({model!r}, TrackParameters())
ZohStepper(ss)
print(json.dumps(dict(seconds=time.perf_counter() - t0, states=ss.n_states)))
"""
BUSY = "import time\\nend = time.monotonic() + 3600\\nwhile time.monotonic() < end:\\n    pass\\n"


def one(model: str, threads) -> dict:
    out = subprocess.run([sys.executable, "-c", WORKER.format(model=model, threads=threads)], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", nargs="*", default=["fe2d", "fe3d_rigid_sleeper", "fe3d_flexible_sleeper"])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--load", type=int, default=1, help="busy processes in the loaded condition")
    args = parser.parse_args(argv)
    settings = {"1 thread (trackcore)": 1, "default (OpenBLAS: one per core)": None}
    times = {(m, s, c): [] for m in args.models for s in settings for c in ("idle", "loaded")}
    states = {}
    for _ in range(args.runs):
        for condition in ("idle", "loaded"):
            loaders = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(args.load)] \
                if condition == "loaded" else []
            try:
                time.sleep(0.5 if loaders else 0)
                for model in args.models:
                    for label, threads in settings.items():
                        r = one(model, threads)
                        times[(model, label, condition)].append(r["seconds"])
                        states[model] = r["states"]
                        print(f"  {condition:6s} {model} {label}: {r['seconds']:.2f} s", file=sys.stderr, flush=True)
            finally:
                for p in loaders:
                    p.kill()
                    p.wait()
    print(f"Model build + reduction + modal stepper (an FMU's initialisation), fresh processes, median of "
          f"{args.runs}; {os.cpu_count()} cores; loaded = {args.load} busy process(es); load average at the end "
          f"{os.getloadavg()[0]:.1f}")
    w = max(len(m) for m in args.models)
    print(f"{'model':<{w}} {'states':>6} {'1 thread idle':>14} {'default idle':>13} {'1 thread loaded':>16} "
          f"{'default loaded':>15} {'default/1 idle':>15} {'default/1 loaded':>17}")
    for m in args.models:
        med = {k[1:]: statistics.median(v) for k, v in times.items() if k[0] == m}
        one_i, def_i = med[("1 thread (trackcore)", "idle")], med[("default (OpenBLAS: one per core)", "idle")]
        one_l, def_l = med[("1 thread (trackcore)", "loaded")], med[("default (OpenBLAS: one per core)", "loaded")]
        print(f"{m:<{w}} {states[m]:>6} {one_i:>13.2f}s {def_i:>12.2f}s {one_l:>15.2f}s {def_l:>14.2f}s "
              f"{def_i / one_i:>15.2f} {def_l / one_l:>17.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
