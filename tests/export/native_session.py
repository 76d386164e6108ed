"""One native FMU instance driven through fmpy, FMI 2 or FMI 3 alike (FMU2Slave /
FMU3Slave), with the FMU's log messages collected: used by the tests in-process and in
child processes."""
from __future__ import annotations

import shutil
import tempfile

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException


class NativeSession:
    """Instantiate (logging on), initialise on demand, step, get/set by name."""

    def __init__(self, path: str, name: str = "instance", messages: list | None = None, *, logging: bool = True,
                 unzip_dir: str | None = None):
        self.md = read_model_description(path)
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages = [] if messages is None else messages
        self._own_dir = unzip_dir is None
        self.dir = extract(path, tempfile.mkdtemp(prefix="native-fmu-")) if unzip_dir is None else unzip_dir
        ident = self.md.coSimulation.modelIdentifier
        self.time = 0.0
        self.stepping = False
        if self.version == 2:
            from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
                fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
            from fmpy import calloc, free

            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident, instanceName=name)
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._callbacks = callbacks
            self.fmu.instantiate(callbacks=callbacks, loggingOn=logging)
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate(loggingOn=logging, logMessage=self._log3)

    def _log2(self, env, instance, status, category, message):
        self.messages.append((status, message.decode()))

    def _log3(self, env, status, category, message):
        self.messages.append((status, message.decode()))

    # ------------------------------------------------------------------ calls
    def initialise(self, start_time: float = 0.0) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time)
        self.fmu.exitInitializationMode()
        self.time = start_time
        self.stepping = True

    def _setter(self, type_):
        f = self.fmu
        if type_ in ("Real", "Float64"):
            return f.setReal if self.version == 2 else f.setFloat64
        if type_ in ("Integer", "Int32"):
            return f.setInteger if self.version == 2 else f.setInt32
        if type_ == "Boolean":
            return f.setBoolean
        return f.setString

    def _getter(self, type_):
        f = self.fmu
        if type_ in ("Real", "Float64"):
            return f.getReal if self.version == 2 else f.getFloat64
        if type_ in ("Integer", "Int32"):
            return f.getInteger if self.version == 2 else f.getInt32
        if type_ == "Boolean":
            return f.getBoolean
        return f.getString

    def set(self, values: dict) -> None:
        for name, value in values.items():
            self._setter(self.types[name])([self.vr[name]], [value])

    def get(self, names):
        out = []
        for name in names:
            value = self._getter(self.types[name])([self.vr[name]])[0]
            out.append(value.decode() if isinstance(value, bytes) else value)
        return out

    def step(self, h: float) -> None:
        self.fmu.doStep(self.time, h)
        self.time += h

    def run(self, forces, steps, inputs=("wheel_force",), outputs=("rail_displacement", "rail_velocity")):
        """Hold each force row over its step; outputs after every step (array)."""
        forces = np.asarray(forces, dtype=float).reshape(len(steps), -1)
        out = []
        for f, h in zip(forces, steps):
            self.set(dict(zip(inputs, f)))
            self.step(float(h))
            out.append(self.get(outputs))
        return np.array(out)

    def status_of(self, call, *args) -> int:
        """Status of a call (0 if it returned normally, else the FMICallException's)."""
        try:
            call(*args)
        except FMICallException as exc:
            return exc.status
        return 0

    # ------------------------------------------------------------------ state
    def get_state(self):
        return self.fmu.getFMUstate() if self.version == 2 else self.fmu.getFMUState()

    def set_state(self, state) -> None:
        (self.fmu.setFMUstate if self.version == 2 else self.fmu.setFMUState)(state)

    def free_state(self, state) -> None:
        (self.fmu.freeFMUstate if self.version == 2 else self.fmu.freeFMUState)(state)

    def serialize(self, state) -> bytes:
        return bytes(self.fmu.serializeFMUstate(state) if self.version == 2 else self.fmu.serializeFMUState(state))

    def deserialize(self, data: bytes):
        return self.fmu.deSerializeFMUstate(data) if self.version == 2 else self.fmu.deserializeFMUState(data)

    def reset(self) -> None:
        self.fmu.reset()
        self.time = 0.0
        self.stepping = False

    def close(self) -> None:
        if self.stepping:
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
        self.fmu.freeInstance()
        if self._own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
