"""The fmpy host of trackcore's scripts, tests and reports: an FMI 2.0 co-simulation FMU
instantiated with ``fmpy.fmi2.FMU2Slave`` and driven step by step.

    with FmuSession("FE2DTrack.fmu", logger=print) as s:
        s.initialise({"railpad_stiffness": 585e6})
        y = s.run(force, 2e-5)                       # outputs read after each step

Needs fmpy (the ``test`` extra).
"""
from __future__ import annotations

import shutil
from ctypes import byref

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

__all__ = ["FmuSession", "simulate_fmu_held_input"]


class FmuSession:
    """An FMI 2.0 co-simulation FMU instantiated with fmpy (``fmpy.fmi2.FMU2Slave``), for
    scripts and tests: ``with FmuSession(path, logger=print) as s: ...``.

    ``s.fmu`` is the FMU2Slave, ``s.vr[name]`` the value reference of a variable;
    :meth:`initialise` sets start values by name and initialises; :meth:`run` drives
    one input with a held sequence.  logger: callable(status: int, message: str) that
    receives the FMU's log messages (logging is switched on when given)."""

    def __init__(self, fmu_path, *, logger=None, instance_name: str = "trackcore"):
        self.model_description = read_model_description(str(fmu_path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.vr = {name: v.valueReference for name, v in self.variables.items()}
        self._unzip = extract(str(fmu_path))
        self.fmu = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self._unzip,
                             modelIdentifier=self.model_description.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self._callbacks = None
        if logger is not None:
            def _log(env, name, status, category, message):
                logger(int(status), message.decode("utf-8", errors="replace"))

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(_log)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(cb))     # formats the printf arguments of the FMU's messages
            self._callbacks = cb
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logger is not None)
        self.time = 0.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Free the instance (and unload the library)."""
        if self.fmu is not None:
            self.fmu.freeInstance()
            self.fmu = None
            shutil.rmtree(self._unzip, ignore_errors=True)

    def set(self, values: dict) -> None:
        """Set variables by name, each with the setter of its type."""
        for name, value in values.items():
            v = self.variables[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setString([v.valueReference], [str(value)])

    def get(self, names) -> list:
        """Real values of variables ``names``."""
        return self.fmu.getReal([self.vr[n] for n in names])

    def initialise(self, start_values: dict | None = None, start_time: float = 0.0) -> None:
        """setupExperiment, start values, enter/exit initialisation mode."""
        self.fmu.setupExperiment(startTime=start_time)
        self.set(start_values or {})
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.time = start_time

    def run(self, force, step_size: float, *, input_name="wheel_force",
            outputs=("rail_displacement", "rail_velocity")) -> np.ndarray:
        """force[k] [N] set before step k and held over it; returns the outputs read
        after each step, shape (len(force), len(outputs)).  ``input_name``: one input,
        or a sequence of m inputs with force of shape (n, m).  A rejected step raises
        ``fmpy.fmi1.FMICallException``."""
        names = [input_name] if isinstance(input_name, str) else list(input_name)
        vr_in = [self.vr[n] for n in names]
        vr_out = [self.vr[o] for o in outputs]
        u = np.asarray(force, dtype=float).reshape(len(force), len(names)).tolist()
        out = np.empty((len(u), len(vr_out)))
        fmu, t0 = self.fmu, self.time
        for k, uk in enumerate(u):
            fmu.setReal(vr_in, uk)
            fmu.doStep(t0 + k * step_size, step_size)
            out[k] = fmu.getReal(vr_out)
        self.time = t0 + len(u) * step_size
        return out


def simulate_fmu_held_input(fmu_path, force, step_size: float, *, start_values: dict | None = None,
                            input_name: str = "wheel_force", outputs=("rail_displacement", "rail_velocity"),
                            logger=None) -> np.ndarray:
    """Run a co-simulation FMU with fmpy from rest: force[k] [N] held over step k of
    h [s]; returns the outputs read after each step, shape (len(force), len(outputs)).
    input_name: one input or a sequence of them (force then (n, m), see
    :meth:`FmuSession.run`); start_values: parameter name -> value; logger: see
    :class:`FmuSession`."""
    with FmuSession(fmu_path, logger=logger) as s:
        s.initialise(start_values)
        out = s.run(force, step_size, input_name=input_name, outputs=outputs)
        s.fmu.terminate()
    return out
