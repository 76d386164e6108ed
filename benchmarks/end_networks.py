"""Short Models 2-4 with fitted passive end networks (ends="semi_infinite_network") against the
infinite track: frequency domain, reduced state space, native FMU.

Model 2 against the exact discrete analytical receptance; Models 3-4 (``--model``) against
the infinite FE track of the same model (ends="semi_infinite", the exact Floquet ends),
under equal wheel loads and under a left-rail load (driving point).

Prints the largest magnitude error |(|H| - |H_an|)| / |H_an| on the paper's 400 log points
10 Hz - 2 kHz outside and inside 890-1030 Hz, for the full model (frequency response of
M, C, K with the networks), its reduced state space (what the FMUs step) and, with
``--fmu``, a native FMU exported and identified through fmpy (20 Hz - 2 kHz, multisine,
h = 2e-5 s, 12 transient periods of 0.2 s); beside the earlier figures of the free/absorbing ends.  Also the network
size and the fit time (first build: the fit; then the cache), the least decaying mode of the
model with its networks (``end_networks.slowest_band_mode``), with the load average.

Run:  python benchmarks/end_networks.py [--model fe2d] [--sleepers 9] [--elements 8] [--railpad-stiffness K]
                                       [--sleeper-spacing L] [--fmu] [--ship]

``--railpad-stiffness`` [N/m] (Table 1: 195e6) and ``--sleeper-spacing`` [m] (0.65) measure a
refit: with other parameters the network is fitted on the first build (minutes; set
``TRACKCORE_CACHE`` to an empty folder to fit again).  The band reported apart is
890-1030 Hz moved with the track's pinned-pinned frequency (``end_networks.pinned_pinned_scale``).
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


def errors(f, h, ref, band=BAND):
    e = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
    inside = (f >= band[0]) & (f <= band[1])
    i_in = np.flatnonzero(inside)[np.argmax(e[inside])]
    i_out = np.flatnonzero(~inside)[np.argmax(e[~inside])]
    return f"{100 * e[i_out]:.2f} ({f[i_out]:.0f} Hz)", f"{100 * e[i_in]:.2f} ({f[i_in]:.0f} Hz)"


def _reference(model, p, f, opts, case, position="sleeper"):
    """The reference receptance [m/N] at ``f`` [Hz]: Model 2 the exact discrete analytical
    receptance; Models 3-4 the infinite FE track of the same model (ends="semi_infinite":
    the exact Floquet ends, frequency domain) under load case ``case``."""
    if model == "fe2d":
        return analytical.discrete_receptance(p, f, position)
    return registry.receptance(model, p, f, load_case=case, load_position=position, **dict(opts, ends="semi_infinite"))


def _cases(model):
    """The load cases a row is made for: Model 2's one wheel force; equal and left-rail-only
    wheel loads on Models 3-4."""
    return [None] if model == "fe2d" else ["symmetric", "left"]


def _driving_point(h, model, case):
    """The first output's receptance [m/N] under load case ``case`` from a receptance
    matrix h (n_f, n_out, n_in), with the registry's load-case weights."""
    cases = registry.get_model(model).load_cases
    weights = np.asarray(cases[case] if case is not None else next(iter(cases.values())), dtype=float)
    return h[:, 0, :weights.size] @ weights


def _networks(system):
    """[(name, the build's network facts)]: Model 2's one network, Models 3-4's two."""
    return list(end_networks.system_networks(system.info).items())


def _ship(system, model):
    """Copy the networks this build fitted (not those it loaded from the package) into the
    package's shipped fits."""
    key = system.info["end_network_key"]
    for name, facts in _networks(system):
        if facts.get("cache") == "shipped":
            continue
        fitted = end_networks.load_network(os.path.join(cache_directory(), facts["file_name"]))
        fitted.info["provenance"] = f"fit_model_end_network (FIT_VERSION {end_networks.FIT_VERSION})"
        file = end_networks.fit_file_name(dict(key, rail_combination=name) if name else key, shipped=True)
        end_networks.save_network(fitted, os.path.join(end_networks.SHIPPED_FITS, file))
        print(f"shipped {model} {name} network as {file}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="fe2d", choices=("fe2d", "fe3d_rigid_sleeper", "fe3d_flexible_sleeper"))
    ap.add_argument("--sleepers", type=int, default=9)
    ap.add_argument("--elements", type=int, default=8)
    ap.add_argument("--railpad-stiffness", type=float, default=None, metavar="K",
                    help="railpad stiffness k_p [N/m] (default: Table 1's)")
    ap.add_argument("--sleeper-spacing", type=float, default=None, metavar="L",
                    help="sleeper spacing L_s [m] (default: Table 1's)")
    ap.add_argument("--fmu", action="store_true", help="also export and identify a native FMU (minutes)")
    ap.add_argument("--ship", action="store_true",
                    help="copy the fitted networks into the package's shipped fits (maintainers)")
    args = ap.parse_args(argv)
    changed = {k: v for k, v in (("railpad_stiffness", args.railpad_stiffness),
                                 ("sleeper_spacing", args.sleeper_spacing)) if v is not None}
    p = TrackParameters().replace(**changed)
    scale = end_networks.pinned_pinned_scale(analytical.pinned_pinned_frequency(p))
    band = (BAND[0] * scale, BAND[1] * scale)
    model = args.model
    opts = dict(n_sleepers=args.sleepers, elements_per_span=args.elements, ends="semi_infinite_network")
    f = log_frequencies()
    rows = []
    t0 = time.perf_counter()
    system = registry.build_system(model, p, **opts)
    t_build = time.perf_counter() - t0
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores, shared)")
    print(f"model {model}: {args.sleepers} sleepers ({(args.sleepers - 1) * p.sleeper_spacing:.1f} m), "
          f"{args.elements} elements per span; {system.n_dofs - system.info['n_network_dofs']} model dofs + "
          f"{system.info['n_network_dofs']} network dofs; build {t_build:.1f} s")
    for name, net in _networks(system):
        print(f"  {name or 'end'} network: {net['n_internal']} dofs per end, fit {net.get('fit_time_s', float('nan')):.1f} s "
              f"(cache {net.get('cache')}), passivity margin {net['passivity_margin']:.2g}")
    hz, decay = end_networks.slowest_band_mode(system)
    print(f"  least decaying mode of the model with its networks (5 Hz - 3 kHz): {hz:.1f} Hz, {decay:.3g} 1/s "
          f"(a build that fits warns below {end_networks.UNDAMPED_DECAY:g} 1/s)")
    if args.ship:
        _ship(system, model)
    reference = "analytical discrete receptance" if model == "fe2d" else "infinite FE track (ends='semi_infinite')"
    for case in _cases(model):
        for position in ("sleeper", "midspan"):
            label = position if case is None else f"{case} loads, {position}"
            ref = _reference(model, p, f, opts, case, position)
            h = registry.build_system(model, p, load_position=position, **opts).receptance(f)
            rows.append((f"network ends, full model, {label}", *errors(f, _driving_point(h, model, case), ref, band)))
            t1 = time.perf_counter()
            ss = registry.state_space(model, p, load_position=position, **opts)
            h_ss = _driving_point(ss.frequency_response(f), model, case)
            rows.append((f"network ends, reduced state space ({ss.n_states} states), {label}",
                         *errors(f, h_ss, ref, band)))
            print(f"state space ({label}): {ss.n_states} states in {time.perf_counter() - t1:.1f} s, slowest pole "
                  f"{ss.poles().real.max():.3g} 1/s")
    if args.fmu:
        from trackcore.export import export_model
        from trackcore.fmu_validation import identify

        with tempfile.TemporaryDirectory() as d:
            t1 = time.perf_counter()
            path, _ = export_model(model, p, opts, out=os.path.join(d, "Short.fmu"))
            t_export = time.perf_counter() - t1
            for case in _cases(model):
                t1 = time.perf_counter()
                res = identify(path, model=model, step_size=2e-5, frequency_resolution=5.0, transient_periods=12,
                               load_case=case)
                fi, hi = res["frequencies"], res["receptance"]
                keep = (fi >= 20) & (fi <= 2000)
                ref = _reference(model, p, fi[keep], opts, case)
                rows.append((f"network ends, native FMU identified (20 Hz - 2 kHz){'' if case is None else ', ' + case}",
                             *errors(fi[keep], hi[keep], ref, band)))
                print(f"FMU ({case or 'wheel force'}): identification {time.perf_counter() - t1:.1f} s (12 transient "
                      f"periods), periodicity error {res['periodicity_error']:.2g}")
            print(f"FMU export {t_export:.1f} s")
    w = max(len(r[0]) for r in rows + EARLIER)
    print(f"\nreference: {reference}")
    print(f"{'case':<{w}} | {f'max error outside {band[0]:.0f}-{band[1]:.0f} Hz %':>32} | {'inside %':>18}")
    for label, out, inside in (EARLIER if model == "fe2d" and not changed else []) + rows:
        print(f"{label:<{w}} | {out:>32} | {inside:>18}")


if __name__ == "__main__":
    main()
