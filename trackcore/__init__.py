"""trackcore: railway ballasted-track dynamic models (Shih et al., ICSV24 2017), their
receptances, passive reduced state-space models and exact time stepping, exported as
FMI co-simulation FMUs.

    from trackcore import TrackParameters, receptance, log_frequencies
    h = receptance("fe2d", TrackParameters(railpad_stiffness=585e6), log_frequencies())   # m/N

SI units everywhere.  The models are listed by ``trackcore.registry.model_names()``;
``docs/architecture.md`` maps the modules.
"""
from ._version import __version__
from .parameters import ParameterError, TrackParameters
from .registry import build_system, receptance, reduced_model, state_space
from .statespace import StateSpace, ZohStepper, state_space_model
from .system import SecondOrderSystem, log_frequencies

__all__ = ["__version__", "TrackParameters", "ParameterError", "receptance", "build_system", "reduced_model",
           "state_space", "log_frequencies", "SecondOrderSystem", "StateSpace", "state_space_model", "ZohStepper"]
