"""The sweep file: a TOML document naming a system, the stop time and the axes, checked on reading.

Format (every key but ``system``, ``stop_time`` and one axis is optional)::

    system = "hpdob2_g0.15"        # a configuration key (hpdob_fmu.loop.configurations), or
                                   # an .ssd/.ssp file, relative to the sweep file
    stop_time = 8.0                # s, a whole number of the system's steps
    schedule = "gauss-seidel"      # or "jacobi"
    samples = 4                    # random draws per grid point (needs [[random]] axes)
    seed = 1                       # of the random draws

    [[axis]]                       # grid axes: every combination of their values is a cell
    parameters = ["observer.g_p", "observer.g_o"]   # one axis may set several parameters
    linspace = [0.05, 0.5, 10]     # or values = [...], or logspace = [start, stop, n]

    [[axis]]
    name = "Jn/J"                  # a linked axis: each parameter = value * the cell's plant.J
    parameters = ["observer.Jn", "controller.Jn"]
    times = "plant.J"
    values = [1.0, 3.0, 4.5, 6.0]

    [[random]]                     # random axes: `samples` seeded draws, the same for every grid point
    parameter = "plant.b"
    uniform = [0.03, 0.06]         # or integers = [low, high] (both included), e.g. for plant.seed

``parameter = "c.p"`` is short for ``parameters = ["c.p"]``; an axis is named by ``name``, else by
its first parameter.  :func:`load` refuses, before anything runs, an unknown key, component or
parameter, an empty axis, a stop time that is not a whole number of steps, and an axis value or
range end outside its parameter's bound (:mod:`hpdob_fmu.core.parameters`); every message starts
with the file and names the axis.  A linked axis (``times``) may scale by a parameter that another
axis sets directly (``plant.J`` drawn at random, ``Jn/J`` then fixes the ratio); the products are
checked when the cells are expanded (:func:`hpdob_fmu.sweep.cells.expand`), also before any run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Union

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from ..core import fmu_variables
from ..core.errors import ParameterError, SystemDefinitionError, UsageError
from ..core.fmu_records import parameter_values

Value = Union[float, int, bool]

TOP_KEYS = ("system", "stop_time", "schedule", "samples", "seed", "axis", "random")
AXIS_KEYS = ("name", "parameter", "parameters", "times", "values", "linspace", "logspace")
RANDOM_KEYS = ("name", "parameter", "parameters", "times", "uniform", "integers")
FIXED = ("Ts",)
"""Parameters no axis may set: a discrete FMU's ``Ts`` is the system's step."""


class SweepError(UsageError):
    """A sweep file that cannot run: the message starts with the file and names the axis."""


@dataclass(frozen=True)
class Axis:
    """One axis: its values set every parameter in ``parameters`` (times the cell's ``times``)."""

    name: str
    parameters: Tuple[str, ...]
    values: Tuple[Value, ...] = ()
    times: Optional[str] = None
    uniform: Optional[Tuple[float, float]] = None  # random axes: a uniform draw in [low, high)
    integers: Optional[Tuple[int, int]] = None  # random axes: an integer draw in [low, high]

    @property
    def is_random(self) -> bool:
        """Whether the axis is drawn (``[[random]]``) rather than listed (``[[axis]]``)."""
        return self.uniform is not None or self.integers is not None


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file.

    ``components`` maps each component to its FMU name, ``base`` holds the value of every
    parameter of every component (``"component.parameter"``: the system's binding, else the
    FMU's start value) before the axes apply.
    """

    source: Path
    system: str  # the configuration key or the system file, as written
    system_file: Optional[Path]  # None for a configuration key
    step_size: float
    stop_time: float
    schedule: str
    axes: Tuple[Axis, ...]
    random: Tuple[Axis, ...]
    samples: int
    seed: int
    components: Mapping[str, str]
    base: Mapping[str, Value]

    @property
    def swept(self) -> Tuple[str, ...]:
        """Every parameter that some axis sets, in axis order."""
        return tuple(p for axis in self.axes + self.random for p in axis.parameters)

    @property
    def n_steps(self) -> int:
        """Macro steps of one cell."""
        return int(round(self.stop_time / self.step_size))


def load(path: Union[str, Path]) -> SweepSpec:
    """Read and check the sweep file ``path`` (:class:`SweepError` on the first problem)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise SweepError(f"{path}: cannot read the sweep file: {error.strerror or error}") from None
    except tomllib.TOMLDecodeError as error:
        raise SweepError(f"{path}: not valid TOML: {error}") from None
    return parse(data, path)


def parse(data: Mapping[str, Any], source: Path) -> SweepSpec:
    """Check the parsed TOML ``data`` of the sweep file ``source`` (see the module docstring)."""
    where = str(source)
    _known_keys(data, TOP_KEYS, where)
    for key in ("system", "stop_time"):
        if key not in data:
            raise SweepError(f"{where}: missing {key!r}")
    system = data["system"]
    if not isinstance(system, str) or not system:
        raise SweepError(f"{where}: system = {system!r} must be a configuration key or an .ssd/.ssp file")
    system_file, components, bindings, step_size = _system_parts(system, source)
    base = {f"{c}.{name}": value for c, fmu in components.items()
            for name, value in parameter_values(fmu, bindings.get(c, {})).items()}
    stop_time = _stop_time(data["stop_time"], step_size, where)
    from ..core.schedules import SCHEDULES

    schedule = data.get("schedule", "gauss-seidel")
    if schedule not in SCHEDULES:
        raise SweepError(f"{where}: schedule = {schedule!r} must be one of {', '.join(SCHEDULES)}")
    axes = tuple(_axis(entry, i, where, components, base, random=False) for i, entry in
                 enumerate(_tables(data.get("axis", []), "axis", where)))
    random = tuple(_axis(entry, i, where, components, base, random=True) for i, entry in
                   enumerate(_tables(data.get("random", []), "random", where)))
    if not axes and not random:
        raise SweepError(f"{where}: no axis: give at least one [[axis]] (or [[random]]) table")
    samples = _count(data.get("samples", 1 if random else 0), "samples", where, low=0)
    if random and samples < 1:
        raise SweepError(f"{where}: samples = {samples!r} must be >= 1 with [[random]] axes")
    if samples and not random:
        raise SweepError(f"{where}: samples = {samples!r} needs at least one [[random]] axis")
    seed = _count(data.get("seed", 0), "seed", where, low=0)
    _distinct(axes + random, where, base)
    return SweepSpec(source=source, system=system, system_file=system_file, step_size=step_size,
                     stop_time=stop_time, schedule=schedule, axes=axes, random=random, samples=samples, seed=seed,
                     components=dict(components), base=base)


def _known_keys(table: Mapping[str, Any], allowed: Tuple[str, ...], where: str) -> None:
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise SweepError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} (allowed: {', '.join(allowed)})")


def _tables(entries: Any, key: str, where: str) -> list:
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise SweepError(f"{where}: {key} must be an array of tables ([[{key}]])")
    return entries


def _count(value: Any, key: str, where: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SweepError(f"{where}: {key} = {value!r} must be an integer >= {low}")
    return value


def _system_parts(system: str, source: Path):
    """``(system file or None, {component: FMU}, {component: bindings}, step)`` of ``system``."""
    from ..loop.configurations import BY_KEY, TS

    if system in BY_KEY:
        configuration = BY_KEY[system]
        return None, dict(configuration.components()), configuration.parameters(), TS
    path = (source.parent / system).resolve()
    if path.suffix not in (".ssd", ".ssp"):
        raise SweepError(f"{source}: system = {system!r} is neither a configuration ({', '.join(BY_KEY)}) "
                         "nor an .ssd/.ssp file")
    from ..cosim.system import read_ssd

    try:
        parsed = read_ssd(path)
    except SystemDefinitionError as error:
        raise SweepError(f"{source}: system = {system!r}: {error}") from None
    components = {}
    for c in parsed.components:
        if c.fmu.stem not in fmu_variables.FMUS:
            raise SweepError(f"{source}: component {c.name!r} uses {c.fmu.name}, not one of this package's FMUs "
                             f"({', '.join(fmu_variables.FMU_NAMES)})")
        components[c.name] = c.fmu.stem
    return path, components, {c.name: dict(c.parameters) for c in parsed.components}, parsed.step_size


def _stop_time(value: Any, step: float, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise SweepError(f"{where}: stop_time = {value!r} must be a positive number of seconds")
    n = round(value / step)
    if n < 1 or not math.isclose(n * step, value, rel_tol=1e-9, abs_tol=1e-12 * step):
        raise SweepError(f"{where}: stop_time = {value!r} s is not a whole number of steps of {step!r} s "
                         f"(e.g. {max(n, 1) * step!r})")
    return float(value)


def parameter_variable(name: str, components: Mapping[str, str], where: str):
    """The declaration of ``"component.parameter"`` (:class:`SweepError` naming what exists otherwise)."""
    component, _, parameter = name.partition(".")
    if component not in components:
        raise SweepError(f"{where}: unknown component {component!r} in {name!r} (components: "
                         f"{', '.join(components)})")
    fmu = components[component]
    names = [v.name for v in fmu_variables.FMUS[fmu].variables if v.causality == "parameter"]
    if parameter not in names:
        raise SweepError(f"{where}: {component} ({fmu}) has no parameter {parameter!r} in {name!r} "
                         f"(parameters: {', '.join(names)})")
    if parameter in FIXED:
        raise SweepError(f"{where}: {name} cannot be swept: it is the system's step")
    return fmu_variables.variable(fmu, parameter)


def check_value(name: str, value: Any, components: Mapping[str, str], where: str) -> Value:
    """``value`` checked (and converted) for ``"component.parameter"`` against its declared bound."""
    variable = parameter_variable(name, components, where)
    try:
        return fmu_variables.check_parameter(variable, value)
    except ParameterError as error:
        raise SweepError(f"{where}: {name.partition('.')[0]}.{error}") from None


def _axis(entry: Mapping[str, Any], index: int, where: str, components: Mapping[str, str],
          base: Mapping[str, Value], random: bool) -> Axis:
    kind = "random" if random else "axis"
    _known_keys(entry, RANDOM_KEYS if random else AXIS_KEYS, f"{where}: [[{kind}]] number {index + 1}")
    if ("parameter" in entry) == ("parameters" in entry):
        raise SweepError(f"{where}: [[{kind}]] number {index + 1}: give either parameter or parameters")
    parameters = [entry["parameter"]] if "parameter" in entry else entry["parameters"]
    if not isinstance(parameters, list) or not parameters or not all(isinstance(p, str) for p in parameters):
        raise SweepError(f"{where}: [[{kind}]] number {index + 1}: parameters = {parameters!r} must be a "
                         "non-empty list of 'component.parameter' names")
    name = entry.get("name", parameters[0])
    if not isinstance(name, str) or not name:
        raise SweepError(f"{where}: [[{kind}]] number {index + 1}: name = {name!r} must be a non-empty string")
    at = f"{where}: axis {name!r}"
    for p in parameters:
        parameter_variable(p, components, at)
    times = entry.get("times")
    if times is not None:
        if not isinstance(times, str):
            raise SweepError(f"{at}: times = {times!r} must be a 'component.parameter' name")
        if parameter_variable(times, components, f"{at}: times").type != "Real":
            raise SweepError(f"{at}: times = {times!r} must be a Real parameter")
        if any(parameter_variable(p, components, at).type != "Real" for p in parameters):
            raise SweepError(f"{at}: times needs Real parameters, got {parameters}")
    axis = Axis(name, tuple(parameters), times=times)
    if random:
        return _random_axis(entry, axis, at, components, base)
    sources = [k for k in ("values", "linspace", "logspace") if k in entry]
    if len(sources) != 1:
        raise SweepError(f"{at}: give exactly one of values, linspace, logspace (got {sources or 'none'})")
    values = _values(sources[0], entry[sources[0]], at)
    if not values:
        raise SweepError(f"{at}: {sources[0]} gives no value: the grid would be empty")
    if times is None:  # the values themselves are the parameter values: check them now
        for p in parameters:
            checked = [check_value(p, v, components, at) for v in values]
        values = checked
    else:  # factors of the parameter `times`: the products are checked per cell
        bad = [v for v in values if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)]
        if bad:
            raise SweepError(f"{at}: {sources[0]} value {bad[0]!r} is not a finite number")
        values = [float(v) for v in values]
    return Axis(name, tuple(parameters), tuple(values), times)


def _values(kind: str, spec: Any, at: str) -> list:
    if kind == "values":
        if not isinstance(spec, list):
            raise SweepError(f"{at}: values = {spec!r} must be a list")
        return list(spec)
    if (not isinstance(spec, list) or len(spec) != 3 or isinstance(spec[2], bool) or not isinstance(spec[2], int)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in spec[:2])):
        raise SweepError(f"{at}: {kind} = {spec!r} must be [start, stop, count]")
    start, stop, count = spec
    if count < 0:
        raise SweepError(f"{at}: {kind} count = {count!r} must be >= 1")
    import numpy as np

    if kind == "logspace":
        if not (start > 0 and stop > 0):
            raise SweepError(f"{at}: logspace = {spec!r} needs start > 0 and stop > 0")
        return [float(x) for x in np.geomspace(start, stop, count)]
    return [float(x) for x in np.linspace(start, stop, count)]


def _random_axis(entry: Mapping[str, Any], axis: Axis, at: str, components: Mapping[str, str],
                 base: Mapping[str, Value]) -> Axis:
    sources = [k for k in ("uniform", "integers") if k in entry]
    if len(sources) != 1:
        raise SweepError(f"{at}: give exactly one of uniform, integers (got {sources or 'none'})")
    kind, span = sources[0], entry[sources[0]]
    number = int if kind == "integers" else (int, float)
    if (not isinstance(span, list) or len(span) != 2 or any(isinstance(x, bool) or not isinstance(x, number)
                                                             for x in span) or not span[0] <= span[1]):
        raise SweepError(f"{at}: {kind} = {span!r} must be [low, high] with low <= high")
    if axis.times is None:
        for p in axis.parameters:
            for end in span:
                check_value(p, end, components, at)
    if kind == "integers":
        return Axis(axis.name, axis.parameters, times=axis.times, integers=(int(span[0]), int(span[1])))
    return Axis(axis.name, axis.parameters, times=axis.times, uniform=(float(span[0]), float(span[1])))


def _distinct(axes: Tuple[Axis, ...], where: str, base: Mapping[str, Value]) -> None:
    seen: Dict[str, str] = {}
    names = set()
    for axis in axes:
        if axis.name in names:
            raise SweepError(f"{where}: two axes are named {axis.name!r}")
        if axis.name in base and axis.name not in axis.parameters:
            raise SweepError(f"{where}: axis {axis.name!r}: its name is a parameter it does not set")
        names.add(axis.name)
        for p in axis.parameters:
            if p in seen:
                raise SweepError(f"{where}: {p} is set by two axes, {seen[p]!r} and {axis.name!r}")
            seen[p] = axis.name
    linked = {p: axis.name for axis in axes if axis.times is not None for p in axis.parameters}
    for axis in axes:
        if axis.times in linked:
            raise SweepError(f"{where}: axis {axis.name!r}: times = {axis.times!r} is itself set by the linked "
                             f"axis {linked[axis.times]!r}; scale by a parameter that is fixed or set directly")
