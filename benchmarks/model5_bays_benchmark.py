"""Model 5's reduction with the substructured solver over identical bays against the
same reduction with one sparse LU per expansion point, side by side in one run.

    python benchmarks/model5_bays_benchmark.py [--default-mesh] [--repeat N] [--no-check] [--baseline DIR]
                                               [--no-sparse-lu]

Each run is a fresh Python process (one process, no workers; peak memory is its
``ru_maxrss``) timing what ``registry.receptance`` does for 400 frequencies on an empty
cache: build Model 5, reduce it (rational Arnoldi, ``factorization`` 'bays' or
'sparse_lu'), solve the reduced model at the 400 log-spaced frequencies 10 Hz - 2 kHz.
The two factorisations alternate (``--repeat`` pairs) so that both see the same load of
a shared machine; the load average is printed with every run.  ``--baseline DIR`` adds,
in each set, a 'bays' run of the package in DIR (a checkout of an earlier version: the
same measurement of the code before a change, side by side); ``--no-sparse-lu`` leaves
the (slow) sparse-LU runs out, for timing 'bays' against the baseline only.  Each row gives the split
of its time: build, factorisations, Arnoldi steps, the rest of the reduction (basis,
projections, error estimate) and the 400-frequency solve of the reduced model.  The
first 'bays' run is also checked (not timed) against direct sparse solves of the full
model at ``table5_benchmark.CHECK_HZ``; the models are compared at all 400 frequencies.
Prints a table; asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from table5_benchmark import CHECK_HZ, PAPER_SIZE_MESH  # noqa: E402


def child(options: dict, factorization: str, out: str | None, check: bool) -> dict:
    """In this fresh process: build + reduce + 400 frequencies, timed; optionally save
    the 400-frequency receptance to ``out`` (.npy) and (``check``, not timed) compare the
    reduced model with direct sparse solves of the full model at CHECK_HZ."""
    import resource
    import time

    import numpy as np

    import trackcore
    from trackcore import registry
    from trackcore.parameters import TrackParameters
    from trackcore.system import log_frequencies

    p = TrackParameters()
    f = log_frequencies()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    system = registry.build_system("fe3d_ballast", p, **options)
    t_build = time.perf_counter() - t0
    red = registry.reduced_model("fe3d_ballast", p, system=system, tolerance=1e-3, cache=False,
                                 settings=dict(factorization=factorization), **options)
    t_red = time.perf_counter() - t0 - t_build
    h = red.receptance(f)[:, 0, 0]
    total = time.perf_counter() - t0
    usage = resource.getrusage(resource.RUSAGE_SELF)                 # before the (untimed) check
    peak = usage.ru_maxrss / 1024
    if out:
        np.save(out, h)
    info = red.info
    extra = dict(package=str(Path(trackcore.__file__).resolve().parents[1]))
    if check:
        fc = np.array(CHECK_HZ)
        d = system.receptance(fc)[:, 0, 0]
        extra["direct_max_rel_error"] = float(np.max(np.abs(red.receptance(fc)[:, 0, 0] - d) / np.abs(d)))
    return dict(**extra, cpu_s=usage.ru_utime + usage.ru_stime, factorization=info["factorization"], dof=system.n_dofs, time_s=total, build_s=t_build,
                factorization_s=info["factorization_time_s"], solve_s=info["solve_time_s"], order=info["order"],
                rest_s=t_red - info["factorization_time_s"] - info["solve_time_s"], frequencies_s=total - t_build - t_red,
                estimate=info["estimate"], peak_mb=peak, load_before=load, load_after=os.getloadavg()[0])


def run(args: list[str], package: str | None = None) -> dict:
    env = dict(os.environ)
    env.pop("TRACKCORE_WORKERS", None)
    if package:                                          # import trackcore from that checkout
        env["PYTHONPATH"] = os.pathsep.join([package] + [p for p in [env.get("PYTHONPATH")] if p])
    out = subprocess.run([sys.executable, __file__] + args, capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    row = json.loads(out.stdout.strip().splitlines()[-1])
    if package and Path(row["package"]) != Path(package).resolve():
        raise RuntimeError(f"the baseline run imported trackcore from {row['package']}, not from {package}")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--check", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--options", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--default-mesh", action="store_true", help="Model 5's default mesh instead of the paper-size one")
    ap.add_argument("--repeat", type=int, default=1, help="pairs of runs (default 1)")
    ap.add_argument("--no-check", action="store_true", help="skip the direct-solve check")
    ap.add_argument("--no-sparse-lu", action="store_true", help="leave out the sparse-LU runs")
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="also time 'bays' with the trackcore package of this checkout (an earlier version)")
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(json.loads(args.options), args.child, args.out, args.check)))
        return 0
    options = {} if args.default_mesh else PAPER_SIZE_MESH
    rows = []
    runs = [("bays", None)] + ([] if args.no_sparse_lu else [("sparse_lu", None)]) + (
        [("bays", args.baseline)] if args.baseline else [])
    with tempfile.TemporaryDirectory(prefix="model5_bays_") as tmp:
        npy = {f"{m}{'_baseline' if b else ''}": str(Path(tmp) / f"{m}{'_baseline' if b else ''}.npy") for m, b in runs}
        for i in range(args.repeat):
            for method, base in runs:
                check = ["--check"] if method == "bays" and not base and i == 0 and not args.no_check else []
                key = f"{method}{'_baseline' if base else ''}"
                rows.append(run(["--child", method, "--options", json.dumps(options), "--out", npy[key]] + check,
                                package=base))
                rows[-1]["label"] = rows[-1]["factorization"] + (" [baseline]" if base else "")
                print(f"  {rows[-1]['label']}: {rows[-1]['time_s']:.1f} s", file=sys.stderr, flush=True)
        h = {k: np.load(v) for k, v in npy.items()}
        versus = (None if args.no_sparse_lu else
                  float(np.max(np.abs(h["bays"] - h["sparse_lu"]) / np.abs(h["sparse_lu"]))))
        versus_base = (float(np.max(np.abs(h["bays"] - h["bays_baseline"]) / np.abs(h["bays_baseline"])))
                       if args.baseline else None)
    mesh = "default mesh" if args.default_mesh else "paper-size mesh " + json.dumps(PAPER_SIZE_MESH)
    print(f"Model 5, {mesh}, {rows[0]['dof']:,} dof: build + reduction + 400 frequencies, one process each, "
          f"{os.cpu_count()} CPUs")
    head = (f"{'factorization':<45}{'time s':>8}{'CPU s':>7}{'build':>7}{'factor.':>8}{'Arnoldi':>8}{'rest':>6}"
            f"{'400 f':>6}{'order':>6}{'estimate':>10}{'peak MB':>9}{'load':>12}")
    print(head)
    print("-" * len(head))
    for r in rows:
        rest = r.get("rest_s", float("nan"))
        print(f"{r['label']:<45}{r['time_s']:>8.1f}{r['cpu_s']:>7.1f}{r['build_s']:>7.1f}{r['factorization_s']:>8.1f}"
              f"{r['solve_s']:>8.1f}{rest:>6.1f}{r.get('frequencies_s', float('nan')):>6.1f}{r['order']:>6}"
              f"{r['estimate']:>10.1e}{r['peak_mb']:>9.0f}{r['load_before']:>6.1f}{r['load_after']:>6.1f}")
    bays = [r["time_s"] for r in rows if r["label"].startswith("bays") and "[baseline]" not in r["label"]]
    lu = [r["time_s"] for r in rows if r["label"].startswith("sparse_lu")]
    ratio = f"time ratio sparse_lu / bays (runs side by side): {sum(lu) / sum(bays):.2f}; " if lu else ""
    print(f"{ratio}time = wall clock [s], "
          "CPU = user + system time of the run's process (imports included); split: build, factorisations, "
          "Arnoldi steps, rest of the reduction (basis, projections, estimate), 400 frequencies; "
          "load = 1-minute load average before and after each run")
    if args.baseline:
        base = [r["time_s"] for r in rows if "[baseline]" in r["label"]]
        print(f"time ratio baseline bays / bays (runs side by side): {sum(base) / sum(bays):.2f}; "
              f"models' max rel. difference at the 400 frequencies {versus_base:.1e}")
    if "direct_max_rel_error" in rows[0]:
        print(f"bays model vs direct sparse solves of the full model at {', '.join(f'{x:g}' for x in CHECK_HZ)} Hz: "
              f"max rel. error {rows[0]['direct_max_rel_error']:.1e}")
    if versus is not None:
        print(f"bays model vs sparse_lu model at the 400 frequencies: max rel. difference {versus:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
