"""Helpers of the FMU tests: a small fmpy driver, recorded measurement sequences and the core's
reference outputs (a uniquely named module, imported by the tests and by conftest.py)."""

from __future__ import annotations

import itertools
import json
import math
import random
import subprocess
import textwrap
from typing import Dict, List, Optional, Tuple

import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions

from hpdob_fmu.core import fmu_variables, plant
from hpdob_fmu.core.fmu_records import run_core
from hpdob_fmu.cosim import fmi_logging

OBSERVERS = tuple(fmu_variables.OBSERVER_ORDERS)
TS = fmu_variables.variable("ConventionalDOb", "Ts").start
FMI_OK, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 2, 3, 4


_ROUTES: Dict[str, "Instance"] = {}
_CALLBACKS: List[fmi2CallbackFunctions] = []
_COUNTER = itertools.count()


def _route_log(instance, status, category, message):
    receiver = _ROUTES.get(instance.decode())
    if receiver is not None:
        receiver.logs.append((status, (category or b"").decode(), message.decode()))


def _callbacks() -> fmi2CallbackFunctions:
    """One callbacks structure for all instances (the process's one FMI logger,
    :mod:`hpdob_fmu.cosim.fmi_logging`), its messages routed by instance name."""
    if not _CALLBACKS:
        _CALLBACKS.append(fmi_logging.callbacks(_route_log)[0])
    return _CALLBACKS[0]


class Instance:
    """One FMU instance driven through fmpy's FMU2Slave; FMI failures become status codes."""

    def __init__(self, name: str, unpacked, instance_name: Optional[str] = None) -> None:
        self.name = name
        self.description, directory = unpacked[name]
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.logs: List[Tuple[int, str, str]] = []
        self.instance_name = f"{instance_name or name}#{next(_COUNTER)}"
        self.fmu = self._open(directory)
        self.alive = True

    def _open(self, directory):
        """Load and instantiate the FMU (FMI 2.0; its messages reach ``self.logs``)."""
        _ROUTES[self.instance_name] = self
        fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=directory, modelIdentifier=self.name,
                        instanceName=self.instance_name)
        fmu.instantiate(callbacks=_callbacks(), loggingOn=True)
        return fmu

    def messages(self) -> str:
        return "\n".join(message for _, _, message in self.logs)

    def call(self, method: str, *args) -> int:
        """Call an fmpy method; return the FMI status (0 when it succeeded)."""
        try:
            getattr(self.fmu, method)(*args)
        except FMICallException as error:
            return error.status
        return FMI_OK

    def set(self, **values) -> None:
        for name, value in values.items():
            variable = self.variables[name]
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}
            setter[variable.type]([variable.valueReference], [value])

    def get(self, *names: str) -> List[float]:
        out = []
        for name in names:
            variable = self.variables[name]
            getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}
            out.append(getter[variable.type]([variable.valueReference])[0])
        return out

    def outputs(self) -> List[float]:
        return self.get(*[v.name for v in self.description.modelVariables if v.causality == "output"])

    def initialize(self, start_time: float = 0.0, **parameters) -> int:
        """setupExperiment, set ``parameters`` in initialization mode, exit; the exit status."""
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**parameters)
        return self.call("exitInitializationMode")

    def step(self, t: float, h: float, **inputs) -> int:
        self.set(**inputs)
        return self.call("doStep", t, h)

    def free(self) -> None:
        if self.alive:
            self.fmu.freeInstance()
            self.alive = False
            _ROUTES.pop(self.instance_name, None)


# -- recorded measurement sequences and the core's answers ------------------------------------------------


def recorded_sequence(n: int = 300, seed: int = 3) -> Dict[str, np.ndarray]:
    """Measurements ``q(k)``, ``qd(k)`` and ``u(k-1)`` of the core plant under a disturbed, noisy run."""
    rng = random.Random(seed)
    p = plant.make_plant_params(0.125, 0.045, plant.DisturbanceParams(coulomb=0.2, gravity=0.3,
                                                                      periodic_amplitude=0.4, periodic_frequency=7.0))
    q, qd, u_prev = [0.1], [0.0], [0.0]
    for k in range(n - 1):
        u = 0.8 * math.sin(2 * math.pi * 3.0 * k * TS) + rng.uniform(-0.2, 0.2)
        x = plant.advance(p, k * TS, TS, q[-1], qd[-1], u)
        q.append(x[0] + rng.gauss(0, 1e-5))
        qd.append(x[1] + rng.gauss(0, 1e-3))
        u_prev.append(u)
    return {"q": np.array(q), "qd": np.array(qd), "u": np.array(u_prev)}


def core_observer(name: str, seq: Dict[str, np.ndarray], **parameters) -> Dict[str, np.ndarray]:
    """The core's outputs per sample k (docs/design.md section 2) for FMU ``name`` with ``parameters``."""
    outputs = run_core(name, parameters, seq).outputs
    return {o: np.array(values[1:]) for o, values in outputs.items()}  # [0] is the preview after init


def core_plant(steps: int, h: float, u: float = 0.3, tau_in: float = 0.0, **parameters) -> np.ndarray:
    """Rows ``(q, qd, u_applied, tau_d)`` at t = 0, h, 2h, ... from the core for ServoPlant ``parameters``."""
    run = run_core("ServoPlant", parameters, {"u": [u] * steps, "tau_in": [tau_in] * steps}, step_size=h)
    return np.column_stack([run.outputs[o] for o in ("q", "qd", "u_applied", "tau_d")])


# Runs every FMU through fmpy.simulate_fmu with sinusoidal inputs and prints a JSON report.
SCRIPT = textwrap.dedent("""
    import importlib.util, json, sys
    import numpy as np
    config = json.loads(sys.argv[1])
    importable_before = {m: importlib.util.find_spec(m) is not None for m in ("hpdob_fmu", "scipy", "pythonfmu")}
    if config["fake"]:
        sys.path.insert(0, config["fake"])
        import hpdob_fmu, hpdob_fmu.core, hpdob_fmu.core.observers, hpdob_fmu.core.fmu_variables
        import pythonfmu, pythonfmu.enums
    before = {n: m for n, m in sys.modules.items() if n.split(".")[0] in ("hpdob_fmu", "pythonfmu")}
    from fmpy import read_model_description, simulate_fmu
    outputs = {}
    # twice: fmpy deletes each extraction folder after the run, the second run must not need it
    for name, path in list(config["fmus"].items()) * 2:
        md = read_model_description(path)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        t = np.arange(101) * 1e-4
        signals = np.zeros(len(t), dtype=[("time", float)] + [(i, float) for i in inputs])
        signals["time"] = t
        for j, i in enumerate(inputs):
            signals[i] = 0.2 * (j + 1) * np.sin(2 * np.pi * 50 * t + j)
        result = simulate_fmu(path, input=signals, stop_time=t[-1], output_interval=1e-4)
        columns = {c: result[c].tolist() for c in result.dtype.names}
        assert outputs.setdefault(name, columns) == columns, name
    untouched = all(sys.modules[n] is m for n, m in before.items())
    try:
        import hpdob_fmu.core.observers
        host = hpdob_fmu.core.observers.__file__
    except ImportError:
        host = None
    try:
        import pythonfmu
        host_pythonfmu = pythonfmu.__file__
    except ImportError:
        host_pythonfmu = None
    importable = {m: importlib.util.find_spec(m) is not None for m in ("hpdob_fmu", "scipy", "pythonfmu")}
    report = {
        "importable_before": importable_before,
        "importable_after": importable,
        "outputs": outputs,
        "untouched": untouched,
        "bundles": sorted({n.split(".")[0] for n in sys.modules if n.startswith("_hpdob_fmu_") and "." in n}),
        "host_hpdob_fmu": host,
        "host_pythonfmu": host_pythonfmu,
        "bundle_files": sorted({m.__file__ for n, m in sys.modules.items()
                                if n.startswith("_hpdob_fmu_") and getattr(m, "__file__", None)}),
    }
    print(json.dumps(report))
""")


def simulate_all(python, fmu_paths, cwd, fake=None, isolated=False) -> dict:
    """Run :data:`SCRIPT` with interpreter ``python`` (``-I`` if ``isolated``) and return its report."""
    config = {"fmus": {n: str(p) for n, p in fmu_paths.items()}, "fake": fake and str(fake)}
    command = [str(python)] + (["-I"] if isolated else []) + ["-c", SCRIPT, json.dumps(config)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=cwd)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])
