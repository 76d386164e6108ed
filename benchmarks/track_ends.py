"""Accuracy and cost of Model 2 with semi-infinite track ends against free and absorbing ends.

Prints the largest magnitude error |(|H| - |H_an|)| / |H_an| [%] of ``fe2d`` against the
exact discrete analytical receptance (``analytical.discrete_receptance``) on the paper's
400 log-spaced frequencies 10 Hz - 2 kHz, outside ("out") and inside ("in") the
pinned-pinned band 890-1030 Hz, and on a dense grid (850-1100 Hz every 0.25 Hz added;
mid-span: the 2 Hz either side of f_pp left out, where the analytical mid-span receptance
is singular), above a sleeper and at mid-span:

* the old configurations (19.5 m = 31 sleepers free and absorbing, n = 8 and 16);
* ends='semi_infinite' (the semi-infinite FE track of the same mesh) and
  'semi_infinite_analytical' (exact rail beyond the ends) on 3 and 9 sleepers for
  n = 8 .. 64 rail elements per span.

Then the time of a 400-frequency receptance of short models against the 67-sleeper
default (free ends, n = 8), measured side by side, with the load average; and for
Models 3 and 4 the difference of the 67-sleeper free and absorbing models from the
infinite FE track of the same mesh (5 sleepers with semi-infinite ends), and the time.

Run:  python benchmarks/track_ends.py [--quick]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from trackcore import analytical as an
from trackcore import registry
from trackcore.models import fe2d
from trackcore.parameters import TrackParameters
from trackcore.system import log_frequencies

BAND = (890.0, 1030.0)


def errors(p, h_grid, h_dense, grid, dense, ref, load_position):
    """(out, in, dense) max magnitude error [%]."""
    pp = an.pinned_pinned_frequency(p)
    band = (grid >= BAND[0]) & (grid <= BAND[1])
    e = 100 * np.abs(np.abs(h_grid) - np.abs(ref[0])) / np.abs(ref[0])
    ed = 100 * np.abs(np.abs(h_dense) - np.abs(ref[1])) / np.abs(ref[1])
    keep = np.ones(dense.size, bool) if load_position == "sleeper" else np.abs(dense - pp) > 2
    return e[~band].max(), e[band].max(), grid[np.argmax(e)], ed[keep].max()


def row(p, grid, dense, ref, lp, **options):
    s = fe2d.build(p, load_position=lp, **options)
    h = s.receptance(dense)[:, 0, 0]
    return errors(p, h[np.searchsorted(dense, grid)], h, grid, dense, ref, lp)


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer meshes, no 9-sleeper rows")
    ap.add_argument("--only-3d", action="store_true", help="only the 3D models' part")
    args = ap.parse_args(argv)
    p = TrackParameters()
    grid = log_frequencies()
    dense = np.unique(np.concatenate([grid, np.arange(850.0, 1100.0, 0.25)]))
    ref = {lp: (an.discrete_receptance(p, grid, lp), an.discrete_receptance(p, dense, lp))
           for lp in ("sleeper", "midspan")}
    print(f"f_pp = {an.pinned_pinned_frequency(p):.1f} Hz; load average {load_average()}")
    if not args.only_3d:
        model2(p, grid, dense, ref, args)
    models_3d(p, grid)


def model2(p, grid, dense, ref, args):
    print(f"{'ends':>26} {'sleepers':>8} {'n':>3} | {'sleeper: out':>12} {'in':>6} {'at Hz':>6} {'dense':>6} | "
          f"{'mid-span: out':>13} {'in':>6} {'at Hz':>6} {'dense':>6}")
    cases = [("free", 31, 8), ("free", 31, 16), ("absorbing", 31, 8), ("absorbing", 31, 16)]
    meshes = (8, 16, 32) if args.quick else (8, 16, 24, 32, 40, 48, 64)
    for ends in ("semi_infinite", "semi_infinite_analytical"):
        for ns in ((3,) if args.quick else (3, 9)):
            cases += [(ends, ns, n) for n in meshes]
    for ends, ns, n in cases:
        cells = []
        for lp in ("sleeper", "midspan"):
            out, inside, at, d = row(p, grid, dense, ref[lp], lp, n_sleepers=ns, elements_per_span=n, ends=ends)
            cells.append(f"{out:6.2f} {inside:6.2f} {at:6.0f} {d:6.2f}")
        print(f"{ends:>26} {ns:8d} {n:3d} | {cells[0]:>26} | {cells[1]:>27}")

    print(f"\n400-frequency receptance, median of 3 [s] (load average {load_average()}):")
    timed = [("free", 67, 8), ("semi_infinite", 3, 32), ("semi_infinite", 5, 32), ("semi_infinite", 9, 40),
             ("semi_infinite_analytical", 3, 16), ("semi_infinite_analytical", 9, 16)]
    base = None
    for ends, ns, n in timed:
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            fe2d.build(p, n_sleepers=ns, elements_per_span=n, ends=ends).receptance(grid)
            ts.append(time.perf_counter() - t0)
        t = float(np.median(ts))
        base = base or t
        print(f"{ends:>26} {ns:3d} sleepers n = {n:2d}: {t:6.3f} s  ({t / base:4.2f} x the 67-sleeper default)")
    print(f"load average {load_average()}")


def models_3d(p, grid):
    print("\n3D models, symmetric load above a sleeper: |H| difference [%] from the infinite FE track of the same "
          "mesh (5 sleepers, ends='semi_infinite', n = 8), and the 400-frequency time (median of 3) beside the "
          "67-sleeper default")
    for name in ("fe3d_rigid_sleeper", "fe3d_flexible_sleeper"):
        exact = registry.receptance(name, p, grid, n_sleepers=5, ends="semi_infinite")
        band = (grid >= BAND[0]) & (grid <= BAND[1])
        for ends in ("free", "absorbing"):
            h = registry.receptance(name, p, grid, ends=ends)
            e = 100 * np.abs(np.abs(h) - np.abs(exact)) / np.abs(exact)
            print(f"  {name:>22} 67 sleepers {ends:>9}: out {e[~band].max():6.2f} in {e[band].max():6.2f}")
        times = {}
        for label, opts in (("67 sleepers free n = 8", {}),
                            ("5 sleepers semi_infinite n = 32", dict(n_sleepers=5, elements_per_span=32,
                                                                     ends="semi_infinite"))):
            ts = []
            for _ in range(3):
                t0 = time.perf_counter()
                registry.receptance(name, p, grid, **opts)
                ts.append(time.perf_counter() - t0)
            times[label] = float(np.median(ts))
        base = next(iter(times.values()))
        print("  " + "; ".join(f"{k}: {v:.3f} s ({v / base:.2f} x)" for k, v in times.items()))
    print(f"load average {load_average()}")


if __name__ == "__main__":
    main()
