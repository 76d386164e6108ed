"""Structure-preserving (Galerkin) model-order reduction of track models.

A reduction projects a :class:`~trackcore.system.SecondOrderSystem` onto a real basis
and returns a small :class:`ReducedSystem` of the same kind, passive and stable by
construction.  Two strategies:

* ``"krylov"`` -- :func:`reduce_system`, adaptive second-order rational Krylov with an
  error estimate at every grid frequency (the default; Models 2-4);
* ``"arnoldi"`` -- :func:`arnoldi_reduce`, rational Arnoldi at a few expansion points,
  for 10^5 dofs (Model 5).

    red = reduce(system, strategy="krylov", f_max=2000.0, tolerance=0.01)
    red.receptance(frequencies_hz)                    # m/N, as the full system's

:mod:`trackcore.reduction.cache` keeps reduced models on disk.  Theory, measurements and
why not modal truncation: ``docs/reduction.md``.
"""
from __future__ import annotations

from typing import Callable

from . import cache
from .arnoldi import arnoldi_reduce, default_workers
from .basis import CROSS_RECEPTANCE_FLOOR, ReducedSystem, progress_text, receptance_error
from .krylov import reduce_system
from ..linalg import single_blas_thread
from ..parameters import ParameterError
from ..system import SecondOrderSystem

__all__ = ["ReducedSystem", "reduce", "reduce_system", "arnoldi_reduce", "receptance_error", "STRATEGIES",
           "progress_text", "default_workers", "cache", "CROSS_RECEPTANCE_FLOOR"]

#: Reduction strategies by name (the registry names one per model).
STRATEGIES: dict[str, Callable[..., ReducedSystem]] = {"krylov": reduce_system, "arnoldi": arnoldi_reduce}


@single_blas_thread
def reduce(system: SecondOrderSystem, *, strategy: str = "krylov", f_max: float = 2000.0, tolerance: float = 0.01,
           progress: Callable[[dict], None] | None = None, **settings) -> ReducedSystem:
    """Reduce ``system`` with ``strategy`` so that its receptance is within ``tolerance``
    (complex relative error) from 10 Hz to ``f_max`` [Hz]; ``settings`` go to the
    strategy's function, ``progress`` receives its progress reports (dicts)."""
    if strategy not in STRATEGIES:
        raise ParameterError(f"unknown reduction strategy {strategy!r}; known: {', '.join(STRATEGIES)}")
    return STRATEGIES[strategy](system, f_max=f_max, tolerance=tolerance, progress=progress, **settings)
