"""Short Model 2 with fitted passive end networks (ends="semi_infinite_network") against the
exact discrete analytical receptance: frequency domain, reduced state space, native FMU.

Prints the largest magnitude error |(|H| - |H_an|)| / |H_an| on the paper's 400 log points
10 Hz - 2 kHz outside and inside 890-1030 Hz, for the full model (frequency response of
M, C, K with the networks), its reduced state space (what the FMUs step) and, with
``--fmu``, a native FMU exported and identified through fmpy (20 Hz - 2 kHz, multisine,
h = 2e-5 s, 12 transient periods of 0.2 s); beside the earlier figures of the free/absorbing ends.  Also the network
size and the fit time (first build: the fit; then the cache), with the load average.

Run:  python benchmarks/end_networks.py [--sleepers 9] [--elements 8] [--railpad-stiffness K] [--fmu] [--ship]

``--railpad-stiffness`` [N/m] (Table 1: 195e6) measures a refit: with other parameters the
network is fitted on the first build (minutes; set ``TRACKCORE_CACHE`` to an empty folder
to fit again).
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from trackcore import analytical, end_networks, registry
from trackcore.parameters import TrackParameters
from trackcore.system import log_frequencies
from trackcore.user_cache import cache_directory

BAND = (890.0, 1030.0)
#: Earlier figures (docs/absorbing_ends.md; the default 67-sleeper FE2DTrack.fmu as reported
#: before this work, not re-measured here): (label, out-of-band %, in-band %).
EARLIER = [("absorbing ends, 31 sleepers (19.5 m), n = 16, frequency domain", "4.8", "17.9"),
           ("absorbing ends, 31 sleepers (19.5 m), n = 8, frequency domain", "5.5", "23.9 (963 Hz)"),
           ("FE2DTrack.fmu (67 sleepers, absorbing, n = 8), identified", "3.55 (1040 Hz)", "<= 3.55"),
           ("network ends before (9 sleepers, IIE n = 32), full model, load sleeper", "2.51 (509 Hz)", "3.16 (963 Hz)"),
           ("network ends before, native FMU identified", "2.51 (510 Hz)", "3.29 (960 Hz)")]


def errors(f, h, ref):
    e = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
    inside = (f >= BAND[0]) & (f <= BAND[1])
    i_in = np.flatnonzero(inside)[np.argmax(e[inside])]
    i_out = np.flatnonzero(~inside)[np.argmax(e[~inside])]
    return f"{100 * e[i_out]:.2f} ({f[i_out]:.0f} Hz)", f"{100 * e[i_in]:.2f} ({f[i_in]:.0f} Hz)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sleepers", type=int, default=9)
    ap.add_argument("--elements", type=int, default=8)
    ap.add_argument("--railpad-stiffness", type=float, default=None, metavar="K",
                    help="railpad stiffness k_p [N/m] (default: Table 1's)")
    ap.add_argument("--fmu", action="store_true", help="also export and identify a native FMU (minutes)")
    ap.add_argument("--ship", action="store_true",
                    help="copy the fitted network into the package's shipped fits (maintainers, Table 1 parameters)")
    args = ap.parse_args(argv)
    p = TrackParameters() if args.railpad_stiffness is None else \
        TrackParameters().replace(railpad_stiffness=args.railpad_stiffness)
    if args.ship and p != TrackParameters():
        ap.error("--ship is for the Table 1 parameters")
    opts = dict(n_sleepers=args.sleepers, elements_per_span=args.elements, ends="semi_infinite_network")
    f = log_frequencies()
    rows = []
    t0 = time.perf_counter()
    system = registry.build_system("fe2d", p, **opts)
    t_build = time.perf_counter() - t0
    net = system.info["end_network"]
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores, shared)")
    print(f"model: {args.sleepers} sleepers ({(args.sleepers - 1) * p.sleeper_spacing:.1f} m), {args.elements} "
          f"elements per span; {system.n_dofs - system.info['n_network_dofs']} model dofs + "
          f"{system.info['n_network_dofs']} network dofs ({net['n_internal']} per end); build {t_build:.1f} s "
          f"(fit {net.get('fit_time_s', float('nan')):.1f} s, cache {net.get('cache')}); passivity margin "
          f"{net['passivity_margin']:.2g}")
    if args.ship:                                 # the network as fitted by this build, for this model's key
        fitted = end_networks.load_network(os.path.join(cache_directory(), net["file_name"]))
        fitted.info["provenance"] = f"fit_model_end_network (FIT_VERSION {end_networks.FIT_VERSION})"
        name = end_networks.fit_file_name(system.info["end_network_key"], shipped=True)
        end_networks.save_network(fitted, os.path.join(end_networks.SHIPPED_FITS, name))
        print(f"shipped {name}")
    for position in ("sleeper", "midspan"):
        ref = analytical.discrete_receptance(p, f, position)
        sys_ = system if position == "sleeper" else registry.build_system("fe2d", p, load_position=position, **opts)
        rows.append((f"network ends, full model, load {position}", *errors(f, sys_.receptance(f)[:, 0, 0], ref)))
        t1 = time.perf_counter()
        ss = registry.state_space("fe2d", p, load_position=position, **opts)
        h_ss = ss.frequency_response(f)[:, 0, 0]
        rows.append((f"network ends, reduced state space ({ss.n_states} states), load {position}",
                     *errors(f, h_ss, ref)))
        print(f"state space ({position}): {ss.n_states} states in {time.perf_counter() - t1:.1f} s")
    if args.fmu:
        from trackcore.export import export_model
        from trackcore.fmu_validation import identify

        with tempfile.TemporaryDirectory() as d:
            t1 = time.perf_counter()
            path, _ = export_model("fe2d", p, opts, out=os.path.join(d, "FE2DShort.fmu"))
            t_export = time.perf_counter() - t1
            t1 = time.perf_counter()
            res = identify(path, model="fe2d", step_size=2e-5, frequency_resolution=5.0, transient_periods=12)
            fi, hi = res["frequencies"], res["receptance"]
            keep = (fi >= 20) & (fi <= 2000)
            rows.append(("network ends, native FMU identified (20 Hz - 2 kHz)",
                         *errors(fi[keep], hi[keep], analytical.discrete_receptance(p, fi[keep]))))
            print(f"FMU: export {t_export:.1f} s, identification {time.perf_counter() - t1:.1f} s (12 transient "
                  f"periods), periodicity error {res['periodicity_error']:.2g}")
    print(f"slowest pole of the reduced model: {ss.poles().real.max():.3g} 1/s")
    w = max(len(r[0]) for r in rows + EARLIER)
    print(f"\n{'case':<{w}} | {'max error outside 890-1030 Hz %':>32} | {'inside %':>18}")
    for label, out, inside in EARLIER + rows:
        print(f"{label:<{w}} | {out:>32} | {inside:>18}")


if __name__ == "__main__":
    main()
