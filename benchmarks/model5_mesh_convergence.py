"""Mesh convergence of Model 5 (brick ballast layer) up to 2 kHz.

    OMP_NUM_THREADS=1 python benchmarks/model5_mesh_convergence.py [--n-sleepers 21]

For a sequence of ballast meshes (elements under each sleeper footprint, across each
gap, over the height, lateral element length) on a shorter track (``--n-sleepers``,
21 by default: the mesh error is local, the same length is used for every mesh), prints

* the static stiffness at c = 0.4 m and the correction factor c that matches the
  analytical static stiffness on that mesh (trackcore.studies.figure9);
* the receptance difference, 10 Hz - 2 kHz (400 log-spaced frequencies), of each mesh
  against the finest one, (i) at c = 0.4 m and (ii) with c matched on each mesh, as the
  largest and the median of |H - H_fine| / |H_fine| and the largest difference of
  magnitude in % (the paper's Table 3 measure).

Receptances come from the cached Krylov-reduced models (checked against direct solves
to ~1e-7 in tests and in the Figure 9 study).  Prints a table; asserts nothing.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from trackcore import registry
from trackcore.parameters import TrackParameters
from trackcore.studies.figure9 import matched_correction_factor
from trackcore.system import log_frequencies

#: name -> (footprint_elements, gap_elements, ballast_layers, sleeper_element_length [m])
MESHES = {
    "coarse": (1, 2, 2, 0.4),
    "default": (2, 4, 4, 0.2),
    "x2": (4, 8, 4, 0.2),
    "z2": (2, 4, 8, 0.2),
    "y2": (2, 4, 4, 0.1),
    "fine": (4, 8, 6, 0.1),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-sleepers", type=int, default=21)
    ap.add_argument("--meshes", nargs="+", default=list(MESHES), choices=list(MESHES))
    args = ap.parse_args(argv)
    p = TrackParameters()
    f = log_frequencies()
    rows = {}
    for name in args.meshes:
        fp, gap, layers, lat = MESHES[name]
        opts = dict(n_sleepers=args.n_sleepers, footprint_elements=fp, gap_elements=gap, ballast_layers=layers,
                    sleeper_element_length=lat)
        t0 = time.perf_counter()
        m = matched_correction_factor(p, **opts)
        h04 = registry.reduced_model("fe3d_ballast", p, **opts).receptance(f)[:, 0, 0]
        hc = registry.reduced_model("fe3d_ballast", p.replace(ballast_correction_factor=round(m["c"], 4)), **opts).receptance(f)[:, 0, 0]
        n = registry.build_system("fe3d_ballast", p, **opts).n_dofs
        rows[name] = dict(n=n, k04=m["stiffness_at"][0.4], c=m["c"], h04=h04, hc=hc, t=time.perf_counter() - t0)
        print(f"  {name}: {n} dof, {time.perf_counter() - t0:.0f} s", flush=True)
    ref = rows[args.meshes[-1]]
    print(f"\nModel 5 mesh convergence, {args.n_sleepers} sleepers, reference: mesh '{args.meshes[-1]}'")
    head = (f"{'mesh':<9}{'(fp,gap,nz,dy)':>18}{'dof':>8}{'K(c=0.4) MN/m':>15}{'matched c':>11}"
            f"{'c=0.4: max|dH|/|H|':>20}{'median':>9}{'max d|H| %':>11}"
            f"{'c matched: max':>16}{'median':>9}{'max d|H| %':>11}")
    print(head)
    print("-" * len(head))
    for name in args.meshes:
        r = rows[name]
        e04 = np.abs(r["h04"] - ref["h04"]) / np.abs(ref["h04"])
        ec = np.abs(r["hc"] - ref["hc"]) / np.abs(ref["hc"])
        m04 = 100 * np.max(np.abs(np.abs(r["h04"]) - np.abs(ref["h04"])) / np.abs(ref["h04"]))
        mc = 100 * np.max(np.abs(np.abs(r["hc"]) - np.abs(ref["hc"])) / np.abs(ref["hc"]))
        print(f"{name:<9}{str(MESHES[name]):>18}{r['n']:>8}{r['k04'] / 1e6:>15.2f}{r['c']:>11.3f}"
              f"{e04.max():>20.3f}{np.median(e04):>9.3f}{m04:>11.1f}{ec.max():>16.3f}{np.median(ec):>9.3f}{mc:>11.1f}")
    print("fp: elements under a footprint (0.25 m), gap: across a gap (0.40 m), nz: over the height (0.3 m), "
          "dy: lateral element length [m]. dof of the half model on this shorter track.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
