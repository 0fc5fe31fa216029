"""``hpdob-fmu simulate SYSTEM.ssd``: co-simulate an SSP system with the FMPy-driven master."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

from ..atomic import replaced_when_complete
from ..core.errors import CosimError, SystemDefinitionError, UsageError
from ..core.interfaces import DEFAULT_INTEGRATOR, DEFAULT_RTOL, INTEGRATORS
from ..core.schedules import CLOCK_SCHEDULES, MASTER_SCHEDULES
from . import inputs


def register(subparsers) -> None:
    """Add the ``simulate`` command."""
    parser = subparsers.add_parser(
        "simulate",
        help="co-simulate an SSP system (.ssd or .ssp)",
        description="Co-simulate an SSP system with the fixed-step master on fmpy (FMI 2.0 and 3.0 Co-Simulation "
        "FMUs, and Model Exchange FMUs that the master integrates; its loop runs in C when no FMU runs Python and "
        "none is Model Exchange) and write the outputs at every communication point to a CSV file.",
    )
    parser.add_argument("system", type=Path, help="SystemStructure .ssd file or .ssp package")
    parser.add_argument("--fmu-dir", type=Path, help="take the FMUs from this folder (default: the paths in the file)")
    parser.add_argument("--stop-time", type=inputs.positive, help="stop time in s (default: the system's DefaultExperiment)")
    parser.add_argument("--schedule", choices=MASTER_SCHEDULES, default="gauss-seidel",
                        help="master algorithm (default: gauss-seidel, the paper's zero-delay controller; clocked, "
                        "scheduled: FMI 3.0 clocks in Event Mode or Scheduled Execution, for the clocked FMUs, "
                        "docs/clocks.md)")
    parser.add_argument("--order", nargs="+", metavar="COMPONENT", help="Gauss-Seidel order (default: from the connections)")
    parser.add_argument("--interface", nargs="+", type=inputs.interface_choice, default=[], metavar="COMPONENT=me|cs",
                        help="run these components as Model Exchange (me: the master integrates them and handles their "
                        "time events; native FMUs only) or Co-Simulation (cs) (default: the system file's "
                        "implementation attribute, else cs)")
    parser.add_argument("--integrator", choices=INTEGRATORS, default=DEFAULT_INTEGRATOR,
                        help="how the master integrates Model Exchange components: rk4 (fixed step, the component's "
                        "n_substeps per step, the Co-Simulation plant's arithmetic) or cvode (SUNDIALS CVode through "
                        f"fmpy) (default: {DEFAULT_INTEGRATOR})")
    parser.add_argument("--rtol", type=inputs.tolerance, metavar="RTOL",
                        help=f"relative tolerance of --integrator cvode (default: {DEFAULT_RTOL:g})")
    parser.add_argument("--start-values", nargs="+", default=[], metavar="NAME VALUE",
                        help="component.variable value pairs overriding the system's parameter values")
    parser.add_argument("--parameters", type=Path, action="append", metavar="FILE.ssv",
                        help="SSP parameter values (e.g. from identify or tune): NAME sets that parameter of every "
                        "component whose FMU has it, COMPONENT.NAME or FMU.NAME one; repeated, a later file wins; "
                        "--start-values override them")
    parser.add_argument("--output-interval", type=inputs.positive, help="recording interval in s, a multiple of the step")
    parser.add_argument("--output-variables", nargs="+", metavar="COMPONENT.VARIABLE", help="outputs to record (default: all)")
    parser.add_argument("--output-file", type=Path, help="result file: .csv (FMPy's CSV), .parquet or .mat (MATLAB), from the extension; the rows are "
                        "written while the run goes on (default: <system>_out.csv)")
    parser.add_argument("--plot", type=Path, metavar="PNG",
                        help=f"also plot the recorded outputs to this file ({', '.join(inputs.PLOT_EXTENSIONS)})")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="show a progress bar (default: on a terminal, for long runs)")
    parser.set_defaults(run=run)


def parse_start_values(pairs) -> dict:
    """``["a.b", "1.5", "c.d", "true"]`` -> ``{"a.b": "1.5", "c.d": "true"}``: the texts, which the master
    reads by each variable's declared type (one spelling of Booleans: ``true``/``false``/``1``/``0``)."""
    if len(pairs) % 2:
        raise UsageError(f"--start-values takes NAME VALUE pairs, got {len(pairs)} words: {' '.join(pairs)}")
    values = {}
    for name, text in zip(pairs[::2], pairs[1::2]):
        if "." not in name.strip(".") or name in values:
            raise UsageError(f"--start-values {name} {text}: " + (f"{name} is given twice" if name in values else
                             "the name must be COMPONENT.VARIABLE"))
        values[name] = text
    return values


def interfaces_of(system, given, integrator: str, rtol, schedule: str) -> dict:
    """``{component: interface}`` of ``--interface`` pairs, each checked against the system and its FMU
    (an unknown component, one named twice, Model Exchange asked of an FMU without it or under a clocked
    schedule: exit 2), and ``--rtol`` only with ``--integrator cvode``."""
    from ..cosim.plan import resolve_interfaces  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..cosim.system import model_description

    if rtol is not None and integrator != "cvode":
        raise inputs.OptionError("--rtol", repr(rtol), f"is CVode's tolerance: give --integrator cvode (not {integrator})")
    chosen = {}
    for name, interface in given:
        text = f"{name}={interface}"
        if interface == "me" and schedule in CLOCK_SCHEDULES:
            raise inputs.OptionError("--interface", text, f"the {schedule} schedule drives no Model Exchange "
                                     "components: use gauss-seidel or jacobi")
        if name in chosen:
            raise inputs.OptionError("--interface", text, f"component {name!r} is given twice")
        try:
            component = system.component(name)
            resolve_interfaces(system, {c.name: model_description(c.fmu) for c in system.components}, {name: interface})
        except SystemDefinitionError as error:
            raise inputs.OptionError("--interface", text, str(error)) from None
        chosen[component.name] = interface
    return chosen


def check_grid(system, stop_time, output_interval) -> None:
    """Refuse a stop time that is not a whole number of output intervals (the last steps would be lost)."""
    if output_interval is None:
        return
    stop = system.stop_time if stop_time is None else stop_time
    h = system.step_size
    decimation = round(output_interval / h)
    if stop is None or decimation < 1 or not math.isclose(decimation * h, output_interval, rel_tol=1e-9):
        return  # the master names these
    steps = round((stop - system.start_time) / h)
    if steps % decimation:
        whole = system.start_time + (steps // decimation + 1) * decimation * h
        raise UsageError(f"--output-interval {output_interval!r}: the run of {stop - system.start_time!r} s is not a "
                         f"whole number of output intervals, its last {steps % decimation} steps would not be "
                         f"recorded: give a stop time of {whole:.12g} s or another interval")


CSV_MIN_BYTES = 2
"""The fewest bytes a value takes in the CSV: one digit and its separator."""


def check_room(master, stop_time, output_interval, output: Path, plot: bool, n_columns: int) -> None:
    """Refuse, before the run, a recording that cannot fit where its rows go: in memory with ``--plot`` or
    a ``.mat`` file (both keep every row), on the output's disk for a CSV file (at least
    :data:`CSV_MIN_BYTES` a value).  A Parquet file, compressed, has no such lower bound."""
    from ..cosim.master import Timeline, check_fits_memory  # loaded when the command runs

    timeline = Timeline.of(master.plan.system, stop_time, output_interval, None)
    rows = timeline.n_steps // timeline.decimation + 1
    suffix = output.suffix.lower()
    if plot or suffix == ".mat":
        check_fits_memory(rows, n_columns + 1, timeline.stop_time, output_interval)
    elif suffix == ".csv" and not (output.exists() and not output.is_file()):  # a device or pipe has no disk
        free = shutil.disk_usage(output.resolve().parent).free
        needed = rows * (n_columns + 1) * CSV_MIN_BYTES
        if needed > free:
            raise UsageError(f"--output-file {output}: stop time = {timeline.stop_time!r} s with an output interval "
                             f"of {output_interval or 'one step'} writes {rows:,} rows of {n_columns + 1} values, at "
                             f"least {needed / 2**30:,.1f} GiB, more than the free space on its disk "
                             f"({free / 2**30:,.1f} GiB): shorten the run or record less often (--output-interval)")


def parameter_file_values(system, path: Path) -> dict:
    """``{"component.variable": value}`` that the ``.ssv`` at ``path`` sets on the components of ``system``."""
    from ..core.ssv import bind, read_ssv  # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..cosim.system import model_description

    models = {c.name: model_description(c.fmu).modelName for c in system.components}
    bound = bind(read_ssv(path), models, str(path))
    return {f"{component}.{name}": value for component, values in bound.items() for name, value in values.items()}


def run(args: argparse.Namespace) -> int:
    """Read the system, co-simulate, stream the rows to the result file (all of them, under a name
    that says so, on a failure or Ctrl-C)."""
    # loaded when the command runs: `hpdob-fmu --help` stays fast
    from ..cosim.master import Master
    from ..cosim.recorder import column_units
    from ..cosim.result_formats import EXTENSIONS
    from ..cosim.results import ResultWriter
    from ..cosim.system import read_ssd

    inputs.input_file("system", args.system, (".ssd", ".ssp"))
    inputs.existing_folder("--fmu-dir", args.fmu_dir)
    overrides = parse_start_values(args.start_values)
    system = read_ssd(args.system, fmu_dir=args.fmu_dir)
    output = args.output_file or Path(f"{args.system.stem}_out.csv")
    run_inputs = [args.system] + [c.fmu for c in system.components] + list(args.parameters or ())
    inputs.output_file("--output-file", output, EXTENSIONS, run_inputs)  # before a run that may be long
    if args.plot is not None:
        inputs.output_file("--plot", args.plot, inputs.PLOT_EXTENSIONS, run_inputs + [output])
    check_grid(system, args.stop_time, args.output_interval)
    start_values = {}
    for path in args.parameters or ():
        inputs.input_file("--parameters", path, (".ssv",))
        start_values.update(parameter_file_values(system, path))
    start_values.update(overrides)  # --start-values override the files
    interfaces = interfaces_of(system, args.interface, args.integrator, args.rtol, args.schedule)
    master = Master(system, schedule=args.schedule, order=args.order, start_values=start_values, interfaces=interfaces,
                    integrator=args.integrator, rtol=DEFAULT_RTOL if args.rtol is None else args.rtol)
    if master.model_exchange_components:
        how = "RK4, each component's n_substeps per step" if args.integrator == "rk4" else \
            f"CVode, rtol {DEFAULT_RTOL if args.rtol is None else args.rtol:g}"
        inputs.say("simulate", f"Model Exchange: {', '.join(master.model_exchange_components)}, integrated by the "
                   f"master ({how}); the loop runs in Python (the C loop runs Co-Simulation components only)")
    columns = list(master.plan.output_names) if args.output_variables is None else list(args.output_variables)
    check_room(master, args.stop_time, args.output_interval, output, args.plot is not None, len(columns))
    writer = ResultWriter(output, ["time"] + columns, column_units(master.plan, columns))
    kept_rows = []  # with --plot the rows are also kept in memory, for the figure
    try:
        result = master.run(stop_time=args.stop_time, output_interval=args.output_interval,
                            record=args.output_variables, progress=args.progress,
                            sink=_Tee(writer, kept_rows) if args.plot else writer)
    except (CosimError, KeyboardInterrupt) as error:
        interrupted = isinstance(error, KeyboardInterrupt)
        if not writer.rows:
            writer.discard()
            raise
        kept = output.with_name(f"{output.stem}_{'interrupted' if interrupted else 'failed'}{output.suffix}")
        what = f"{writer.rows} rows recorded before the {'interruption' if interrupted else 'failure'}"
        try:
            writer.close(kept=kept)
            print(f"hpdob-fmu simulate: {what} are in {inputs.announced(kept)}", file=sys.stderr)
        except OSError as write_error:  # report it, then the failure itself
            print(f"hpdob-fmu simulate: the {what} could not be written: {write_error}", file=sys.stderr)
        raise
    except BaseException:
        writer.discard()
        raise
    writer.close()
    print(f"{writer.rows} rows -> {output}")
    if args.plot:
        import numpy as np

        from ..cosim.system import system_units
        from ..plotting import plot_result  # matplotlib: only with --plot

        with replaced_when_complete(args.plot) as partial:  # never a half-written figure under its name
            plot_result(np.concatenate(kept_rows + [result]), partial,
                        title=f"Co-simulation of {system.name} ({args.schedule} schedule)", units=system_units(system),
                        file_format=args.plot.suffix.lstrip(".").lower())
        print(f"plot -> {args.plot}")
    return 0


class _Tee:
    """A sink that hands the rows to the writer and keeps them as structured arrays (for ``--plot``)."""

    def __init__(self, writer, kept: list) -> None:
        self.writer, self.kept = writer, kept

    def append(self, times, values) -> None:
        from ..cosim.recorder import structured

        self.writer.append(times, values)
        self.kept.append(structured(self.writer.columns[1:], times, values))
