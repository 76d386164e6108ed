"""FMU co-simulation cost: microseconds per communication step, real-time factor, and
start-up (initialisation) times on an idle and on a loaded machine, for the pythonfmu
FMUs and their native (compiled C) twins.

    python benchmarks/fmu_benchmark.py [--steps 20000] [--repeat 5] [--only TwoDofTrack FE2DTrack]
                                       [--baseline REV] [--load 1] [--startup-runs 2]
                                       [--c-steps 200000] [--no-native]

Builds the trackcore FMUs (``build_fmus.build``), their native FMI 2 twins
(``build_fmus.build_native``: ``trackcore.export`` with the default parameters, export
time = model build + reduction + modal form + C + compile + zip), a trivial pythonfmu
FMU (an echo slave: one input copied to two outputs, no physics) and, with ``--baseline
REV``, the same FMUs from the trackcore package of git revision REV (e.g. ``main``), all
in the same run.  Nothing sets thread variables: the FMUs run as a user runs them.

1. Per step: in one fresh Python process, a plain ``fmpy.fmi2.FMU2Slave`` loop --
   setReal(all inputs: wheel forces), doStep(h), getReal(all outputs: rail displacements
   and velocities) -- at h = 1e-4 s and 1e-5 s, the FMUs interleaved run by run so that
   they share the machine's load.  The echo slave is what pythonfmu + fmpy cost by
   themselves; the goal is that the track physics adds no more than that (ratio <= 2).
   Real-time factor = simulated time / wall time = h / (time per step).
   The same loop at h = 1e-5 s is run again while ``--load`` other processes keep the
   CPU busy (pure-Python busy loops); idle, loaded and their ratio side by side.
2. C host (native FMUs): ``tests/fmu/native_host/fmi2_stream_host.c`` compiled with the
   system compiler (-O2), in a process with no Python: per step fmi2SetReal(all inputs)
   + fmi2DoStep(h = 1e-5 s) + fmi2GetReal(all outputs), median of 5 repetitions of
   ``--c-steps`` steps; idle and loaded.
3. Start-up: each FMU instantiated and initialised (model build and reduction) in a
   fresh process, ``--startup-runs`` times idle and as often while ``--load`` other
   processes keep the CPU busy (pure-Python busy loops), the cases interleaved so that a
   baseline and its FMU see the same conditions; medians and their ratios.

Prints tables; asserts nothing.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ECHO = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class EchoSlave(Fmi2Slave):
    """Trivial FMU: outputs y1 = y2 = the input u of the last step."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y1 = 0.0
        self.y2 = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    start=0.0))
        self.register_variable(Real("y1", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        self.register_variable(Real("y2", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        self.y1 = self.u
        self.y2 = self.u
        return True
'''



def worker(paths: list[str], steps: int, step_sizes: list[float], repeat: int) -> dict:
    """In one fresh process: instantiate + initialise every FMU (each model's first
    build in the process: not cached), then time the stepping loops, interleaving the
    FMUs round by round so that they see the same machine load."""
    import numpy as np
    from fmpy import read_model_description

    force = (1e5 * np.random.default_rng(0).standard_normal(steps)).tolist()
    fmus, out = {}, {}
    for path in paths:
        md = read_model_description(path)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        vr_in = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        vr_out = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        fmu, instantiate_s, initialise_s = _start(path, md, "bench")
        n_states = fmu.getInteger([vr["n_states"]])[0] if "n_states" in vr else 0
        fmus[path] = (fmu, vr_in, vr_out)
        out[path] = dict(instantiate_s=instantiate_s, initialise_s=initialise_s, n_states=n_states,
                         runs={repr(h): [] for h in step_sizes})
    times = {path: 0.0 for path in fmus}
    for h in step_sizes:
        for path, (fmu, vr_in, vr_out) in fmus.items():
            fmu.setReal(vr_in, [0.0] * len(vr_in))
            fmu.doStep(times[path], h)  # the first step at a new h computes the coefficients: not timed
            times[path] += h
        for _ in range(repeat):
            for path, (fmu, vr_in, vr_out) in fmus.items():
                t = times[path]
                values = [[u] * len(vr_in) for u in force]
                start = time.perf_counter()
                for u in values:
                    fmu.setReal(vr_in, u)
                    fmu.doStep(t, h)
                    fmu.getReal(vr_out)
                    t += h
                out[path]["runs"][repr(h)].append((time.perf_counter() - start) / steps)
                times[path] = t
    for path, (fmu, _, _) in fmus.items():
        fmu.terminate()
        fmu.freeInstance()
        runs = out[path].pop("runs")
        out[path]["per_step"] = {k: dict(best=min(v), median=statistics.median(v)) for k, v in runs.items()}
    return out


def cold_start(path: str) -> dict:
    """In a fresh process: import fmpy, then time fmi2Instantiate (loads the FMU's Python
    code and numpy/scipy) and initialisation (builds the model) of one FMU."""
    from fmpy import read_model_description

    fmu, instantiate_s, initialise_s = _start(path, read_model_description(path), "cold")
    fmu.terminate()
    fmu.freeInstance()
    return dict(instantiate_s=instantiate_s, initialise_s=initialise_s)


def _start(path: str, md, instance_name: str):
    """Extract, instantiate and initialise one FMU; return it with the seconds taken by
    fmi2Instantiate and by initialisation (setup, enter and exit initialisation mode)."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    unzip = extract(path)
    t0 = time.perf_counter()
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=instance_name)
    fmu.instantiate()
    t1 = time.perf_counter()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, t1 - t0, time.perf_counter() - t1


def _subprocess(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True)
    lines = out.stdout.strip().splitlines()
    if out.returncode != 0:
        if lines and lines[-1].startswith("{"):
            # pythonfmu's teardown (README, FMUs: "Limits of pythonfmu") aborted the worker at
            # interpreter exit, after it had printed every measurement: keep them, say so
            print(f"  (worker exited with {out.returncode} at interpreter teardown after its results: "
                  f"{out.stderr.strip().splitlines()[-1] if out.stderr.strip() else ''})", file=sys.stderr, flush=True)
        else:
            raise RuntimeError(f"benchmark worker failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(lines[-1])


BUSY = "import time\nend = time.monotonic() + 3600\nwhile time.monotonic() < end:\n    pass\n"


@contextlib.contextmanager
def busy_processes(n: int):
    """``n`` pure-Python busy loops in other processes while the block runs."""
    loaders = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(n)]
    try:
        time.sleep(0.5 if loaders else 0.0)
        yield
    finally:
        for proc in loaders:
            proc.kill()
            proc.wait()


def startup_times(rows, runs: int, load: int) -> dict:
    """name -> {"idle": [init s], "loaded": [init s]} from fresh processes (cold starts),
    interleaved: every run goes through all FMUs idle, then all with ``load`` busy
    processes running."""
    out = {name: {"idle": [], "loaded": [], "instantiate": []} for name, _ in rows}
    for _ in range(runs):
        for condition in ("idle", "loaded"):
            with busy_processes(load if condition == "loaded" else 0):
                for name, path in rows:
                    r = _subprocess(["--cold-start", str(path)])
                    out[name][condition].append(r["initialise_s"])
                    out[name]["instantiate"].append(r["instantiate_s"])
                    print(f"  start-up {condition:6s} {name}: {r['initialise_s']:.2f} s", file=sys.stderr, flush=True)
    return out


H_REAL_TIME = 1e-5


def c_host(folder: Path) -> Path:
    """The FMI 2 C host of the tests, compiled with the system compiler (-O2)."""
    from trackcore.export import find_c_compiler

    exe = folder / "fmi2_stream_host"
    subprocess.run(find_c_compiler() + ["-std=c99", "-O2", "-o", str(exe),
                                        str(ROOT / "tests" / "fmu" / "native_host" / "fmi2_stream_host.c"),
                                        "-ldl", "-lm"], check=True)
    return exe


def c_host_seconds_per_step(host: Path, fmu: Path, folder: Path, steps: int, h: float = H_REAL_TIME) -> float:
    """Seconds per step of a native FMI 2 FMU in the C host (no Python in the process):
    setReal(all inputs) + doStep(h) + getReal(all outputs), median of 5 repetitions."""
    import zipfile

    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    unpacked = folder / fmu.stem
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unpacked)
    vr_in = ",".join(str(v.valueReference) for v in md.modelVariables if v.causality == "input")
    vr_out = ",".join(str(v.valueReference) for v in md.modelVariables if v.causality == "output")
    binary = unpacked / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    run = subprocess.run([str(host), str(binary), md.guid, vr_in, vr_out, "bench", str(steps), repr(h)],
                         capture_output=True, text=True, env={}, check=True)
    return 1e-9 * float(run.stdout.split()[1])


def baseline_package(revision: str, into: Path) -> Path:
    """The trackcore package of git revision ``revision``, extracted into ``into``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "trackcore"], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into / "trackcore"


def measure(paths: list[Path], steps: int, step_sizes, repeat: int) -> dict:
    return _subprocess(["--worker", json.dumps([str(p) for p in paths]), "--steps", str(steps),
                        "--repeat", str(repeat), "--step-sizes", json.dumps(list(step_sizes))])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="timed steps per run")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per step size (best and median)")
    parser.add_argument("--only", nargs="*", help="trackcore FMU class names to measure (default: all)")
    parser.add_argument("--baseline", help="git revision whose trackcore is built and measured beside (e.g. main)")
    parser.add_argument("--load", type=int, default=1, help="busy processes during the loaded start-ups (default 1)")
    parser.add_argument("--startup-runs", type=int, default=2, help="cold starts per FMU and condition (default 2)")
    parser.add_argument("--c-steps", type=int, default=200_000, help="steps per C-host repetition (default 200000)")
    parser.add_argument("--no-native", action="store_true", help="leave out the native FMUs")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--cold-start", help=argparse.SUPPRESS)
    parser.add_argument("--step-sizes", default="[1e-4, 1e-5]", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    step_sizes = json.loads(args.step_sizes)
    if args.cold_start:
        print(json.dumps(cold_start(args.cold_start)), flush=True)
        return 0
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker), args.steps, step_sizes, args.repeat)), flush=True)
        return 0

    sys.path.insert(0, str(ROOT))
    import build_fmus
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="fmu_bench_") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        built = build_fmus.build(tmp / "fmus", args.only)
        build_total = time.perf_counter() - t0
        rows = [(b.name, b.path, b.build_s) for b in built]
        natives = [] if args.no_native else build_fmus.build_native(tmp / "native", args.only, fmi_versions=(2,))
        native_rows = [(f"{b.twin} native", b.path, b.build_s) for b in natives]
        if args.baseline:
            (tmp / "baseline").mkdir()
            package = baseline_package(args.baseline, tmp / "baseline")
            old = build_fmus.build(tmp / "baseline" / "fmus", args.only, package=package)
            rows += [(f"{b.name} [{args.baseline}]", b.path, b.build_s) for b in old]
            rows.sort(key=lambda r: r[0])
        (tmp / "echo").mkdir()
        script = tmp / "echo" / "echo_slave.py"
        script.write_text(ECHO)
        t0 = time.perf_counter()
        echo_path = FmuBuilder.build_FMU(script, dest=tmp / "fmus")
        echo_build = time.perf_counter() - t0
        rows = [("EchoSlave (trivial)", echo_path, echo_build)] + sorted(rows + native_rows)
        print("measuring the step loop ...", file=sys.stderr, flush=True)
        measured = measure([Path(p) for _, p, _ in rows], args.steps, step_sizes, args.repeat)
        print(f"measuring the step loop at h = {H_REAL_TIME:g} s with {args.load} busy process(es) ...",
              file=sys.stderr, flush=True)
        with busy_processes(args.load):
            loaded = measure([Path(p) for _, p, _ in rows], args.steps, [H_REAL_TIME], args.repeat)
        c_times = {}
        if native_rows:
            print("measuring the native FMUs in the C host, idle and loaded ...", file=sys.stderr, flush=True)
            host = c_host(tmp)
            for name, path, _ in native_rows:
                c_times[name] = {"idle": c_host_seconds_per_step(host, Path(path), tmp, args.c_steps)}
            with busy_processes(args.load):
                for name, path, _ in native_rows:
                    c_times[name]["loaded"] = c_host_seconds_per_step(host, Path(path), tmp, args.c_steps)
        print("measuring start-up times ...", file=sys.stderr, flush=True)
        startup = startup_times([(name, path) for name, path, _ in rows], args.startup_runs, args.load)
        results = {name: dict(measured[str(path)], build_s=build_s, startup=startup[name],
                              loaded=loaded[str(path)]["per_step"][repr(H_REAL_TIME)], c_host=c_times.get(name))
                   for name, path, build_s in rows}

    echo = results["EchoSlave (trivial)"]["per_step"]
    print(f"FMU co-simulation cost, plain fmpy FMU2Slave loop (setReal inputs, doStep, getReal outputs), "
          f"{args.steps} steps x {args.repeat} runs, best (median) per step; Python {sys.version.split()[0]}, "
          f"{os.cpu_count()} cores, load average at the end {os.getloadavg()[0]:.1f}")
    print(f"builds: trackcore FMUs {build_total:.2f} s together, echo FMU {echo_build:.2f} s\n")
    w = max(len(n) for n in results)
    head = (f"{'FMU':<{w}} {'states':>6}   " +
            "   ".join(f"{'us/step h=' + format(h, 'g'):>22} {'RTF':>6} {'x echo':>6}" for h in step_sizes))
    print(head)
    print("-" * len(head))
    for name, r in results.items():
        cells = []
        for h in step_sizes:
            p = r["per_step"][repr(h)]
            cells.append(f"{1e6 * p['best']:>10.1f} ({1e6 * p['median']:6.1f})    {h / p['median']:6.2f} "
                         f"{p['median'] / echo[repr(h)]['median']:6.2f}")
        print(f"{name:<{w}} {r['n_states']:>6}   " + "   ".join(cells))
    print("\nRTF = h / median time per step (> 1: faster than real time); x echo = median time per step / the "
          "trivial FMU's (runs interleaved, so the medians see the same load; the echo sets 1 input and reads 2 "
          "outputs, the 3D FMUs 2 and 4).  '<model> native': the compiled-C twin (trackcore export, FMI 2).")

    h = H_REAL_TIME
    key = repr(h)
    print(f"\nh = {h:g} s, idle and with {args.load} busy process(es) on the {os.cpu_count()} cores (fmpy loop: median "
          f"of {args.repeat} runs of {args.steps} steps; C host: median of 5 runs of {args.c_steps} steps, no Python "
          "in the process)")
    head = (f"{'FMU':<{w}} {'states':>6} {'export':>7} | {'fmpy us/step idle':>17} {'loaded':>7} {'ratio':>6} "
            f"{'RTF idle':>8} {'RTF load':>8} | {'C host us/step idle':>19} {'loaded':>7} {'ratio':>6} "
            f"{'RTF idle':>8} {'RTF load':>8}")
    print(head)
    print("-" * len(head))
    for name, r in results.items():
        idle, load = r["per_step"][key]["median"], r["loaded"]["median"]
        export = f"{r['build_s']:6.2f}s" if name.endswith(" native") else f"{'':>7}"
        line = (f"{name:<{w}} {r['n_states']:>6} {export} | {1e6 * idle:>17.2f} {1e6 * load:>7.2f} {load / idle:>6.2f} "
                f"{h / idle:>8.2f} {h / load:>8.2f} |")
        c = r.get("c_host")
        if c:
            line += (f" {1e6 * c['idle']:>19.3f} {1e6 * c['loaded']:>7.3f} {c['loaded'] / c['idle']:>6.2f} "
                     f"{h / c['idle']:>8.1f} {h / c['loaded']:>8.1f}")
        print(line)
    print("export: trackcore.export with the default parameters (model build + reduction + modal form + C + "
          "compile + zip; Model 5's reduced model from the disk cache); ratio = loaded / idle; RTF = h / time per step.")

    print(f"\nStart-up (fmi2Instantiate, then setup + enter/exit initialisation: model build, reduction, modal "
          f"decomposition) in fresh processes, median of {args.startup_runs}; loaded = with {args.load} busy "
          f"process(es) on the {os.cpu_count()} cores, interleaved with the idle runs")
    head = f"{'FMU':<{w}} {'build':>7} {'load':>7} {'init idle':>10} {'init loaded':>12} {'loaded/idle':>12}"
    if args.baseline:
        head += f" {'idle vs base':>13} {'loaded vs base':>15}"
    print(head)
    print("-" * len(head))
    for name, r in results.items():
        st = r["startup"]
        idle, loaded = statistics.median(st["idle"]), statistics.median(st["loaded"])
        line = (f"{name:<{w}} {r['build_s']:>6.2f}s {statistics.median(st['instantiate']):>6.3f}s {idle:>9.2f}s "
                f"{loaded:>11.2f}s {loaded / idle:>12.2f}")
        base = f"{name} [{args.baseline}]" if args.baseline else None
        if base in results:
            bs = results[base]["startup"]
            line += (f" {idle / statistics.median(bs['idle']):>13.3f} "
                     f"{loaded / statistics.median(bs['loaded']):>15.3f}")
        print(line)
    if args.baseline:
        print(f"\nvs base = this tree's median / the {args.baseline} FMU's median in the same condition (< 1: faster).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
