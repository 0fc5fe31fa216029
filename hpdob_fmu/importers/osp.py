"""Run the FMUs and the SSP systems through the OSP importers: libcosim (libcosimpy) and ecos (ecospy).

Two jobs, each for either tool (``tool="libcosim"`` or ``"ecos"``):

:func:`replay`
    Open loop: one FMU, recorded input sequences set before every step, every Real output read
    after it.
:func:`run_ssp`
    Closed loop: an SSP ``.ssd`` system for ``n_steps`` steps, every Real output of every component
    recorded at every communication point.

Both return rows in the convention of :class:`~hpdob_fmu.cosim.master.Master`: row 0 holds the
outputs after initialisation, row ``k + 1`` the outputs after the ``doStep`` from ``t_k``; columns
are ``time`` and ``<component>.<variable>`` (for :func:`replay`, the bare output names).  So for an
observer FMU fed ``q(k), qd(k), u(k-1)`` as input row ``k``, row ``k + 1`` is ``tau_hat(k)``.

Measured facts this module relies on (lab notes, libcosimpy 0.0.6 / libcosim 0.11.2, ecospy 0.7.2):

* Both tools are **Jacobi** masters: every FMU steps from ``t_k`` with the outputs of ``t_k``.
* libcosim: a value given to the override manipulator before the ``n``-th ``step()`` is set just
  before ``doStep(t_n)``.  Its time-series observer stores sample 0 after initialisation and
  sample ``m`` after ``doStep(t_{m-1})``; libcosimpy's ``time_series_real_samples`` drops one
  sample and the observer keeps only 10 000 samples unless given a buffer size, so
  :func:`_samples` calls the C function itself on a buffer of ``n_steps + 1``.
* libcosim's time is integer nanoseconds: ``t_n = n * step_ns / 1e9`` exactly, and the step it
  passes is ``t_{n+1} - t_n`` in double, off ``Ts`` by ~2e-16 t/Ts relative.  ecos accumulates
  ``t += h`` and passes ``h`` exactly.  An FMU that integrates over the passed step (the plant)
  therefore differs from a master with ``t = k h`` at the 1e-13 level; with a dyadic step
  (a power of two in seconds, a whole number of ns) all three agree bit for bit.
* libcosim crashes (SIGSEGV) on ``add_local_slave`` with a NULL slave (a missing FMU) and on
  ``from_ssp_file`` without a step size: both are checked first.  ecos ignores an ``fmi2Error``
  of ``doStep`` silently; a comparison of the outputs catches it.
* libcosim reads FMU sources from the ``.ssd``; ecos applies one *named* parameter set (the
  systems written by :mod:`.ssd_writer` name every set ``parameters``).  :func:`prepare_ssd`
  writes a temporary copy with other FMU sources, parameter values and step, for both tools.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from ..core.errors import CosimError, SystemDefinitionError
from ..core.formatting import seconds
from ..cosim.ssd_writer import PARAMETER_SET
from ..cosim.fmi_calls import ssp_type
from ..cosim.system import NAMESPACES, Value, model_description

TOOLS = ("libcosim", "ecos")
SSD_NS, SSV_NS, OSP_NS = NAMESPACES["ssd"], NAMESPACES["ssv"], NAMESPACES["osp"]


FMI_VERSIONS = {"libcosim": ("2",), "ecos": ("2", "3")}
"""The FMI versions each tool runs here: libcosim (libcosimpy 0.0.6) loads FMI 1.0 and 2.0 FMUs only;
ecos (ecospy 0.7.2) also loads FMI 3.0 Co-Simulation FMUs (it prints "Loading FMI version 3..." and a
line about ``fmi3GetVersion`` on stdout while it probes the binary; the results equal fmpy's)."""


def unavailable(tool: str, fmu: Optional[Path] = None) -> Optional[str]:
    """Why ``tool`` cannot run here (e.g. ``"ecospy: OSError: libtbb.so.12 ..."``), or cannot run
    ``fmu`` (an FMI version it does not load), or None."""
    _check_tool(tool)
    if fmu is not None:
        version = str(model_description(Path(fmu)).fmiVersion)
        if version.split(".")[0] not in FMI_VERSIONS[tool]:
            return f"{tool} runs FMI {', '.join(v + '.0' for v in FMI_VERSIONS[tool])} FMUs only, not FMI {version}"
    try:
        if tool == "libcosim":
            import libcosimpy.CosimExecution  # noqa: F401
        else:
            import ecospy  # noqa: F401  (loads libecosc, which needs libtbb12)
    except Exception as error:  # ImportError, or OSError from a missing shared library
        package = "libcosimpy" if tool == "libcosim" else "ecospy"
        return f"{package} cannot be imported: {type(error).__name__}: {error}"
    return None


def _check_tool(tool: str) -> None:
    if tool not in TOOLS:
        raise SystemDefinitionError(f"tool = {tool!r} must be one of {', '.join(TOOLS)}")


def step_ns(step_size: float) -> int:
    """``step_size`` in whole nanoseconds (libcosim's time unit); ``SystemDefinitionError`` otherwise."""
    ns = round(step_size * 1e9)
    if ns < 1 or not math.isclose(ns * 1e-9, step_size, rel_tol=1e-9, abs_tol=0.0):
        raise SystemDefinitionError(f"step size {step_size!r} s is not a whole number of nanoseconds (libcosim)")
    return int(ns)


def _real_outputs(fmu: Path):
    return [v for v in model_description(fmu).modelVariables if v.causality == "output" and ssp_type(v.type) == "Real"]


# -- (a) open-loop replay --------------------------------------------------------------------------------


def replay(
    fmu: Union[str, Path],
    inputs: Mapping[str, Sequence[float]],
    step_size: float,
    parameters: Optional[Mapping[str, Value]] = None,
    tool: str = "libcosim",
) -> np.ndarray:
    """Feed recorded input sequences to one FMU, one step per input row, and record its outputs.

    Parameters
    ----------
    fmu : str or Path
    inputs : mapping
        ``{input name: sequence}``, all of one length ``n``; row ``k`` is set before the
        ``doStep`` from ``t_k = k * step_size``.
    step_size : float
        Communication step in s (a whole number of ns for libcosim).
    parameters : mapping, optional
        Parameter (and input start) values, set before initialisation.
    tool : {"libcosim", "ecos"}

    Returns
    -------
    numpy.ndarray
        ``n + 1`` rows: ``time`` and every Real output; row 0 after initialisation, row ``k + 1``
        after the ``doStep`` from ``t_k``.

    Raises
    ------
    CosimError
        The tool failed (message names the tool, the FMU and the time).
    """
    _check_tool(tool)
    fmu = Path(fmu).resolve()
    names = [v.name for v in _real_outputs(fmu)]
    columns = {name: np.asarray(values, dtype=float) for name, values in inputs.items()}
    known = {v.name for v in model_description(fmu).modelVariables
             if v.causality == "input" and ssp_type(v.type) == "Real"}
    if not columns or not set(columns) <= known:
        raise SystemDefinitionError(f"{fmu.name}: inputs {sorted(columns)} must be some of its Real inputs "
                                    f"{sorted(known)}")
    lengths = {len(v) for v in columns.values()}
    if len(lengths) != 1:
        raise SystemDefinitionError(f"input sequences of {fmu.name} have different lengths {sorted(lengths)}")
    n = lengths.pop()
    run = _replay_libcosim if tool == "libcosim" else _replay_ecos
    times, values = run(fmu, columns, n, step_size, dict(parameters or {}), names)
    out = np.zeros(n + 1, dtype=[("time", float)] + [(name, float) for name in names])
    out["time"] = times
    for j, name in enumerate(names):
        out[name] = values[:, j]
    return out


def _replay_libcosim(fmu: Path, inputs, n: int, step_size: float, parameters, names):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    _quiet_libcosim()
    execution = CosimExecution.from_step_size(step_size=step_ns(step_size))
    slave = CosimLocalSlave(fmu_path=str(fmu), instance_name=fmu.stem)
    if not slave.ptr():  # add_local_slave would segfault
        raise CosimError(f"libcosim: cannot load {fmu}: {_libcosim_error()}", component=fmu.stem)
    index = execution.add_local_slave(slave)
    variables = {v.name.decode(): v for v in execution.slave_variables(index)}
    _libcosim_initial_values(execution, index, variables, parameters, fmu.stem)
    series = CosimObserver.create_time_series(buffer_size=n + 16)
    execution.add_observer(series)
    for name in names:
        series.start_time_series(index, value_reference=variables[name].reference, variable_type=CosimVariableType.REAL)
    override = CosimManipulator.create_override()
    execution.add_manipulator(override)
    input_vrs = [variables[name].reference for name in inputs]
    rows = np.column_stack(list(inputs.values()))
    try:
        for k in range(n):
            override.slave_real_values(index, input_vrs, [float(x) for x in rows[k]])
            if not execution.step():
                raise CosimError(f"libcosim: {fmu.stem}: doStep from t = {seconds(k * step_size)} failed: "
                                 f"{_libcosim_error()}", component=fmu.stem, time=k * step_size)
        return _collect(series, {name: (index, variables[name].reference) for name in names}, n)
    finally:
        del execution  # destroys the execution (fmi2Terminate, free) before its observers


def _replay_ecos(fmu: Path, inputs, n: int, step_size: float, parameters, names):
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    instance = fmu.stem
    types = {v.name: v.type for v in model_description(fmu).modelVariables}
    times = np.zeros(n + 1)
    values = np.zeros((n + 1, len(names)))
    rows = np.column_stack(list(inputs.values()))
    try:
        with EcosSimulationStructure() as structure:
            structure.add_model(instance, str(fmu))
            if parameters:
                structure.add_parameter_set(PARAMETER_SET, {
                    f"{instance}::{name}": _typed(types, name, value, fmu) for name, value in parameters.items()})
            with EcosSimulation(structure=structure, step_size=step_size) as sim:
                if not sim.init(parameter_set=PARAMETER_SET if parameters else None):
                    raise CosimError(f"ecos: {instance}: initialisation failed: {EcosLib.get_last_error()}",
                                     component=instance, time=0.0)
                get = [f"{instance}::{name}" for name in names]
                values[0] = [sim.get_real(g) for g in get]
                for k in range(n):
                    for name, x in zip(inputs, rows[k]):
                        sim.set_real(f"{instance}::{name}", float(x))
                    times[k + 1] = sim.step()
                    values[k + 1] = [sim.get_real(g) for g in get]
                sim.terminate()
    except CosimError:
        raise
    except Exception as error:  # ecospy raises bare Exception with the library's message
        raise CosimError(f"ecos: {instance}: {error}", component=instance) from None
    return times, values


# -- (b) SSP closed loop -----------------------------------------------------------------------------------


def prepare_ssd(
    ssd: Union[str, Path],
    dest: Union[str, Path],
    fmu_dir: Optional[Union[str, Path]] = None,
    start_values: Optional[Mapping[str, Value]] = None,
    step_size: Optional[float] = None,
) -> Path:
    """Write a copy of the ``.ssd`` as ``dest/SystemStructure.ssd`` for libcosim and ecos.

    The folder ``dest`` is then an unzipped SSP package: ecos opens only such folders and ``.ssp``
    archives, libcosim also the file.

    FMU sources are rewritten relative to ``dest`` (to the same file names in ``fmu_dir`` when
    given), each ``"<component>.<variable>": value`` of ``start_values`` is written into the
    component's first parameter set (added if missing, typed from the FMU), and ``step_size``
    replaces the OSP ``baseStepSize``.  The ``ssd:``/``ssv:``/``osp:`` prefixes are kept: libcosim
    matches them literally.
    """
    from lxml import etree

    ssd = Path(ssd).resolve()
    if ssd.suffix != ".ssd" or not ssd.is_file():
        raise SystemDefinitionError(f"{str(ssd)!r}: expected an existing .ssd file")
    dest = Path(dest)
    tree = etree.parse(str(ssd))
    components = {}
    for element in tree.getroot().iter(f"{{{SSD_NS}}}Component"):
        source = Path(fmu_dir) / Path(element.get("source")).name if fmu_dir else ssd.parent / element.get("source")
        source = source.resolve()
        element.set("source", Path(_relative(source, dest)).as_posix())
        components[element.get("name")] = (element, source)
    for key, value in (start_values or {}).items():
        component, _, variable = key.partition(".")
        if component not in components or not variable:
            raise SystemDefinitionError(f"start value {key!r}: no component {component!r} in {ssd.name} "
                                        f"(components: {', '.join(components)})")
        element, source = components[component]
        types = {v.name: v.type for v in model_description(source).modelVariables}
        _set_parameter(element, variable, _typed(types, variable, value, source))
    if step_size is not None:
        for algorithm in tree.getroot().iter(f"{{{OSP_NS}}}FixedStepAlgorithm"):
            algorithm.set("baseStepSize", repr(float(step_size)))
    target = dest / "SystemStructure.ssd"
    tree.write(str(target), xml_declaration=True, encoding="UTF-8")
    return target


def _relative(path: Path, start: Path) -> str:
    return os.path.relpath(path, Path(start).resolve())


def _typed(types: Mapping[str, str], name: str, value: Value, fmu: Path) -> Value:
    if name not in types:
        raise SystemDefinitionError(f"{fmu.name} has no variable {name!r}")
    kind = ssp_type(types[name])  # FMI 3.0 Float64 -> Real, Int32 -> Integer
    converters = {"Real": float, "Integer": int, "Boolean": bool}
    if kind not in converters:
        raise SystemDefinitionError(f"{fmu.name}: {name} has type {kind}; only Real, Integer, Boolean can be set")
    return converters[kind](value)


def _set_parameter(component, name: str, value: Value) -> None:
    from lxml import etree

    kind = "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"
    text = str(value).lower() if isinstance(value, bool) else repr(value)
    parameters = component.find(f".//{{{SSV_NS}}}ParameterSet/{{{SSV_NS}}}Parameters")
    if parameters is None:
        bindings = component.find(f"{{{SSD_NS}}}ParameterBindings")
        if bindings is None:
            bindings = etree.SubElement(component, f"{{{SSD_NS}}}ParameterBindings")
        values = etree.SubElement(etree.SubElement(bindings, f"{{{SSD_NS}}}ParameterBinding"),
                                  f"{{{SSD_NS}}}ParameterValues")
        parameter_set = etree.SubElement(values, f"{{{SSV_NS}}}ParameterSet", version="1.0", name=PARAMETER_SET)
        parameters = etree.SubElement(parameter_set, f"{{{SSV_NS}}}Parameters")
    for parameter in parameters.findall(f"{{{SSV_NS}}}Parameter"):
        if parameter.get("name") == name:
            parameters.remove(parameter)
    parameter = etree.SubElement(parameters, f"{{{SSV_NS}}}Parameter", name=name)
    etree.SubElement(parameter, f"{{{SSV_NS}}}{kind}", value=text)


def run_ssp(
    ssd: Union[str, Path],
    n_steps: int,
    fmu_dir: Optional[Union[str, Path]] = None,
    start_values: Optional[Mapping[str, Value]] = None,
    step_size: Optional[float] = None,
    tool: str = "libcosim",
) -> np.ndarray:
    """Run an SSP system for ``n_steps`` steps and record every Real output at every point.

    Parameters
    ----------
    ssd : str or Path
        The system's ``.ssd`` file (as written by :mod:`.ssd_writer`).
    n_steps : int
    fmu_dir : str or Path, optional
        Take each FMU from this folder (by file name) instead of the file's ``source``.
    start_values : mapping, optional
        ``{"<component>.<variable>": value}`` overriding the system's parameter values.
    step_size : float, optional
        Communication step in s; default: the file's ``osp:FixedStepAlgorithm/@baseStepSize``.
    tool : {"libcosim", "ecos"}

    Returns
    -------
    numpy.ndarray
        ``n_steps + 1`` rows (row 0 after initialisation), columns ``time`` and
        ``<component>.<variable>`` for the components in file order, outputs in model-description
        order.

    Raises
    ------
    CosimError
        The tool failed to load or run the system.
    """
    from ..cosim.system import read_ssd

    _check_tool(tool)
    if not isinstance(n_steps, int) or n_steps < 1:
        raise SystemDefinitionError(f"n_steps = {n_steps!r} must be an integer >= 1")
    system = read_ssd(ssd, fmu_dir=fmu_dir)  # checks the file and finds the FMUs and the step
    h = system.step_size if step_size is None else float(step_size)
    outputs = {c.name: [v.name for v in _real_outputs(c.fmu)] for c in system.components}
    with tempfile.TemporaryDirectory(prefix=f"hpdob-{tool}-") as tmp:
        prepared = prepare_ssd(ssd, tmp, fmu_dir=fmu_dir, start_values=start_values, step_size=step_size)
        run = _run_libcosim if tool == "libcosim" else _run_ecos
        times, columns = run(prepared, n_steps, h, outputs, Path(ssd).name)
    out = np.zeros(n_steps + 1, dtype=[("time", float)] + [(c, float) for c in columns])
    out["time"] = times
    for c, values in columns.items():
        out[c] = values
    return out


def _run_libcosim(ssd: Path, n_steps: int, h: float, outputs: Mapping[str, Sequence[str]], label: str):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    _quiet_libcosim()
    ns = step_ns(h)
    try:  # always with step_size: without it and without the OSP annotation libcosim segfaults
        execution = CosimExecution.from_ssp_file(str(ssd.parent), step_size=ns)
    except AssertionError:
        raise CosimError(f"libcosim: cannot load {label}: {_libcosim_error()}") from None
    try:
        slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
        series = CosimObserver.create_time_series(buffer_size=n_steps + 16)
        execution.add_observer(series)
        where = {}
        for component, names in outputs.items():
            variables = {v.name.decode(): v.reference for v in execution.slave_variables(slaves[component])}
            for name in names:
                where[f"{component}.{name}"] = (slaves[component], variables[name])
                series.start_time_series(slaves[component], value_reference=variables[name],
                                         variable_type=CosimVariableType.REAL)
        if not execution.step(n_steps):
            t = execution.status().current_time * 1e-9
            message = _libcosim_error()
            failed = re.search(r"error: ([^:]+):", message)
            raise CosimError(f"libcosim: {label}: a step failed, simulation time now {t!r} s: {message}",
                             component=failed.group(1).strip() if failed else None, time=t)
        times, values = _collect(series, where, n_steps)
        return times, {c: values[:, j] for j, c in enumerate(where)}
    finally:
        del execution


def _run_ecos(ssd: Path, n_steps: int, h: float, outputs: Mapping[str, Sequence[str]], label: str):
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("warn")
    names = [f"{c}.{o}" for c, outs in outputs.items() for o in outs]
    get = [name.replace(".", "::", 1) for name in names]
    times = np.zeros(n_steps + 1)
    values = np.zeros((n_steps + 1, len(names)))
    try:
        with EcosSimulation(ssp_path=str(ssd.parent), step_size=h) as sim:
            if not sim.init(parameter_set=PARAMETER_SET):
                raise CosimError(f"ecos: {label}: initialisation failed: {EcosLib.get_last_error()}", time=0.0)
            values[0] = [sim.get_real(g) for g in get]
            for k in range(n_steps):
                times[k + 1] = sim.step()
                values[k + 1] = [sim.get_real(g) for g in get]
            sim.terminate()
    except CosimError:
        raise
    except Exception as error:  # ecospy raises bare Exception with the library's message
        raise CosimError(f"ecos: {label}: {error}") from None
    return times, {c: values[:, j] for j, c in enumerate(names)}


# -- libcosim plumbing ------------------------------------------------------------------------------------


def _quiet_libcosim() -> None:
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)  # without it FMILIB prints debug lines


def _libcosim_error() -> str:
    from libcosimpy._internal import get_last_error_message

    return get_last_error_message() or "no message"


def _libcosim_initial_values(execution, index: int, variables, values: Mapping[str, Value], name: str) -> None:
    """Parameters before initialisation: ``real/integer/boolean_initial_value``."""
    from libcosimpy.CosimEnums import CosimVariableType

    setters = {CosimVariableType.REAL.value: (execution.real_initial_value, float),
               CosimVariableType.INTEGER.value: (execution.integer_initial_value, int),
               CosimVariableType.BOOLEAN.value: (execution.boolean_initial_value, bool)}
    for variable, value in values.items():
        if variable not in variables or variables[variable].type not in setters:
            raise SystemDefinitionError(f"libcosim: {name} has no Real, Integer or Boolean variable {variable!r}")
        setter, convert = setters[variables[variable].type]
        if not setter(index, variables[variable].reference, convert(value)):
            raise CosimError(f"libcosim: {name}: cannot set {variable} = {value!r}: {_libcosim_error()}",
                             component=name)


def step_sizes(tool: str, times: Sequence[float], step_size: float) -> List[float]:
    """The step sizes ``tool`` passed to the FMUs at the recorded communication points ``times``.

    libcosim passes the difference of its (integer-nanosecond, hence exact) times; ecos adds
    ``step_size`` to its time and passes ``step_size`` (libcosim.md, measured).  With these and
    ``times``, :meth:`~hpdob_fmu.cosim.master.Master.run` (``timing=``) repeats the tool's doSteps.
    """
    if tool == "ecos":
        return [float(step_size)] * (len(times) - 1)
    return [float(b) - float(a) for a, b in zip(times[:-1], times[1:])]


def _samples(series, index: int, reference: int, n: int):
    """Every sample of one Real variable: ``(times in s, values)``, ``n`` of them from step 0.

    Calls ``cosim_observer_slave_get_real_samples`` through a fresh function object: libcosimpy's
    wrapper drops one sample and rewrites the ``argtypes`` of the cached one.
    """
    from ctypes import c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy._internal import libcosimc

    function = libcosimc()["cosim_observer_slave_get_real_samples"]
    function.restype = c_int64
    values, steps, times = (c_double * n)(), (c_int64 * n)(), (c_int64 * n)()
    got = function(series.ptr(), c_int(index), c_uint32(reference), c_int64(0), c_size_t(n), values, steps, times)
    if got != n or list(steps[:n]) != list(range(n)):
        raise CosimError(f"libcosim: the time-series observer returned {got} samples, expected {n} (steps 0..{n - 1})")
    return np.array(times[:n], dtype=np.int64) / 1e9, np.array(values[:n])


def _collect(series, where: Mapping[str, tuple], n_steps: int):
    times = None
    values = np.zeros((n_steps + 1, len(where)))
    for j, (index, reference) in enumerate(where.values()):
        t, values[:, j] = _samples(series, index, reference, n_steps + 1)
        times = t if times is None else times
    return times, values
