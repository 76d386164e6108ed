"""Shared base of the trackcore FMI 2.0 co-simulation FMUs (pythonfmu slaves).

An FMU script in ``fmus/`` is a few lines: a subclass of :class:`TrackSlave` naming a
registry model (:mod:`trackcore.registry`), the :class:`~trackcore.parameters.TrackParameters`
fields it exposes, and whether it needs model-order reduction.  Everything else is here:

* FMI variables, registered in a fixed order (so value references are stable):
  the model's inputs (``wheel_force`` [N], positive pressing the rail down), outputs
  (``rail_displacement`` [m], positive down, then ``rail_velocity`` [m/s], under each
  load), the track parameters (units, descriptions, min/max from the parameter
  validation rules, Table 1 start values), the model options of the registry entry and,
  for reduced models, ``reduction_f_max`` [Hz] / ``reduction_tolerance`` -- all fixed
  parameters -- and the calculated parameter ``n_states``.  Names come from the
  :class:`~trackcore.system.SecondOrderSystem` of the model (``input_names`` /
  ``output_names``), so a 3D model gets ``wheel_force_left`` ... without code here.
* The model description is completed at build time through ``to_xml`` overrides:
  ``unit``/``min``/``max`` attributes, ``UnitDefinitions`` (SI base-unit exponents),
  ``ModelStructure/Outputs`` with ``dependencies=""`` (no direct feedthrough: a force does
  not move the rail instantly, D = 0) and ``ModelStructure/InitialUnknowns``, and the
  capability flags ``canGetAndSetFMUstate`` / ``canSerializeFMUstate``.
* Initialisation (``exit_initialization_mode``) validates the parameters, builds the
  second-order system, reduces it (or converts it exactly) to a :class:`StateSpace` and
  prepares a :class:`~trackcore.statespace.ZohStepper`, logging how long each part took.
  An invalid parameter raises :class:`~trackcore.parameters.ParameterError` (the message
  names the parameter and the value); pythonfmu reports it as fmi2Fatal and the host can
  still free the instance.  Built models are cached per process (keyed by model,
  parameters and options), so re-initialising after ``fmi2Reset`` or instantiating the
  same track twice does not rebuild it; each instance gets its own copy of the stepper.
* ``do_step`` advances the exact zero-order-hold discretisation by the communication step
  h [s] (any h > 0; coefficients are recomputed when h changes).  A NaN or infinite input,
  a step size that is not positive and finite, or a non-finite result (overflow) leaves
  the state as it was, logs an error naming the cause and returns ``False``
  (fmi2Discard) -- never an exception.
* FMU state: ``_get_fmu_state`` / ``_set_fmu_state`` capture everything that determines the
  future trajectory -- the stepper's modal state vector (real and imaginary parts), the
  inputs, outputs, time and every parameter value -- as JSON-compatible data, which
  pythonfmu serialises.  Restoring a state taken with other parameter values rebuilds
  the model for them.  ``fmi2Reset`` is pythonfmu's: a fresh slave object, back to the
  state after instantiation.

Several trackcore FMUs share one interpreter and ``sys.modules`` in a host process.  The
FMU scripts have distinct module names, and ``build_fmus.py`` bundles this package
into each FMU's resources under a content-hashed name (``trackcore_<hash>``), so FMUs
built from identical code share one copy and FMUs built from different code never mix.
This module therefore uses relative imports only.
"""
from __future__ import annotations

import copy
import math
import re
import sys
import time
from collections import OrderedDict
from pathlib import Path
from typing import ClassVar
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from . import parameters as _parameters
from . import registry
from .parameters import ParameterError, TrackParameters
from .statespace import ZohStepper

# Everything the slaves use is imported here, eagerly: hosts often delete an FMU's
# extracted resources after freeing it, and a later FMU of the same bundle reuses the
# modules already in sys.modules, so nothing may be imported lazily from the bundle.
from .models import ballast as _ballast
from .reduction import state_space_model

#: Folder of an FMU's resources holding the reduced models it ships.
SHIPPED_MODELS_FOLDER = "reduced_models"

__all__ = [
    "TrackSlave",
    "TABLE1_PARAMETERS",
    "UNITS",
    "STATE_FORMAT",
    "UnitReal",
    "BoundedInteger",
]

#: The Table 1 parameters of a half track with viscous damping (library names).  The
#: loss factors are left out: hysteretic damping is frequency-domain only.
#: ``rail_poisson_ratio`` (not in Table 1, G = E / (2 (1 + nu))) is included because the
#: Timoshenko rail uses it.
TABLE1_PARAMETERS: tuple[str, ...] = (
    "rail_density", "rail_youngs_modulus", "rail_area", "rail_second_moment",
    "rail_shear_coefficient", "rail_poisson_ratio", "railpad_stiffness", "railpad_damping",
    "sleeper_mass", "sleeper_spacing", "ballast_stiffness", "ballast_damping",
)

#: Units used by the FMUs: name -> exponents of the SI base units (kg, m, s).
UNITS: dict[str, dict[str, int]] = {
    "N": dict(kg=1, m=1, s=-2),
    "m": dict(m=1),
    "m/s": dict(m=1, s=-1),
    "kg": dict(kg=1),
    "kg/m^3": dict(kg=1, m=-3),
    "Pa": dict(kg=1, m=-1, s=-2),
    "m^2": dict(m=2),
    "m^4": dict(m=4),
    "N/m": dict(kg=1, s=-2),
    "N.s/m": dict(kg=1, s=-1),
    "N.s/m^2": dict(kg=1, m=-1, s=-1),
    "Hz": dict(s=-1),
    "s": dict(s=1),
}

#: Format tag of the FMU state (get/set/serialize).
STATE_FORMAT = "trackcore-fmu-state/1"

_NO_UNIT = ("1", "", None)
_BOUNDS = {"positive": (0.0, None), "nonnegative": (0.0, None), "poisson": (-1.0, 0.5)}
_FAILED = "failed"


def _unit_of(text: str | None) -> str | None:
    """Normalise a unit string ('N s/m^2' -> 'N.s/m^2'); None if dimensionless/unknown."""
    if text in _NO_UNIT:
        return None
    u = text.strip().replace(" ", ".")
    return u if u in UNITS else None


def _option_unit(description: str) -> str | None:
    """The unit in the last [...] of an option description, if it is one of UNITS."""
    found = re.findall(r"\[([^\]]+)\]", description)
    return _unit_of(found[-1]) if found else None


def _signal_info(name: str) -> tuple[str, str]:
    """(unit, description) of a model input/output from its name."""
    side = ""
    for suffix in ("_left", "_right"):
        if name.endswith(suffix):
            side = f" ({suffix[1:]} rail)"
    if name.startswith("wheel_force"):
        return "N", f"wheel-rail contact force on the rail at the load point{side} [N], positive pressing the rail down"
    if name.startswith("rail_displacement"):
        return "m", f"vertical rail displacement at the load point{side} [m], positive down"
    if name.startswith("rail_velocity"):
        return "m/s", f"vertical rail velocity at the load point{side} [m/s], positive down"
    return None, name.replace("_", " ")


class UnitReal(Real):
    """pythonfmu ``Real`` with ``unit``, ``min``, ``max`` (and ``nominal``) attributes."""

    def __init__(self, name, *, unit=None, min=None, max=None, nominal=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit, self.min, self.max, self.nominal = unit, min, max, nominal

    def to_xml(self) -> Element:
        node = super().to_xml()
        real = node.find("Real")
        if self.unit is not None:
            real.set("unit", self.unit)
        for key in ("min", "max", "nominal"):
            value = getattr(self, key)
            if value is not None:
                real.set(key, f"{value:.16g}")
        return node


class BoundedInteger(Integer):
    """pythonfmu ``Integer`` with ``min`` / ``max`` attributes."""

    def __init__(self, name, *, min=None, max=None, **kwargs):
        super().__init__(name, **kwargs)
        self.min, self.max = min, max

    def to_xml(self) -> Element:
        node = super().to_xml()
        for key in ("min", "max"):
            value = getattr(self, key)
            if value is not None:
                node.find("Integer").set(key, str(int(value)))
        return node


#: Extra references to the FMU script modules' globals, one per class definition (see
#: TrackSlave.__init_subclass__).
_SCRIPT_GLOBALS_REFS: list = []

_MODEL_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()
_MODEL_CACHE_SIZE = 8
_SIGNAL_NAMES: dict[tuple, tuple] = {}


class TrackSlave(Fmi2Slave):
    """Base pythonfmu slave of a trackcore track model (see the module docstring).

    Subclass attributes:
      model: registry name of a system model (e.g. ``"two_dof"``, ``"fe2d"``);
      track_parameters: TrackParameters fields exposed as fixed parameters;
      model_options: registry options exposed (None: all of the model's options);
      reduce: True for a model that needs reduction: exposes ``reduction_f_max`` [Hz]
        and ``reduction_tolerance``, passed to
        ``trackcore.reduction.state_space_model(system, f_max=..., tolerance=...)``;
        False for a small model (Model 1), which that function converts exactly;
      signals: optional ``(input_names, displacement_output_names)`` of the model, to
        avoid building its default system only to learn them (large models); checked
        against the built model at initialisation;
      default_experiment: pythonfmu ``DefaultExperiment`` (step size!);
      ships_reduced_model: True for a model whose reduction is slow (Model 5):
        build_fmus.py puts the reduced model of the default parameters into the FMU's
        resources (``reduced_models/``), which initialisation then reads instead of
        reducing again; other parameter values are reduced (and cached) as usual.
    Class attributes ``description``, ``author``, ``version``, ``license`` go into the
    model description.
    """

    model: ClassVar[str] = ""
    track_parameters: ClassVar[tuple[str, ...]] = TABLE1_PARAMETERS
    model_options: ClassVar[tuple[str, ...] | None] = None
    reduce: ClassVar[bool] = False
    signals: ClassVar[tuple[tuple[str, ...], tuple[str, ...]] | None] = None
    reduction_defaults: ClassVar[dict] = {"reduction_f_max": 2000.0, "reduction_tolerance": 0.01}
    ships_reduced_model: ClassVar[bool] = False

    author = "trackcore"
    license = "MIT"
    version = "0.1.0"
    # 5e-5 s: the zero-order hold of the master costs sinc(f h) = -1.6 % in magnitude and
    # a half-step delay of 18 deg at 2 kHz (0.4 % and 9 deg at 1 kHz); use 1e-5 s
    # (-0.07 %, 3.6 deg) where the phase at high frequency matters (stiff contact).
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=5e-5)

    # ------------------------------------------------------------------ set-up
    def __init_subclass__(cls, **kwargs):
        """Work around a reference-count bug of pythonfmu 0.6.x-0.7.0's binary.

        At every fmi2Instantiate, PySlaveInstance.cpp ``findClass`` imports the script
        module, executes the script again in its globals (which defines this class once
        more) and then ``Py_DECREF``s the *borrowed* ``PyModule_GetDict`` result.  A thin
        script's globals are referenced by nothing but the module, so the dict is freed
        and the next instantiation of the same FMU in the process fails ("[ctor]
        findClass AttributeError: module has no attribute ''", or heap corruption:
        PythonFMU issue #228).  Each class definition here adds one reference, which
        balances the one that findClass then takes away."""
        super().__init_subclass__(**kwargs)
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _SCRIPT_GLOBALS_REFS.append(module.__dict__)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if not self.model:
            raise TypeError(f"{type(self).__name__} must set the registry model name 'model'")
        if self.ships_reduced_model and self.resources:
            shipped = Path(self.resources) / SHIPPED_MODELS_FOLDER
            if shipped.is_dir():
                _ballast.add_cache_directory(shipped)
        spec = registry.get_model(self.model)
        if not spec.is_system:
            raise TypeError(f"model {self.model!r} is analytical: an FMU needs a system model")
        names = self._signal_names()
        self._input_names, self._output_names = names
        self._inputs = [0.0] * len(self._input_names)
        self._outputs = [0.0] * len(self._output_names)
        self._values: dict[str, object] = {}
        self._types: dict[str, type] = {}
        self._stepper: ZohStepper | None = None
        self._fingerprint: str | None = None
        self._phase = "instantiated"
        self._time = 0.0
        self._n_states = 0

        for i, name in enumerate(self._input_names):
            unit, text = _signal_info(name)
            self.register_variable(UnitReal(
                name, unit=unit, description=text, causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous, start=0.0,
                getter=lambda i=i: self._inputs[i], setter=lambda v, i=i: self._set_input(i, v)))
        for i, name in enumerate(self._output_names):
            unit, text = _signal_info(name)
            self.register_variable(UnitReal(
                name, unit=unit, description=text, causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous, initial=Fmi2Initial.calculated,
                getter=lambda i=i: self._outputs[i]))

        info = _parameters.parameter_info()
        kinds = getattr(_parameters, "_FIELDS", {})
        defaults = TrackParameters()
        for name in self.track_parameters:
            if name not in info:
                raise TypeError(f"{name!r} is not a TrackParameters field")
            _, unit, text = info[name]
            lo, hi = _BOUNDS.get(kinds.get(name, (None, None))[1], (None, None))
            value = _default_value(defaults, name)
            self._add_parameter(name, value, f"{text} [{unit}]", _unit_of(unit), lo, hi)

        options = spec.options if self.model_options is None else {k: spec.options[k] for k in self.model_options}
        for name, (default, text) in options.items():
            self._add_parameter(name, default, text, _option_unit(text) if isinstance(default, float) else None)
        if self.reduce:
            self._add_parameter("reduction_f_max", float(self.reduction_defaults["reduction_f_max"]),
                                "upper frequency of the band the reduced model must reproduce [Hz]", "Hz", 0.0)
            self._add_parameter("reduction_tolerance", float(self.reduction_defaults["reduction_tolerance"]),
                                "relative receptance error allowed in that band [1]", None, 0.0, 1.0)
        self.register_variable(BoundedInteger(
            "n_states", description="number of states of the (reduced) state-space model, set at initialisation",
            causality=Fmi2Causality.calculatedParameter, variability=Fmi2Variability.fixed,
            initial=Fmi2Initial.calculated, min=0, getter=lambda: self._n_states))

    @classmethod
    def _signal_names(cls) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Input and output names from the model's default system (cached): the outputs
        are the displacements then their velocity twins, as in the StateSpace."""
        key = (cls.model, cls.signals)
        if key not in _SIGNAL_NAMES:
            if cls.signals is not None:
                inputs, outputs = cls.signals
            else:
                system = registry.build_system(cls.model, TrackParameters())
                inputs, outputs = system.input_names, system.output_names
            vel = tuple(o.replace("displacement", "velocity") for o in outputs)
            _SIGNAL_NAMES[key] = (tuple(inputs), tuple(outputs) + vel)
        return _SIGNAL_NAMES[key]

    def _add_parameter(self, name, value, description, unit=None, lo=None, hi=None):
        kind = type(value)
        self._values[name] = value
        self._types[name] = kind
        common = dict(description=description, causality=Fmi2Causality.parameter,
                      variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact,
                      getter=lambda: self._values[name], setter=lambda v: self._set_parameter(name, v))
        if kind is bool:
            var = Boolean(name, **common)
        elif kind is int:
            var = BoundedInteger(name, min=lo, max=hi, **common)
        elif kind is float:
            var = UnitReal(name, unit=unit, min=lo, max=hi, **common)
        elif kind is str:
            var = String(name, **common)
        else:
            raise TypeError(f"parameter {name!r} has an unsupported type {kind.__name__}")
        self.register_variable(var)

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict | None = None) -> Element:
        """Model description with units, min/max, UnitDefinitions, ModelStructure
        (Outputs with no direct feedthrough, InitialUnknowns) and the state flags."""
        options = dict(model_options or {})
        options.setdefault("canGetAndSetFMUstate", True)
        options.setdefault("canSerializeFMUstate", True)
        root = super().to_xml(options)

        used = sorted({v.unit for v in self.vars.values() if getattr(v, "unit", None)})
        units = Element("UnitDefinitions")
        for name in used:
            unit = SubElement(units, "Unit", name=name)
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        children = list(root)
        position = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
        root.insert(position, units)

        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        index = {v.value_reference: i + 1 for i, v in enumerate(self.vars.values())}
        outputs = [v for v in self.vars.values() if v.causality == Fmi2Causality.output]
        if outputs:
            node = SubElement(structure, "Outputs")
            for v in outputs:
                # D = 0: an output does not depend directly on any input.
                SubElement(node, "Unknown", index=str(index[v.value_reference]), dependencies="")
        initial = [v for v in self.vars.values()
                   if (v.causality == Fmi2Causality.output and v.initial in (Fmi2Initial.calculated, Fmi2Initial.approx))
                   or v.causality == Fmi2Causality.calculatedParameter]
        if initial:
            node = SubElement(structure, "InitialUnknowns")
            for v in initial:
                attrib = dict(index=str(index[v.value_reference]))
                if v.causality == Fmi2Causality.output:
                    attrib["dependencies"] = ""  # the model starts at rest: outputs are 0
                # calculated parameters: no attribute = depend on all parameters
                SubElement(node, "Unknown", attrib)
        return root

    # ------------------------------------------------------------------ setters
    def _set_input(self, i: int, value) -> None:
        self._inputs[i] = float(value)  # NaN / inf accepted here, rejected by do_step

    def _set_parameter(self, name: str, value) -> None:
        kind = self._types[name]
        if kind is float:
            value = float(value)
        elif kind is int:
            value = int(value)
        elif kind is bool:
            value = bool(value)
        else:
            value = str(value)
        if self._phase == "initialised" and not _same(value, self._values[name]):
            message = (f"{self.instance_name}: {name}={value!r}: fixed parameters cannot change after initialisation "
                       f"(current value {self._values[name]!r}); use fmi2Reset first")
            self.log(message, Fmi2Status.error)
            raise ParameterError(message)
        self._values[name] = value

    # ------------------------------------------------------------------ model building
    def track_parameter_values(self) -> TrackParameters:
        """TrackParameters from the FMU's parameter values (others at their defaults)."""
        return TrackParameters(**{k: self._values[k] for k in self.track_parameters})

    def _key(self) -> tuple:
        return (self.model, self.reduce, tuple(sorted((k, repr(v)) for k, v in self._values.items())))

    def _log_reduction_progress(self, state: dict) -> None:
        """Log one step of the model-order reduction (order, factorisations, time)."""
        self.log(f"{self.instance_name}: reduction order {state.get('order')}, "
                 f"{state.get('n_factorizations')} factorisations, {state.get('elapsed_s', 0.0):.1f} s")

    def _build(self) -> tuple:
        """Validate, build and convert the model; returns (stepper, info) (cached)."""
        key = self._key()
        if key in _MODEL_CACHE:
            _MODEL_CACHE.move_to_end(key)
            stepper, info = _MODEL_CACHE[key]
            return copy.deepcopy(stepper), dict(info, cached=True)
        t0 = time.perf_counter()
        params = self.track_parameter_values()
        params.require_viscous("a trackcore FMU")
        spec = registry.get_model(self.model)
        options = registry.parse_options(self.model, {k: self._values[k] for k in spec.options if k in self._values})
        system = registry.build_system(self.model, params, **options)
        t1 = time.perf_counter()
        reduction = {}
        if self.reduce:
            f_max = self._values["reduction_f_max"]
            tol = self._values["reduction_tolerance"]
            if not (math.isfinite(f_max) and f_max > 0):
                raise ParameterError(f"reduction_f_max must be positive and finite [Hz], got {f_max!r}")
            if not (math.isfinite(tol) and 0 < tol < 1):
                raise ParameterError(f"reduction_tolerance must lie in (0, 1), got {tol!r}")
            reduction = dict(f_max=f_max, tolerance=tol, callback=self._log_reduction_progress)
        ss = state_space_model(system, **reduction)
        t2 = time.perf_counter()
        if tuple(ss.input_names) != self._input_names or tuple(ss.output_names) != self._output_names:
            raise ArithmeticError(f"state-space signals {ss.input_names} -> {ss.output_names} do not match the "
                                  f"FMU variables {self._input_names} -> {self._output_names}")
        if ss.D.size and abs(ss.D).max() != 0:
            raise ArithmeticError("state-space model has direct feedthrough (D != 0), declared as none")
        stepper = ZohStepper(ss)
        t3 = time.perf_counter()
        info = dict(n_dofs=system.n_dofs, n_states=stepper.n_states, system_s=t1 - t0, state_space_s=t2 - t1,
                    modal_s=t3 - t2, total_s=t3 - t0, cached=False,
                    method=ss.info.get("method", "exact state space"),
                    error_estimate=ss.info.get("max_error_estimate"),
                    reduced_model_cache=ss.info.get("cache"), reduced_model_file=ss.info.get("cache_path"))
        _MODEL_CACHE[key] = (copy.deepcopy(stepper), dict(info))
        while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
            _MODEL_CACHE.popitem(last=False)
        return stepper, info

    def _initialise(self) -> None:
        t0 = time.perf_counter()
        try:
            stepper, info = self._build()
        except ParameterError as exc:
            self._phase = _FAILED
            self.log(f"{self.instance_name}: invalid parameter: {exc}", Fmi2Status.error)
            raise
        except Exception as exc:
            self._phase = _FAILED
            self.log(f"{self.instance_name}: building model {self.model!r} failed: {type(exc).__name__}: {exc}",
                     Fmi2Status.error)
            raise
        self._stepper = stepper
        self._fingerprint = repr(self._key())
        self._n_states = stepper.n_states
        self._outputs = [float(v) for v in stepper.outputs()]
        self._phase = "initialised"
        what = info["method"]
        if info["error_estimate"]:
            what += f", estimated receptance error {100 * info['error_estimate']:.2f} %"
        if info.get("reduced_model_cache") == "hit":
            what += f", reduced model read from {info['reduced_model_file']}"
        if info["cached"]:
            self.log(f"{self.instance_name}: model {self.model!r} ({info['n_dofs']} dofs -> {info['n_states']} "
                     f"states, {what}) taken from this process's cache in "
                     f"{1e3 * (time.perf_counter() - t0):.1f} ms (first build took {info['total_s']:.3f} s)")
        else:
            self.log(f"{self.instance_name}: built model {self.model!r} in {info['total_s']:.3f} s: "
                     f"system {info['n_dofs']} dofs {1e3 * info['system_s']:.1f} ms, state space "
                     f"{info['n_states']} states {1e3 * info['state_space_s']:.1f} ms ({what}), "
                     f"modal stepper {1e3 * info['modal_s']:.1f} ms")

    # ------------------------------------------------------------------ FMI calls
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def exit_initialization_mode(self):
        self._initialise()

    def do_step(self, current_time: float, step_size: float) -> bool:
        stepper = self._stepper
        if stepper is None:
            self.log(f"{self.instance_name}: doStep before successful initialisation", Fmi2Status.discard)
            return False
        if not (step_size > 0 and math.isfinite(step_size)):
            self.log(f"{self.instance_name}: communication step size must be positive and finite, "
                     f"got {step_size!r} s; step rejected", Fmi2Status.discard)
            return False
        u = self._inputs
        if not math.isfinite(math.fsum(u)):  # one check for all inputs (NaN, inf, or overflow)
            for name, value in zip(self._input_names, u):
                if not math.isfinite(value):
                    self.log(f"{self.instance_name}: {name}={value!r} N at t={current_time!r} s is not finite; "
                             f"step rejected, state unchanged", Fmi2Status.discard)
                    return False
        z = stepper.z.copy()
        y = stepper.step(u, step_size).tolist()
        if not math.isfinite(sum(y)):
            stepper.z = z
            bad = [f"{n}={v!r}" for n, v in zip(self._output_names, y) if not math.isfinite(v)] or [repr(y)]
            self.log(f"{self.instance_name}: {', '.join(bad)} at t={current_time + step_size!r} s "
                     f"(inputs {u!r}): not finite; step rejected, state unchanged", Fmi2Status.discard)
            return False
        self._outputs = y
        self._time = current_time + step_size
        return True

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict:
        return {
            "format": STATE_FORMAT,
            "model": self.model,
            "phase": self._phase,
            "fingerprint": self._fingerprint,
            "time": self._time,
            "parameters": dict(self._values),
            "inputs": list(self._inputs),
            "outputs": list(self._outputs),
            "stepper": None if self._stepper is None else self._stepper.get_state(),
        }

    def _set_fmu_state(self, state: dict) -> None:
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT or state.get("model") != self.model:
            message = (f"{self.instance_name}: not a {self.model!r} FMU state of format {STATE_FORMAT!r} "
                       f"(got {type(state).__name__})")
            self.log(message, Fmi2Status.error)
            raise ValueError(message)
        values = state["parameters"]
        if set(values) != set(self._values):
            raise ValueError(f"{self.instance_name}: FMU state has other parameters than this FMU")
        if state["phase"] == "initialised":
            if self._phase != "initialised" or state["fingerprint"] != self._fingerprint:
                self._values = {k: self._types[k](v) for k, v in values.items()}
                self._initialise()
            self._stepper.set_state(state["stepper"])
        else:
            self._values = {k: self._types[k](v) for k, v in values.items()}
            self._stepper, self._fingerprint, self._n_states = None, None, 0
        self._phase = state["phase"]
        self._time = float(state["time"])
        self._inputs = [float(v) for v in state["inputs"]]
        self._outputs = [float(v) for v in state["outputs"]]


def _default_value(defaults: TrackParameters, name: str) -> float:
    """Start value of a parameter: the Table 1 default, with the damping default resolved."""
    value = getattr(defaults, name)
    if value is None and name == "railpad_damping":
        return float(defaults.railpad.damping)
    if value is None and name == "ballast_damping":
        return float(defaults.ballast.damping)
    if value is None:
        raise TypeError(f"parameter {name!r} has no default value to expose")
    return float(value)


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
