"""Helpers of the native-flavour tests: an FMI 3.0 twin of the FMI 2.0 test driver of tests/fmu, and
the two drivers behind one name (a uniquely named module, imported by the tests and conftest.py)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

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
