"""The native wheel-on-track FMU of a registry model: the data its C core steps.

The export builds, with the interaction library, exactly what the pythonfmu
wheel-on-track FMU builds at initialisation (track reduced by
:func:`~trackcore.interaction.build_track`, wheel, Hertz contact, built-in irregularity,
:func:`~trackcore.interaction.make_stepper`) and takes the numbers from that stepper:
the track's complex modal data, the wheel mass, the Hertz constant, the static load and
compression, the internal step, the speed.  The built-in irregularity becomes a table of
the library's r(s) sampled in distance (:func:`irregularity_table`), linearly
interpolated in C (:func:`table_irregularity` is the same interpolation in numpy).
A wheel on the half-track models (1, 2, 5), a rigid wheelset on the two-rail models
(3, 4).  Details: ``docs/export.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .. import registry
from ..fmi.variables import (
    COMPUTED_WHEN_ZERO,
    IRREGULARITY_INPUT_LIMIT,
    IRREGULARITY_INPUTS,
    IRREGULARITY_PARAMETERS,
    IRREGULARITY_SIDES,
    WHEEL_IRREGULARITY_KINDS,
    contact_suffixes,
    wheel_on_track_variables,
)
from ..interaction import HertzContact, Vehicle, build_track, make_irregularity, make_stepper
from ..interaction.contact import static_compression
from ..interaction.stepper import ModalTrack
from ..interaction.vehicle import BOUNDS as VEHICLE_BOUNDS
from ..parameters import WHEEL_FORCE_LIMIT, ParameterError, TrackParameters
from .fmu import ExportError

__all__ = ["WheelData", "IrregularityTable", "wheel_values", "wheel_stepper", "wheel_data", "irregularity_table",
           "table_irregularity", "TABLE_STEP", "MAX_TABLE_INTERVALS", "extra_states", "WHEEL_EXPERIMENT"]

#: Target spacing [m] of the built-in irregularity table (a 50 mm flat: 5000 intervals,
#: interpolation error ~3e-11 m), and the most intervals a table may have.
TABLE_STEP = 1.0e-5
MAX_TABLE_INTERVALS = 200_000
#: State values of the C core after the modal coordinates, per contact and in all
#: (TC_W_PER_CONTACT, TC_W_EXTRA(nc) in trackcore_core.h).
WHEEL_STATES_PER_CONTACT = 8


def extra_states(n_contacts: int) -> int:
    """State values after the modal coordinates (TC_W_EXTRA(nc)): the time, then
    WHEEL_STATES_PER_CONTACT per contact."""
    return 1 + WHEEL_STATES_PER_CONTACT * n_contacts
#: Default experiment of a wheel-on-track FMU (the pythonfmu one's).
WHEEL_EXPERIMENT = {"start_time": 0.0, "stop_time": 0.1, "step_size": 1e-3}


@dataclass(frozen=True)
class IrregularityTable:
    """r(start + k step) [m], k = 0 .. len(values) - 1; zero outside; ``max_error`` [m]:
    the largest |linear interpolation - library r| measured on 8 points per interval."""

    start: float
    step: float
    values: np.ndarray
    max_error: float


@dataclass(frozen=True)
class WheelData:
    """What the C core of a wheel-on-track FMU steps (see ``tc_wheel`` in
    trackcore_core.h): complex modal data as (Re, Im) pairs -- eigenvalues (n_modes, 2)
    [1/s], V^-1 B (n_modes, n_contacts, 2), the displacement and velocity rows at the
    contacts (n_contacts, n_modes, 2); the wheel mass [kg] and, for a wheelset, the
    inverse mass matrix of the wheel displacements ``minv`` (2, 2) [1/kg]; the contact;
    the internal step [s], speed [m/s], one irregularity table per contact (or None);
    the track's state-space order ``n_track_states``."""

    lam: np.ndarray
    bm: np.ndarray
    cd: np.ndarray
    cv: np.ndarray
    minv: np.ndarray
    wheel_mass: float
    hertz_constant: float
    static_load: float
    static_compression: float
    max_step: float
    speed: float
    tables: tuple
    n_track_states: int
    force_limit: float = WHEEL_FORCE_LIMIT
    irregularity_limit: float = IRREGULARITY_INPUT_LIMIT
    max_substeps: float = 1.0e7

    @property
    def n_modes(self) -> int:
        return self.lam.shape[0]

    @property
    def n_contacts(self) -> int:
        return self.bm.shape[1]

    @property
    def n_states(self) -> int:
        """Doubles of the C state (modal coordinates as Re, Im, and the extras)."""
        return 2 * self.n_modes + extra_states(self.n_contacts)

    @property
    def table(self) -> IrregularityTable | None:
        """The first built-in irregularity table (None: none on any contact)."""
        return next((t for t in self.tables if t is not None), None)


def _own_parameters(model: str) -> list:
    """The wheel-on-track variables that are not track parameters, options or reduction."""
    spec = registry.get_model(model)
    track = set(spec.parameters) | set(spec.options) | {"reduction_f_max", "reduction_tolerance"}
    return [v for v in wheel_on_track_variables(spec) if v.causality == "parameter" and v.name not in track]


def wheel_values(model: str, wheel: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The wheel, contact, speed, internal step and irregularity parameters of the
    wheel-on-track FMU of ``model`` (its variables' start values, overridden by
    ``wheel``), type- and range-checked; ExportError naming the parameter and value."""
    variables = {v.name: v for v in _own_parameters(model)}
    values = {name: v.start for name, v in variables.items()}
    for name, value in dict(wheel or {}).items():
        if name not in variables:
            raise ExportError(f"unknown parameter {name!r} (not a track parameter, see `trackcore parameters`, nor a "
                              f"wheel-on-track one: {', '.join(variables)})")
        v = variables[name]
        if v.type == "String":
            value = str(value)
        else:
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ExportError(f"wheel-on-track parameter {name}={value!r} is not a number") from None
            if not math.isfinite(value) or (v.min is not None and value < v.min) or (
                    v.max is not None and value > v.max):
                raise ExportError(f"wheel-on-track parameter {name}={value!r} [{v.unit or '1'}] lies outside "
                                  f"[{v.min}, {v.max}]")
        values[name] = value
    for name, choices in (("irregularity_kind", WHEEL_IRREGULARITY_KINDS),
                          ("irregularity_input", IRREGULARITY_INPUTS), ("irregularity_side", IRREGULARITY_SIDES)):
        if name not in values:
            continue
        if values[name] not in choices:
            raise ExportError(f"{name} must be one of {', '.join(choices)}, got {values[name]!r}")
    return values


def _irregularity(values: Mapping[str, Any], wheel_radius: float):
    kind = values["irregularity_kind"]
    if kind == "none":
        return None
    if kind == "sine":
        raise ExportError("irregularity_kind='sine' has no end, so no table: a native wheel-on-track FMU takes "
                          "a sine through its irregularity input (export with irregularity_kind='none')")
    from ..interaction.irregularity import KINDS

    names = KINDS[kind][1]
    lib = {libname: values[fmu] for fmu, (libname, *_) in IRREGULARITY_PARAMETERS.items() if libname in names}
    if "input" in names and values["irregularity_input"] != "default":
        lib["input"] = values["irregularity_input"]
    try:
        return make_irregularity(kind, lib, wheel_radius=wheel_radius)
    except ParameterError as exc:
        raise ExportError(f"irregularity_kind={kind!r}: {exc} (parameter irregularity_<name>)") from None


def wheel_stepper(model: str, parameters: TrackParameters | None, options: Mapping | None,
                  values: Mapping[str, Any], *, f_max: float | None = None, tolerance: float | None = None,
                  progress=None):
    """(InteractionStepper, ImpactTrack, irregularities per contact) as the pythonfmu
    wheel-on-track FMU of ``model`` builds them from the same values (``f_max``,
    ``tolerance``: the band of a reduced model; None for an exact one; ``progress(str)``
    hears about a reduction)."""
    spec = registry.get_model(model)
    n_contacts = len(contact_suffixes(spec))
    parameters = parameters or TrackParameters()
    try:
        parameters.require_viscous("a trackcore FMU")

        def given(name):
            return None if name in COMPUTED_WHEN_ZERO and values[name] == 0.0 else values[name]

        vehicle = Vehicle(**{n: given(n) for n in VEHICLE_BOUNDS if n in values})
        contact = HertzContact(**{n: given(n) for n in HertzContact.names()})
    except ParameterError as exc:
        raise ExportError(str(exc)) from None
    irregularity = _irregularity(values, vehicle.wheel_radius)
    if n_contacts == 2:
        side = values.get("irregularity_side", "both")
        irregularity = {"both": [irregularity, irregularity], "left": [irregularity, None],
                        "right": [None, irregularity]}[side]
    else:
        irregularity = [irregularity]
    band = {} if f_max is None else dict(f_max=f_max, tolerance=tolerance)
    track = build_track(model, parameters, dict(options or {}),
                        progress=progress, **band)
    try:
        stepper = make_stepper(track, vehicle, contact, irregularity, speed=values["speed"],
                               time_step=values["time_step"])
    except ParameterError as exc:
        raise ExportError(str(exc)) from None
    return stepper, track, irregularity


def irregularity_table(irregularity, *, step: float = TABLE_STEP) -> IrregularityTable | None:
    """The table of the library's ``irregularity`` (None: none) over its extent, equal
    intervals of at most ``step`` [m] (at least 2000, an even number: a flat's centre
    is a node), and its measured interpolation error."""
    if irregularity is None:
        return None
    a, b = (float(e) for e in irregularity.extent)
    if not (math.isfinite(a) and math.isfinite(b) and b > a):
        raise ExportError(f"the irregularity's extent [{a}, {b}] m is not finite: it cannot be tabulated")
    n = max(2000, int(math.ceil((b - a) / step)))
    n += n % 2
    if n > MAX_TABLE_INTERVALS:
        raise ExportError(f"the irregularity spans {b - a:g} m: {n} table intervals of {step:g} m exceed "
                          f"{MAX_TABLE_INTERVALS}")
    ds = (b - a) / n
    values = np.asarray(irregularity(a + ds * np.arange(n + 1)), dtype=float)
    table = IrregularityTable(a, ds, values, 0.0)
    check = a + ds * (np.arange(8 * n + 1) / 8.0)
    error = float(np.max(np.abs(table_irregularity(table)(check) - np.asarray(irregularity(check), dtype=float))))
    return IrregularityTable(a, ds, values, error)


def table_irregularity(table: IrregularityTable | None):
    """r(s) [m] of a table as the C core interpolates it (linear, zero outside)."""
    if table is None:
        return None
    t = table.values
    n = t.size

    def r(distance):
        s = np.asarray(distance, dtype=float)
        u = (s - table.start) / table.step
        inside = (u > 0.0) & (u < n - 1)
        k = np.minimum(np.floor(np.where(inside, u, 0.0)).astype(int), n - 2)
        frac = np.where(inside, u, 0.0) - k
        return np.where(inside, t[k] + frac * (t[k + 1] - t[k]), 0.0)

    return r


def wheel_data(stepper, track, tables) -> WheelData:
    """The :class:`WheelData` of an InteractionStepper (one or two contacts) on a
    ModalTrack without suspension; ``tables``: the irregularity table per contact."""
    if not isinstance(stepper.track, ModalTrack) or stepper.n_contacts not in (1, 2) or \
            stepper.vehicle.has_suspension:
        raise ExportError("a native wheel-on-track FMU needs one or two contacts on a modal track and no "
                          "suspension")
    modal = track.modal                      # the decomposition the stepper's ModalTrack steps
    if stepper.track.eigenvalues is not modal.eigenvalues:
        raise ExportError("the stepper's track is not the exported track's modal decomposition")
    pair = lambda a: np.ascontiguousarray(np.stack([a.real, a.imag], axis=-1).reshape(-1, 2))  # noqa: E731
    w = stepper.vehicle.static_wheel_load
    nc = stepper.n_contacts
    stack = lambda a: np.ascontiguousarray(np.stack([a.real, a.imag], axis=-1))  # noqa: E731
    spacing = track.params.rail_gauge_spacing if nc == 2 else None     # as make_stepper
    minv = np.linalg.inv(stepper.vehicle.model(nc, spacing).mass) if nc == 2 else np.zeros((2, 2))
    return WheelData(lam=pair(modal.eigenvalues), bm=stack(modal.bm), cd=stack(modal.cd), cv=stack(modal.cv),
                     minv=np.ascontiguousarray(minv),
                     wheel_mass=float(stepper.vehicle.wheel_mass), hertz_constant=float(stepper.hertz_constant),
                     static_load=float(w), static_compression=float(static_compression(w, stepper.hertz_constant)),
                     max_step=float(stepper.max_step), speed=float(stepper.speed), tables=tuple(tables),
                     n_track_states=int(track.n_states))

