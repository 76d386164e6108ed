"""The paper's Table 5 for every model: degrees of freedom, time for 400 frequencies,
peak memory, and (where an FMU exists) FMU microseconds per step and real-time factor
at h = 1e-5 s, beside the paper's numbers.

    OMP_NUM_THREADS=1 python benchmarks/table5_benchmark.py [--no-fmu] [--no-paper-size]
                                                            [--only MODEL ...]

Each model runs in a fresh Python process (so that peak memory, ``ru_maxrss``, is its
own and nothing is cached in memory), timing ``registry.receptance`` on 400 log-spaced
frequencies 10 Hz - 2 kHz *including the model build*.  Model 5 (``fe3d_ballast``) runs
with an empty reduced-model cache (cold: build + Arnoldi reduction + 400 reduced solves,
``--workers`` processes factorising expansion points in parallel, default 1; the
reduction factorises by substructuring over the identical bays, ``docs/results_model5.md``)
and then again in a second process with the cache it left (warm), on the registry
default mesh and on a mesh of the paper's size (~179k dof, ``PAPER_SIZE_MESH``), the
latter with a direct-solve check of the reduced model at ``CHECK_HZ`` (not timed).
The Python baseline RSS (interpreter + numpy/scipy imported) is printed for reference.
FMU columns: from ``benchmarks/fmu_benchmark.py``'s measurement (plain fmpy loop) for the
FMUs that ``build_fmus.py`` builds.  Prints a table; asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The paper's Table 5: model number -> (degrees of freedom, CPU time [s] for 400 frequencies).
PAPER_TABLE5 = {1: (2, 0.01), 2: (3710, 21.7), 3: (15644, 56.0), 4: (24488, 84.4), 5: (175524, 3047.0)}
#: Model 5 mesh with about the paper's number of dofs (~179k: the default refined along the track, 5 layers).
PAPER_SIZE_MESH = dict(footprint_elements=5, gap_elements=8, ballast_layers=5, sleeper_element_length=0.1)
#: registry model -> FMU class name (fmus/*.py).
FMU_NAMES = {"two_dof": "TwoDofTrack", "fe2d": "FE2DTrack", "fe3d_rigid_sleeper": "FE3DRigidSleeperTrack",
             "fe3d_flexible_sleeper": "FE3DFlexibleSleeperTrack", "fe3d_ballast": "FE3DBallastTrack"}


#: Frequencies [Hz] of the direct-solve check of the paper-size Model 5 (none is an expansion point).
CHECK_HZ = (37.0, 230.0, 490.0, 700.0, 1330.0, 1650.0)


def child(name: str, options: dict, check: int, workers: int = 1) -> dict:
    """In this (fresh) process: time registry.receptance on 400 frequencies, build included."""
    import resource
    import time

    import numpy as np

    from trackcore import registry
    from trackcore.parameters import TrackParameters
    from trackcore.system import log_frequencies

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    load = os.getloadavg()[0]
    p = TrackParameters()
    f = log_frequencies()
    progress = []
    if name == "fe3d_ballast":
        os.environ["TRACKCORE_WORKERS"] = str(workers)          # the user's switch for parallel LUs
        t0 = time.perf_counter()
        system = registry.build_system(name, p, **options)
        t_build = time.perf_counter() - t0
        red = registry.reduced_model(name, p, system=system, progress=lambda d: progress.append(
            (d["n_factorizations"], round(d["shift_hz"]), d["order"], round(d["elapsed_s"], 1)))
            if d.get("stage") == "added" else None, **options)
        red.receptance(f)                                   # the timed 400 frequencies
        total = time.perf_counter() - t0
        dof = system.n_dofs
        extra = dict(build_s=t_build, cache=red.info["cache"], order=red.info["order"],
                     n_factorizations=red.info["n_factorizations"],
                     factorization_s=red.info.get("factorization_time_s"), solve_s=red.info.get("solve_time_s"),
                     factorization=red.info.get("factorization", "-"), progress=progress)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        extra["worker_peak_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        extra["workers"] = workers
        extra["estimate"] = red.info.get("estimate")
        if check:
            fc = np.array(CHECK_HZ)
            d = system.receptance(fc)[:, 0, 0]
            hc = red.receptance(fc)[:, 0, 0]
            extra["check_max_rel_error"] = float(np.max(np.abs(hc - d) / np.abs(d)))
            extra["check_hz"] = [float(x) for x in fc]
    else:
        spec = registry.get_model(name)
        t0 = time.perf_counter()
        registry.receptance(name, p, f, **options)
        total = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        dof = registry.build_system(name, p, **options).n_dofs if spec.is_system else None
        extra = {}
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return dict(name=name, dof=dof, time_s=total, peak_mb=peak, baseline_mb=base, load=(load, os.getloadavg()[0]),
                cpu_s=usage.ru_utime + usage.ru_stime, **extra)


def run_child(name, options=None, check=0, cache_dir=None, workers=1) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    if cache_dir is not None:
        env["TRACKCORE_CACHE"] = str(cache_dir)
    out = subprocess.run([sys.executable, __file__, "--child", name, "--options", json.dumps(options or {}),
                          "--check", str(check), "--workers", str(workers)], capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise RuntimeError(f"{name} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def fmu_costs(models) -> dict:
    """us per step and RTF at h = 1e-5 s of the FMUs build_fmus.py knows (by class name)."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import build_fmus
    import fmu_benchmark

    wanted = [FMU_NAMES[m] for m in models if m in FMU_NAMES]
    with tempfile.TemporaryDirectory(prefix="table5_") as tmp:
        try:
            built = build_fmus.build(Path(tmp), wanted)
        except Exception:                                   # unknown names: build what exists
            built = [b for b in build_fmus.build(Path(tmp)) if b.name in wanted]
        measured = fmu_benchmark.measure([b.path for b in built], 20000, [1e-5], 3)
        return {b.name: dict(us=1e6 * measured[str(b.path)]["per_step"]["1e-05"]["best"],
                             states=measured[str(b.path)]["n_states"]) for b in built}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--options", default="{}", help=argparse.SUPPRESS)
    ap.add_argument("--check", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=1,
                    help="processes factorising Model 5's expansion points in parallel (default 1: one process, "
                         "the library default)")
    ap.add_argument("--only", nargs="+", default=None)
    ap.add_argument("--no-fmu", action="store_true", help="skip the FMU columns")
    ap.add_argument("--no-paper-size", action="store_true", help="skip Model 5 at the paper's mesh size")
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, json.loads(args.options), args.check, args.workers)))
        return 0

    from trackcore import registry

    names = args.only or registry.model_names()
    rows = []
    with tempfile.TemporaryDirectory(prefix="table5_cache_") as cache:
        for name in names:
            if name == "fe3d_ballast":
                cold = run_child(name, cache_dir=cache, workers=args.workers)
                warm = run_child(name, cache_dir=cache)
                rows.append(("fe3d_ballast (default mesh)", cold, warm))
                if not args.no_paper_size:
                    cold = run_child(name, PAPER_SIZE_MESH, check=1, cache_dir=cache, workers=args.workers)
                    warm = run_child(name, PAPER_SIZE_MESH, cache_dir=cache)
                    rows.append(("fe3d_ballast (paper-size mesh)", cold, warm))
            else:
                rows.append((name, run_child(name), None))
            print(f"  measured {rows[-1][0]}", file=sys.stderr, flush=True)
    fmu = {} if args.no_fmu else fmu_costs(names)

    print(f"Table 5: 400 log-spaced frequencies 10 Hz - 2 kHz, build included, one fresh process per row; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          "OMP/OpenBLAS threads = 1")
    head = (f"{'model':<32}{'dof':>9}{'time s':>9}{'warm s':>8}{'peak MB':>9}{'FMU us/step':>12}{'RTF':>7}"
            f"   {'paper':<8}{'paper dof':>10}{'paper s':>9}")
    print(head)
    print("-" * len(head))
    for label, r, warm in rows:
        spec = registry.get_model(r["name"])
        num = int(spec.title.split(":")[0].split()[1]) if spec.title.startswith("Model") else None
        paper = PAPER_TABLE5.get(num)
        pc = f"{'Model ' + str(num):<8}{paper[0]:>10,}{paper[1]:>9g}" if paper else f"{'-':<8}{'-':>10}{'-':>9}"
        fm = fmu.get(FMU_NAMES.get(r["name"], ""), None) if "paper-size" not in label else None
        fmc = f"{fm['us']:>12.1f}{1e-5 / (1e-6 * fm['us']):>7.2f}" if fm else f"{'-':>12}{'-':>7}"
        dof = f"{r['dof']:>9,}" if r["dof"] else f"{'-':>9}"
        ws = f"{warm['time_s']:>8.2f}" if warm else f"{'-':>8}"
        print(f"{label:<32}{dof}{r['time_s']:>9.3f}{ws}{r['peak_mb']:>9.0f}{fmc}   {pc}")
    print(f"peak MB = ru_maxrss of the row's process (Python + numpy/scipy alone: ~{rows[0][1]['baseline_mb']:.0f} MB). "
          "warm = Model 5 again with the reduced model cached on disk. RTF = h / time per step at h = 1e-5 s.")
    for label, r, _ in rows:
        if "order" in r:
            print(f"{label}: build {r['build_s']:.1f} s, reduction order {r['order']} from {r['n_factorizations']} "
                  f"factorisations ({r['factorization']}) with {r['workers']} worker process(es) (summed over them: "
                  f"{r['factorization_s']:.1f} s factorising, {r['solve_s']:.1f} s in Arnoldi steps), "
                  f"error estimate {r['estimate']:.1e}, peak memory of a worker {r['worker_peak_mb']:.0f} MB; "
                  + (f"check vs direct solves at {', '.join(f'{x:.0f}' for x in r['check_hz'])} Hz: "
                     f"max rel. error {r['check_max_rel_error']:.1e}; " if "check_hz" in r else "")
                  + f"shifts (n, Hz, order, s): {r['progress']}; CPU time of the process {r['cpu_s']:.1f} s "
                  f"(imports included); load average {r['load'][0]:.1f} before, {r['load'][1]:.1f} after")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
