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

import os
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import analytical
from .end_networks import system_networks
from .linalg import single_blas_thread
from .models import ballast, fe2d, fe3d, two_dof
from .parameters import (FREQUENCY_RANGE, MAX_FREQUENCY_POINTS, TABLE1_PARAMETERS, ModelOption, NumericalError,
                         ParameterError, ResourceError, TrackParameters, changed_from_table1)
from .reduction import ReducedSystem, reduce
from .reduction import cache as cache_module
from .statespace import StateSpace, state_space_model
from .system import SecondOrderSystem

__all__ = ["ModelSpec", "ReductionSpec", "MODELS", "get_model", "model_names", "parse_options", "receptance",
           "build_system", "reduced_model", "state_space", "estimate_resources", "check_frequencies",
           "check_receptance", "memory_limit", "cached_reduction_file"]


@dataclass(frozen=True)
class ReductionSpec:
    """How a system model is reduced for the time domain.

    strategy: a :data:`trackcore.reduction.STRATEGIES` name; cached: reduced models are
    kept on disk (:mod:`trackcore.reduction.cache`) and an FMU of the model ships the
    reduced model of its defaults; max_tolerance: the tolerance used is at most this;
    for_frequency_response: a receptance on many frequencies goes through the reduced
    model (a sparse LU per frequency of the full model is too slow); settings: the
    strategy's own settings, as (name, value) pairs (e.g. the Arnoldi ``factorization``),
    used when the model's strategy runs (part of the cache key)."""

    strategy: str = "krylov"
    cached: bool = False
    max_tolerance: float | None = None
    for_frequency_response: bool = False
    settings: tuple = ()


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
    reduced for the time domain (None: converted exactly, no reduction); size: params,
    **options -> (dofs, nonzeros of its sparse LU per dof), counted without building
    (:func:`estimate_resources`)."""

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
    size: Callable[..., tuple[int, float]] | None = None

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
                   options=fe2d.OPTIONS, build=fe2d.build, reduction=ReductionSpec("krylov"), size=fe2d.dof_count))
register(ModelSpec("fe3d_rigid_sleeper", "Model 3: 3D FE full track, both rails on rigid sleepers",
                   options=fe3d.RIGID_OPTIONS, build=fe3d.build_rigid_sleeper, load_cases=_TWO_RAIL_LOADS,
                   inputs=fe3d.INPUT_NAMES, outputs=fe3d.OUTPUT_NAMES,
                   parameters=TABLE1_PARAMETERS + ("rail_gauge_spacing", "sleeper_length"),
                   reduction=ReductionSpec("krylov"),
                   size=lambda p, **o: fe3d.dof_count(p, flexible=False, **o)))
register(ModelSpec("fe3d_flexible_sleeper", "Model 4: 3D FE full track, both rails on Timoshenko-beam sleepers",
                   options=fe3d.FLEXIBLE_OPTIONS, build=fe3d.build_flexible_sleeper, load_cases=_TWO_RAIL_LOADS,
                   inputs=fe3d.INPUT_NAMES, outputs=fe3d.OUTPUT_NAMES,
                   parameters=TABLE1_PARAMETERS + _SLEEPER_PARAMETERS, reduction=ReductionSpec("krylov"),
                   size=lambda p, **o: fe3d.dof_count(p, flexible=True, **o)))
register(ModelSpec("fe3d_ballast", "Model 5: flexible sleepers on a brick-element ballast layer (half track, "
                                   "symmetric load)",
                   options=ballast.OPTIONS, build=ballast.build, load_cases={"symmetric": (1.0,)},
                   parameters=TABLE1_PARAMETERS + _SLEEPER_PARAMETERS + _BALLAST_LAYER_PARAMETERS,
                   reduction=ReductionSpec("arnoldi", cached=True, max_tolerance=1e-3, for_frequency_response=True,
                                           settings=(("factorization", "bays"),)),
                   size=ballast.dof_count))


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
        opts[key] = spec.options[key].check(key, _convert(key, value, spec.options[key].default))
    return opts


# ---------------------------------------------------------------------- sizes, checks
#: Bytes per dof besides the LU: the sparse M, C, K (and their copies), per
#: factorisation kept: the LU's nonzeros at 16 B (complex) x 1.5 (SuperLU's work space);
#: a Krylov reduction keeps up to 16 factorisations and a basis of up to 256 vectors with
#: 4 products each (8 B); the Arnoldi one a factorisation per worker, its 46-step
#: Arnoldi vectors (complex, twice the length) and a basis of 368 vectors with products.
_MATRIX_BYTES_PER_DOF = 2000
_KRYLOV_LUS, _KRYLOV_BASIS_BYTES = 16, 256 * 5 * 8
_ARNOLDI_BASIS_BYTES = 368 * 5 * 8 + 2 * 46 * 16


def memory_limit() -> int:
    """Bytes a trackcore problem may take: ``$TRACKCORE_MEMORY_LIMIT`` [bytes] if set, else
    3/4 of this machine's physical memory (8 GiB when it cannot be read)."""
    env = os.environ.get("TRACKCORE_MEMORY_LIMIT")
    if env:
        try:
            return int(float(env))
        except ValueError:
            raise ParameterError(f"TRACKCORE_MEMORY_LIMIT must be a number of bytes, got {env!r}") from None
    try:
        return int(0.75 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def _gb(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:.3g} GB" if n_bytes >= 1e8 else f"{n_bytes / 1e6:.3g} MB"


def estimate_resources(name: str, params: TrackParameters | None = None, purpose: str = "receptance",
                       **options) -> dict:
    """Size and memory of system model ``name`` with ``options``, counted before anything
    is built: dict(n_dofs, lu_fill (LU nonzeros per dof), memory_bytes for ``purpose``
    'receptance' (one LU at a time) or 'reduction' (the model's strategy), limit_bytes
    (:func:`memory_limit`)).  Options are validated first (ranges, ParameterError)."""
    spec = _system_spec(name)
    params = params or TrackParameters()
    opts = parse_options(name, options)
    if spec.size is None:
        n, fill = 2, 3.0
    else:
        n, fill = spec.size(params, **opts)
    lu = n * fill * 16 * 1.5
    memory = n * _MATRIX_BYTES_PER_DOF + lu
    if purpose == "reduction":
        if spec.reduction is not None and spec.reduction.strategy == "arnoldi":
            from .reduction import default_workers

            memory += (default_workers() - 1) * lu + n * _ARNOLDI_BASIS_BYTES
        else:
            memory += (_KRYLOV_LUS - 1) * lu + n * _KRYLOV_BASIS_BYTES
    elif purpose != "receptance":
        raise ValueError(f"purpose must be 'receptance' or 'reduction', got {purpose!r}")
    return dict(n_dofs=int(n), lu_fill=float(fill), memory_bytes=float(memory), limit_bytes=memory_limit())


def _require_fits(name: str, params: TrackParameters, purpose: str, options: dict) -> dict:
    """ResourceError (with the estimate) when :func:`estimate_resources` exceeds the limit."""
    est = estimate_resources(name, params, purpose, **options)
    if est["memory_bytes"] > est["limit_bytes"]:
        spec = get_model(name)
        opts = parse_options(name, options)
        given = ", ".join(f"{k}={v!r}" for k, v in opts.items() if v != spec.options[k].default) or "defaults"
        what = "its reduction" if purpose == "reduction" else "a frequency response"
        raise ResourceError(
            f"model {name} with {given}: about {est['n_dofs']:,} dofs and ~{_gb(est['memory_bytes'])} for {what}, "
            f"more than the {_gb(est['limit_bytes'])} allowed here (3/4 of the memory; $TRACKCORE_MEMORY_LIMIT); "
            f"use fewer sleepers or a coarser mesh")
    return est


def check_frequencies(frequencies_hz, *, allow_zero: bool = True) -> np.ndarray:
    """The frequencies [Hz] as a 1-D float array; ParameterError unless each is finite,
    >= 0 (> 0 if not ``allow_zero``) and at most FREQUENCY_RANGE[1], and there are at most
    MAX_FREQUENCY_POINTS of them."""
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float)).ravel()
    lo, hi = FREQUENCY_RANGE
    if f.size > MAX_FREQUENCY_POINTS:
        raise ResourceError(f"{f.size} frequencies: at most {MAX_FREQUENCY_POINTS} per receptance "
                            f"(a curve needs a few hundred)")
    bad = f[~np.isfinite(f) | (f < 0) | (f > hi) | ((f == 0) & (not allow_zero))]
    if bad.size:
        worst = float(bad[np.argmax(np.where(np.isfinite(bad), np.abs(bad), np.inf))])
        raise ParameterError(f"frequency {worst:g} Hz ({bad.size} of {f.size}) is outside "
                             f"{'[0' if allow_zero else '(0'}, {hi:g}] Hz (beam models of a rail mean nothing above "
                             f"{hi:g} Hz)")
    return f


def check_receptance(name: str, h: np.ndarray, frequencies_hz, params: TrackParameters | None = None,
                     *, passive: bool = True) -> np.ndarray:
    """``h`` [m/N] unchanged if every value is finite and, for a driving-point receptance
    (``passive``), Im(H) <= 0 within round-off (a passive track absorbs power); else
    NumericalError naming the model, the first bad frequency and the cause."""
    h = np.asarray(h)
    f = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    bad = ~np.isfinite(h)
    if np.any(bad):
        i = int(np.flatnonzero(bad.reshape(bad.shape[0], -1).any(axis=1))[0])
        raise NumericalError(
            f"model {name}: receptance not finite at {f[i]:g} Hz ({int(bad.sum())} of {h.size} values): the "
            f"parameters are outside what double precision can resolve{_non_default(params)}")
    if passive:
        hd = h if h.ndim == 1 else h.reshape(h.shape[0], -1)[:, 0]
        tol = 1e-9 * np.abs(hd) + 1e-300
        wrong = hd.imag > tol
        if np.any(wrong):
            i = int(np.flatnonzero(wrong)[0])
            raise NumericalError(
                f"model {name}: driving-point receptance has Im(H) > 0 at {f[i]:g} Hz (phase "
                f"{np.degrees(np.angle(hd[i])):+.1f} deg, {int(wrong.sum())} of {hd.size} frequencies): impossible "
                f"for a passive track, lost to round-off{_non_default(params)}")
    return h


def _non_default(params: TrackParameters | None) -> str:
    if params is None:
        return ""
    changed = [f"{k}={v!r}" for k, v in changed_from_table1(params.resolved()).items()]
    return f" (parameters changed: {', '.join(changed)})" if changed else ""


def _system_spec(name: str) -> ModelSpec:
    spec = get_model(name)
    if not spec.is_system:
        raise ParameterError(f"model {name} is analytical: it has no second-order system")
    return spec


@single_blas_thread
def build_system(name: str, params: TrackParameters | None = None, **options) -> SecondOrderSystem:
    """Build the second-order system of system model ``name`` (refused with a
    ResourceError, before anything is built, when it would not fit in memory)."""
    params = params or TrackParameters()
    _require_fits(name, params, "receptance", options)
    return _system_spec(name).build(params, **parse_options(name, options))


@single_blas_thread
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
    _require_fits(name, params, "reduction", options)
    how = spec.reduction or ReductionSpec()
    reduction = _reduction_settings(how, f_min, f_max, tolerance, strategy, settings)

    def tagged(state):
        progress(dict(state, model=name))

    def compute() -> ReducedSystem:
        full = system if system is not None else spec.build(params, **opts)
        return reduce(full, progress=tagged if progress is not None else None, **reduction)

    if not (how.cached if cache is None else cache):
        return compute()
    return cache_module.cached_reduction(name, _cache_key(params, opts, reduction), compute)


def _reduction_settings(how: ReductionSpec, f_min, f_max, tolerance, strategy=None, settings=None) -> dict:
    """The settings a reduction runs with (and its cache key holds): the strategy (the
    model's unless named), the model's settings of its own strategy (``how.settings``),
    the extra ``settings``, the band [Hz] and the tolerance (at most the model's
    ``max_tolerance``)."""
    if how.max_tolerance is not None:
        tolerance = min(tolerance, how.max_tolerance)
    strategy = strategy or how.strategy
    own = dict(how.settings) if strategy == how.strategy else {}
    return dict(own, **(settings or {}), strategy=strategy, f_min=float(f_min), f_max=float(f_max),
                tolerance=float(tolerance))


def _cache_key(params: TrackParameters, opts: dict, settings: dict) -> dict:
    return dict(params=params.resolved(), options=opts, reduction=settings)


def cached_reduction_file(name: str, params: TrackParameters | None = None, *, f_max: float = 2000.0,
                          tolerance: float = 0.01, f_min: float = 10.0, **options):
    """The disk-cache file :func:`reduced_model` would read for these arguments, or None
    when it would reduce (or the model's reductions are not cached)."""
    spec = _system_spec(name)
    how = spec.reduction or ReductionSpec()
    if not how.cached:
        return None
    settings = _reduction_settings(how, f_min, f_max, tolerance)
    return cache_module.find(name, _cache_key(params or TrackParameters(), parse_options(name, options), settings))


@single_blas_thread
def state_space(name: str, params: TrackParameters | None = None, *, f_max: float = 2000.0, tolerance: float = 0.01,
                progress: Callable[[dict], None] | None = None, **options) -> StateSpace:
    """The state-space model of system model ``name`` the FMUs step (inputs: wheel
    forces [N]; outputs: rail displacements [m] then velocities [m/s]): exact for a model
    without reduction, else :func:`reduced_model` (band up to ``f_max`` [Hz],
    ``tolerance``) converted by :func:`trackcore.statespace.state_space_model`.  The
    full system is built first (it validates the parameters and options; ``info``
    has its ``system_build_time_s``, and ``end_network_origins`` for fitted ends)."""
    spec = _system_spec(name)
    params = params or TrackParameters()
    if spec.reduction is not None:
        _require_fits(name, params, "reduction", options)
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
    networks = system_networks(system.info)
    if networks:      # where each end network came from: 'shipped', 'hit' (the disk cache), 'miss' (fitted now)
        ss.info["end_network_origins"] = tuple(f.get("cache") for f in networks.values())
    return ss


@single_blas_thread
def receptance(name: str, params: TrackParameters | None, frequencies_hz, *, load_case: str | None = None,
               progress: Callable[[dict], None] | None = None, **options) -> np.ndarray:
    """Driving-point receptance [m/N] of model ``name`` at ``frequencies_hz`` [Hz]:
    the displacement of the first output under the model's load case (unit load).  A
    model whose reduction serves the frequency response (Model 5) is solved directly at
    up to 3 frequencies and through its cached reduced model (band min f .. max f,
    ``progress`` as :func:`reduced_model`) at more.

    Checked before anything is computed: frequencies (:func:`check_frequencies`), options
    and the problem's size (:func:`estimate_resources`); after: every value finite and
    Im(H) <= 0 (:func:`check_receptance`, NumericalError otherwise)."""
    spec = get_model(name)
    params = params or TrackParameters()
    opts = parse_options(name, options)
    f = check_frequencies(frequencies_hz, allow_zero=spec.is_system)
    if not spec.is_system:
        if load_case not in (None, *spec.load_cases):
            raise ParameterError(f"unknown load case {load_case!r} for model {name}")
        with np.errstate(all="ignore"):        # overflow shows as non-finite values, checked below
            h = spec.analytical(params, f, **opts)
        return check_receptance(name, h, f, params)
    case = load_case or next(iter(spec.load_cases))
    if case not in spec.load_cases:
        raise ParameterError(f"unknown load case {case!r} for model {name}; known: {', '.join(spec.load_cases)}")
    reduce_first = spec.reduction is not None and spec.reduction.for_frequency_response and f.size > 3
    _require_fits(name, params, "reduction" if reduce_first else "receptance", options)
    system = spec.build(params, **opts)
    if reduce_first:
        positive = f[f > 0]
        f_min = float(positive.min()) if positive.size else 1.0
        f_max = max(float(f.max()), 1.0001 * f_min)
        red = reduced_model(name, params, f_min=f_min, f_max=f_max, tolerance=spec.reduction.max_tolerance or 0.01,
                            progress=progress, system=system, **opts)
        h = red.receptance(f)
    else:
        with np.errstate(all="ignore"):
            h = system.receptance(f)
    return check_receptance(name, h[:, 0, :] @ np.asarray(spec.load_cases[case], dtype=float), f, params)
