"""Accuracy of Model 2 with free and absorbing rail ends against model length.

Prints, for each length, the largest magnitude error |(|H| - |H_an|)| / |H_an| of
``fe2d`` against the exact discrete analytical receptance (``analytical_discrete``):
on the paper's 400 log-spaced frequencies 10 Hz - 2 kHz ("grid"), outside the
pinned-pinned band 890-1030 Hz ("out"), and on a dense grid (the 400 points plus
850-1100 Hz every 0.25 Hz, "dense"; for the mid-span load the 2 Hz either side of the
pinned-pinned frequency are left out of "dense", because there the analytical mid-span
receptance of the Table 1 track is singular).  Also the mesh alone: an exactly infinite
FE track (3 sleepers with semi-infinite FE track ends, ``benchmarks/track_ends.py``)
against the analytical one.  The rail is the IIE element (``rail_element="iie"``), the one
the absorbing ends were designed and measured with.

Run:  python benchmarks/absorbing_ends.py [--elements 16] [--quick]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from trackcore import analytical as an
from trackcore.models import fe2d, rail
from trackcore.parameters import TrackParameters
from trackcore.system import log_frequencies


def infinite_fe_receptance(params: TrackParameters, f_hz, elements_per_span: int, load_position: str):
    """Receptance [m/N] of the infinite periodic FE track (same IIE rail mesh): Model 2
    of 3 sleepers with the semi-infinite FE track attached at both ends
    (``ends="semi_infinite"``, ``docs/track_ends.md``).  Frequency domain only."""
    return fe2d.build(params, n_sleepers=3, elements_per_span=elements_per_span, load_position=load_position,
                      ends="semi_infinite", rail_element="iie").receptance(f_hz)[:, 0, 0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, nargs="+", default=[8, 16])
    ap.add_argument("--quick", action="store_true", help="only 10.4, 19.5 and 42.9 m")
    args = ap.parse_args(argv)
    p = TrackParameters()
    pp = an.pinned_pinned_frequency(p)
    grid = log_frequencies()
    dense = np.unique(np.concatenate([grid, np.arange(850.0, 1100.0, 0.25)]))
    band = (grid >= 890) & (grid <= 1030)
    ref = {lp: (an.discrete_receptance(p, grid, lp), an.discrete_receptance(p, dense, lp))
           for lp in ("sleeper", "midspan")}
    sleepers = (17, 31, 67) if args.quick else (17, 25, 31, 33, 45, 55, 67)
    c_w, c_t = rail.end_dashpots(p)
    print(f"absorbing defaults: zone {rail.ABSORBING_LENGTH} m, c'_max {rail.ABSORBING_DAMPING:.3g} N s/m^2, "
          f"p {rail.ABSORBING_EXPONENT}; end dashpots c_w {c_w:.4g} N s/m, c_theta {c_t:.4g} N s m "
          f"(factors {rail.END_DASHPOT_FACTORS} x free-rail wave resistance at f_pp = {pp:.1f} Hz)")
    for n in args.elements:
        for lp in ("sleeper", "midspan"):
            h_inf = infinite_fe_receptance(p, dense, n, lp)
            e_inf = np.abs(np.abs(h_inf) - np.abs(ref[lp][1])) / np.abs(ref[lp][1])
            keep = np.ones(dense.size, bool) if lp == "sleeper" else np.abs(dense - pp) > 2
            print(f"\nn = {n} elements per span, load above {'a sleeper' if lp == 'sleeper' else 'mid-span'}; "
                  f"mesh alone (infinite FE track): dense max {100 * e_inf[keep].max():.1f} %")
            print(f"{'length m':>9} {'sleepers':>8} | {'free: grid':>10} {'out':>6} {'dense':>6} | "
                  f"{'absorbing: grid':>15} {'out':>6} {'dense':>6} | {'s':>5}")
            for ns in sleepers:
                row = []
                t0 = time.perf_counter()
                for ends in ("free", "absorbing"):
                    try:
                        sys_ = fe2d.build(p, n_sleepers=ns, elements_per_span=n, load_position=lp, ends=ends,
                                          rail_element="iie")
                    except Exception as exc:  # noqa: BLE001 - report and go on
                        row.append(f"{'n/a':>10} {'':>6} {'':>6}")
                        print(exc)
                        continue
                    h = sys_.receptance(dense)[:, 0, 0]
                    e = np.abs(np.abs(h) - np.abs(ref[lp][1])) / np.abs(ref[lp][1])
                    eg = e[np.searchsorted(dense, grid)]
                    row.append(f"{100 * eg.max():10.1f} {100 * eg[~band].max():6.1f} {100 * e[keep].max():6.1f}")
                print(f"{(ns - 1) * p.sleeper_spacing:9.1f} {ns:8d} | {row[0]} | {row[1]:>22} | "
                      f"{time.perf_counter() - t0:5.1f}")


if __name__ == "__main__":
    main()
