"""FMI 2.0 co-simulation FMUs of the track models, through pythonfmu (Python hosts,
tunable parameters).

* :mod:`trackcore.fmi.variables` -- the variables of each model's FMU (units, bounds,
  model structure), plain data, testable without building an FMU;
* :mod:`trackcore.fmi.slave` -- :class:`TrackSlave`, the pythonfmu slave: life cycle,
  stepping, FMU state;
* :mod:`trackcore.fmi.wheel` -- :class:`WheelOnTrackSlave`, the same slave with a wheel,
  its Hertz contact and an irregularity on the track inside (the interaction stepper);
  imported by the wheel-on-track FMU scripts only, so that a force-in FMU does not load
  the interaction library.

An FMU script is a subclass naming the model::

    class FE2DTrack(fmi.TrackSlave):
        description = "Model 2 ..."
        model = "fe2d"
"""
from .slave import STATE_FORMAT, TrackSlave
from .variables import UNITS, Variable, model_variables, wheel_on_track_variables

__all__ = ["TrackSlave", "STATE_FORMAT", "Variable", "model_variables", "wheel_on_track_variables", "UNITS"]
