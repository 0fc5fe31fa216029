"""``hpdob-fmu check``: does this copy of an FMU still do what its embedded references say?

For one FMU: read its embedded references (:func:`hpdob_fmu.fmus.references.read_references`),
validate its model description (:func:`fmpy.validation.validate_fmu`), run its default experiment
(``DefaultExperiment``: ``n = (stopTime - startTime) / stepSize`` steps, start values, input row
``k`` set before the ``doStep`` from ``t_k``) in each importer, and compare every output the
result file names with it under the FMI cross-check band (:func:`hpdob_fmu.testing.band_rows`).

Importers (:data:`IMPORTERS`): ``fmpy`` (always; ``FMU2Slave``/``FMU3Slave`` through
:func:`hpdob_fmu.verification.isolation.run_fmu`; a clocked FMI 3.0 FMU through
:func:`run_clocked`, which activates its input clock at every sample in Event Mode), and on request
``libcosim`` (FMI 2.0) and ``ecos`` (FMI 2.0 and 3.0 Co-Simulation without event mode) through
:func:`hpdob_fmu.cosim.libcosim.replay`.  An importer that cannot run here, or cannot load the
FMU (its FMI version, or Event Mode for a clocked FMU), is reported as skipped, not as a failure.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from ..core.errors import SystemDefinitionError
from ..testing import BandRow, band_rows

IMPORTERS = ("fmpy", "libcosim", "ecos")


class ImporterRun(NamedTuple):
    """The outcome of one importer on one FMU: band rows, or why it was skipped."""

    importer: str
    rows: List[BandRow]
    skipped: Optional[str] = None
    short: Optional[str] = None  # why the run did not reach the stop time

    @property
    def ok(self) -> bool:
        return self.skipped is not None or (self.short is None and all(row.ok for row in self.rows))


class Experiment(NamedTuple):
    """An FMU's default experiment: step, number of steps, the input sequences, the expected result."""

    step_size: float
    n: int
    inputs: Dict[str, np.ndarray]
    result: np.ndarray


def default_experiment(fmu: Path) -> Experiment:
    """The default experiment of ``fmu`` with its embedded references; ``SystemDefinitionError``
    if the FMU, its manifest, its CSV files or its ``DefaultExperiment`` are unusable."""
    from ..cosim.system import model_description
    from ..fmus.references import read_references

    refs = read_references(fmu)
    md = model_description(fmu)
    experiment = md.defaultExperiment
    if md.coSimulation is None or experiment is None or not experiment.stepSize:
        raise SystemDefinitionError(f"{fmu}: check needs a Co-Simulation FMU whose DefaultExperiment gives a step size")
    start, stop, step = (float(experiment.startTime or 0.0), float(experiment.stopTime or 0.0),
                         float(experiment.stepSize))
    n = int(round((stop - start) / step))
    if start != 0.0 or n < 1 or not math.isclose(n * step, stop, rel_tol=1e-9):
        raise SystemDefinitionError(f"{fmu}: DefaultExperiment startTime {start!r}, stopTime {stop!r}, stepSize "
                                    f"{step!r}: check needs startTime 0 and a whole number of steps")
    variables = {v.name: v for v in md.modelVariables}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    foreign = [c for c in refs.result.dtype.names[1:] if c not in outputs]
    if foreign:
        raise SystemDefinitionError(f"{fmu}: the result file {refs.files['result']} names {foreign}, which are not "
                                    f"outputs of the FMU")
    if len(refs.result) != n + 1:
        raise SystemDefinitionError(f"{fmu}: the result file {refs.files['result']} has {len(refs.result)} rows, the "
                                    f"default experiment of {n} steps gives {n + 1}")
    real_inputs = [v.name for v in md.modelVariables if v.causality == "input" and v.type in ("Real", "Float64")]
    if refs.inputs is None:
        inputs = {name: np.full(n, float(variables[name].start or 0.0)) for name in real_inputs}
    else:
        given = list(refs.inputs.dtype.names[1:])
        unknown = [c for c in given if c not in real_inputs]
        if unknown or len(refs.inputs) < n:
            raise SystemDefinitionError(f"{fmu}: the input file {refs.files['input']} " + (
                f"names {unknown}, which are not Real inputs of the FMU ({', '.join(real_inputs)})" if unknown else
                f"has {len(refs.inputs)} rows, the default experiment needs {n}"))
        inputs = {name: np.asarray(refs.inputs[name][:n], float) for name in given}
    if not inputs:
        raise SystemDefinitionError(f"{fmu}: has no Real input: check drives FMUs with inputs only")
    return Experiment(step, n, inputs, refs.result)


def input_clocks(fmu: Path) -> List[int]:
    """Value references of the input clocks of ``fmu`` (none for an FMI 2.0 or unclocked FMU)."""
    from ..cosim.system import model_description

    return [v.valueReference for v in model_description(fmu).modelVariables
            if v.type == "Clock" and v.causality == "input"]


def run_clocked(fmu: Path, experiment: Experiment, clocks: Sequence[int]) -> np.ndarray:
    """A clocked FMI 3.0 FMU's default experiment in fmpy's ``FMU3Slave``, as an importer of clocks.

    At every sample ``t_k``, in Event Mode: set the input row ``k``, activate the input clocks, read
    the outputs (row ``k + 1``, what the unclocked FMU gives after its ``doStep`` from ``t_k``),
    update the discrete states; then Step Mode and one ``doStep`` of the step size to ``t_(k+1)``.
    ``CosimError`` names the call, the time and the FMU's log if the FMU refuses one.
    """
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    from ..core.errors import CosimError
    from ..cosim.system import model_description

    md = model_description(fmu)
    variables = {v.name: v for v in md.modelVariables}
    names = list(experiment.inputs)
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
    log: List[str] = []
    unzipped = extract(str(fmu))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=Path(fmu).stem)
    n, h = experiment.n, experiment.step_size
    rows = np.zeros(n + 1, dtype=[("time", float)] + [(v.name, float) for v in outputs])
    out_vrs = [v.valueReference for v in outputs]
    in_vrs = [variables[name].valueReference for name in names]
    t, call = 0.0, "fmi3InstantiateCoSimulation"
    try:
        slave.instantiate(eventModeUsed=True, logMessage=lambda *args: log.append(str(args[-1])))
        call = "fmi3EnterInitializationMode"
        slave.enterInitializationMode(startTime=0.0, stopTime=n * h)
        call = "fmi3ExitInitializationMode"
        slave.exitInitializationMode()  # Event Mode at the start time
        rows[0] = (0.0, *slave.getFloat64(out_vrs))
        for k in range(n):
            t = k * h
            if k:
                call = "fmi3EnterEventMode"
                slave.enterEventMode()
            call = "fmi3SetFloat64"
            slave.setFloat64(in_vrs, [float(experiment.inputs[name][k]) for name in names])
            call = "fmi3SetClock"
            slave.setClock(list(clocks), [True] * len(clocks))
            call = "fmi3GetFloat64"
            rows[k + 1] = ((k + 1) * h, *slave.getFloat64(out_vrs))
            call = "fmi3UpdateDiscreteStates"
            slave.updateDiscreteStates()
            call = "fmi3EnterStepMode"
            slave.enterStepMode()
            call = "fmi3DoStep"
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        call = "fmi3Terminate"
        slave.terminate()
    except Exception as error:  # fmpy raises on a status above warning
        raise CosimError(f"fmpy: {Path(fmu).stem}: {call} failed at t = {t!r} s: "
                         f"{'; '.join(log) or error}", component=Path(fmu).stem, time=t) from None
    finally:
        try:
            slave.freeInstance()
        except Exception:  # noqa: BLE001 - freeing must not hide the original error
            pass
        import shutil

        shutil.rmtree(unzipped, ignore_errors=True)
    return rows


def run_importer(fmu: Path, experiment: Experiment, importer: str) -> np.ndarray:
    """The FMU's outputs in its default experiment under ``importer`` (row 0 after initialisation)."""
    if importer == "fmpy":
        from .isolation import run_fmu

        clocks = input_clocks(fmu)
        if clocks:
            return run_clocked(fmu, experiment, clocks)

        return run_fmu(fmu, {}, experiment.inputs, experiment.step_size)
    from ..cosim import libcosim

    return libcosim.replay(fmu, experiment.inputs, experiment.step_size, None, tool=importer)


def check_fmu(fmu: Path, importers: Sequence[str] = ("fmpy",)) -> List[ImporterRun]:
    """Run ``fmu``'s default experiment in every importer (fmpy first, always) and compare."""
    from ..cosim import libcosim

    unknown = [i for i in importers if i not in IMPORTERS]
    if unknown:
        raise SystemDefinitionError(f"importer(s) {unknown} must be some of {', '.join(IMPORTERS)}")
    experiment = default_experiment(Path(fmu))
    runs = []
    for importer in ["fmpy"] + [i for i in dict.fromkeys(importers) if i != "fmpy"]:
        reason = libcosim.unavailable(importer, fmu) if importer in libcosim.TOOLS else None
        if reason is None and importer != "fmpy" and input_clocks(Path(fmu)):
            reason = f"{importer} has no FMI 3.0 Event Mode, which a clocked FMU needs"
        if reason:
            runs.append(ImporterRun(importer, [], skipped=reason))
            continue
        got = run_importer(Path(fmu), experiment, importer)
        expected_end = float(experiment.result["time"][-1])
        short = None if len(got) == len(experiment.result) else (
            f"{len(got)} rows up to t = {float(got['time'][-1])!r} s, the result file {len(experiment.result)} rows "
            f"up to {expected_end!r} s")
        runs.append(ImporterRun(importer, band_rows(got, experiment.result), short=short))
    return runs


def validation_problems(fmu: Path) -> List[str]:
    """``fmpy.validation.validate_fmu`` of ``fmu``: its problems (none: a valid model description)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(fmu)))
