"""The pythonfmu slave of every trackcore FMU: its life cycle, stepping and state.

An FMU script in ``fmus/`` subclasses :class:`TrackSlave` naming a registry model; the
variables come from :func:`trackcore.fmi.variables.model_variables`.  Initialisation
builds the model's state space (:func:`trackcore.registry.state_space`; cached per
process, a cached model's shipped reduced model read from ``resources/reduced_models/``)
and a :class:`~trackcore.statespace.ZohStepper`; ``do_step`` advances it exactly by the
communication step, refusing non-finite inputs, step sizes or results with fmi2Discard
and the state unchanged; the FMU state (get/set/serialize) holds everything that
determines the future trajectory.  The behaviour an importer sees is in README (FMUs).

Several trackcore FMUs share one interpreter and ``sys.modules`` in a host process: each
carries this package under a content-hashed name (``build_fmus.py``), so this module
uses relative imports only and imports everything eagerly (hosts often delete an FMU's
extracted resources after freeing it, and a later FMU of the same bundle reuses the
modules already in ``sys.modules``).
"""
from __future__ import annotations

import copy
import math
import sys
import time
from collections import OrderedDict
from pathlib import Path
from typing import ClassVar
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .. import registry
from .._version import __version__
from ..parameters import ParameterError, TrackParameters
from ..reduction import cache, progress_text
from ..statespace import ZohStepper
from .variables import model_structure, model_variables, unit_definitions

__all__ = ["TrackSlave", "STATE_FORMAT", "SHIPPED_MODELS_FOLDER"]

#: Folder of an FMU's resources holding the reduced models it ships.
SHIPPED_MODELS_FOLDER = "reduced_models"

#: Format tag of the FMU state (get/set/serialize).
STATE_FORMAT = "trackcore-fmu-state/1"

_FAILED = "failed"
_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter,
              "calculatedParameter": Fmi2Causality.calculatedParameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "fixed": Fmi2Variability.fixed}
_INITIAL = {"exact": Fmi2Initial.exact, "calculated": Fmi2Initial.calculated, None: None}
_PYTHON_TYPE = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class UnitReal(Real):
    """pythonfmu ``Real`` with ``unit``, ``min``, ``max`` attributes."""

    def __init__(self, name, *, unit=None, min=None, max=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit, self.min, self.max = unit, min, max

    def to_xml(self) -> Element:
        node = super().to_xml()
        real = node.find("Real")
        if self.unit is not None:
            real.set("unit", self.unit)
        for key in ("min", "max"):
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


class TrackSlave(Fmi2Slave):
    """Base pythonfmu slave of a trackcore track model (see the module docstring).

    Subclass attributes: ``model``, the registry name of a system model (e.g.
    ``"two_dof"``, ``"fe2d"``); ``default_experiment`` (pythonfmu
    ``DefaultExperiment``, step size!).  Class attributes ``description``, ``author``,
    ``version``, ``license`` go into the model description."""

    model: ClassVar[str] = ""

    author = "trackcore"
    license = "MIT"
    version = __version__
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
        PythonFMU upstream issue #228).  Each class definition here adds one reference,
        which balances the one that findClass then takes away."""
        super().__init_subclass__(**kwargs)
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _SCRIPT_GLOBALS_REFS.append(module.__dict__)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if not self.model:
            raise TypeError(f"{type(self).__name__} must set the registry model name 'model'")
        spec = registry.get_model(self.model)
        if not spec.is_system:
            raise TypeError(f"model {self.model!r} is analytical: an FMU needs a system model")
        self._spec = spec
        if spec.reduction is not None and spec.reduction.cached and self.resources:
            shipped = Path(self.resources) / SHIPPED_MODELS_FOLDER
            if shipped.is_dir():
                cache.add_cache_directory(shipped)
        variables = model_variables(spec)
        self._input_names = tuple(v.name for v in variables if v.causality == "input")
        self._output_names = tuple(v.name for v in variables if v.causality == "output")
        self._inputs = [0.0] * len(self._input_names)
        self._outputs = [0.0] * len(self._output_names)
        self._values: dict[str, object] = {}
        self._types: dict[str, type] = {}
        self._stepper: ZohStepper | None = None
        self._fingerprint: str | None = None
        self._phase = "instantiated"
        self._time = 0.0
        self._n_states = 0
        for v in variables:
            self.register_variable(self._fmi_variable(v))

    def _fmi_variable(self, v):
        """The pythonfmu variable of declaration ``v`` with its getter and setter."""
        common = dict(description=v.description, causality=_CAUSALITY[v.causality],
                      variability=_VARIABILITY[v.variability])
        if v.initial is not None:
            common["initial"] = _INITIAL[v.initial]
        if v.causality == "input":
            i = self._input_names.index(v.name)
            return UnitReal(v.name, unit=v.unit, start=v.start, getter=lambda: self._inputs[i],
                            setter=lambda value: self._set_input(i, value), **common)
        if v.causality == "output":
            i = self._output_names.index(v.name)
            return UnitReal(v.name, unit=v.unit, getter=lambda: self._outputs[i], **common)
        if v.causality == "calculatedParameter":
            return BoundedInteger(v.name, min=v.min, max=v.max, getter=lambda: self._n_states, **common)
        name = v.name
        self._values[name] = v.start
        self._types[name] = _PYTHON_TYPE[v.type]
        common.update(getter=lambda: self._values[name], setter=lambda value: self._set_parameter(name, value))
        if v.type == "Boolean":
            return Boolean(name, **common)
        if v.type == "Integer":
            return BoundedInteger(name, min=v.min, max=v.max, **common)
        if v.type == "Real":
            return UnitReal(name, unit=v.unit, min=v.min, max=v.max, **common)
        return String(name, **common)

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict | None = None) -> Element:
        """Model description with units, min/max, UnitDefinitions, ModelStructure
        (:mod:`trackcore.fmi.variables`) and the state flags."""
        options = dict(model_options or {})
        options.setdefault("canGetAndSetFMUstate", True)
        options.setdefault("canSerializeFMUstate", True)
        root = super().to_xml(options)
        variables = model_variables(self._spec)
        children = list(root)
        position = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
        root.insert(position, unit_definitions(variables))
        old = root.find("ModelStructure")
        old.clear()
        old.extend(list(model_structure(variables)))
        return root

    # ------------------------------------------------------------------ setters
    def _set_input(self, i: int, value) -> None:
        self._inputs[i] = float(value)  # NaN / inf accepted here, rejected by do_step

    def _set_parameter(self, name: str, value) -> None:
        kind = self._types[name]
        value = kind(value)
        if self._phase == "initialised" and not _same(value, self._values[name]):
            message = (f"{self.instance_name}: {name}={value!r}: fixed parameters cannot change after initialisation "
                       f"(current value {self._values[name]!r}); use fmi2Reset first")
            self.log(message, Fmi2Status.error)
            raise ParameterError(message)
        self._values[name] = value

    # ------------------------------------------------------------------ model building
    def track_parameter_values(self) -> TrackParameters:
        """TrackParameters from the FMU's parameter values (others at their defaults)."""
        return TrackParameters(**{k: self._values[k] for k in self._spec.parameters})

    def _key(self) -> tuple:
        return (self.model, tuple(sorted((k, repr(v)) for k, v in self._values.items())))

    def _log_reduction_progress(self, state: dict) -> None:
        """Log one step of the model-order reduction (order, factorisations, time)."""
        self.log(f"{self.instance_name}: {progress_text(state)}")

    def _build(self) -> tuple:
        """Validate, build and convert the model; returns (stepper, info) (cached)."""
        key = self._key()
        if key in _MODEL_CACHE:
            _MODEL_CACHE.move_to_end(key)
            stepper, info = _MODEL_CACHE[key]
            return copy.deepcopy(stepper), dict(info)
        t0 = time.perf_counter()
        params = self.track_parameter_values()
        params.require_viscous("a trackcore FMU")
        options = {k: self._values[k] for k in self._spec.options}
        reduction = {}
        if self._spec.reduction is not None:
            f_max = self._values["reduction_f_max"]
            tol = self._values["reduction_tolerance"]
            if not (math.isfinite(f_max) and f_max > 0):
                raise ParameterError(f"reduction_f_max must be positive and finite [Hz], got {f_max!r}")
            if not (math.isfinite(tol) and 0 < tol < 1):
                raise ParameterError(f"reduction_tolerance must lie in (0, 1), got {tol!r}")
            reduction = dict(f_max=f_max, tolerance=tol, progress=self._log_reduction_progress)
        ss = registry.state_space(self.model, params, **reduction, **options)
        t1 = time.perf_counter()
        if tuple(ss.input_names) != self._input_names or tuple(ss.output_names) != self._output_names:
            raise ArithmeticError(f"state-space signals {ss.input_names} -> {ss.output_names} do not match the "
                                  f"FMU variables {self._input_names} -> {self._output_names}")
        if ss.D.size and abs(ss.D).max() != 0:
            raise ArithmeticError("state-space model has direct feedthrough (D != 0), declared as none")
        stepper = ZohStepper(ss)
        t2 = time.perf_counter()
        t_system = ss.info["system_build_time_s"]
        info = dict(n_dofs=ss.info.get("n_dofs_full"), n_states=stepper.n_states, system_s=t_system,
                    state_space_s=t1 - t0 - t_system,
                    modal_s=t2 - t1, total_s=t2 - t0, method=ss.info.get("method", "exact state space"),
                    error_estimate=ss.info.get("max_error_estimate"),
                    reduced_model_cache=ss.info.get("cache"), reduced_model_file=ss.info.get("cache_path"))
        _MODEL_CACHE[key] = (copy.deepcopy(stepper), dict(info, cached=True))
        while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
            _MODEL_CACHE.popitem(last=False)
        return stepper, dict(info, cached=False)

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


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
