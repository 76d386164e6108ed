"""Benchmark: the first (cold-cache) reduction of each wheel-on-track track, 10 Hz - 5 kHz
(what `trackcore impact`, the wheel-on-track FMUs and `trackcore export --wheel-on-track`
do), with the reduced model's frequency response evaluated as now and as before, side by
side in one run.

    python benchmarks/wheel_track_reduction.py [--only fe3d_flexible_sleeper ...]

"now": :class:`trackcore.reduction.basis.ReducedResponse` -- the outputs on the 400-point
error grid straight from the modal form, the states only at the residual frequencies, the
eigenvector conditioning by power iterations on the LU it solves with.  "before": the
states on the whole grid, then projected, and ``numpy.linalg.cond`` (an SVD) -- the code
replaced, restated here as the reference.  Each run has its own empty cache folder; both
must give the same order and error estimate.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
import scipy.linalg as sla

from trackcore.interaction import build_track
from trackcore.interaction.track import clear_cache
from trackcore.reduction import arnoldi, basis

MODELS = ("fe2d", "fe3d_rigid_sleeper", "fe3d_flexible_sleeper")


class BeforeResponse:
    """The evaluation replaced: every state on the whole grid, then projected; SVD cond."""

    def __init__(self, mr, cr, kr, br):
        nr = kr.shape[0]
        self.args = (mr, cr, kr, br)
        mc = sla.cho_factor(mr)
        a = np.block([[np.zeros((nr, nr)), np.eye(nr)], [-sla.cho_solve(mc, kr), -sla.cho_solve(mc, cr)]])
        self.lam, vec = np.linalg.eig(a)
        self.modal = np.linalg.cond(vec) < 1e8
        self.shapes = vec[:nr]
        if self.modal:
            self.g = np.linalg.solve(vec, np.vstack([np.zeros_like(br), sla.cho_solve(mc, br)]))

    def states(self, w):
        if not self.modal:
            return basis.ReducedResponse(*self.args).states(w)
        return np.einsum("ik,fk,km->fim", self.shapes, 1.0 / (1j * w[:, None] - self.lam[None, :]), self.g,
                         optimize=True)

    def outputs(self, lr, w):
        return np.einsum("pr,frm->fpm", lr, self.states(w))


def reduce_once(model: str, response) -> dict:
    """Time build_track(model, f_max=5 kHz) with an empty cache and ``response``."""
    clear_cache()
    saved = arnoldi.ReducedResponse
    arnoldi.ReducedResponse = response
    try:
        with tempfile.TemporaryDirectory() as cache:
            os.environ["TRACKCORE_CACHE"] = cache
            t0 = time.perf_counter()
            track = build_track(model, f_max=5000.0)
            seconds = time.perf_counter() - t0
    finally:
        arnoldi.ReducedResponse = saved
        os.environ.pop("TRACKCORE_CACHE", None)
    return dict(s=seconds, states=track.n_states, estimate=track.info.get("estimate"),
                steps=track.info.get("arnoldi_steps"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=MODELS, default=list(MODELS))
    args = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    print(f"{'model':24s} {'states':>14s} {'steps':>5s} {'before [s]':>10s} {'now [s]':>8s} "
          f"{'now/before':>10s} {'estimates (before, now)':>24s}")
    for model in args.only:
        before = reduce_once(model, BeforeResponse)
        now = reduce_once(model, basis.ReducedResponse)
        same = before["states"] == now["states"]
        print(f"{model:24s} {now['states']:>14d} {now['steps']:>5d} {before['s']:10.1f} {now['s']:8.1f} "
              f"{now['s'] / before['s']:10.2f} {before['estimate']:11.3g} {now['estimate']:11.3g}"
              f"{'' if same else '  (orders differ: ' + str(before['states']) + ')'}", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
