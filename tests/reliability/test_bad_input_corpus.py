"""The command line under bad input: a corpus generated from tables (option x kind of wrongness).

Every case runs ``hpdob_fmu.cli.main`` in this process on a prepared folder and asserts the exit
status, one message line that names the culprit (the option, the file or the value), no Python
traceback (and no use of the last-resort handler, which would mean an unforeseen path), and that
every file that existed before is byte-identical after.  docs/reliability.md gives the corpus's
size by command and kind (``python -m pytest tests/reliability/test_bad_input_corpus.py -q -s -k
counts`` prints it).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import shutil
import zipfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import pytest

from hpdob_fmu import cli
from hpdob_fmu.sweep import table
from hpdob_fmu.sweep.driver import run_sweep
from .reliability_helpers import MODELS, ROOT

USAGE, FAILED = 2, 1


@dataclass(frozen=True)
class Case:
    """One bad input: the command line (``{w}`` is the prepared folder), the expected exit status,
    what the message must contain, and where it goes (``err``; ``check`` reports on stdout)."""

    command: str
    kind: str
    argv: Tuple[str, ...]
    status: int
    culprit: str
    stream: str = "err"

    @property
    def id(self) -> str:
        return f"{self.command}-{self.kind}-" + "_".join(a.replace("{w}/", "") for a in self.argv[-2:])


# -- the kinds of wrongness ---------------------------------------------------------------------------

NOT_FINITE = ("nan", "inf", "-inf", "1e400", "NaN")
NOT_A_NUMBER = ("abc", "", "1,5", "0x10")
NOT_POSITIVE = ("0", "-1", "-1e-9")
NOT_AN_INTEGER = ("abc", "1.5", "")
NOT_A_BOOLEAN = ("maybe", "no", "off", "2", "yes", "on", "")


def numbers(command: str, base: Sequence[str], option: str, positive: bool = False, status: int = USAGE) -> List[Case]:
    """``option`` given every non-finite and non-numeric value (and, if it must be > 0, the others)."""
    kinds = [("not-finite", v) for v in NOT_FINITE] + [("not-a-number", v) for v in NOT_A_NUMBER]
    if positive:
        kinds += [("not-positive", v) for v in NOT_POSITIVE]
    return [Case(command, kind, (command, *base, option, value), status, option) for kind, value in kinds]


def integers(command: str, base: Sequence[str], option: str, low: int) -> List[Case]:
    """``option`` given non-integers and an integer below ``low``."""
    values = list(NOT_AN_INTEGER) + [str(low - 1)]
    return [Case(command, "not-an-integer" if v != str(low - 1) else "out-of-range", (command, *base, option, v),
                 USAGE, option) for v in values]


def choices(command: str, base: Sequence[str], option: str) -> List[Case]:
    """``option`` given a word that is not one of its choices."""
    return [Case(command, "unknown-choice", (command, *base, option, v), USAGE, option) for v in ("bogus", "")]


def dests(command: str, base: Sequence[str], option: str = "--dest") -> List[Case]:
    """An output folder that is a file, or lies below a file."""
    return [Case(command, "dest-is-a-file", (command, *base, option, "{w}/a_file.txt"), FAILED, "is a file"),
            Case(command, "dest-below-a-file", (command, *base, option, "{w}/a_file.txt/sub"), FAILED, "is a file")]


def fmu_dirs(command: str, base: Sequence[str]) -> List[Case]:
    """``--fmu-dir`` that does not exist or is a file."""
    return [Case(command, "fmu-dir-missing", (command, *base, "--fmu-dir", "{w}/nowhere"), FAILED, "--fmu-dir"),
            Case(command, "fmu-dir-is-a-file", (command, *base, "--fmu-dir", "{w}/a_file.txt"), FAILED, "--fmu-dir")]


# -- the corpus, command by command ------------------------------------------------------------------

SIM = ("{w}/pd.ssd", "--fmu-dir", "{w}/fmus")
SIM_SHORT = SIM + ("--stop-time", "0.01")


def simulate_cases() -> List[Case]:
    c = "simulate"
    cases = numbers(c, SIM, "--stop-time", positive=True) + numbers(c, SIM_SHORT, "--output-interval", positive=True)
    cases += choices(c, SIM_SHORT, "--schedule") + fmu_dirs(c, ("{w}/pd.ssd", "--stop-time", "0.01"))
    for value in NOT_A_BOOLEAN:  # one spelling of Booleans: the DOb is neither on nor off for these
        cases.append(Case(c, "not-a-boolean", (c, *SIM_SHORT, "--start-values", "controller.use_dob", value),
                          FAILED, "controller.use_dob"))
    for name, values in (("plant.J", ("abc", "nan", "inf", "")), ("plant.n_substeps", ("1.5", "abc", "two"))):
        cases += [Case(c, "bad-start-value", (c, *SIM_SHORT, "--start-values", name, v), FAILED, name) for v in values]
    cases += [
        Case(c, "start-values-odd", (c, *SIM_SHORT, "--start-values", "plant.J"), FAILED, "--start-values"),
        Case(c, "start-values-no-component", (c, *SIM_SHORT, "--start-values", "J", "0.1"), FAILED, "--start-values"),
        Case(c, "start-values-twice", (c, *SIM_SHORT, "--start-values", "plant.J", "0.1", "plant.J", "0.2"),
             FAILED, "plant.J"),
        Case(c, "start-values-unknown", (c, *SIM_SHORT, "--start-values", "plant.nope", "1"), FAILED, "nope"),
        Case(c, "start-values-unknown-component", (c, *SIM_SHORT, "--start-values", "nobody.J", "1"), FAILED,
             "nobody"),
        Case(c, "grid-output-interval", (c, *SIM, "--stop-time", "0.0105", "--output-interval", "0.001"), FAILED,
             "--output-interval"),
        Case(c, "grid-output-interval", (c, *SIM, "--stop-time", "0.01", "--output-interval", "0.003"), FAILED,
             "--output-interval"),
        Case(c, "off-grid-output-interval", (c, *SIM, "--stop-time", "0.01", "--output-interval", "0.00015"), FAILED,
             "output interval"),
        Case(c, "off-grid-stop-time", (c, *SIM, "--stop-time", "0.01005"), FAILED, "stop time"),
        Case(c, "too-large", (c, *SIM, "--stop-time", "1e12"), FAILED, "free space on its disk"),  # CSV: streamed
        Case(c, "too-large", (c, *SIM, "--stop-time", "1e9", "--plot", "{w}/p.png"), FAILED, "memory"),  # rows kept
    ]
    for kind, path, culprit in (
        ("system-missing", "{w}/none.ssd", "no such file"), ("system-is-a-folder", "{w}/folder.ssd", "is a folder"),
        ("system-extension", "{w}/a_file.txt", "unknown extension"), ("system-not-a-zip", "{w}/text.ssp", "not a zip"),
        ("system-zip-not-ssp", "{w}/plain.ssp", "no SystemStructure.ssd"),
        ("system-not-xml", "{w}/garbage.ssd", "garbage.ssd"),
    ) + tuple((f"ssd-{name}", f"{{w}}/{name}.ssd", culprit) for name, culprit in SSD_CORRUPTIONS_CULPRIT.items()):
        cases.append(Case(c, kind, (c, path, "--fmu-dir", "{w}/fmus", "--stop-time", "0.01"), FAILED, culprit))
    for kind, folder, culprit in (("fmus-an-fmu-is-a-folder", "{w}/folder_fmus", "is a folder"),
                                  ("fmus-an-fmu-is-not-a-zip", "{w}/text_fmus", "not a zip"),
                                  ("fmus-an-fmu-is-missing", "{w}/specs", "does not exist")):
        cases.append(Case(c, kind, (c, "{w}/pd.ssd", "--fmu-dir", folder, "--stop-time", "0.01"), FAILED, culprit))
    for kind, path, culprit in (
        ("output-txt", "{w}/out.txt", "unknown extension"), ("output-xyz", "{w}/out.xyz", "unknown extension"),
        ("output-no-extension", "{w}/out", "unknown extension"), ("output-the-system", "{w}/pd.ssd", "--output-file"),
        ("output-an-fmu", "{w}/fmus/ServoPlant.fmu", "--output-file"),
        ("output-is-a-folder", "{w}/folder.csv", "is a folder"),
        ("output-folder-missing", "{w}/nowhere/out.csv", "does not exist"),
        ("output-below-a-file", "{w}/a_file.txt/out.csv", "does not exist"),
    ):
        cases.append(Case(c, kind, (c, *SIM_SHORT, "--output-file", path), FAILED, culprit))
    for kind, path in (("plot-xyz", "{w}/plot.xyz"), ("plot-no-extension", "{w}/plot"),
                       ("plot-folder-missing", "{w}/nowhere/plot.png"), ("plot-the-result", "{w}/existing.csv")):
        cases.append(Case(c, kind, (c, *SIM_SHORT, "--output-file", "{w}/existing.csv", "--plot", path), FAILED,
                          "--plot"))
    return cases


SSD_CORRUPTIONS = {  # name: (text in pd.ssd, its replacement)
    "real-abc": ('<ssv:Real value="0.125"/>', '<ssv:Real value="abc"/>'),
    "real-nan": ('<ssv:Real value="0.125"/>', '<ssv:Real value="nan"/>'),
    "real-empty": ('<ssv:Real value="0.125"/>', '<ssv:Real value=""/>'),
    "boolean-no": ('<ssv:Boolean value="false"/>', '<ssv:Boolean value="no"/>'),
    "boolean-maybe": ('<ssv:Boolean value="false"/>', '<ssv:Boolean value="maybe"/>'),
    "integer-1.5": ('<ssv:Boolean value="false"/>', '<ssv:Integer value="1.5"/>'),
    "step-zero": ('baseStepSize="0.0001"', 'baseStepSize="0"'),
    "step-abc": ('baseStepSize="0.0001"', 'baseStepSize="abc"'),
    "stop-time-abc": ('stopTime="', 'stopTime="abc'),
    "fmu-missing": ('source="../fmus/ServoPlant.fmu"', 'source="../fmus/NoSuch.fmu"'),
}
SSD_CORRUPTIONS_CULPRIT = {"real-abc": "'abc'", "real-nan": "'nan'", "real-empty": "''", "boolean-no": "'no'",
                           "boolean-maybe": "'maybe'", "integer-1.5": "'1.5'", "step-zero": "step size",
                           "step-abc": "baseStepSize", "stop-time-abc": "stopTime", "fmu-missing": "NoSuch.fmu"}

EST = ("{w}/log.csv", "--observer", "dob", "--output-file", "{w}/est.csv")
EST_HP = ("{w}/log.csv", "--observer", "hpdob2", "--output-file", "{w}/est.csv")


def estimate_cases() -> List[Case]:
    c = "estimate"
    cases = []
    for option in ("--Jn", "--bn", "--Ts", "--tau-hat-start", "--time-tolerance"):
        cases += [x for x in numbers(c, EST, option) if x.kind == "not-finite" or x.argv[-1] in ("abc", "")]
    for option, base in (("--g", EST), ("--g-p", EST_HP), ("--g-o", EST_HP)):
        for kind, value in (("not-finite", "nan"), ("not-finite", "0.1,inf"), ("not-a-number", "abc"),
                            ("not-a-number", "0.1,,0.2"), ("repeated", "0.15,0.15"), ("repeated", "0.1,0.2,0.1")):
            cases.append(Case(c, kind, (c, *base, option, value), USAGE, option))
    cases += integers(c, ("{w}/log.csv", "--output-file", "{w}/est.csv"), "--order", 0)
    cases += integers(c, EST, "--chunk-rows", 1)
    cases += [Case(c, "unknown-choice", (c, "{w}/log.csv", "--observer", v), USAGE, "--observer")
              for v in ("bogus", "dob,nope", "")]
    for value in ("nan:nan", "0:inf", "abc", "1:0", "0.01:0.01", "x:1"):
        cases.append(Case(c, "bad-window", (c, *EST, "--report", "{w}/report", "--steady", value), FAILED, value))
    for kind, path, culprit in (("output-xyz", "{w}/est.xyz", "unknown extension"),
                                ("output-the-log", "{w}/log.csv", "the log itself"),
                                ("output-is-a-folder", "{w}/folder.csv", "is a folder"),
                                ("output-folder-missing", "{w}/nowhere/est.csv", "does not exist")):
        cases.append(Case(c, kind, (c, "{w}/log.csv", "--observer", "dob", "--output-file", path), FAILED, culprit))
    cases += dests(c, EST, "--report")
    for kind, path, culprit in (("log-missing", "{w}/none.csv", "no such file"),
                                ("log-is-a-folder", "{w}/folder.csv", "is a folder"),
                                ("log-extra-field", "{w}/log_extra_field.csv", "5 fields"),
                                ("log-missing-column", "{w}/log_no_u.csv", "'u'"),
                                ("log-not-a-number", "{w}/log_text.csv", "'x'")):
        cases.append(Case(c, kind, (c, path, "--observer", "dob", "--output-file", "{w}/est.csv"), FAILED, culprit))
    return cases


def analyze_cases() -> List[Case]:
    c = "analyze"
    base = ("--dest", "{w}/analysis")
    cases = []
    for option in ("--J", "--b", "--bn", "--Ts", "--Kp", "--Kd"):
        cases += [x for x in numbers(c, base, option) if x.argv[-1] in ("nan", "inf", "-inf", "abc", "")]
    cases += integers(c, base, "--resolution", 4)
    cases.append(Case(c, "too-large", (c, *base, "--resolution", "100000000"), USAGE, "--resolution"))
    cases += dests(c, ())
    cases.append(Case(c, "out-of-bound", (c, *base, "--J", "-1"), FAILED, "J = -1.0"))
    return cases


def build_cases() -> List[Case]:
    c = "build"
    return dests(c, ()) + [
        Case(c, "unknown-name", (c, "--dest", "{w}/built", "NoSuch"), FAILED, "NoSuch"),
        Case(c, "unknown-choice", (c, "--dest", "{w}/built", "--fmi-version", "4"), USAGE, "--fmi-version"),
        Case(c, "not-an-integer", (c, "--dest", "{w}/built", "--fmi-version", "two"), USAGE, "--fmi-version"),
        Case(c, "native-option-alone", (c, "--dest", "{w}/built", "--flavour", "pythonfmu", "--cc", "gcc"), FAILED,
             "--cc"),  # the default flavour is native with a C compiler: --cc alone is not wrong
        Case(c, "native-option-alone", (c, "--dest", "{w}/built", "--clocked"), FAILED, "--native"),
    ]


def paper_cases() -> List[Case]:
    c = "paper"
    base = ("--dest", "{w}/paper")
    return (numbers(c, base, "--stop-time", positive=True) + dests(c, ()) + fmu_dirs(c, base)
            + choices(c, base, "--backend"))


SWEEP = ("--dest", "{w}/sweep", "--workers", "0", "--fmu-dir", "{w}/fmus")


def sweep_cases() -> List[Case]:
    c = "sweep"
    cases = [Case(c, f"spec-{name}", (c, f"{{w}}/specs/{name}.toml", *SWEEP), FAILED, culprit)
             for name, (_, culprit) in SPECS.items()]
    cases += [
        Case(c, "spec-missing", (c, "{w}/none.toml", *SWEEP), FAILED, "no such file"),
        Case(c, "spec-is-a-folder", (c, "{w}/folder.toml", *SWEEP), FAILED, "is a folder"),
        Case(c, "spec-extension", (c, "{w}/a_file.txt", *SWEEP), FAILED, "unknown extension"),
        Case(c, "too-large", (c, "{w}/specs/ok.toml", *SWEEP, "--max-cells", "1"), FAILED, "--max-cells"),
    ]
    cases += integers(c, ("{w}/specs/ok.toml", "--dest", "{w}/sweep"), "--workers", 0)
    cases += integers(c, ("{w}/specs/ok.toml", "--dest", "{w}/sweep"), "--max-cells", 1)
    cases += dests(c, ("{w}/specs/ok.toml",)) + fmu_dirs(c, ("{w}/specs/ok.toml", "--dest", "{w}/sweep"))
    for other in ("other_stop_time", "other_schedule", "other_observer", "other_grid"):  # resumed into the table
        cases.append(Case(c, "resume-other-spec", (c, f"{{w}}/specs/{other}.toml", "--dest", "{w}/done",
                                                   "--workers", "0", "--fmu-dir", "{w}/fmus"), FAILED, "spec_hash"))
    cases += [
        Case(c, "resume-other-fmus", (c, "{w}/specs/ok.toml", "--dest", "{w}/partial", "--workers", "0", "--fmu-dir",
                                      "{w}/other_fmus"), FAILED, "fmus_hash"),
        Case(c, "resume-damaged-table", (c, "{w}/specs/ok.toml", "--dest", "{w}/damaged", "--workers", "0",
                                         "--fmu-dir", "{w}/fmus"), FAILED, "line 2"),
        Case(c, "resume-older-table", (c, "{w}/specs/ok.toml", "--dest", "{w}/older", "--workers", "0",
                                       "--fmu-dir", "{w}/fmus"), FAILED, "no spec_hash column"),
    ]
    return cases


SPEC_HEAD = 'system = "hpdob2_g0.15"\nstop_time = 0.002\n'
GAIN_AXIS = '[[axis]]\nname = "gain"\nparameters = ["observer.g_p", "observer.g_o"]\n'
RATIO_AXIS = ('[[axis]]\nname = "Jn/J"\nparameters = ["observer.Jn", "controller.Jn"]\ntimes = "plant.J"\n'
              'values = [1.0, 2.0]\n')
SPECS = {  # name: (sweep file, what the message names)
    "repeated-value": (SPEC_HEAD + GAIN_AXIS + "values = [0.1, 0.1]\n", "0.1 twice"),
    "repeated-linspace": (SPEC_HEAD + GAIN_AXIS + "linspace = [0.1, 0.1, 3]\n", "twice"),
    "repeated-ratio": (SPEC_HEAD + GAIN_AXIS + "values = [0.1]\n" + RATIO_AXIS.replace("1.0, 2.0", "2.0, 2.0"),
                       "twice"),
    "duplicate-draws": (SPEC_HEAD + "samples = 4\n" + GAIN_AXIS + 'values = [0.1]\n[[random]]\nparameter = "plant.seed"\n'
                        "integers = [0, 1]\n", "same cell"),
    "billion-cells": (SPEC_HEAD + GAIN_AXIS + "linspace = [0.01, 1.9, 1000000000]\n", "1,000,000,000 cells"),
    "million-squared": (SPEC_HEAD + GAIN_AXIS + "linspace = [0.01, 1.9, 1001]\n"
                        + RATIO_AXIS.replace("values = [1.0, 2.0]", "linspace = [1.0, 2.0, 1000]"), "cells"),
    "samples-too-many": (SPEC_HEAD + "samples = 2000000\n" + GAIN_AXIS + 'values = [0.1]\n[[random]]\n'
                         'parameter = "plant.b"\nuniform = [0.03, 0.06]\n', "cells"),
    "gain-out-of-bound": (SPEC_HEAD + GAIN_AXIS + "values = [0.1, 2.5]\n", "2.5"),
    "gain-nan": (SPEC_HEAD + GAIN_AXIS + "values = [nan]\n", "nan"),
    "gain-text": (SPEC_HEAD + GAIN_AXIS + 'values = ["0.1"]\n', "'0.1'"),
    "stop-time-nan": (SPEC_HEAD.replace("0.002", "nan") + GAIN_AXIS + "values = [0.1]\n", "stop_time"),
    "stop-time-off-grid": (SPEC_HEAD.replace("0.002", "0.00215") + GAIN_AXIS + "values = [0.1]\n", "stop_time"),
    "boolean-no": (SPEC_HEAD + '[[axis]]\nparameter = "controller.use_dob"\nvalues = ["no"]\n', "use_dob"),
    "unknown-key": (SPEC_HEAD + "stoptime = 1\n" + GAIN_AXIS + "values = [0.1]\n", "stoptime"),
    "not-toml": ("system = \n", "not valid TOML"),
    "not-utf8": ("\udcff", "UTF-8"),
    "empty-axis": (SPEC_HEAD + GAIN_AXIS + "values = []\n", "empty"),
    "unknown-parameter": (SPEC_HEAD + '[[axis]]\nparameter = "observer.nope"\nvalues = [1.0]\n', "nope"),
}
SPEC_FILES = {  # the sweep run into {w}/done, and others that may not resume it
    "ok": SPEC_HEAD + GAIN_AXIS + "values = [0.15, 0.3]\n",
    "other_stop_time": SPEC_HEAD.replace("0.002", "0.003") + GAIN_AXIS + "values = [0.15, 0.3]\n",
    "other_schedule": SPEC_HEAD + 'schedule = "jacobi"\n' + GAIN_AXIS + "values = [0.15, 0.3]\n",
    "other_observer": SPEC_HEAD.replace("hpdob2_g0.15", "dob_g0.15")
    + '[[axis]]\nname = "gain"\nparameter = "observer.g"\nvalues = [0.15, 0.3]\n',
    "other_grid": SPEC_HEAD + GAIN_AXIS + "values = [0.15, 0.3, 0.45]\n",
    "ok2d": SPEC_HEAD + GAIN_AXIS + "values = [0.15, 0.3]\n" + RATIO_AXIS,
    "dob2d": SPEC_HEAD.replace("hpdob2_g0.15", "dob_g0.15")
    + '[[axis]]\nname = "gain"\nparameter = "observer.g"\nvalues = [0.15, 0.3]\n' + RATIO_AXIS,
    "hpdob2_other_stop": SPEC_HEAD.replace("0.002", "0.004") + GAIN_AXIS + "values = [0.15, 0.3]\n" + RATIO_AXIS,
}


def sweep_maps_cases() -> List[Case]:
    c = "sweep-maps"
    cases = [
        Case(c, "other-observer", (c, "{w}/specs/dob2d.toml", "--dest", "{w}/table2d"), FAILED, "spec_hash"),
        Case(c, "other-stop-time", (c, "{w}/specs/hpdob2_other_stop.toml", "--dest", "{w}/table2d"), FAILED,
             "spec_hash"),
        Case(c, "other-observer", (c, "{w}/specs/dob2d.toml", "--dest", "{w}/older2d"), FAILED, "not cells of"),
        Case(c, "other-stop-time", (c, "{w}/specs/hpdob2_other_stop.toml", "--dest", "{w}/older2d"), FAILED,
             "not cells of"),
        Case(c, "other-spec-hash", (c, "{w}/specs/hpdob2_other_stop.toml", "--dest", "{w}/table2d_hashed"), FAILED,
             "spec_hash"),
        Case(c, "damaged-table", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/damaged2d"), FAILED, "line 2"),
        Case(c, "no-table", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/folder.csv"), FAILED, "no sweep table"),
        Case(c, "dest-missing", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/nowhere"), FAILED, "--dest"),
        Case(c, "dest-is-a-file", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/a_file.txt"), FAILED, "--dest"),
        Case(c, "spec-missing", (c, "{w}/none.toml", "--dest", "{w}/table2d"), FAILED, "no such file"),
        Case(c, "one-axis", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/table2d", "--axes", "gain"), FAILED, "two axes"),
        Case(c, "unknown-axis", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/table2d", "--axes", "gain,nope"), FAILED,
             "nope"),
        Case(c, "unknown-metric", (c, "{w}/specs/ok2d.toml", "--dest", "{w}/table2d", "--metrics", "nope"), FAILED,
             "nope"),
    ]
    return cases


def check_cases() -> List[Case]:
    c = "check"
    return [Case(c, kind, (c, path), FAILED, culprit, stream="out") for kind, path, culprit in (
        ("fmu-missing", "{w}/none.fmu", "no such file"), ("fmu-is-a-folder", "{w}/folder.fmu", "is a folder"),
        ("fmu-not-a-zip", "{w}/text.fmu", "text.fmu"), ("fmu-zip-not-fmu", "{w}/plain.fmu", "plain.fmu"))] + [
        Case(c, "unknown-choice", (c, "{w}/fmus/HPDOb2.fmu", "--importer", "bogus"), USAGE, "--importer")]


def cross_check_cases() -> List[Case]:
    c = "cross-check"
    return dests(c, ("--fmu-dir", "{w}/fmus")) + fmu_dirs(c, ("--dest", "{w}/bundle")) + choices(
        c, ("--dest", "{w}/bundle"), "--flavour") + [
        Case(c, "renamed-fmu", (c, "--dest", "{w}/bundle", "--fmu-dir", "{w}/renamed_fmus"), FAILED, "HPDOb1.fmu")]


def verify_cases() -> List[Case]:
    c = "verify"
    return (numbers(c, (), "--stop-time", positive=True)[:6] + fmu_dirs(c, ())
            + [Case(c, "unknown-flavour", (c, "--flavour", "bogus", "--fmu-dir", "{w}/fmus"), FAILED, "bogus"),
               Case(c, "unknown-choice", (c, "--checks", "bogus"), USAGE, "--checks")])


def identify_cases() -> List[Case]:
    c = "identify"
    base = ("{w}/log.csv", "--output-file", "{w}/identified.ssv")
    cases = numbers(c, base, "--Ts", positive=True)[:9] + numbers(c, base, "--time-tolerance", positive=True)[:6]
    cases += [Case(c, "not-positive", (c, *base, "--min-speed", "-1"), USAGE, "--min-speed"),
              Case(c, "not-finite", (c, *base, "--min-speed", "nan"), USAGE, "--min-speed")]
    for kind, argv, culprit in (
        ("log-missing", ("{w}/none.csv",), "no such file"), ("log-is-a-folder", ("{w}/folder.csv",), "is a folder"),
        ("output-xyz", ("{w}/log.csv", "--output-file", "{w}/x.xyz"), "--output-file"),
        ("output-the-log", ("{w}/log.csv", "--output-file", "{w}/log.csv"), "--output-file"),
        ("output-folder-missing", ("{w}/log.csv", "--output-file", "{w}/nowhere/x.ssv"), "does not exist"),
        ("plot-xyz", (*base, "--plot", "{w}/plot.xyz"), "--plot"),
    ):
        cases.append(Case(c, kind, (c, *argv), FAILED, culprit))
    return cases


def tune_cases() -> List[Case]:
    c = "tune"
    base = ("--dest", "{w}/tuned", "--no-check")
    cases = []
    for option in ("--Jn", "--bn", "--Ts", "--Kp", "--Kd", "--noise-budget", "--check-time", "--margin", "--qd-noise"):
        cases += [Case(c, kind, (c, *base, option, value), USAGE, option)
                  for kind, value in (("not-finite", "nan"), ("not-a-number", "abc"), ("not-positive", "-1"))]
    cases += [Case(c, "out-of-bound", (c, *base, "--margin", "1.5"), USAGE, "--margin"),
              Case(c, "not-finite", (c, *base, "--ratio", "1", "inf"), USAGE, "--ratio"),
              Case(c, "out-of-range", (c, *base, "--ratio", "2", "1"), USAGE, "--ratio")]
    cases += dests(c, ("--no-check",)) + fmu_dirs(c, base)
    cases += [Case(c, "parameters-missing", (c, *base, "--parameters", "{w}/none.ssv"), FAILED, "--parameters"),
              Case(c, "parameters-extension", (c, *base, "--parameters", "{w}/a_file.txt"), FAILED, "--parameters"),
              Case(c, "noise-report-missing", (c, *base, "--noise-report", "{w}/none.json"), FAILED, "--noise-report")]
    return cases


def top_cases() -> List[Case]:
    return [Case("hpdob-fmu", "unknown-command", ("nope",), USAGE, "nope"),
            Case("hpdob-fmu", "no-command", (), USAGE, "COMMAND"),
            Case("hpdob-fmu", "unknown-option", ("simulate", "{w}/pd.ssd", "--stopp", "1"), USAGE, "--stopp")]


def _ids(cases: Sequence[Case]) -> List[str]:
    """Readable and unique: ``command-kind-last_two_words``, numbered where two cases would share one."""
    seen: Counter = Counter()
    ids = []
    for case in cases:
        seen[case.id] += 1
        ids.append(case.id if seen[case.id] == 1 else f"{case.id}-{seen[case.id]}")
    return ids


CASES = (simulate_cases() + estimate_cases() + analyze_cases() + build_cases() + paper_cases() + sweep_cases()
         + sweep_maps_cases() + check_cases() + cross_check_cases() + verify_cases() + identify_cases() + tune_cases()
         + top_cases())


# -- the prepared folder -----------------------------------------------------------------------------

def _zip(path: Path, name: str) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(name, "not what it should be")


def _log(path: Path, rows: int = 40, extra: str = "", header: str = "time,q,qd,u") -> None:
    lines = [header] + [f"{k * 1e-3!r},{0.001 * k!r},0.1,0.5" for k in range(rows)]
    if extra:
        lines[5] = extra
    path.write_text("\n".join(lines) + "\n")


def _table_with_hash(source: Path, dest: Path, spec_hash: str) -> None:
    """The table ``source`` with every row's ``spec_hash`` replaced by ``spec_hash``."""
    dest.mkdir()
    lines = table.rows(source)
    j = lines[0].index("spec_hash")
    import csv

    with open(dest / table.CSV_NAME, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(lines[0])
        for line in lines[1:]:
            writer.writerow(line[:j] + [spec_hash] + line[j + 1:])


@pytest.fixture(scope="module")
def world(tmp_path_factory, fmu_dir) -> Path:
    """Everything the cases point at: the FMUs, a system, a log, sweep files and tables, decoys."""
    w = tmp_path_factory.mktemp("bad_input")
    shutil.copytree(fmu_dir, w / "fmus")
    ssd = (MODELS / "pd.ssd").read_text()
    (w / "pd.ssd").write_text(ssd.replace("../fmus/", "fmus/"))
    for name, (old, new) in SSD_CORRUPTIONS.items():
        assert old in ssd, name
        (w / f"{name}.ssd").write_text(ssd.replace(old, new, 1))
    (w / "garbage.ssd").write_text("<not xml")
    (w / "a_file.txt").write_text("a file\n")
    (w / "existing.csv").write_text("a result that must survive\n")
    for name in ("folder.ssd", "folder.csv", "folder.toml", "folder.fmu"):
        (w / name).mkdir()
    (w / "text.ssp").write_text("not a zip")
    (w / "text.fmu").write_text("not a zip")
    _zip(w / "plain.ssp", "readme.txt")
    _zip(w / "plain.fmu", "readme.txt")
    _log(w / "log.csv")
    _log(w / "log_extra_field.csv", extra="0.005,0.005,0.1,0.5,9")
    _log(w / "log_no_u.csv", header="time,q,qd,torque")
    _log(w / "log_text.csv", extra="0.005,x,0.1,0.5")
    specs = w / "specs"
    specs.mkdir()
    for name, (text, _) in SPECS.items():
        (specs / f"{name}.toml").write_bytes(b"\xff\xfe" if name == "not-utf8" else text.encode())
    for name, text in SPEC_FILES.items():
        (specs / f"{name}.toml").write_text(text)
    quiet = lambda line: None  # noqa: E731
    run_sweep(specs / "ok.toml", w / "done", workers=0, fmu_dir=w / "fmus", log=quiet)
    run_sweep(specs / "ok2d.toml", w / "table2d", workers=0, fmu_dir=w / "fmus", log=quiet)
    _table_with_hash(w / "table2d" / table.CSV_NAME, w / "table2d_hashed", "0123456789abcdef")
    for damaged, source in (("damaged", "done"), ("damaged2d", "table2d")):
        (w / damaged).mkdir()
        lines = (w / source / table.CSV_NAME).read_text().splitlines(keepends=True)
        (w / damaged / table.CSV_NAME).write_text(lines[0] + lines[1].replace(",", ",,", 1) + "".join(lines[2:]))
    (w / "partial").mkdir()
    lines = (w / "done" / table.CSV_NAME).read_text().splitlines(keepends=True)
    (w / "partial" / table.CSV_NAME).write_text("".join(lines[:2]))  # one of the two cells: resumable
    for older, source in (("older", "done"), ("older2d", "table2d")):  # tables without the hash columns
        (w / older).mkdir()
        lines = table.rows(w / source / table.CSV_NAME)
        (w / older / table.CSV_NAME).write_text("\n".join(",".join(line[:-2]) for line in lines) + "\n")
    shutil.copytree(fmu_dir, w / "other_fmus")
    with zipfile.ZipFile(w / "other_fmus" / "HPDOb2.fmu", "a") as archive:
        archive.writestr("documentation/extra.txt", "these are other FMUs")
    (w / "folder_fmus").mkdir()
    (w / "folder_fmus" / "ServoPlant.fmu").mkdir()
    (w / "text_fmus").mkdir()
    (w / "text_fmus" / "ServoPlant.fmu").write_text("not a zip")
    shutil.copytree(fmu_dir, w / "renamed_fmus")
    shutil.copyfile(fmu_dir / "HPDOb2.fmu", w / "renamed_fmus" / "HPDOb1.fmu")
    return w


def _snapshot(folder: Path) -> Dict[str, tuple]:
    """Every file below ``folder``: size, modification time and (below 1 MB: every file but the FMUs) a
    hash of the bytes."""
    files = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            info = p.stat()
            digest = hashlib.sha256(p.read_bytes()).hexdigest() if info.st_size < 1 << 20 else ""
            files[str(p.relative_to(folder))] = (info.st_size, info.st_mtime_ns, digest)
    return files


def run_cli(argv: Sequence[str]) -> Tuple[int, str, str]:
    """``hpdob_fmu.cli.main(argv)`` in this process: exit status, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(list(argv))
        except SystemExit as exit_:
            status = exit_.code
    return status, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("case", CASES, ids=_ids(CASES))
def test_bad_input_is_one_line_naming_the_culprit(case, world, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # default output names land here, not in the repository
    monkeypatch.setenv(cli.CRASH_DIR_VARIABLE, str(tmp_path))
    argv = [a.replace("{w}", str(world)) for a in case.argv]
    before = _snapshot(world)
    status, out, err = run_cli(argv)
    message = [line for line in (out if case.stream == "out" else err).splitlines() if line.strip()]
    everything = out + err
    assert "Traceback" not in everything and "internal error" not in everything, everything
    assert status == case.status, everything
    assert len(message) == 1 and case.culprit.lower() in message[0].lower(), everything
    if case.stream == "err":
        assert message[0].startswith("hpdob-fmu"), message
    assert _snapshot(world) == before  # nothing that existed was touched, nothing new written there
    assert not list(tmp_path.iterdir())  # and nothing was written beside


FAMILIES = (  # family of docs/reliability.md's table: the kinds it holds (by prefix)
    ("number", ("not-finite", "not-a-number", "not-positive", "not-an-integer", "out-of-range", "out-of-bound",
                "too-large", "grid-", "off-grid-", "repeated", "bad-window")),
    ("Boolean", ("not-a-boolean",)),
    ("word", ("unknown-", "no-command", "native-option", "one-axis", "start-values-", "bad-start-value")),
    ("input file", ("parameters-", "noise-report-", "system-", "log-", "spec-missing", "spec-is-a-folder", "spec-extension", "fmu-missing",
                    "fmu-is-a-folder", "fmu-not-a-zip", "fmu-zip-not-fmu", "fmu-dir-", "fmus-")),
    ("file contents", ("ssd-", "spec-", "renamed-fmu")),
    ("output path", ("output-", "plot-", "dest-", "no-table")),
    ("sweep table", ("resume-", "other-", "damaged-")),
)


def family(kind: str) -> str:
    """The family of a kind of wrongness (the first whose prefixes match)."""
    return next(name for name, prefixes in FAMILIES if kind.startswith(prefixes))


def test_counts_by_command_and_kind():
    """The corpus is at least 200 cases over every command (the counts of docs/reliability.md)."""
    by_command = Counter(case.command for case in CASES)
    matrix = Counter((case.command, family(case.kind)) for case in CASES)
    names = [name for name, _ in FAMILIES]
    lines = [f"| command | {' | '.join(names)} | all |", f"|---|{'---|' * (len(names) + 1)}"]
    for command in sorted(by_command):
        label = f"`{command}`" + (" (no or unknown command)" if command == "hpdob-fmu" else "")
        lines.append(f"| {label} | " + " | ".join(str(matrix[command, n] or "") for n in names)
                     + f" | {by_command[command]} |")
    lines.append("| all | " + " | ".join(str(sum(matrix[c, n] for c in by_command)) for n in names)
                 + f" | {len(CASES)} |")
    print("\n" + "\n".join(lines))
    doc = (ROOT / "docs" / "reliability.md").read_text()
    assert "\n".join(lines) in doc and f"holds the rules: {len(CASES)} bad command lines" in doc, \
        "docs/reliability.md: paste the table printed by this test (-s)"
    assert len(CASES) >= 200
    assert set(by_command) >= {c.rsplit(".", 1)[1].replace("_", "-") for c in cli.COMMAND_MODULES}
    assert len({case.argv for case in CASES}) == len(CASES)  # no case twice
