"""The pythonfmu slave of every trackcore FMU: its life cycle, stepping and state.

An FMU script in ``fmus/`` subclasses :class:`TrackSlave` naming a registry model; the
variables come from :func:`trackcore.fmi.variables.model_variables`.  Initialisation
builds the model's state space (:func:`trackcore.registry.state_space`; cached per
process, a cached model's shipped reduced model read from ``resources/reduced_models/``)
and a :class:`~trackcore.statespace.ZohStepper`; ``do_step`` advances it exactly by the
communication step, refusing non-finite inputs, step sizes or results with fmi2Discard
and the state unchanged; the FMU state (get/set/serialize) holds everything that
determines the future trajectory.  The behaviour an importer sees is in README (FMUs).
A subclass may declare other variables (:meth:`TrackSlave.declared_variables`) and
build another stepper (:meth:`TrackSlave.make_stepper`): the wheel-on-track FMUs
(:mod:`trackcore.fmi.wheel`) keep all the rest.

No exception leaves a callback (pythonfmu turns one into fmi2Fatal, and its error path
frees the Python objects of the instance while it still uses them: a second failing call
crashed the host).  The getters and setters are pythonfmu's, replaced: unknown value
references, wrong types and fixed parameters set after initialisation are logged as
errors and ignored (pythonfmu's setters can only return fmi2OK otherwise); ``do_step``
refuses with fmi2Discard; only a failed initialisation raises (fmi2Fatal, the one
non-OK status pythonfmu gives it), after balancing the references pythonfmu then
releases (:func:`_survive_fatal`), so the host can free the instance and go on.

Several trackcore FMUs share one interpreter and ``sys.modules`` in a host process: each
carries this package under a content-hashed name (``build_fmus.py``), so this module
uses relative imports only and imports everything eagerly (hosts often delete an FMU's
extracted resources after freeing it, and a later FMU of the same bundle reuses the
modules already in ``sys.modules``).
"""
from __future__ import annotations

import atexit
import copy
import ctypes
import json
import math
import os
import sys
import threading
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
from ..end_networks import NetworkNotFittedError, fits_refused
from ..parameters import (REDUCTION_F_MAX_RANGE, REDUCTION_TOLERANCE_RANGE, ParameterError, TrackParameters,
                          changed_from_table1)
from ..reduction import cache, progress_text
from ..linalg import single_blas_thread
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
#: Path -> ``finalizePythonInterpreter`` of each pythonfmu binary loaded in this process
#: (see :func:`_release_interpreter_state_before_exit`).
_PYTHONFMU_RELEASES: dict = {}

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
    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """Queue ``msg`` for the host's logger with every '%' doubled: the FMI 2 logger
        takes a printf format (a value such as '%s' in a message crashed a host that
        formats it)."""
        super().log(_printf_literal(str(msg)), status, category)

    def __init_subclass__(cls, **kwargs):
        """Work around a reference-count bug of pythonfmu 0.6.x-0.7.0's binary.

        At every fmi2Instantiate, PySlaveInstance.cpp ``findClass`` imports the script
        module, executes the script again in its globals (which defines this class once
        more) and then ``Py_DECREF``s the *borrowed* ``PyModule_GetDict`` result.  A thin
        script's globals are referenced by nothing but the module, so the dict is freed
        and the next instantiation of the same FMU in the process fails ("[ctor]
        findClass AttributeError: module has no attribute ''", or heap corruption:
        reported upstream to PythonFMU).  Each class definition here adds one reference,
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
        if self.resources:
            _release_interpreter_state_before_exit(Path(self.resources).parent)
        if spec.reduction is not None and spec.reduction.cached and self.resources:
            shipped = Path(self.resources) / SHIPPED_MODELS_FOLDER
            if shipped.is_dir():
                cache.add_cache_directory(shipped)
        variables = self.declared_variables()
        self._input_names = tuple(v.name for v in variables if v.causality == "input")
        # (lower, upper, unit) of every input: beyond them (or NaN) a step is refused
        self._input_bounds = [(v.min, v.max, v.unit or "") for v in variables if v.causality == "input"]
        self._output_names = tuple(v.name for v in variables if v.causality == "output")
        self._inputs = [float(v.start) for v in variables if v.causality == "input"]
        self._outputs = [0.0] * len(self._output_names)
        self._values: dict[str, object] = {}
        self._types: dict[str, type] = {}
        self._stepper: ZohStepper | None = None
        self._fingerprint: str | None = None
        self._phase = "instantiated"
        self._time = 0.0
        self._n_states = 0
        self._h = None                      # last accepted communication step size [s]
        self._refusal: str | None = None    # why every doStep is refused (a failed state restore)
        for v in variables:
            self.register_variable(self._fmi_variable(v))
        # value reference -> (name, getter, setter or None) per FMI type; the step path's lists
        self._by_type = {kind: {} for kind in ("Real", "Integer", "Boolean", "String")}
        self._type_of = {}
        for vr, var in self.vars.items():
            kind = next(k for k, cls in (("Boolean", Boolean), ("Integer", Integer), ("Real", Real),
                                          ("String", String)) if isinstance(var, cls))
            settable = var.causality in (Fmi2Causality.input, Fmi2Causality.parameter)
            self._by_type[kind][vr] = (var.name, var.getter, var.setter if settable else None)
            self._type_of[vr] = kind
        self._input_vrs = [vr for vr, var in self.vars.items() if var.causality == Fmi2Causality.input]
        self._output_vrs = [vr for vr, var in self.vars.items() if var.causality == Fmi2Causality.output]

    def _fmi_variable(self, v):
        """The pythonfmu variable of declaration ``v`` with its getter and setter."""
        common = dict(description=v.description, causality=_CAUSALITY[v.causality],
                      variability=_VARIABILITY[v.variability])
        if v.initial is not None:
            common["initial"] = _INITIAL[v.initial]
        if v.causality == "input":
            i = self._input_names.index(v.name)
            return UnitReal(v.name, unit=v.unit, min=v.min, max=v.max, start=v.start, getter=lambda: self._inputs[i],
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

    def declared_variables(self) -> list:
        """The FMU's variables (:mod:`trackcore.fmi.variables`), in value reference order."""
        return model_variables(self._spec)

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict | None = None) -> Element:
        """Model description with units, min/max, UnitDefinitions, ModelStructure
        (:mod:`trackcore.fmi.variables`) and the state flags."""
        options = dict(model_options or {})
        options.setdefault("canGetAndSetFMUstate", True)
        options.setdefault("canSerializeFMUstate", True)
        root = super().to_xml(options)
        variables = self.declared_variables()
        children = list(root)
        position = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
        root.insert(position, unit_definitions(variables))
        old = root.find("ModelStructure")
        old.clear()
        old.extend(list(model_structure(variables)))
        return root

    # ------------------------------------------------------------------ setters
    def _set_input(self, i: int, value) -> None:
        self._inputs[i] = float(value)  # NaN / inf accepted here, refused by do_step

    def _set_parameter(self, name: str, value) -> None:
        """Set a fixed parameter; after initialisation a change is logged and ignored."""
        kind = self._types[name]
        value = kind(value)
        if self._phase == "initialised" and not _same(value, self._values[name]):
            self.log(f"{self.instance_name}: {name}={value!r}: fixed parameters cannot change after initialisation "
                     f"(current value {self._values[name]!r}); ignored, use fmi2Reset first", Fmi2Status.error)
            return
        self._values[name] = value

    # ------------------------------------------------------------------ FMI get / set
    def _error(self, call: str, exc: BaseException) -> None:
        self.log(f"{self.instance_name}: {call} failed: {type(exc).__name__}: {exc}", Fmi2Status.error)

    def _set(self, kind: str, call: str, vrs, values) -> None:
        """Set variables of FMI type ``kind``; unknown references, other types, outputs and
        calculated parameters are logged as one error and skipped."""
        table = self._by_type[kind]
        bad = []
        for vr, value in zip(vrs, values):
            entry = table.get(vr)
            if entry is None or entry[2] is None:
                bad.append(self._describe(vr, kind, value))
                continue
            try:
                entry[2](value)
            except (TypeError, ValueError, OverflowError) as exc:
                bad.append(f"{entry[0]}={value!r} ({exc})")
        if bad:
            self.log(f"{self.instance_name}: {call}: ignored {'; '.join(bad)}", Fmi2Status.error)

    def _get(self, kind: str, call: str, vrs, missing) -> list:
        """Values of FMI type ``kind``; ``missing`` (logged as an error) for unknown
        references and variables of another type.  Always one value per reference."""
        table = self._by_type[kind]
        out, bad = [], []
        for vr in vrs:
            entry = table.get(vr)
            if entry is None:
                bad.append(self._describe(vr, kind))
                out.append(missing)
            else:
                out.append(_PYTHON_TYPE[kind](entry[1]()))
        if bad:
            self.log(f"{self.instance_name}: {call}: {'; '.join(bad)}; returned {missing!r}", Fmi2Status.error)
        return out

    def _describe(self, vr, kind: str, value=None) -> str:
        given = "" if value is None else f" (value {value!r})"
        other = self._type_of.get(vr)
        if other is None:
            return f"unknown value reference {vr!r}{given}"
        name = self.vars[vr].name
        if other != kind:
            return f"value reference {vr} ({name}) is a {other}, not a {kind}{given}"
        return f"{name} (value reference {vr}) cannot be set: it is {self.vars[vr].causality.name}{given}"

    def set_real(self, vrs, values):
        if vrs == self._input_vrs:                       # the step path: every input at once
            self._inputs = [float(v) for v in values]    # NaN / inf refused by do_step
            return
        try:
            self._set("Real", "fmi2SetReal", vrs, values)
        except Exception as exc:                          # never reaches pythonfmu
            self._error("fmi2SetReal", exc)

    def get_real(self, vrs):
        if vrs == self._output_vrs:                      # the step path: every output at once
            return self._outputs
        try:
            return self._get("Real", "fmi2GetReal", vrs, math.nan)
        except Exception as exc:
            self._error("fmi2GetReal", exc)
            return [math.nan] * len(vrs)

    def set_integer(self, vrs, values):
        try:
            self._set("Integer", "fmi2SetInteger", vrs, values)
        except Exception as exc:
            self._error("fmi2SetInteger", exc)

    def get_integer(self, vrs):
        try:
            return self._get("Integer", "fmi2GetInteger", vrs, 0)
        except Exception as exc:
            self._error("fmi2GetInteger", exc)
            return [0] * len(vrs)

    def set_boolean(self, vrs, values):
        try:
            self._set("Boolean", "fmi2SetBoolean", vrs, values)
        except Exception as exc:
            self._error("fmi2SetBoolean", exc)

    def get_boolean(self, vrs):
        try:
            return self._get("Boolean", "fmi2GetBoolean", vrs, False)
        except Exception as exc:
            self._error("fmi2GetBoolean", exc)
            return [False] * len(vrs)

    def set_string(self, vrs, values):
        try:
            self._set("String", "fmi2SetString", vrs, ["" if v is None else v for v in values])
        except Exception as exc:
            self._error("fmi2SetString", exc)

    def get_string(self, vrs):
        try:
            return self._get("String", "fmi2GetString", vrs, "")
        except Exception as exc:
            self._error("fmi2GetString", exc)
            return [""] * len(vrs)

    # ------------------------------------------------------------------ model building
    def track_parameter_values(self) -> TrackParameters:
        """TrackParameters from the FMU's parameter values (others at their defaults)."""
        return TrackParameters(**{k: self._values[k] for k in self._spec.parameters})

    def _key(self) -> tuple:
        return (type(self).make_stepper.__qualname__, self.model,
                tuple(sorted((k, repr(v)) for k, v in self._values.items())))

    def _how_to_fit(self) -> str:
        """How to fit, outside the simulator, the end networks this FMU's values need."""
        values = {k: self._values[k] for k in self._spec.parameters}
        given = [f"{k}={v!r}" for k, v in changed_from_table1(values).items()]
        options = [f"{k}={self._values[k]}" for k, o in self._spec.options.items()
                   if k != "ends" and self._values[k] != o.default]
        command = " ".join(["trackcore fit-ends", self.model] + (["--param"] + given if given else [])
                           + (["--option"] + options if options else []))
        return (f"fit it once outside the simulator with `{command}` (writes it to the cache folder, "
                "$TRACKCORE_CACHE or ~/.cache/trackcore, which this FMU reads: give the simulator the same one)")

    def _log_reduction_progress(self, state: dict) -> None:
        """Log one step of the model-order reduction (order, factorisations, time)."""
        self.log(f"{self.instance_name}: {progress_text(state)}")

    @single_blas_thread
    def _build(self) -> tuple:
        """Validate, build and convert the model; returns (stepper, info) (cached per
        process: a deep copy of the stepper built first)."""
        key = self._key()
        if key in _MODEL_CACHE:
            _MODEL_CACHE.move_to_end(key)
            stepper, info = _MODEL_CACHE[key]
            return copy.deepcopy(stepper), dict(info)
        with fits_refused(self._how_to_fit()):
            stepper, info = self.make_stepper()
        _MODEL_CACHE[key] = (copy.deepcopy(stepper), dict(info, cached=True))
        while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
            _MODEL_CACHE.popitem(last=False)
        return stepper, dict(info, cached=False)

    def make_stepper(self) -> tuple:
        """Validate the parameters, build the model and its stepper; returns (stepper,
        info).  The stepper has ``try_step(inputs, h)`` (outputs, or None leaving the
        state unchanged), ``outputs()``, ``n_states``, ``get_state()``, ``set_state()``;
        info: n_dofs, n_states, system_s, state_space_s, modal_s, total_s, method,
        error_estimate, reduced_model_cache, reduced_model_file."""
        t0 = time.perf_counter()
        params = self.track_parameter_values()
        params.require_viscous("a trackcore FMU")
        options = {k: self._values[k] for k in self._spec.options}
        reduction = {}
        if self._spec.reduction is not None:
            f_max = self._values["reduction_f_max"]
            tol = self._values["reduction_tolerance"]
            for name, value, (lo, hi) in (("reduction_f_max", f_max, REDUCTION_F_MAX_RANGE),
                                          ("reduction_tolerance", tol, REDUCTION_TOLERANCE_RANGE)):
                if not (math.isfinite(value) and lo <= value <= hi):
                    raise ParameterError(f"{name} must lie in [{lo:g}, {hi:g}] (see trackcore.parameters), "
                                         f"got {value!r}")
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
                    reduced_model_cache=ss.info.get("cache"), reduced_model_file=ss.info.get("cache_path"),
                    end_network_origins=ss.info.get("end_network_origins"))
        return stepper, info

    def _initialise(self) -> None:
        t0 = time.perf_counter()
        try:
            stepper, info = self._build()
        except NetworkNotFittedError as exc:
            self._phase = _FAILED
            self.log(f"{self.instance_name}: {exc}", Fmi2Status.error)
            raise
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
        if info.get("end_network_origins"):
            words = {"shipped": "shipped with trackcore", "hit": "read from the cache folder", "miss": "fitted"}
            what += ", end networks " + " and ".join(sorted({words.get(o, str(o)) for o in info["end_network_origins"]}))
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
        try:
            self._time = float(start_time)
        except Exception as exc:
            self._error("fmi2SetupExperiment", exc)

    def exit_initialization_mode(self):
        """Build the model.  A failure (invalid parameter, a model too large, a numerical
        failure: logged with its cause by :meth:`_initialise`) raises: fmi2Fatal is the only
        non-OK status pythonfmu gives this call.  The host can still free the instance,
        create others and, after fmi2Reset, initialise this one again."""
        try:
            self._initialise()
        except Exception as exc:
            _survive_fatal(self)
            # pythonfmu logs this text as the logger's printf format
            raise RuntimeError(_printf_literal(f"{self.instance_name}: initialisation failed: "
                                               f"{type(exc).__name__}: {exc}")) from None

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance by ``step_size``; False (fmi2Discard, state unchanged, logged) for a
        step before initialisation, an invalid step size, an input that is not finite or
        beyond its declared bounds (a wheel force: +-WHEEL_FORCE_LIMIT), outputs that would
        not be finite, or any failure."""
        try:
            stepper = self._stepper
            if stepper is None or self._refusal is not None:
                return self._discard(self._refusal or "doStep before successful initialisation")
            if step_size != self._h:
                if not (step_size > 0 and math.isfinite(step_size)):
                    return self._discard(f"communication step size must be positive and finite, got {step_size!r} s")
                self._h = step_size
            u = self._inputs
            for f, (lo, hi, _) in zip(u, self._input_bounds):
                if not lo <= f <= hi:                                     # also False for NaN
                    return self._refuse_input(current_time)
            y = stepper.try_step(u, step_size)
            if y is None:
                return self._discard(f"outputs at t={current_time + step_size!r} s (inputs {u!r}) would not be "
                                     f"finite")
            self._outputs = y
            self._time = current_time + step_size
            return True
        except Exception as exc:          # e.g. OverflowError: a discard, never a fatal
            return self._discard(f"step failed: {type(exc).__name__}: {exc}")

    def _discard(self, why: str) -> bool:
        self.log(f"{self.instance_name}: {why}; step rejected, state unchanged", Fmi2Status.discard)
        return False

    def _refuse_input(self, t) -> bool:
        for name, value, (lo, hi, unit) in zip(self._input_names, self._inputs, self._input_bounds):
            if not math.isfinite(value):
                return self._discard(f"{name}={value!r} {unit} at t={t!r} s is not finite")
            if not lo <= value <= hi:
                bound = f"+-{hi:g} {unit}" if lo == -hi else f"[{lo:g}, {hi:g}] {unit}"
                return self._discard(f"{name}={value!r} {unit} at t={t!r} s is beyond the physical bound {bound}")
        return self._discard(f"inputs {self._inputs!r} at t={t!r} s refused")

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
        """Restore a state from :meth:`_get_fmu_state`.  Anything else (garbage bytes
        deserialised, another model's state) is logged as an error and leaves this
        instance as it was, except that every doStep is then refused (fmi2Discard, with
        the reason) until a valid state is set or the FMU is reset: pythonfmu lets this
        call return fmi2OK only, and the host must not go on from a state it did not get."""
        try:
            self._restore(state)
            self._refusal = None
        except Exception as exc:
            why = f"FMU state not restored ({type(exc).__name__}: {exc})"
            self.log(f"{self.instance_name}: fmi2SetFMUstate: {why}; doStep refused until a valid state is set",
                     Fmi2Status.error)
            self._refusal = why

    def _restore(self, state) -> None:
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT or state.get("model") != self.model:
            detail = state.get("error") if isinstance(state, dict) and "error" in state else type(state).__name__
            raise ValueError(f"not a {self.model!r} FMU state of format {STATE_FORMAT!r} (got {detail})")
        values = state["parameters"]
        if not isinstance(values, dict) or set(values) != set(self._values):
            raise ValueError("the state has other parameters than this FMU")
        values = {k: self._types[k](v) for k, v in values.items()}
        stepper_state = state["stepper"]
        inputs = [float(v) for v in state["inputs"]]
        outputs = [float(v) for v in state["outputs"]]
        if len(inputs) != len(self._inputs) or len(outputs) != len(self._outputs):
            raise ValueError("the state has another number of inputs or outputs")
        phase, t = state["phase"], float(state["time"])
        if phase == "initialised":
            saved = (self._values, self._phase, self._stepper, self._fingerprint, self._n_states)
            try:
                if self._phase != "initialised" or state["fingerprint"] != self._fingerprint:
                    self._values = values
                    self._initialise()
                self._stepper.set_state(stepper_state)
            except Exception:
                self._values, self._phase, self._stepper, self._fingerprint, self._n_states = saved
                raise
        elif phase in ("instantiated", _FAILED):
            self._values = values
            self._stepper, self._fingerprint, self._n_states = None, None, 0
        else:
            raise ValueError(f"unknown phase {phase!r} in the state")
        self._phase = phase
        self._time = t
        self._inputs = inputs
        self._outputs = outputs

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        """The state dict of serialised bytes; for bytes that are not a serialised
        state, a marker that :meth:`_set_fmu_state` refuses (never an exception)."""
        try:
            return json.loads(bytes(state).decode("utf-8"))
        except Exception as exc:
            return {"format": None, "error": f"bytes that are not a serialised FMU state: {type(exc).__name__}"}


def _survive_fatal(slave) -> None:
    """Let one exception pass to pythonfmu without crashing the host later.

    pythonfmu 0.7.0's PySlaveInstance.cpp, on any Python exception, releases its references
    to the slave instance, its class and its log queue (``cleanPyObject``), keeps the
    pointers, and releases them again when the instance is freed.  One extra reference
    to each of the three per exception balances that, so the objects stay alive until
    the instance is freed and are released then.  (Without it, the next call on the
    instance, a second instance of the FMU, or interpreter exit used freed memory.)"""
    incref = ctypes.pythonapi.Py_IncRef
    incref.argtypes = [ctypes.py_object]
    incref.restype = None
    for obj in (slave, type(slave), slave.log_queue):
        incref(obj)


def _printf_literal(text: str) -> str:
    """``text`` as a printf format that prints it as written ('%' doubled)."""
    return text.replace("%", "%%")


def _release_interpreter_state_before_exit(fmu_folder: Path) -> None:
    """Keep pythonfmu 0.7.0's binary from releasing its interpreter state twice at exit.

    The binary holds its interpreter state in a static ``shared_ptr`` and also resets it
    in a library destructor (``finalizePythonInterpreter``).  The library cannot be
    unloaded (it has unique C++ symbols), so at process exit the C++ static destructor
    frees the state first and the library destructor then releases the freed block
    again: heap corruption ("corrupted double-linked list") after the host's work was
    done, in some exits (valgrind: invalid read in finalizePythonInterpreter of a block
    freed by the exit handlers).  Calling ``finalizePythonInterpreter`` once from Python's
    own exit, before those two, leaves both with nothing to release.  Only on Linux, and
    only where the host started Python on the process's main thread (where pythonfmu
    started the interpreter itself, its finalisation runs from that very function)."""
    if not sys.platform.startswith("linux") or threading.main_thread().native_id != os.getpid():
        return
    for library in sorted((fmu_folder / "binaries" / "linux64").glob("*.so")):
        key = str(library)
        if key in _PYTHONFMU_RELEASES:
            continue
        try:       # only a library this process has already loaded; never load one
            release = ctypes.CDLL(key, mode=os.RTLD_NOLOAD | os.RTLD_LAZY).finalizePythonInterpreter
        except (OSError, AttributeError):
            continue
        release.argtypes, release.restype = [], None
        if not _PYTHONFMU_RELEASES:
            atexit.register(_release_all)
        _PYTHONFMU_RELEASES[key] = release


def _release_all() -> None:
    for release in _PYTHONFMU_RELEASES.values():
        release()
    _PYTHONFMU_RELEASES.clear()


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
