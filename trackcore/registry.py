"""The one table of track models: name -> builder, options, inputs, outputs, parameters
and reduction strategy.

The CLI, the studies, the FMUs, the export and the tests all find models here.  A model
is either analytical (a closed-form or exact receptance function) or a *system* model
whose builder returns a :class:`~trackcore.system.SecondOrderSystem`; everything
downstream (frequency response, reduction, stepping, FMU) treats system models alike.

    receptance("fe2d", TrackParameters(), log_frequencies())       # m/N
    system = build_system("fe3d_flexible_sleeper", TrackParameters())
    ss = state_space("fe2d", TrackParameters(), f_max=2000.0)       # reduced, as the FMUs use it
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import analytical
from .models import ballast, fe2d, fe3d, two_dof
from .parameters import TABLE1_PARAMETERS, ModelOption, ParameterError, TrackParameters
from .reduction import ReducedSystem, reduce
from .reduction import cache as cache_module
from .statespace import StateSpace, state_space_model
from .system import SecondOrderSystem

__all__ = ["ModelSpec", "ReductionSpec", "MODELS", "get_model", "model_names", "parse_options", "receptance",
           "build_system", "reduced_model", "state_space"]


@dataclass(frozen=True)
class ReductionSpec:
    """How a system model is reduced for the time domain.

    strategy: a :data:`trackcore.reduction.STRATEGIES` name; cached: reduced models are
    kept on disk (:mod:`trackcore.reduction.cache`) and an FMU of the model ships the
    reduced model of its defaults; max_tolerance: the tolerance used is at most this;
    for_frequency_response: a receptance on many frequencies goes through the reduced
    model (a sparse LU per frequency of the full model is too slow)."""

    strategy: str = "krylov"
    cached: bool = False
    max_tolerance: float | None = None
    for_frequency_response: bool = False


@dataclass(frozen=True)
class ModelSpec:
    """One registered model.

    name: registry name (CLI, FMUs, tests); title: human name with the paper's number;
    options: option name -> :class:`~trackcore.parameters.ModelOption`; build: params,
    **options -> SecondOrderSystem (system models) or None; analytical: params,
    frequencies_hz, **options -> receptance [m/N] (analytical models) or None;
    load_cases: name -> weights of the system's inputs (the forces applied, per unit
    load) for the driving-point receptance, the first the default; inputs / outputs:
    the system's input (force [N]) and displacement output [m] names; parameters: the
    track parameters the model uses (what its FMU exposes); reduction: how it is
    reduced for the time domain (None: converted exactly, no reduction)."""

    name: str
    title: str
    options: dict = field(default_factory=dict)
    build: Callable[..., SecondOrderSystem] | None = None
    analytical: Callable[..., np.ndarray] | None = None
    load_cases: dict = field(default_factory=lambda: {"single": (1.0,)})
    inputs: tuple[str, ...] = ("wheel_force",)
    outputs: tuple[str, ...] = ("rail_displacement",)
    parameters: tuple[str, ...] = TABLE1_PARAMETERS
    reduction: ReductionSpec | None = None

    @property
    def is_system(self) -> bool:
        return self.build is not None

    def defaults(self) -> dict:
        return {k: v.default for k, v in self.options.items()}


MODELS: dict[str, ModelSpec] = {}


def register(spec: ModelSpec) -> ModelSpec:
    """Add a model to the registry (names are unique)."""
    if spec.name in MODELS:
        raise ValueError(f"model {spec.name!r} registered twice")
    MODELS[spec.name] = spec
    return spec


#: Load cases of the two-rail models: weights of (wheel_force_left, wheel_force_right).
_TWO_RAIL_LOADS = {"symmetric": (1.0, 1.0), "left": (1.0, 0.0)}
#: Sleeper parameters of the 3D models (beyond Table 1).
_SLEEPER_PARAMETERS = ("rail_gauge_spacing", "sleeper_length", "sleeper_width", "sleeper_height",
                       "sleeper_youngs_modulus", "sleeper_poisson_ratio", "sleeper_shear_coefficient")
_BALLAST_LAYER_PARAMETERS = ("ballast_correction_factor", "ballast_density", "ballast_poisson_ratio",
                             "ballast_top_half_width", "ballast_bottom_half_width", "ballast_height")

register(ModelSpec(
    "analytical_continuous", "Analytical: Timoshenko rail on continuous two-layer support",
    analytical=analytical.continuous_receptance))
register(ModelSpec(
    "analytical_discrete", "Analytical: infinite Timoshenko rail on discrete supports (exact, Floquet)",
    options={"load_position": ModelOption("sleeper", "'sleeper' or 'midspan'")},
    analytical=analytical.discrete_receptance))
register(ModelSpec(
    "two_dof", "Model 1: 2-dof co-running track", build=two_dof.build,
    # Model 1 has no rail shear deformation: kappa and nu do not enter it
    parameters=tuple(p for p in TABLE1_PARAMETERS if p not in ("rail_shear_coefficient", "rail_poisson_ratio"))))
register(ModelSpec("fe2d", "Model 2: 2D FE half track (Timoshenko rail, discrete sleepers)",
                   options=fe2d.OPTIONS, build=fe2d.build, reduction=ReductionSpec("krylov")))
register(ModelSpec("fe3d_rigid_sleeper", "Model 3: 3D FE full track, both rails on rigid sleepers",
                   options=fe3d.RIGID_OPTIONS, build=fe3d.build_rigid_sleeper, load_cases=_TWO_RAIL_LOADS,
                   inputs=fe3d.INPUT_NAMES, outputs=fe3d.OUTPUT_NAMES,
                   parameters=TABLE1_PARAMETERS + ("rail_gauge_spacing", "sleeper_length"),
                   reduction=ReductionSpec("krylov")))
register(ModelSpec("fe3d_flexible_sleeper", "Model 4: 3D FE full track, both rails on Timoshenko-beam sleepers",
                   options=fe3d.FLEXIBLE_OPTIONS, build=fe3d.build_flexible_sleeper, load_cases=_TWO_RAIL_LOADS,
                   inputs=fe3d.INPUT_NAMES, outputs=fe3d.OUTPUT_NAMES,
                   parameters=TABLE1_PARAMETERS + _SLEEPER_PARAMETERS, reduction=ReductionSpec("krylov")))
register(ModelSpec("fe3d_ballast", "Model 5: flexible sleepers on a brick-element ballast layer (half track, "
                                   "symmetric load)",
                   options=ballast.OPTIONS, build=ballast.build, load_cases={"symmetric": (1.0,)},
                   parameters=TABLE1_PARAMETERS + _SLEEPER_PARAMETERS + _BALLAST_LAYER_PARAMETERS,
                   reduction=ReductionSpec("arnoldi", cached=True, max_tolerance=1e-3, for_frequency_response=True)))


def model_names() -> list[str]:
    """Registered model names, in registration order."""
    return list(MODELS)


def get_model(name: str) -> ModelSpec:
    """The :class:`ModelSpec` called ``name``; unknown names raise ParameterError."""
    try:
        return MODELS[name]
    except KeyError:
        raise ParameterError(f"unknown model {name!r}; known: {', '.join(MODELS)}") from None


def _convert(name, text, default):
    if not isinstance(text, str):
        return text
    try:
        if isinstance(default, bool):
            if text.lower() in ("1", "true", "yes"):
                return True
            if text.lower() in ("0", "false", "no"):
                return False
            raise ValueError
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            return float(text)
    except ValueError:
        raise ParameterError(f"option {name} expects a {type(default).__name__}, got {text!r}") from None
    return text


def parse_options(name: str, options: dict | None = None) -> dict:
    """Full option dict of model ``name``: defaults updated with ``options`` (strings
    are converted to the default's type).  Unknown options raise ParameterError."""
    spec = get_model(name)
    opts = spec.defaults()
    for key, value in (options or {}).items():
        if key not in spec.options:
            known = ", ".join(spec.options) or "none"
            raise ParameterError(f"unknown option {key!r} for model {name}; known: {known}")
        opts[key] = _convert(key, value, spec.options[key].default)
    return opts


def _system_spec(name: str) -> ModelSpec:
    spec = get_model(name)
    if not spec.is_system:
        raise ParameterError(f"model {name} is analytical: it has no second-order system")
    return spec


def build_system(name: str, params: TrackParameters | None = None, **options) -> SecondOrderSystem:
    """Build the second-order system of system model ``name``."""
    return _system_spec(name).build(params or TrackParameters(), **parse_options(name, options))


def reduced_model(name: str, params: TrackParameters | None = None, *, f_max: float = 2000.0,
                  tolerance: float = 0.01, f_min: float = 10.0, progress: Callable[[dict], None] | None = None,
                  system: SecondOrderSystem | None = None, strategy: str | None = None, cache: bool | None = None,
                  settings: dict | None = None, **options) -> ReducedSystem:
    """Model ``name`` reduced so that its receptance is within ``tolerance`` (at most the
    model's ``max_tolerance``) from ``f_min`` to ``f_max`` [Hz]; by the model's strategy
    (:class:`ReductionSpec`) unless ``strategy`` names another, with the strategy's extra
    ``settings`` (e.g. Arnoldi ``steps``); read from / written to the disk cache for a
    cached model or when ``cache`` is True (``info["cache"]``: 'hit' or 'miss').
    ``system``: the built full model, if at hand; ``progress`` receives the strategy's
    progress reports (dicts, with ``model``)."""
    spec = _system_spec(name)
    params = params or TrackParameters()
    opts = parse_options(name, options)
    how = spec.reduction or ReductionSpec()
    if how.max_tolerance is not None:
        tolerance = min(tolerance, how.max_tolerance)
    reduction = dict(settings or {}, strategy=strategy or how.strategy, f_min=float(f_min), f_max=float(f_max),
                     tolerance=float(tolerance))

    def tagged(state):
        progress(dict(state, model=name))

    def compute() -> ReducedSystem:
        full = system if system is not None else spec.build(params, **opts)
        return reduce(full, progress=tagged if progress is not None else None, **reduction)

    if not (how.cached if cache is None else cache):
        return compute()
    return cache_module.cached_reduction(name, dict(params=params.resolved(), options=opts, reduction=reduction),
                                         compute)


def state_space(name: str, params: TrackParameters | None = None, *, f_max: float = 2000.0, tolerance: float = 0.01,
                progress: Callable[[dict], None] | None = None, **options) -> StateSpace:
    """The state-space model of system model ``name`` the FMUs step (inputs: wheel
    forces [N]; outputs: rail displacements [m] then velocities [m/s]): exact for a model
    without reduction, else :func:`reduced_model` (band up to ``f_max`` [Hz],
    ``tolerance``) converted by :func:`trackcore.statespace.state_space_model`.  The
    full system is built first (it validates the parameters and options; ``info``
    has its ``system_build_time_s``)."""
    spec = _system_spec(name)
    params = params or TrackParameters()
    t0 = time.perf_counter()
    system = build_system(name, params, **options)
    t_system = time.perf_counter() - t0
    if spec.reduction is None:
        ss = state_space_model(system, f_max=f_max, tolerance=tolerance)
    else:
        reduced = reduced_model(name, params, f_max=f_max, tolerance=tolerance, progress=progress, system=system,
                                **options)
        reduced.info.setdefault("n_dofs_full", system.n_dofs)
        ss = state_space_model(reduced)
    ss.info["system_build_time_s"] = t_system
    return ss


def receptance(name: str, params: TrackParameters | None, frequencies_hz, *, load_case: str | None = None,
               progress: Callable[[dict], None] | None = None, **options) -> np.ndarray:
    """Driving-point receptance [m/N] of model ``name`` at ``frequencies_hz`` [Hz]:
    the displacement of the first output under the model's load case (unit load).  A
    model whose reduction serves the frequency response (Model 5) is solved directly at
    up to 3 frequencies and through its cached reduced model (band min f .. max f,
    ``progress`` as :func:`reduced_model`) at more."""
    spec = get_model(name)
    params = params or TrackParameters()
    opts = parse_options(name, options)
    if not spec.is_system:
        if load_case not in (None, *spec.load_cases):
            raise ParameterError(f"unknown load case {load_case!r} for model {name}")
        return spec.analytical(params, frequencies_hz, **opts)
    case = load_case or next(iter(spec.load_cases))
    if case not in spec.load_cases:
        raise ParameterError(f"unknown load case {case!r} for model {name}; known: {', '.join(spec.load_cases)}")
    system = spec.build(params, **opts)
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if spec.reduction is not None and spec.reduction.for_frequency_response and f.size > 3:
        if np.any(~np.isfinite(f)) or np.any(f < 0):
            raise ValueError("frequencies must be finite and >= 0 Hz")
        positive = f[f > 0]
        f_min = float(positive.min()) if positive.size else 1.0
        f_max = max(float(f.max()), 1.0001 * f_min)
        red = reduced_model(name, params, f_min=f_min, f_max=f_max, tolerance=spec.reduction.max_tolerance or 0.01,
                            progress=progress, system=system, **opts)
        h = red.receptance(f)
    else:
        h = system.receptance(f)
    return h[:, 0, :] @ np.asarray(spec.load_cases[case], dtype=float)
