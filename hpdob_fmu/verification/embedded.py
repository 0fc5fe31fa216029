"""``hpdob-fmu check``: does this copy of an FMU still do what its embedded references say?

For one FMU: read its embedded references (:func:`hpdob_fmu.fmus.embedded_results.read_references`),
validate its model description (:func:`fmpy.validation.validate_fmu`), run its default experiment
(``DefaultExperiment``: ``n = (stopTime - startTime) / stepSize`` steps, start values, input row
``k`` set before the ``doStep`` from ``t_k``) in each importer, and compare every output the
result file names with it under the FMI cross-check band (:func:`hpdob_fmu.testing.band_rows`).

Importers (:data:`IMPORTERS`): ``fmpy`` (always; ``FMU2Slave``/``FMU3Slave`` through
:func:`hpdob_fmu.verification.isolation.run_fmu`, which activates a clocked FMI 3.0 FMU's input
clock at every sample in Event Mode), and on request
``libcosim`` (FMI 2.0) and ``ecos`` (FMI 2.0 and 3.0 Co-Simulation without event mode) through
:func:`hpdob_fmu.importers.osp.replay`.  An importer that cannot run here, or cannot load the
FMU (its FMI version, or Event Mode for a clocked FMU), is reported as skipped, not as a failure.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence

import numpy as np

from ..core.errors import SystemDefinitionError
from ..core.formatting import seconds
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
    from ..fmus.embedded_results import read_references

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


def _clocked(fmu: Path) -> bool:
    """Whether ``fmu`` has an input clock (the clocked FMI 3.0 flavour)."""
    from ..cosim.clocks import input_clocks
    from ..cosim.system import model_description

    return bool(input_clocks(model_description(fmu)))


def run_importer(fmu: Path, experiment: Experiment, importer: str) -> np.ndarray:
    """The FMU's outputs in its default experiment under ``importer`` (row 0 after initialisation)."""
    if importer == "fmpy":
        from .isolation import run_fmu

        return run_fmu(fmu, {}, experiment.inputs, experiment.step_size)
    from ..importers import osp

    return osp.replay(fmu, experiment.inputs, experiment.step_size, None, tool=importer)


def check_fmu(fmu: Path, importers: Sequence[str] = ("fmpy",)) -> List[ImporterRun]:
    """Run ``fmu``'s default experiment in every importer (fmpy first, always) and compare."""
    from ..importers import osp

    unknown = [i for i in importers if i not in IMPORTERS]
    if unknown:
        raise SystemDefinitionError(f"importer(s) {unknown} must be some of {', '.join(IMPORTERS)}")
    experiment = default_experiment(Path(fmu))
    runs = []
    for importer in ["fmpy"] + [i for i in dict.fromkeys(importers) if i != "fmpy"]:
        reason = osp.unavailable(importer, fmu) if importer in osp.TOOLS else None
        if reason is None and importer != "fmpy" and _clocked(Path(fmu)):
            reason = f"{importer} has no FMI 3.0 Event Mode, which a clocked FMU needs"
        if reason:
            runs.append(ImporterRun(importer, [], skipped=reason))
            continue
        got = run_importer(Path(fmu), experiment, importer)
        expected_end = float(experiment.result["time"][-1])
        short = None if len(got) == len(experiment.result) else (
            f"{len(got)} rows up to t = {seconds(got['time'][-1])}, the result file {len(experiment.result)} rows "
            f"up to {seconds(expected_end)}")
        runs.append(ImporterRun(importer, band_rows(got, experiment.result), short=short))
    return runs


def validation_problems(fmu: Path) -> List[str]:
    """``fmpy.validation.validate_fmu`` of ``fmu``: its problems (none: a valid model description)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(fmu)))
