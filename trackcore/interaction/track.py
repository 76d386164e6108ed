"""The track side of an impact simulation: a registry model built and reduced to its
passive state space over the band 10 Hz .. f_max, kept for reuse in this process and
on disk (the reduced-model cache of :mod:`trackcore.reduction.cache`).

Reduction: Models 2-4 by rational Arnoldi (:func:`trackcore.reduction.arnoldi_reduce`,
:data:`ARNOLDI_STEPS` steps per expansion point until its error estimate meets the
tolerance), which reaches the wide band an impact needs (5 kHz) in well under a minute
where the greedy Krylov reduction of the FMUs takes several on Model 3; Model 5 by its
own (cached, rational Arnoldi) reduction; Model 1 is exact (no reduction).
``reduction="krylov"`` uses the FMUs' own reduction instead.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

from .. import registry
from ..parameters import ParameterError, TrackParameters
from ..reduction import ReducedSystem
from ..statespace import DIRECT_MAX_DOFS, StateSpace, state_space_model
from ..system import SecondOrderSystem
from .stepper import modal_decomposition

__all__ = ["ImpactTrack", "build_track", "DEFAULT_F_MAX", "DEFAULT_TOLERANCE", "ARNOLDI_STEPS", "clear_cache"]

#: Default reduction band [Hz] and tolerance (``docs/results_impact.md``: the peak
#: force's convergence with the band).
DEFAULT_F_MAX = 5000.0
DEFAULT_TOLERANCE = 0.01
#: Arnoldi steps per expansion point, tried in turn until the reduction's error estimate
#: meets the tolerance (20 suffices for narrow bands; Models 2-4 at 5 kHz need 46).
ARNOLDI_STEPS = (20, 46, 80)
_CACHE: dict = {}


@dataclass
class ImpactTrack:
    """A built track model: ``system`` (full, sparse), ``state_space`` (reduced, or exact
    for Model 1), the band ``f_max`` [Hz] and ``tolerance`` of the reduction,
    ``n_contacts`` (inputs: 1, or 2 for the left and right rail), ``options`` (all, with
    defaults), ``build_time_s`` and ``info`` (reduction facts, ``cache``: hit/miss)."""

    model_name: str
    params: TrackParameters
    options: dict
    system: SecondOrderSystem
    state_space: StateSpace
    f_max: float
    tolerance: float
    build_time_s: float
    info: dict = field(default_factory=dict)
    _modal: object = field(default=None, repr=False, compare=False)

    @property
    def modal(self):
        """The reduced model's :func:`~trackcore.interaction.stepper.modal_decomposition`,
        computed once (an eigenvalue problem of the state matrix)."""
        if self._modal is None:
            self._modal = modal_decomposition(self.state_space)
        return self._modal

    @property
    def n_contacts(self) -> int:
        return self.system.input_matrix.shape[1]

    @property
    def n_states(self) -> int:
        return self.state_space.n_states

    @property
    def is_reduced(self) -> bool:
        return self.info.get("method") != "direct (no reduction)"

    @property
    def load_position(self) -> str | None:
        return self.options.get("load_position")


def _reduce(system, model_name, params, opts, f_max, tolerance, cache, progress) -> ReducedSystem:
    """Rational Arnoldi with ARNOLDI_STEPS steps in turn until its estimate meets the
    tolerance (each attempt cached under its own settings)."""
    if progress is not None:
        progress(f"{model_name}: reducing {system.n_dofs} dofs over 10-{f_max:g} Hz (Arnoldi)")
    for steps in ARNOLDI_STEPS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # not converged: more steps, then a warning below
            red = registry.reduced_model(model_name, params, f_max=f_max, tolerance=tolerance, system=system,
                                         strategy="arnoldi", cache=cache, settings=dict(steps=steps), **opts)
        if red.info.get("converged"):
            break
        if progress is not None:
            progress(f"{model_name}: error estimate {red.info.get('estimate', float('nan')):.3g} > {tolerance:g} "
                     f"with {steps} Arnoldi steps")
    else:
        warnings.warn(f"{model_name}: the reduction to {f_max:g} Hz did not reach tolerance={tolerance:g} "
                      f"(estimate {red.info.get('estimate', float('nan')):.3g})", RuntimeWarning, stacklevel=3)
    red.info["arnoldi_steps"] = steps
    return red


def build_track(model_name: str, params: TrackParameters | None = None, options: dict | None = None, *,
                f_max: float = DEFAULT_F_MAX, tolerance: float = DEFAULT_TOLERANCE, cache: bool = True,
                reduction: str = "arnoldi", progress=None) -> ImpactTrack:
    """Build registry model ``model_name`` with ``params`` and ``options`` and reduce it
    over 10 Hz .. ``f_max`` [Hz] (in (10, 20000]) to ``tolerance`` (in (0, 0.1]); with
    ``cache`` reuse an identical earlier build of this process or a cached reduction on
    disk.  ``reduction``: 'arnoldi' (default) or 'krylov' (the model's own reduction, as
    the FMUs use it; not cached on disk).  ``progress(str)`` hears about a reduction."""
    spec = registry.get_model(model_name)
    if not spec.is_system:
        raise ParameterError(f"model {model_name} is analytical: an impact simulation needs a system model")
    params = params or TrackParameters()
    params.require_viscous("an impact simulation")
    opts = registry.parse_options(model_name, options)
    try:
        f_max = float(f_max)
        tolerance = float(tolerance)
    except (TypeError, ValueError):
        raise ParameterError(f"f_max and tolerance must be numbers, got {f_max!r}, {tolerance!r}") from None
    if not (10.0 < f_max <= 2.0e4):
        raise ParameterError(f"f_max must lie in (10, 20000] Hz, got {f_max!r}")
    if not (0.0 < tolerance <= 0.1):
        raise ParameterError(f"tolerance must lie in (0, 0.1], got {tolerance!r}")
    if reduction not in ("arnoldi", "krylov"):
        raise ParameterError(f"reduction must be 'arnoldi' or 'krylov', got {reduction!r}")
    key = (model_name, tuple(sorted(params.as_dict().items())), tuple(sorted(opts.items())), f_max, tolerance,
           reduction)
    if cache and key in _CACHE:
        return _CACHE[key]
    t0 = time.perf_counter()
    system = spec.build(params, **opts)
    if spec.reduction is None or system.n_dofs <= DIRECT_MAX_DOFS:
        ss = state_space_model(system)
    elif reduction == "krylov" or spec.reduction.strategy == "arnoldi":
        if progress is not None:
            progress(f"{model_name}: reducing over 10-{f_max:g} Hz (the model's own reduction)")
        ss = state_space_model(registry.reduced_model(model_name, params, f_max=f_max, tolerance=tolerance,
                                                      system=system, **opts))
    else:
        ss = state_space_model(_reduce(system, model_name, params, opts, f_max, tolerance, cache, progress))
    track = ImpactTrack(model_name, params, opts, system, ss, f_max, tolerance, time.perf_counter() - t0,
                        info=dict(ss.info))
    if progress is not None and track.is_reduced:
        progress(f"{model_name}: {ss.n_states} states in {track.build_time_s:.1f} s")
    if cache:
        _CACHE[key] = track
    return track


def clear_cache() -> None:
    """Forget the tracks built so far in this process (the disk cache stays)."""
    _CACHE.clear()
