"""Impact simulation: one call from a registry model name to the time histories.

:func:`simulate_impact` builds (or takes) the track, the wheel or wheelset, the Hertz
contact and the irregularity, starts from static equilibrium and integrates them
together (:class:`~trackcore.interaction.stepper.InteractionStepper`), on the reduced
state space (``method="reduced"``, the default) or on the full FE model with Newmark
(``method="full"``, the verification reference).  Units: SI (m, kg, s, N).
"""
from __future__ import annotations

import math
import time as _time

import numpy as np

from ..parameters import ParameterError, TrackParameters
from .contact import HertzContact
from .irregularity import Irregularity
from .result import ImpactResult
from .stepper import InteractionStepper, ModalTrack, NewmarkTrack, RigidTrack
from .track import DEFAULT_F_MAX, DEFAULT_TOLERANCE, ImpactTrack, build_track
from .vehicle import Vehicle

__all__ = ["simulate_impact", "make_stepper", "integrate", "split_parameters", "DEFAULT_TIME_STEP",
           "DEFAULT_AFTER", "DEFAULT_DURATION", "METHODS"]

#: Default internal time step [s] (``docs/results_impact.md``: the peak force's convergence).
DEFAULT_TIME_STEP = 1.0e-5
#: Default run length after the irregularity has passed [s], and without an end [s].
DEFAULT_AFTER = 0.03
DEFAULT_DURATION = 0.1
METHODS = ("reduced", "full")
_MAX_SPEED = 150.0


def split_parameters(values: dict | None = None) -> tuple[TrackParameters, Vehicle, HertzContact]:
    """Track, vehicle and contact parameters from one ``name -> value`` dict (values
    may be strings, e.g. from a command line; 'none' leaves an optional one unset), each
    name routed to the one object that has it.  Unknown names raise ParameterError
    listing the known ones."""
    track, vehicle, contact = {}, {}, {}
    for name, value in (values or {}).items():
        if isinstance(value, str):
            text = value.strip()
            if text.lower() == "none":
                value = None
            else:
                try:
                    value = float(text)
                except ValueError:
                    raise ParameterError(f"{name} must be a real number, got {value!r}") from None
        if name in TrackParameters.names():
            track[name] = value
        elif name in Vehicle.names():
            vehicle[name] = value
        elif name in HertzContact.names():
            contact[name] = value
        else:
            known = TrackParameters.names() + Vehicle.names() + HertzContact.names()
            raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(known)}")
    return TrackParameters(**track), Vehicle(**vehicle), HertzContact(**contact)


def _irregularities(irregularity, n_contacts):
    if irregularity is None:
        return [None] * n_contacts
    if isinstance(irregularity, (list, tuple)):
        if len(irregularity) != n_contacts:
            raise ParameterError(f"give one irregularity per contact ({n_contacts}), got {len(irregularity)}")
        items = list(irregularity)
    else:
        items = [irregularity] * n_contacts
    for it in items:
        if it is not None and not callable(it):
            raise ParameterError(f"an irregularity must be callable (distance [m] -> [m]), got {it!r}")
    return items


def _default_duration(irregularities, speed):
    ends = [it.extent[1] for it in irregularities if isinstance(it, Irregularity)]
    ends = [e for e in ends if math.isfinite(e)]
    if not ends:
        return DEFAULT_DURATION
    return max(ends) / speed + DEFAULT_AFTER


def make_stepper(track: ImpactTrack | None, vehicle: Vehicle, contact: HertzContact, irregularity, *,
                 speed: float, time_step: float, method: str = "reduced",
                 n_contacts: int = 1, contact_spacing: float | None = None) -> InteractionStepper:
    """The stepping core for ``track`` (None: a rigid rail with ``n_contacts``) and the
    given wheel, contact and irregularity at ``speed`` [m/s] with internal step
    ``time_step`` [s]; ``method`` 'reduced' (modal state space) or 'full' (Newmark on the
    full FE model)."""
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if track is None:
        part = RigidTrack(n_contacts)
    elif method == "full":
        part = NewmarkTrack(track.system)
    else:
        part = ModalTrack(modal=track.modal)
    if track is not None:
        n_contacts = track.n_contacts
        if n_contacts == 2 and contact_spacing is None:
            contact_spacing = track.params.rail_gauge_spacing
    irr = _irregularities(irregularity, n_contacts)
    return InteractionStepper(part, vehicle, contact.constant(vehicle.wheel_radius), irr, speed=speed,
                              max_step=time_step, contact_spacing=contact_spacing)


def integrate(stepper: InteractionStepper, duration: float, *, progress=None, chunk: int = 2000,
              meta: dict | None = None) -> ImpactResult:
    """Run ``stepper`` from its current state for ``duration`` [s] at its internal step,
    recording every step (row 0: the state at the start), with the vehicle force on the
    wheel held at its default.  ``progress(str)`` hears every few seconds."""
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise ParameterError(f"duration must be a number [s], got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be positive and finite [s], got {duration!r}")
    h = stepper.max_step
    n = max(1, int(math.ceil(duration / h * (1.0 - 1e-12))))
    if n > 5e7:
        raise ParameterError(f"duration={duration!r} s at time_step={h!r} s needs {n} steps (more than 5e7)")
    first = stepper.outputs()
    keys = ("contact_force", "compression", "wheel_displacement", "rail_displacement", "irregularity")
    out = {k: np.empty((n + 1, stepper.n_contacts)) for k in keys}
    times = np.empty(n + 1)
    times[0] = stepper.time
    for k in keys:
        out[k][0] = first[k]
    t_wall = _time.perf_counter()
    last_report = t_wall
    done = 0
    while done < n:
        m = min(chunk, n - done)
        rec = stepper.steps(m, h, record=True)
        for k in keys:
            out[k][done + 1: done + 1 + m] = rec[k]
        times[done + 1: done + 1 + m] = rec["time"]
        done += m
        now = _time.perf_counter()
        if progress is not None and now - last_report > 3.0:
            progress(f"impact: t = {times[done]:.4g} s of {times[0] + n * h:.4g} s ({100 * done / n:.0f} %)")
            last_report = now
    for k in keys:
        if not np.all(np.isfinite(out[k])):
            raise ArithmeticError(f"non-finite {k} in the impact run")
    run_time = _time.perf_counter() - t_wall
    meta = dict(meta or {})
    meta.setdefault("static_load_n", stepper.vehicle.static_wheel_load)
    meta.setdefault("wheel_mass_kg", stepper.vehicle.wheel_mass)
    meta.setdefault("hertz_constant", stepper.hertz_constant)
    meta.setdefault("speed_m_s", stepper.speed)
    meta.setdefault("time_step_s", h)
    meta.setdefault("track_states", stepper.track.n_states)
    meta["run_time_s"] = run_time
    meta["n_steps"] = n
    sides = ("left", "right") if stepper.n_contacts == 2 else ()
    return ImpactResult(times, out["contact_force"], out["compression"], out["wheel_displacement"],
                        out["rail_displacement"], out["irregularity"], sides, meta)


def simulate_impact(model_name: str = "fe2d", params: TrackParameters | None = None, options: dict | None = None,
                    *, vehicle: Vehicle | None = None, contact: HertzContact | None = None, irregularity=None,
                    speed: float, duration: float | None = None, time_step: float = DEFAULT_TIME_STEP,
                    f_max: float = DEFAULT_F_MAX, tolerance: float = DEFAULT_TOLERANCE, method: str = "reduced",
                    track: ImpactTrack | None = None, progress=None) -> ImpactResult:
    """Impact run of a wheel (a wheelset on the two-rail models) over ``irregularity`` on
    registry model ``model_name`` (``params``, ``options`` as for
    :func:`trackcore.registry.build_system`).

    vehicle, contact: :class:`Vehicle`, :class:`HertzContact` (defaults: 600 kg, 100 kN,
    R = 0.46 m; C_H from R and the 0.3 m rail head); irregularity: an
    :class:`~trackcore.interaction.irregularity.Irregularity` (or any callable
    distance [m] -> [m]) on every contact, or one per contact (left, right), or None;
    speed [m/s] in (0, 150]; duration [s] (None: until the irregularity has passed plus
    0.03 s, or 0.1 s); time_step [s]: the internal step; f_max [Hz], tolerance: the
    reduction of the track; method 'reduced' or 'full' (Newmark on the full FE model);
    track: a prebuilt :func:`~trackcore.interaction.track.build_track` (reused, e.g. over
    speeds).  Returns an :class:`~trackcore.interaction.result.ImpactResult`."""
    from ._checks import check_range

    speed = check_range("speed", speed, "m/s", 0.0, _MAX_SPEED)
    vehicle = vehicle or Vehicle()
    contact = contact or HertzContact()
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if track is None:
        track = build_track(model_name, params, options, f_max=f_max, tolerance=tolerance, progress=progress)
    elif track.model_name != model_name:
        raise ParameterError(f"track was built for {track.model_name}, not {model_name}")
    stepper = make_stepper(track, vehicle, contact, irregularity, speed=speed, time_step=time_step, method=method)
    if duration is None:
        duration = _default_duration(stepper.irregularities, speed)
    reduced = method == "reduced" and track.is_reduced
    first_irr = next((it for it in stepper.irregularities if it is not None), None)
    meta = dict(model=model_name, method=method, options=track.options,
                reduction_f_max_hz=track.f_max if reduced else None,
                track_states=stepper.track.n_states, track_build_time_s=track.build_time_s,
                reduction_converged=track.info.get("converged") if reduced else None,
                irregularity=first_irr.describe() if isinstance(first_irr, Irregularity) else {},
                load_position=track.load_position)
    if progress is not None:
        progress(f"impact: {model_name} ({method}, {stepper.track.n_states} states), {duration:.4g} s "
                 f"at h = {time_step:g} s")
    return integrate(stepper, duration, progress=progress, meta=meta)
