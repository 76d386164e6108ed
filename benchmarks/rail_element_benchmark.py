"""Benchmark: accuracy per degree of freedom and cost of the rail elements of Model 2.

    python benchmarks/rail_element_benchmark.py [--repeat 3] [--n 4 8 12] [--elements iie p1 p2 p3]

For each rail element (``rail_element``) and mesh (n elements per sleeper span) of Model 2
(67 sleepers, free ends, load above the middle sleeper, Table 1): the dofs (in all and
rail dofs per span), the signed difference of receptance magnitude [%] from the analytical
discrete receptance (``analytical_discrete``, exact) at 800, 1000 and 2000 Hz, the largest
|difference| in the pinned-pinned band 890-1030 Hz (29 points) against the analytical
receptance and against the converged FE model (p3, n = 16, same length: the mesh error
alone, without the end reflections of the 42.9 m model), and the best of ``--repeat``
times of the 400-frequency response (10 Hz - 2 kHz) with its time per dof per frequency.
All rows are measured in one run, side by side; the load average is printed with them.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from trackcore import registry
from trackcore.models.rail import RAIL_ELEMENTS
from trackcore.parameters import TrackParameters
from trackcore.system import log_frequencies

FREQUENCIES_HZ = (800.0, 1000.0, 2000.0)
BAND_HZ = (890.0, 1030.0)


def difference_pct(h, ref) -> np.ndarray:
    """Signed difference of receptance magnitude 100 (|h| - |ref|) / |ref| [%]."""
    return 100.0 * (np.abs(h) - np.abs(ref)) / np.abs(ref)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--n", type=int, nargs="+", default=[4, 8, 12])
    ap.add_argument("--elements", nargs="+", default=list(RAIL_ELEMENTS), choices=list(RAIL_ELEMENTS))
    args = ap.parse_args(argv)
    p = TrackParameters()
    f = np.asarray(FREQUENCIES_HZ)
    band = np.linspace(*BAND_HZ, 29)
    grid = log_frequencies(10.0, 2000.0, 400)
    ref = registry.receptance("analytical_discrete", p, f, load_position="sleeper")
    ref_band = registry.receptance("analytical_discrete", p, band, load_position="sleeper")
    conv_band = registry.receptance("fe2d", p, band, elements_per_span=16, rail_element="p3")
    print(f"load average at start: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    head = (f"{'element':>7} {'n':>3} {'dofs':>6} {'rail/span':>9} | "
            + " ".join(f"{x:>8.0f}Hz" for x in FREQUENCIES_HZ)
            + f" | {'band vs an.':>11} {'band vs conv':>12} | {'400 f, s':>8} {'ns/dof/f':>8}")
    print(head)
    print("-" * len(head))
    for element in args.elements:
        for n in args.n:
            opts = dict(elements_per_span=n, rail_element=element)
            d = difference_pct(registry.receptance("fe2d", p, f, **opts), ref)
            hb = registry.receptance("fe2d", p, band, **opts)
            e_an = np.abs(difference_pct(hb, ref_band)).max()
            e_conv = np.abs(difference_pct(hb, conv_band)).max()
            system = registry.build_system("fe2d", p, **opts)
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                system.receptance(grid)
                times.append(time.perf_counter() - t0)
            t = min(times)
            rail_per_span = system.info["rail_dofs"] / (system.info["n_sleepers"] - 1)
            print(f"{element:>7} {n:>3} {system.n_dofs:>6} {rail_per_span:>9.1f} | "
                  + " ".join(f"{x:>+9.3f}%" for x in d)
                  + f" | {e_an:>10.3f}% {e_conv:>11.3f}% | {t:>8.3f} {1e9 * t / grid.size / system.n_dofs:>8.0f}")
    print(f"load average at end: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")


if __name__ == "__main__":
    main()
