"""The pythonfmu slave of the wheel-on-track FMUs: a wheel (a wheelset on the two-rail
models), its Hertz contact, a built-in irregularity and the track, integrated together
inside the FMU by the interaction library's stepper
(:class:`trackcore.interaction.InteractionStepper`: exact modal stepping of the reduced
track, Newton on the contact, sub-steps of at most ``time_step``), so that a vehicle
simulator couples through its soft primary suspension at its own communication step.

Life cycle, hardening (getters, setters, refused steps, FMU state, failed
initialisation) are :class:`trackcore.fmi.slave.TrackSlave`'s; this module adds the
variables (:func:`trackcore.fmi.variables.wheel_on_track_variables`) and the stepper.
Units SI; displacements and forces positive down (``docs/interaction.md``).
"""
from __future__ import annotations

import math
import time

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from ..interaction import (
    HertzContact,
    Vehicle,
    build_track,
    make_irregularity,
    make_stepper,
)
from ..interaction.vehicle import BOUNDS as VEHICLE_BOUNDS
from ..parameters import ParameterError
from .slave import TrackSlave
from .variables import (
    COMPUTED_WHEN_ZERO,
    IRREGULARITY_INPUTS,
    IRREGULARITY_PARAMETERS,
    IRREGULARITY_SIDES,
    WHEEL_IRREGULARITY_KINDS,
    WHEEL_OUTPUTS,
    wheel_on_track_variables,
)

__all__ = ["WheelOnTrackSlave", "WheelOnTrackStepper"]


class WheelOnTrackStepper:
    """The FMU's view of an :class:`~trackcore.interaction.InteractionStepper` with n
    contacts: inputs (vehicle forces [N] per contact, extra irregularities [m] per
    contact), outputs in the order of :data:`WHEEL_OUTPUTS` per contact.  The vehicle
    force is held over a communication step; the extra irregularity goes linearly from
    the previous step's value to the one given (its value at the end of the step)."""

    def __init__(self, core, n_states: int):
        self.core = core
        self.n_states = int(n_states)
        self._n = core.n_contacts
        self._irregularity = [0.0] * self._n       # the extra irregularity at the current time [m]
        force = core.outputs()["contact_force"].tolist()
        self._extremes = force + force              # largest, smallest contact force over the last step [N]

    def outputs(self) -> list[float]:
        o = self.core.outputs()
        n = self._n
        o["contact_force_max"], o["contact_force_min"] = self._extremes[:n], self._extremes[n:]
        return [float(o[name][i]) for name in WHEEL_OUTPUTS for i in range(n)]

    def try_step(self, u, h: float):
        """Advance by h [s] with inputs ``u``; the outputs, or None (state unchanged) if
        they would not be finite.  An exception also leaves the state unchanged."""
        n = self._n
        saved = self.get_state()
        try:
            force = self.core.advance(h, u[:n], None, self._irregularity, u[n:], record=True)["contact_force"]
            self._extremes = force.max(axis=0).tolist() + force.min(axis=0).tolist()
            self._irregularity = [float(v) for v in u[n:]]
            y = self.outputs()
            if not all(math.isfinite(v) for v in y):
                self.set_state(saved)
                return None
        except BaseException:
            self.set_state(saved)
            raise
        return y

    def get_state(self) -> list[float]:
        """The interaction stepper's state, the extra irregularity and the last step's
        force extremes, as floats."""
        return self.core.get_state() + list(self._irregularity) + list(self._extremes)

    def set_state(self, values) -> None:
        values = [float(v) for v in values]
        if not all(math.isfinite(v) for v in values):
            raise ValueError("the stepper state has values that are not finite")
        n = self._n
        self.core.set_state(values[:-3 * n])
        self._irregularity = values[-3 * n:-2 * n]
        self._extremes = values[-2 * n:]


class WheelOnTrackSlave(TrackSlave):
    """Base pythonfmu slave of a wheel-on-track FMU (see the module docstring); a
    subclass names the registry ``model``.  Default experiment step 1e-3 s, the
    communication step a vehicle simulator uses."""

    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.1, step_size=1e-3)

    def declared_variables(self) -> list:
        return wheel_on_track_variables(self._spec)

    def _irregularity(self, wheel_radius: float):
        kind = self._values["irregularity_kind"]
        if kind not in WHEEL_IRREGULARITY_KINDS:
            raise ParameterError(f"irregularity_kind must be one of {', '.join(WHEEL_IRREGULARITY_KINDS)}, "
                                 f"got {kind!r}")
        how = self._values["irregularity_input"]
        if how not in IRREGULARITY_INPUTS:
            raise ParameterError(f"irregularity_input must be one of {', '.join(IRREGULARITY_INPUTS)}, got {how!r}")
        side = self._values.get("irregularity_side", "both")
        if side not in IRREGULARITY_SIDES:
            raise ParameterError(f"irregularity_side must be one of {', '.join(IRREGULARITY_SIDES)}, got {side!r}")
        if kind == "none":
            return None
        from ..interaction.irregularity import KINDS

        names = KINDS[kind][1]
        values = {lib: self._values[fmu] for fmu, (lib, *_) in IRREGULARITY_PARAMETERS.items() if lib in names}
        if "input" in names and how != "default":
            values["input"] = how
        try:
            irregularity = make_irregularity(kind, values, wheel_radius=wheel_radius)
        except ParameterError as exc:
            raise ParameterError(f"irregularity_kind={kind!r}: {exc} (FMU parameter irregularity_<name>)") from None
        return {"both": irregularity, "left": [irregularity, None], "right": [None, irregularity]}[side]

    def make_stepper(self) -> tuple:
        """Track (:func:`~trackcore.interaction.build_track`), wheel, contact and
        irregularity from the parameters, at static equilibrium under the static load."""
        t0 = time.perf_counter()
        v = self._values
        params = self.track_parameter_values()
        params.require_viscous("a trackcore FMU")
        options = {k: v[k] for k in self._spec.options}

        def given(name):
            return None if name in COMPUTED_WHEN_ZERO and v[name] == 0.0 else v[name]

        vehicle = Vehicle(**{n: given(n) for n in VEHICLE_BOUNDS if n in v})
        contact = HertzContact(**{n: given(n) for n in HertzContact.names()})
        irregularity = self._irregularity(vehicle.wheel_radius)
        reduction = {}
        if self._spec.reduction is not None:
            reduction = dict(f_max=v["reduction_f_max"], tolerance=v["reduction_tolerance"])
        track = build_track(self.model, params, options, **reduction)
        t1 = time.perf_counter()
        from ..interaction._checks import check_range
        from ..interaction.solver import _MAX_SPEED

        speed = check_range("speed", v["speed"], "m/s", 0.0, _MAX_SPEED)
        core = make_stepper(track, vehicle, contact, irregularity, speed=speed, time_step=v["time_step"])
        stepper = WheelOnTrackStepper(core, track.n_states)
        if not np.all(np.isfinite(stepper.outputs())):
            raise ArithmeticError("the static equilibrium is not finite")
        t2 = time.perf_counter()
        info = dict(n_dofs=track.system.n_dofs, n_states=track.n_states, system_s=track.build_time_s,
                    state_space_s=max(t1 - t0 - track.build_time_s, 0.0), modal_s=t2 - t1, total_s=t2 - t0,
                    method=track.info.get("method", "exact state space"),
                    error_estimate=track.info.get("max_error_estimate") or track.info.get("estimate"),
                    reduced_model_cache=track.info.get("cache"), reduced_model_file=track.info.get("cache_path"))
        return stepper, info
