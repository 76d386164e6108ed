"""Benchmark: the sparse LU ordering of the unbanded track models (Models 2-4), minimum
degree (SuperLU's MMD_AT_PLUS_A, the previous default) against reverse Cuthill-McKee band
order with natural SuperLU order (``ordering="RCM"``, :func:`trackcore.linalg.sparse_lu`,
the default now), with the IIE and the p2 rail element.

    python benchmarks/lu_ordering_benchmark.py [--models fe2d fe3d_rigid_sleeper ...]

For each case: the nonzeros of L + U of the dynamic stiffness at 900 Hz, and the time of the
reduction that the FMUs run at initialisation (``registry.reduced_model``, default settings,
empty cache), both orderings side by side in one run; the load average is printed with them.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee

import trackcore.system as track_system
from trackcore import registry
from trackcore.parameters import TrackParameters


def lu_fill(system, ordering: str) -> int:
    """Nonzeros of L + U of Z(2 pi 900 Hz) with ``ordering``."""
    w = 2 * np.pi * 900.0
    z = (system.stiffness - w**2 * system.mass + 1j * w * system.damping).tocsc()
    if ordering == "RCM":
        perm = reverse_cuthill_mckee(abs(z).tocsr(), symmetric_mode=True)
        lu = spla.splu(z[perm][:, perm].tocsc(), permc_spec="NATURAL",
                       options=dict(SymmetricMode=True, DiagPivotThresh=0.1))
    else:
        lu = spla.splu(z, permc_spec=ordering, options=dict(SymmetricMode=True, DiagPivotThresh=1.0))
    return lu.L.nnz + lu.U.nnz


def reduction_time(model: str, element: str, ordering: str) -> float:
    """Seconds for registry.reduced_model with ``ordering`` as the systems' LU ordering."""
    original = track_system.SecondOrderSystem.lu_ordering
    track_system.SecondOrderSystem.lu_ordering = property(
        lambda self: "NATURAL" if self.banded else ordering)
    os.environ["TRACKCORE_CACHE"] = tempfile.mkdtemp()
    try:
        t0 = time.perf_counter()
        registry.reduced_model(model, TrackParameters(), rail_element=element)
        return time.perf_counter() - t0
    finally:
        track_system.SecondOrderSystem.lu_ordering = original


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=["fe2d", "fe3d_rigid_sleeper", "fe3d_flexible_sleeper"])
    args = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    print(f"{'model':<24}{'element':>8}{'dofs':>7}{'fill MMD':>10}{'fill RCM':>10}"
          f"{'reduce MMD s':>14}{'reduce RCM s':>14}{'ratio':>7}")
    for model in args.models:
        for element in ("iie", "p2"):
            system = registry.build_system(model, TrackParameters(), rail_element=element)
            fills = [lu_fill(system, o) for o in ("MMD_AT_PLUS_A", "RCM")]
            times = [reduction_time(model, element, o) for o in ("MMD_AT_PLUS_A", "RCM")]
            print(f"{model:<24}{element:>8}{system.n_dofs:>7}{fills[0]:>10}{fills[1]:>10}"
                  f"{times[0]:>14.2f}{times[1]:>14.2f}{times[0] / times[1]:>7.2f}", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
