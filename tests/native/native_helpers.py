"""Helpers of the native-flavour tests: an FMI 3.0 twin of the FMI 2.0 test driver of tests/fmu, and
the two drivers behind one name (a uniquely named module, imported by the tests and conftest.py)."""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path
from typing import Optional

from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3LogMessageCallback

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu"))
import fmu_helpers  # noqa: E402  (the FMI 2.0 driver, recorded sequences and core answers of tests/fmu)

FMI_OK, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 2, 3, 4
VERSIONS = (2, 3)


class Instance3(fmu_helpers.Instance):
    """One FMI 3.0 instance driven through fmpy's FMU3Slave, with the interface of ``fmu_helpers.Instance``."""

    def _open(self, directory):
        fmu = FMU3Slave(guid=self.description.guid, unzipDirectory=directory, modelIdentifier=self.name,
                        instanceName=self.instance_name)
        self._logger = fmi3LogMessageCallback(self._log)  # kept alive as long as the instance
        fmu.instantiate(loggingOn=True, logMessage=self._logger)
        return fmu

    def _log(self, environment, status, category, message):
        self.logs.append((status, (category or b"").decode(), message.decode()))

    def set(self, **values) -> None:
        for name, value in values.items():
            variable = self.variables[name]
            getattr(self.fmu, f"set{variable.type}")([variable.valueReference], [value])

    def get(self, *names: str) -> list:
        return [getattr(self.fmu, f"get{self.variables[n].type}")([self.variables[n].valueReference])[0]
                for n in names]

    def initialize(self, start_time: float = 0.0, stop_time: Optional[float] = None, **parameters) -> int:
        self.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
        self.set(**parameters)
        return self.call("exitInitializationMode")


class Clocked3(Instance3):
    """A clocked FMI 3.0 instance (``build --clocked``): instantiated with ``eventModeUsed``, driven tick by
    tick (fmu_src/native/fmi/README.md); ``tick(k, Ts, **inputs)`` is one whole sample."""

    def _open(self, directory):
        fmu = FMU3Slave(guid=self.description.guid, unzipDirectory=directory, modelIdentifier=self.name,
                        instanceName=self.instance_name)
        self._logger = fmi3LogMessageCallback(self._log)
        fmu.instantiate(loggingOn=True, eventModeUsed=True, logMessage=self._logger)
        self.clock = next(v.valueReference for v in self.description.modelVariables if v.type == "Clock")
        return fmu

    def activate(self, **inputs) -> int:
        """In Event Mode: set the clocked inputs, then activate the clock; the status."""
        self.set(**inputs)
        return self.call("setClock", [self.clock], [True])

    def tick(self, k: int, Ts: float, start_time: float = 0.0, **inputs) -> list:
        """Sample ``k``: (Event Mode after step k-1) activate, read the outputs, commit, step to t_(k+1)."""
        if k > 0:
            assert self.call("enterEventMode") == FMI_OK, self.messages()
        assert self.activate(**inputs) == FMI_OK, self.messages()
        outputs = self.outputs()
        for method, *args in (("updateDiscreteStates",), ("enterStepMode",), ("doStep", start_time + k * Ts, Ts)):
            assert self.call(method, *args) == FMI_OK, (method, self.messages())
        return outputs


class Instance2(fmu_helpers.Instance):
    """The FMI 2.0 driver of tests/fmu, with a stop time."""

    def initialize(self, start_time: float = 0.0, stop_time: Optional[float] = None, **parameters) -> int:
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.set(**parameters)
        return self.call("exitInitializationMode")


DRIVERS = {2: Instance2, 3: Instance3}


class _ModelExchange:
    """The Model Exchange calls of both versions under one set of names (mixed into the drivers below)."""

    update_name = derivatives_name = ""

    def update(self):
        """One pass of the event iteration: ``(status, next_event_time or None)``."""
        try:
            info = getattr(self.fmu, self.update_name)()
        except fmu_helpers.FMICallException as error:
            return error.status, None
        return FMI_OK, (info[5] if info[4] else None)

    def event(self, t: float, **inputs):
        """Event Mode at ``t`` with ``inputs`` (from Continuous-Time Mode), one update, back: ``(status, next)``."""
        for method, *args in (("setTime", t), ("enterEventMode",)):
            status = self.call(method, *args)
            if status != FMI_OK:
                return status, None
        self.set(**inputs)
        status, next_time = self.update()
        if status == FMI_OK:
            status = self.call("enterContinuousTimeMode")
        return status, next_time

    def states(self, n: int = 2) -> list:
        x = (ctypes.c_double * max(n, 1))()
        self.fmu.getContinuousStates(x, n)
        return list(x)[:n]

    def set_states(self, x) -> int:
        return self.call("setContinuousStates", (ctypes.c_double * max(len(x), 1))(*x), len(x))

    def derivatives(self, n: int = 2) -> list:
        dx = (ctypes.c_double * max(n, 1))()
        getattr(self.fmu, self.derivatives_name)(dx, n)
        return list(dx)[:n]

    def nominals(self, n: int = 2) -> list:
        x = (ctypes.c_double * max(n, 1))()
        self.fmu.getNominalsOfContinuousStates(x, n)
        return list(x)[:n]


class ModelExchange2(_ModelExchange, Instance2):
    """An FMI 2.0 Model Exchange instance (fmpy's FMU2Model) of a native FMU."""

    update_name, derivatives_name = "newDiscreteStates", "getDerivatives"

    def _open(self, directory):
        fmu_helpers._ROUTES[self.instance_name] = self
        fmu = FMU2Model(guid=self.description.guid, unzipDirectory=directory, modelIdentifier=self.name,
                        instanceName=self.instance_name)
        fmu.instantiate(callbacks=fmu_helpers._callbacks(), loggingOn=True)
        return fmu


class ModelExchange3(_ModelExchange, Instance3):
    """An FMI 3.0 Model Exchange instance (fmpy's FMU3Model) of a native FMU."""

    update_name, derivatives_name = "updateDiscreteStates", "getContinuousStateDerivatives"

    def _open(self, directory):
        fmu = FMU3Model(guid=self.description.guid, unzipDirectory=directory, modelIdentifier=self.name,
                        instanceName=self.instance_name)
        self._logger = fmi3LogMessageCallback(self._log)
        fmu.instantiate(loggingOn=True, logMessage=self._logger)
        return fmu


ME_DRIVERS = {2: ModelExchange2, 3: ModelExchange3}
"""Model Exchange drivers of the native FMUs: ``event(t, **inputs)``, ``update()``, ``states()``,
``set_states(x)``, ``derivatives()``, ``nominals()`` beside the Co-Simulation drivers' calls."""
