"""``hpdob-fmu simulate SYSTEM.ssd``: co-simulate an SSP system with the FMPy-driven master."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..core.errors import CosimError, SystemDefinitionError, UsageError
from ..core.schedules import MASTER_SCHEDULES


def register(subparsers) -> None:
    """Add the ``simulate`` command."""
    parser = subparsers.add_parser(
        "simulate",
        help="co-simulate an SSP system (.ssd or .ssp)",
        description="Co-simulate an SSP system with the fixed-step master on fmpy (FMI 2.0 and 3.0 Co-Simulation "
        "FMUs; its loop runs in C when no FMU runs Python) and write the outputs at every communication point to a CSV file.",
    )
    parser.add_argument("system", type=Path, help="SystemStructure .ssd file or .ssp package")
    parser.add_argument("--fmu-dir", type=Path, help="take the FMUs from this folder (default: the paths in the file)")
    parser.add_argument("--stop-time", type=float, help="stop time in s (default: the system's DefaultExperiment)")
    parser.add_argument("--schedule", choices=MASTER_SCHEDULES, default="gauss-seidel",
                        help="master algorithm (default: gauss-seidel, the paper's zero-delay controller; clocked, "
                        "scheduled: FMI 3.0 clocks in Event Mode or Scheduled Execution, for the clocked FMUs, "
                        "docs/clocks.md)")
    parser.add_argument("--order", nargs="+", metavar="COMPONENT", help="Gauss-Seidel order (default: from the connections)")
    parser.add_argument("--start-values", nargs="+", default=[], metavar="NAME VALUE",
                        help="component.variable value pairs overriding the system's parameter values")
    parser.add_argument("--parameters", type=Path, action="append", metavar="FILE.ssv",
                        help="SSP parameter values (e.g. from identify or tune): NAME sets that parameter of every "
                        "component whose FMU has it, COMPONENT.NAME or FMU.NAME one; repeated, a later file wins; "
                        "--start-values override them")
    parser.add_argument("--output-interval", type=float, help="recording interval in s, a multiple of the step")
    parser.add_argument("--output-variables", nargs="+", metavar="COMPONENT.VARIABLE", help="outputs to record (default: all)")
    parser.add_argument("--output-file", type=Path, help="result file: .csv (FMPy's CSV), .parquet or .mat (MATLAB), from the extension; the rows are "
                        "written while the run goes on (default: <system>_out.csv)")
    parser.add_argument("--plot", type=Path, metavar="PNG", help="also plot the recorded outputs to this PNG file")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="show a progress bar (default: on a terminal, for long runs)")
    parser.set_defaults(run=run)


def parse_start_values(pairs) -> dict:
    """``["a.b", "1.5", "c.d", "true"]`` -> ``{"a.b": 1.5, "c.d": True}``."""
    if len(pairs) % 2:
        raise SystemDefinitionError(f"--start-values takes NAME VALUE pairs, got {len(pairs)} words: {pairs}")
    values = {}
    for name, text in zip(pairs[::2], pairs[1::2]):
        lowered = text.strip().lower()
        if lowered in ("true", "false"):
            values[name] = lowered == "true"
            continue
        try:
            values[name] = int(text) if text.strip().lstrip("+-").isdigit() else float(text)
        except ValueError:
            values[name] = text
    return values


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
    from ..cosim.result_formats import format_of
    from ..cosim.results import ResultWriter
    from ..cosim.system import read_ssd

    output = args.output_file or Path(f"{args.system.stem}_out.csv")
    format_of(output)  # before a run that may be long
    folder = output.resolve().parent
    if not folder.is_dir():
        raise UsageError(f"--output-file {output}: the folder {folder} does not exist or is not a folder")
    system = read_ssd(args.system, fmu_dir=args.fmu_dir)
    start_values = {}
    for path in args.parameters or ():
        start_values.update(parameter_file_values(system, path))
    start_values.update(parse_start_values(args.start_values))
    master = Master(system, schedule=args.schedule, order=args.order, start_values=start_values)
    columns = list(master.plan.output_names) if args.output_variables is None else list(args.output_variables)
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
            print(f"hpdob-fmu simulate: {what} are in {kept}", file=sys.stderr)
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

        plot_result(np.concatenate(kept_rows + [result]), args.plot,
                    title=f"Co-simulation of {system.name} ({args.schedule} schedule)", units=system_units(system))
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
