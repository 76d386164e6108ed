"""Benchmark: time for the point receptance on 400 log-spaced frequencies (10 Hz - 2 kHz)
of every registered model, beside the paper's Table 5.

    python benchmarks/frf_benchmark.py [--repeat 3] [--max-dofs N] [--skip MODEL ...] [--only MODEL ...]

Models are discovered from :mod:`trackcore.registry` (registry defaults, e.g. fe2d with
67 sleepers and n = 8), so models added later appear by themselves.  For each model:
degrees of freedom (system models), the time to build the second-order system, and
the best of ``--repeat`` runs of the frequency response alone (on a freshly built
system) and of the whole
``registry.receptance`` call (build + response).  The paper's column is matched by the
"Model N" in the registry title.  ``--max-dofs`` skips system models larger than N
dofs (they are built once to count, which is cheap next to 400 solves).  "SuperLU s"
is the same frequency response with the band solver switched off (every model through
SuperLU), measured in the same run beside it, and "band" the half bandwidths after the
reverse Cuthill-McKee ordering (of the nodal system, after the rail elements' interior
dofs are condensed).  "whole s" is the frequency response without that condensation (one
LU of the whole dynamic stiffness per frequency), measured beside it.
"""
from __future__ import annotations

import argparse
import platform
import re
import time

import numpy as np

import trackcore.system as track_system
from trackcore import registry
from trackcore.linalg import BandSolver
from trackcore.parameters import TrackParameters
from trackcore.system import log_frequencies

#: The paper's Table 5: model number -> (degrees of freedom, CPU time [s] for 400 frequencies).
PAPER_TABLE5 = {1: (2, 0.01), 2: (3710, 21.7), 3: (15644, 56.0), 4: (24488, 84.4), 5: (175524, 3047.0)}


def best_of(repeat: int, fn, setup=lambda: None) -> float:
    """Smallest wall-clock time [s] of ``repeat`` calls ``fn(setup())`` (setup untimed)."""
    times = []
    for _ in range(repeat):
        x = setup()
        t0 = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t0)
    return min(times)


def _superlu_time(repeat: int, f, build) -> float:
    """The frequency response's best time with the band solver off (SuperLU for every model)."""
    limit = track_system.BAND_SOLVER_MAX_HALF_BANDWIDTH
    track_system.BAND_SOLVER_MAX_HALF_BANDWIDTH = -1
    try:
        return best_of(repeat, lambda s: s.receptance(f), setup=build)
    finally:
        track_system.BAND_SOLVER_MAX_HALF_BANDWIDTH = limit


def paper_model(title: str) -> int | None:
    m = re.match(r"Model (\d+)\b", title)
    return int(m.group(1)) if m else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per model; the best is printed (default 3)")
    ap.add_argument("--points", type=int, default=400, help="log-spaced frequencies 10 Hz - 2 kHz (default 400)")
    ap.add_argument("--max-dofs", type=int, default=None, help="skip system models with more dofs than this")
    ap.add_argument("--skip", nargs="+", default=[], metavar="MODEL", help="models not to run")
    ap.add_argument("--only", nargs="+", default=None, metavar="MODEL", help="run only these models")
    args = ap.parse_args(argv)

    params = TrackParameters()
    f = log_frequencies(10.0, 2000.0, args.points)
    names = [n for n in (args.only or registry.model_names()) if n not in args.skip]
    print(f"FRF benchmark: {args.points} log-spaced frequencies 10-2000 Hz, best of {args.repeat}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    head = (f"{'model':<24}{'dof':>8}{'band':>7}{'build s':>10}{'FRF s':>10}{'SuperLU s':>11}{'whole s':>9}{'total s':>10}   "
            f"{'paper':<8}{'paper dof':>10}{'paper s':>9}")
    print(head)
    print("-" * len(head))
    for name in names:
        spec = registry.get_model(name)
        number = paper_model(spec.title)
        paper = PAPER_TABLE5.get(number)
        paper_cols = (f"{'Model ' + str(number):<8}{paper[0]:>10,}{paper[1]:>9g}" if paper
                      else f"{'-':<8}{'-':>10}{'-':>9}")
        if spec.is_system:
            system = registry.build_system(name, params)
            dof = system.n_dofs
            if args.max_dofs is not None and dof > args.max_dofs:
                print(f"{name:<24}{dof:>8}{'skipped (--max-dofs)':>48}   {paper_cols}")
                continue
            build = lambda: registry.build_system(name, params)  # noqa: E731
            t_build = best_of(args.repeat, lambda _: build())
            t_frf = best_of(args.repeat, lambda s: s.receptance(f), setup=build)   # fresh system each run
            t_superlu = _superlu_time(args.repeat, f, build)
            t_whole = best_of(args.repeat, lambda s: s._receptance(f), setup=build)
            condensed = system._condensation()
            system = condensed.nodal if condensed is not None else system
            order = system._bandwidth_order()
            pattern = (abs(system.mass) + abs(system.stiffness) + abs(system.damping)).tocoo()
            inverse = np.empty_like(order)
            inverse[order] = np.arange(order.size)
            band = BandSolver(inverse[pattern.row], inverse[pattern.col], dof)
            dof_s, band_s = f"{dof:>8}", f"{band.lower:>3}/{band.upper:<3}"
            build_s, frf_s, superlu_s = f"{t_build:>10.4f}", f"{t_frf:>10.4f}", f"{t_superlu:>11.4f}"
            superlu_s += f"{t_whole:>9.4f}"
        else:
            dof_s, band_s, build_s, frf_s = f"{'-':>8}", f"{'-':>7}", f"{'-':>10}", f"{'-':>10}"
            superlu_s = f"{'-':>11}{'-':>9}"
        t_total = best_of(args.repeat, lambda _: registry.receptance(name, params, f))
        print(f"{name:<24}{dof_s}{band_s}{build_s}{frf_s}{superlu_s}{t_total:>10.4f}   {paper_cols}")
    print("dof: size of the model's second-order system (fe2d: 2 per rail node + 1 per sleeper); "
          "the paper does not say how it counts its degrees of freedom. Times vary with machine load.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
