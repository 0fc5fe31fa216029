"""Co-simulation checks for users' own tests: run a closed loop, run it in the monolithic loop, compare.

The pytest plugin (:mod:`hpdob_fmu.pytest_plugin`) binds these functions to fixtures; they also
work without pytest.  A *system* is one of

* a configuration key of :mod:`hpdob_fmu.loop.configurations` (``"hpdob2_g0.15"``) or a
  :class:`~hpdob_fmu.loop.configurations.Configuration`;
* the path of an SSP ``.ssd`` file or ``.ssp`` package wired as docs/design.md section 4 (a
  ``ServoPlant``, a ``PDController`` and at most one observer, any component names).

``start_values`` maps ``"<component>.<variable>"`` to a value, as ``hpdob-fmu simulate
--start-values`` does.  :func:`cosimulate` runs the fmpy master; :func:`monolithic` the monolithic
loop of the same parameter values (:func:`hpdob_fmu.loop.monolithic.simulate`), with the master's
column names, so :func:`assert_matches` can compare them bit for bit (``rtol = atol = 0``) or
within a stated tolerance.  :func:`assert_within_band` compares with a recorded result under the
FMI cross-check band (:func:`fmpy.util.validate_signal`, which :func:`fmpy.util.validate_result`
applies to every signal).  Every assertion names the column, the time and the deviation.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Dict, List, Mapping, NamedTuple, Optional, Sequence, Union

import numpy as np
from fmpy.util import read_csv, validate_signal

from .core.errors import SystemDefinitionError
from .core.formatting import distinct, seconds
from .core.fmu_variables import OBSERVER_ORDERS
from .cosim.master import Master
from .cosim.results import read_result as read_file
from .cosim.ssd_writer import ssd_text
from .cosim.system import model_description, read_ssd
from .loop import configurations as cfg
from .loop.monolithic import MASTER_COLUMNS, in_master_columns, simulate

SystemLike = Union[str, Path, object]  # a configuration key, an .ssd/.ssp path, or a Configuration
ROLE_OF_FMU = dict({"ServoPlant": "plant", "PDController": "controller"}, **{n: "observer" for n in OBSERVER_ORDERS})


def _seconds(t: Optional[float]) -> str:
    """A time in a message, or ``-`` where there is none."""
    return "-" if t is None else seconds(t)


def load_system(system: SystemLike, fmu_dir: Optional[Union[str, Path]] = None):
    """A :class:`~hpdob_fmu.cosim.system.System` from a configuration (key or object) or an SSP file;
    ``fmu_dir``: the folder of the five FMUs (required for a configuration)."""
    if isinstance(system, cfg.Configuration) or (isinstance(system, str) and system in cfg.BY_KEY):
        configuration = cfg.BY_KEY[system] if isinstance(system, str) else system
        if fmu_dir is None:
            raise SystemDefinitionError(f"configuration {configuration.key!r}: give fmu_dir, the folder of the FMUs")
        with tempfile.TemporaryDirectory(prefix="hpdob_fmu_system_") as tmp:
            path = Path(tmp) / f"{configuration.key}.ssd"
            path.write_text(ssd_text(configuration, "."))
            return read_ssd(path, fmu_dir=fmu_dir)
    path = Path(system)
    if path.suffix not in (".ssd", ".ssp"):
        known = ", ".join(cfg.BY_KEY)
        raise SystemDefinitionError(f"system {str(system)!r} must be a configuration key ({known}) or an .ssd/.ssp file")
    return read_ssd(path, fmu_dir=fmu_dir)


def cosimulate(system: SystemLike, fmu_dir: Optional[Union[str, Path]] = None,
               start_values: Optional[Mapping[str, object]] = None, schedule: str = "gauss-seidel",
               stop_time: Optional[float] = None) -> np.ndarray:
    """The fmpy master's result of ``system`` (every output, every communication point)."""
    loaded = load_system(system, fmu_dir)
    return Master(loaded, schedule=schedule, start_values=start_values).run(stop_time=stop_time)


def _roles(system) -> Dict[str, str]:
    """``{role: component name}`` from the FMUs' model names; refuses a system not wired as ours."""
    roles: Dict[str, str] = {}
    observer_fmu = None
    for component in system.components:
        model = model_description(component.fmu).modelName
        role = ROLE_OF_FMU.get(model)
        if role is None or role in roles:
            raise SystemDefinitionError(f"system {system.name!r}: component {component.name!r} ({model}) has no "
                                        "monolithic loop: it needs one ServoPlant, one PDController and at most "
                                        f"one of {', '.join(OBSERVER_ORDERS)}")
        roles[role] = component.name
        observer_fmu = model if role == "observer" else observer_fmu
    if set(roles) < {"plant", "controller"}:
        raise SystemDefinitionError(f"system {system.name!r} needs a ServoPlant and a PDController, has {sorted(roles)}")
    wiring = cfg.Configuration("wiring", "", observer_order=OBSERVER_ORDERS.get(observer_fmu)).connections()
    expected = {((roles[a], b), (roles[c], d)) for a, b, c, d in wiring}
    given = {(c.source, c.target) for c in system.connections}
    if given != expected:
        raise SystemDefinitionError(f"system {system.name!r} is not wired as docs/design.md section 4: missing "
                                    f"{sorted(expected - given)}, extra {sorted(given - expected)}")
    return roles


def monolithic(system: SystemLike, fmu_dir: Optional[Union[str, Path]] = None,
              start_values: Optional[Mapping[str, object]] = None, schedule: str = "gauss-seidel",
              stop_time: Optional[float] = None) -> np.ndarray:
    """The monolithic loop's result for ``system`` with the same parameter values, in the master's columns."""
    loaded = load_system(system, fmu_dir)
    roles = _roles(loaded)
    names = {component_name: role for role, component_name in roles.items()}
    values = {role: dict(loaded.component(name).parameters) for role, name in roles.items()}
    for key, value in (start_values or {}).items():
        component, _, variable = str(key).partition(".")
        if component not in names or not variable:
            raise SystemDefinitionError(f"start value {key!r} must be <component>.<variable> with a component of "
                                        f"{', '.join(names)}")
        values[names[component]][variable] = value
    observer_fmu = model_description(loaded.component(roles["observer"]).fmu).modelName if "observer" in roles else None
    config = cfg.loop_config_from_values(values, observer_fmu)
    stop = loaded.stop_time if stop_time is None else stop_time
    if stop is None:
        raise SystemDefinitionError(f"system {loaded.name!r} has no stop time: give stop_time")
    if loaded.start_time != 0.0 or loaded.step_size != config.controller.Ts:
        raise SystemDefinitionError(f"system {loaded.name!r}: the monolithic loop starts at 0 with the step Ts = "
                                    f"{config.controller.Ts!r}; the system starts at {loaded.start_time!r} "
                                    f"with the step {loaded.step_size!r}")
    n = int(round((stop - loaded.start_time) / loaded.step_size))
    return in_master_columns(simulate(config, n, schedule), [c for c in MASTER_COLUMNS if c.partition(".")[0] in roles],
                             roles)



reference = monolithic
"""The former name of :func:`monolithic`, kept for existing tests."""

# -- comparisons --------------------------------------------------------------------------------------


def read_result(result: Union[np.ndarray, str, Path]) -> np.ndarray:
    """A result as a structured array: as given, or read from a result file (FMPy's CSV, which is also
    the cross-check format, Parquet or MATLAB: :mod:`hpdob_fmu.cosim.result_formats`)."""
    if isinstance(result, np.ndarray):
        return result
    path = Path(result)
    if not path.is_file():
        raise SystemDefinitionError(f"recorded result {str(path)!r} does not exist")
    return read_file(path)


def _common_columns(result: np.ndarray, expected: np.ndarray, columns: Optional[Sequence[str]]) -> List[str]:
    if columns is None:
        columns = [c for c in expected.dtype.names[1:] if c in result.dtype.names]
    missing = [c for c in columns if c not in result.dtype.names or c not in expected.dtype.names]
    if missing or not columns:
        raise AssertionError(f"columns {missing or 'none'} are not in both results (result has "
                             f"{list(result.dtype.names[:6])}..., expected {list(expected.dtype.names[:6])}...)")
    return list(columns)


def mismatches(result: np.ndarray, expected: np.ndarray, rtol: float = 0.0, atol: float = 0.0,
               columns: Optional[Sequence[str]] = None) -> List[str]:
    """One line per column of ``result`` that differs from ``expected`` by more than
    ``atol + rtol * |expected|`` anywhere (time included): the column, the time of the worst
    deviation, both values and the deviation; the same number of rows is required."""
    if len(result) != len(expected):
        ends = [float(r["time"][-1]) if len(r) else None for r in (result, expected)]
        return [f"{len(result)} rows, expected {len(expected)} (ending at t = {_seconds(ends[0])}, expected {_seconds(ends[1])})"]
    lines = []
    for column in ["time"] + _common_columns(result, expected, columns):
        a, b = np.asarray(result[column], float), np.asarray(expected[column], float)
        excess = np.abs(a - b) - (atol + rtol * np.abs(b))
        excess[np.isnan(a) != np.isnan(b)] = math.inf
        excess[np.isnan(a) & np.isnan(b)] = -math.inf
        bad = excess > 0
        if bad.any():
            k = int(np.argmax(np.where(bad, np.abs(a - b), -1.0)))
            got, want = distinct(a[k], b[k])
            lines.append(f"{column}: {int(bad.sum())} of {len(a)} rows differ; worst at t = {seconds(expected['time'][k])} "
                         f"(row {k}): {got} vs expected {want}, deviation {abs(a[k] - b[k]):.3g} > "
                         f"atol {atol:g} + rtol {rtol:g} * |expected|")
    return lines


def assert_matches(result: np.ndarray, expected: np.ndarray, rtol: float = 0.0, atol: float = 0.0,
                   columns: Optional[Sequence[str]] = None) -> None:
    """Assert that ``result`` equals ``expected`` (e.g. :func:`monolithic`) bit for bit (the default)
    or within ``atol + rtol * |expected|``, in every column both have (or ``columns``)."""
    __tracebackhide__ = True  # pytest shows the caller's line, not this helper's
    lines = mismatches(result, expected, rtol, atol, columns)
    if lines:
        raise AssertionError("co-simulation differs from the expected result:\n  " + "\n  ".join(lines))


class BandRow(NamedTuple):
    """One signal compared under the cross-check band."""

    column: str
    outside: int  # samples outside the band
    samples: int
    worst: float  # largest |result - reference| (the reference interpolated at the result's times)
    worst_time: float
    first_outside: Optional[float]  # time of the first sample outside the band

    @property
    def ok(self) -> bool:
        return self.outside == 0 and math.isfinite(self.worst)

    def line(self) -> str:
        where = f"; first outside at t = {seconds(self.first_outside)}" if self.first_outside is not None else ""
        return (f"{self.column}: worst deviation {self.worst:.3g} at t = {_seconds(self.worst_time)}, {self.outside} of "
                f"{self.samples} samples outside the band{where}: {'ok' if self.ok else 'FAIL'}")


def band_rows(result: np.ndarray, recorded: np.ndarray, columns: Optional[Sequence[str]] = None) -> List[BandRow]:
    """Each common column of ``result`` against ``recorded`` under the FMI cross-check band."""
    t, t_ref = np.asarray(result["time"], float), np.array(recorded["time"], dtype=float)
    rows = []
    for column in _common_columns(result, recorded, columns):
        y, y_ref = np.asarray(result[column], float), np.asarray(recorded[column], float)
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(y_ref))):
            bad = np.flatnonzero(~np.isfinite(y))
            at = float(t[bad[0]]) if len(bad) else float(t_ref[np.flatnonzero(~np.isfinite(y_ref))[0]])
            rows.append(BandRow(column, max(len(bad), 1), len(y), math.inf, at, at))
            continue
        _, _, _, outside = validate_signal(t=t, y=y, t_ref=t_ref.copy(), y_ref=y_ref)
        deviation = np.abs(y - np.interp(t, t_ref, y_ref))
        k = int(np.argmax(deviation))
        first = float(t[np.flatnonzero(outside)[0]]) if outside.any() else None
        rows.append(BandRow(column, int(outside.sum()), len(y), float(deviation[k]), float(t[k]), first))
    return rows


def assert_within_band(result: np.ndarray, recorded: Union[np.ndarray, str, Path],
                       columns: Optional[Sequence[str]] = None) -> None:
    """Assert that every common column (or ``columns``) of ``result`` lies inside the FMI
    cross-check band around ``recorded`` (an array or a CSV file) and that ``result`` reaches its
    stop time."""
    __tracebackhide__ = True
    recorded = read_result(recorded)
    if len(result) < 2 or result["time"][-1] < recorded["time"][-1]:
        end = float(result["time"][-1]) if len(result) else None
        raise AssertionError(f"result ends at t = {_seconds(end)}, the recorded one at {seconds(recorded['time'][-1])}")
    failed = [row.line() for row in band_rows(result, recorded, columns) if not row.ok]
    if failed:
        raise AssertionError("co-simulation leaves the cross-check band of the recorded result:\n  " + "\n  ".join(failed))
