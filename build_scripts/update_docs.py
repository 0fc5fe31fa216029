"""Rewrite the generated blocks of the documentation under ``docs/``.

Run from anywhere: ``python build_scripts/update_docs.py`` rewrites every block,
``python build_scripts/update_docs.py --check`` only lists the stale ones (exit 1 if any).
``tests/unit/test_docs.py`` fails when a block is stale or its markers are lost.

A block sits between ``<!-- generated:NAME begin ... -->`` and ``<!-- generated:NAME end -->`` in
the file that :data:`BLOCKS` names; everything outside the markers is hand-written.

- ``fmu-variables`` (``docs/fmus.md``): the variable tables of the five FMUs, from
  :func:`hpdob_fmu.core.fmu_variables.markdown_tables` (the declaration the slaves register from).
- ``constants`` (``docs/design.md`` section 7): the tolerances and defaults the prose refers to,
  read from the constants in the code, so that no document retypes them.
- ``fmu-files`` (``docs/fmus.md``): where each FMU's code is, every file with what it holds, read
  from the sources' imports, includes and docstrings (:mod:`fmu_files`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from typing import Callable, Dict, List, NamedTuple, Tuple

ROOT = Path(__file__).resolve().parents[1]
for folder in (ROOT, ROOT / "build_scripts"):  # run as a script from another directory, or loaded by a test
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

from hpdob_fmu.fmus.runtime import runtime_constant  # noqa: E402
from hpdob_fmu.core import fmu_variables  # noqa: E402

from fmu_files import fmu_files_block  # noqa: E402


class Block(NamedTuple):
    path: str  # relative to the repository root
    render: Callable[[], str]


class Constant(NamedTuple):
    source: str  # "package.module:NAME" or "fmu_src:NAME" (the FMU runtime's fmu_src/timing.py), imported
    meaning: str


CONSTANTS: Tuple[Constant, ...] = (
    Constant("hpdob_fmu.loop.configurations:TS", "Sampling period `Ts` of the paper and of every configuration [s]"),
    Constant("hpdob_fmu.loop.configurations:INERTIA_RATIO",
             "`Jn/J` of the paper's scenario (the paper does not give it; chosen from the analysis)"),
    Constant("hpdob_fmu.loop.configurations:STOP_TIME", "Length of each co-simulated run of the paper's scenario [s]"),
    Constant("hpdob_fmu.verification.matrix:JACOBI_JN",
             "`Jn` of the Jacobi runs of `hpdob-fmu verify` [kg.m2], small enough for every loop to be stable under "
             "Jacobi delays"),
    Constant("hpdob_fmu.core.discretization:_SERIES_BELOW",
             "`bn Ts / Jn` below which `phi2` is summed from its Taylor series (section 1.3)"),
    Constant("hpdob_fmu.core.observers:MAX_ORDER", "Highest order `N` of the change model in the library and the CLI"),
    Constant("hpdob_fmu.core.fmu_variables:DEFAULT_SAMPLES",
             "Samples in a fixed-step FMU's `DefaultExperiment` (`stopTime = DEFAULT_SAMPLES * Ts`)"),
    Constant("hpdob_fmu.core.plant:DEFAULT_N_SUBSTEPS", "RK4 sub-steps per `ServoPlant` step, by default"),
    Constant("hpdob_fmu.core.parameters:N_SUBSTEPS_MAX",
             "Largest `n_substeps`: bounds the time of one `ServoPlant` step (~13 ms at this value)"),
    Constant("hpdob_fmu.core.plant:STEP_TIME_TOLERANCE",
             "A time within this times `max(1, |step_time|)` of the step load's `step_time` reaches it [s]"),
    Constant("fmu_src:STEP_RTOL",
             "Relative tolerance on a fixed-step FMU's step size (`|h - Ts| <= STEP_RTOL Ts`)"),
    Constant("fmu_src:GRID_TOLERANCE",
             "How far, in samples, a fixed-step FMU's communication point may lie from `t_start + k Ts`"),
    Constant("fmu_src:TIME_RTOL",
             "Relative round-off of a time: `ServoPlant` accepts `t` within `STEP_RTOL h + TIME_RTOL |t|` "
             "of the end of its last step"),
    Constant("hpdob_fmu.cosim.plan:STEP_TOLERANCE",
             "Relative tolerance of the master between a discrete FMU's `Ts` and the system step"),
    Constant("hpdob_fmu.estimation.logs:TIME_TOLERANCE",
             "`estimate`: a log's times may lie this many `Ts` from `t_0 + k Ts`"),
    Constant("hpdob_fmu.verification.matrix:REPLAY_BOUND",
             "Bound of the open-loop replay check, relative to the peak of the compared torques (section 5, item 2)"),
    Constant("hpdob_fmu.verification.matrix:ORACLE_BOUND",
             "Bound of the analytic-oracle check, steady error relative to the disturbance (section 5, item 6)"),
    Constant("hpdob_fmu.core.interfaces:EVENT_TOLERANCE",
             "A Model Exchange time event within this times `max(1, |t|)` of a segment's end is handled there (section 4)"),
    Constant("hpdob_fmu.verification.matrix:CVODE_RTOL",
             "Relative tolerance of CVode in the Model Exchange rows of `hpdob-fmu verify` (the CLI's default)"),
    Constant("hpdob_fmu.verification.matrix:CVODE_TORQUE_BOUND",
             "Bound of the loop's torques with the plant integrated by CVode against the Co-Simulation loop, relative "
             "(section 5, item 3)"),
    Constant("hpdob_fmu.verification.matrix:CVODE_STATE_BOUND",
             "Bound of the plant's `q`, `qd` with CVode against the Co-Simulation loop, absolute [rad, rad/s]"),
    Constant("hpdob_fmu.paper.scenario:LOAD_STEP_EXCLUSION",
             "Seconds after the load step left out of the paper report's estimation-error window"),
)

#: Parameters whose start values are the paper's defaults (section IV), and the FMU that declares them.
PAPER_DEFAULTS: Tuple[Tuple[str, str], ...] = (
    ("ServoPlant", "J"), ("ServoPlant", "b"), ("ConventionalDOb", "Jn"), ("ConventionalDOb", "bn"),
    ("ConventionalDOb", "Ts"), ("ConventionalDOb", "g"), ("HPDOb2", "g_p"), ("HPDOb2", "g_o"),
    ("PDController", "Kp"), ("PDController", "Kd"),
)


def begin_marker(name: str) -> str:
    return f"<!-- generated:{name} begin (python build_scripts/update_docs.py) -->"


def end_marker(name: str) -> str:
    return f"<!-- generated:{name} end -->"


def _number(value) -> str:
    """``repr`` of a number with the exponent's leading zero dropped (``1e-06`` -> ``1e-6``)."""
    text = repr(value)
    return text.replace("e-0", "e-").replace("e+0", "e+")


def _cell(text: str) -> str:
    return text.replace("|", "\\|")  # a bare | would end the table cell


def constant_value(source: str):
    where, name = source.split(":")
    if where == "fmu_src":
        return runtime_constant(name)
    return getattr(importlib.import_module(where), name)


def constants_block() -> str:
    rows = ["| constant | value | meaning |", "|---|---|---|"]
    for c in CONSTANTS:
        rows.append(f"| `{c.source}` | {_number(constant_value(c.source))} | {_cell(c.meaning)} |")
    rows += ["", "Defaults of the paper (section IV), as the FMUs declare them (start values):", "",
             "| parameter | FMU | default | unit |", "|---|---|---|---|"]
    for fmu, name in PAPER_DEFAULTS:
        variable = next(v for v in fmu_variables.FMUS[fmu].variables if v.name == name)
        rows.append(f"| `{name}` | `{fmu}` | {_number(variable.start)} | {variable.unit} |")
    return "\n".join(rows)


BLOCKS: Dict[str, Block] = {
    "fmu-variables": Block("docs/fmus.md", fmu_variables.markdown_tables),
    "constants": Block("docs/design.md", constants_block),
    "fmu-files": Block("docs/fmus.md", fmu_files_block),
}


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with the content between ``name``'s markers replaced by ``body``.

    Raises ValueError when a marker is missing, repeated or out of order, so that a lost block is an
    error rather than silently skipped.
    """
    begin, end = begin_marker(name), end_marker(name)
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"block {name!r}: expected one {begin!r} followed by one {end!r}; found "
                         f"{text.count(begin)} begin and {text.count(end)} end markers")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{body.strip()}\n{end}{tail}"


def stale_blocks() -> List[str]:
    """Names of the blocks whose file does not hold exactly what the generator writes."""
    stale = []
    for name, block in BLOCKS.items():
        text = (ROOT / block.path).read_text()
        if replace_block(text, name, block.render()) != text:
            stale.append(name)
    return stale


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="list stale blocks, write nothing")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_blocks()
        for name in stale:
            print(f"stale: {BLOCKS[name].path} block {name!r}")
        return 1 if stale else 0
    for name, block in BLOCKS.items():
        path = ROOT / block.path
        text = path.read_text()
        new = replace_block(text, name, block.render())
        if new != text:
            path.write_text(new)
            print(f"updated {block.path} ({name})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
