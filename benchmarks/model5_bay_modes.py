"""How many fixed-interface normal modes a Craig-Bampton reduction of one of Model 5's
identical sleeper bays would keep: the eigenfrequencies of the bay interior (faces
clamped), K_ii phi = w^2 M_ii phi, counted below multiples of f_max = 2 kHz.

    python benchmarks/model5_bay_modes.py [--default-mesh]

The bays are those of the substructured solver (``trackcore.reduction.substructure``,
cut at the mid-gap planes); the interior of a bay in the middle of the track is solved
densely (scipy.linalg.eigh).  A component mode synthesis pays only if the modes below
the cut-off are few compared with the interior dofs; the faces (two mid-gap planes)
stay as they are.  Prints a table; asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

sys.path.insert(0, str(Path(__file__).resolve().parent))
from table5_benchmark import PAPER_SIZE_MESH  # noqa: E402

from trackcore import registry  # noqa: E402
from trackcore.parameters import TrackParameters  # noqa: E402
from trackcore.reduction.substructure import bay_structure  # noqa: E402

F_MAX = 2000.0
MULTIPLES = (0.25, 0.5, 1.0, 2.0, 4.0, 10.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--default-mesh", action="store_true", help="Model 5's default mesh instead of the paper-size one")
    args = ap.parse_args(argv)
    options = {} if args.default_mesh else PAPER_SIZE_MESH
    system = registry.build_system("fe3d_ballast", TrackParameters(), **options)
    st = bay_structure(system)
    if st is None:
        print("the bays of this mesh are not periodic")
        return 1
    b = st.n_bays // 2
    i0, i1 = (int(v) for v in st.inner[b])
    k = system.stiffness.tocsr()[i0:i1, i0:i1].toarray()
    m = system.mass.tocsr()[i0:i1, i0:i1].toarray()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    lam = sla.eigh(k, m, eigvals_only=True)
    t_eig = time.perf_counter() - t0
    f = np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)
    faces = int(st.span(b)[1] - st.span(b)[0] - (i1 - i0))
    mesh = "default mesh" if args.default_mesh else "paper-size mesh"
    print(f"Model 5, {mesh}, {system.n_dofs:,} dof, {st.n_bays} bays: bay {b}, {i1 - i0} interior dofs, "
          f"{faces} face dofs (two mid-gap planes); dense eigensolution {t_eig:.1f} s (load {load:.1f})")
    print(f"{'cut-off':>14}{'modes below':>13}{'of interior':>13}")
    for x in MULTIPLES:
        n_below = int(np.sum(f < x * F_MAX))
        print(f"{x:>6g} f_max ={x * F_MAX:>6.0f} Hz{n_below:>7}{n_below / f.size:>12.1%}")
    print(f"lowest fixed-interface frequency {f.min():.0f} Hz, highest {f.max():.0f} Hz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
