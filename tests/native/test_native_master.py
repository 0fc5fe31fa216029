"""The master on the native flavours: FMI 2.0 and FMI 3.0 Co-Simulation FMUs in the same loop.

Every configuration of ``models/`` under both schedules, with the native FMI 2.0 FMUs and with the
native FMI 3.0 FMUs, equals the monolithic reference (:mod:`hpdob_fmu.loop.monolithic`, the Python core)
bit for bit, and so the two versions equal each other; the command line gives the same file with
either folder; an FMI 3.0 FMU's refusal reaches the error with its message.
"""

from __future__ import annotations

import csv
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu import cli

from hpdob_fmu.fmus import flavours
from hpdob_fmu.core.errors import CosimError
from hpdob_fmu.loop.configurations import CONFIGURATIONS
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import read_ssd
from hpdob_fmu.loop.monolithic import simulate
from hpdob_fmu.loop.configurations import BY_KEY, loop_config
from hpdob_fmu.loop.monolithic import MASTER_COLUMNS as COLUMNS  # master column -> reference field
from hpdob_fmu.verification.matrix import JACOBI_JN

MODELS = Path(__file__).resolve().parents[2] / "models"
KEYS = [c.key for c in CONFIGURATIONS]
NATIVE = ("native2", "native3")

pytestmark = pytest.mark.skipif(importlib.util.find_spec("hpdob_fmu.fmus.native") is None,
                                reason="the native flavour (hpdob_fmu.fmus.native) is not in this checkout")


@pytest.fixture(scope="module")
def native_dirs(tmp_path_factory):
    """``{flavour: folder}`` of the native FMI 2.0 and 3.0 FMUs, built once for the module."""
    root = tmp_path_factory.mktemp("native_flavours")
    return {flavour: flavours.build(flavour, root / flavour) for flavour in NATIVE}


def _compare(result, reference):
    assert len(result) == len(reference)
    np.testing.assert_array_equal(result["time"], reference["time"])
    compared = [c for c in COLUMNS if c in result.dtype.names]
    for column in compared:
        np.testing.assert_array_equal(result[column], reference[COLUMNS[column]], err_msg=column)
    assert len(compared) >= 7 and np.all(np.isfinite(result["plant.q"]))


def test_the_folders_hold_the_flavours_they_were_built_as(native_dirs):
    assert {flavour: flavours.detect(d) for flavour, d in native_dirs.items()} == {f: f for f in NATIVE}


@pytest.mark.parametrize("flavour", NATIVE)
@pytest.mark.parametrize("key", KEYS)
def test_gauss_seidel_equals_the_reference_bit_for_bit(native_dirs, flavour, key):
    system = read_ssd(MODELS / f"{key}.ssd", fmu_dir=native_dirs[flavour])
    result = Master(system, "gauss-seidel").run(stop_time=0.5)
    _compare(result, simulate(loop_config(BY_KEY[key]), 5_000, "gauss-seidel"))


@pytest.mark.parametrize("flavour", NATIVE)
@pytest.mark.parametrize("key", ["pd", "dob_g0.25", "hpdob2_g0.15"])
def test_jacobi_equals_the_reference_bit_for_bit(native_dirs, flavour, key):
    system = read_ssd(MODELS / f"{key}.ssd", fmu_dir=native_dirs[flavour])
    overrides = {f"{c.name}.Jn": JACOBI_JN for c in system.components if c.name != "plant"}
    result = Master(system, "jacobi", start_values=overrides).run(stop_time=0.5)
    _compare(result, simulate(loop_config(BY_KEY[key], JACOBI_JN), 5_000, "jacobi"))


def _simulate_csv(ssd: Path, fmu_dir: Path, out: Path):
    code = cli.main(["simulate", str(ssd), "--fmu-dir", str(fmu_dir), "--stop-time", "0.2",
                     "--output-file", str(out), "--start-values", "plant.step_load", "0.7"])
    assert code == 0
    with open(out, newline="") as f:
        return list(csv.reader(f))


def test_simulate_gives_the_same_file_with_fmi2_and_fmi3_fmus(native_dirs, tmp_path):
    ssd = MODELS / "hpdob1_g0.15.ssd"
    rows2 = _simulate_csv(ssd, native_dirs["native2"], tmp_path / "fmi2.csv")
    rows3 = _simulate_csv(ssd, native_dirs["native3"], tmp_path / "fmi3.csv")
    assert len(rows2) == 2_002 and rows2 == rows3  # header + 2001 rows, every character the same


def test_an_fmi3_refusal_names_the_component_and_carries_the_fmu_message(native_dirs):
    system = read_ssd(MODELS / "hpdob2_g0.15.ssd", fmu_dir=native_dirs["native3"])
    with pytest.raises(CosimError) as caught:
        Master(system, start_values={"observer.g_o": 2.5}).run(stop_time=0.01)
    message = str(caught.value)
    assert "component 'observer'" in message and "fmi3ExitInitializationMode" in message, message
    assert "g_o = 2.5" in message, message  # the FMU's own log line, through the FMI 3.0 logMessage callback


@pytest.fixture
def python_loop(monkeypatch):
    """The master's Python loop instead of the C one (kernel.py), for this test."""
    from hpdob_fmu.cosim import kernel

    monkeypatch.setattr(kernel, "_LIBRARY", [None])


@pytest.mark.parametrize("flavour", NATIVE)
@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_the_c_loop_gives_the_python_loops_rows(native_dirs, flavour, schedule, monkeypatch):
    from hpdob_fmu.cosim import kernel

    assert kernel.library() is not None, "the C loop was not compiled: nothing to compare"
    system = read_ssd(MODELS / "hpdob2_g0.15.ssd", fmu_dir=native_dirs[flavour])
    overrides = {"controller.Jn": JACOBI_JN, "observer.Jn": JACOBI_JN} if schedule == "jacobi" else None
    record = ["plant.q", "observer.tau_hat", "controller.u"]
    kwargs = dict(stop_time=1.0, output_interval=3e-4, record=record)  # 10 000 steps: chunks and a remainder
    in_c = Master(system, schedule, start_values=overrides).run(**kwargs)
    monkeypatch.setattr(kernel, "_LIBRARY", [None])
    in_python = Master(system, schedule, start_values=overrides).run(**kwargs)
    assert in_c.dtype.names == ("time", *record) and len(in_c) == 3_334
    for column in in_c.dtype.names:
        np.testing.assert_array_equal(in_c[column], in_python[column], err_msg=column)


@pytest.mark.parametrize("flavour", NATIVE)
@pytest.mark.parametrize("loop", ["c", "python"])
def test_a_refused_step_mid_run_names_component_function_and_time_and_keeps_the_rows(native_dirs, flavour, loop,
                                                                                      request):
    if loop == "python":
        request.getfixturevalue("python_loop")
    system = read_ssd(MODELS / "dob_g0.15.ssd", fmu_dir=native_dirs[flavour])
    h = system.step_size
    points = [k * h for k in range(11)]
    steps = [h] * 5 + [2 * h] + [h] * 4  # the sixth step is two samples long: the discrete FMUs refuse it
    with pytest.raises(CosimError) as caught:
        Master(system).run(timing=(points, steps))
    message, rows = str(caught.value), caught.value.result
    assert "component 'observer'" in message and f"fmi{flavour[-1]}DoStep returned Error" in message, message
    assert f"t = {points[5]!r}" in message and "refused" in message, message
    assert len(rows) == 6 and list(rows["time"]) == points[:6]  # the rows before the refused step


def test_verify_runs_the_matrix_on_both_native_flavours_with_a_flavour_column(native_dirs, capsys):
    code = cli.main(["verify", "--quick", "--fmu-dir", str(native_dirs["native2"]), "--fmu-dir",
                     str(native_dirs["native3"]), "--checks", "validate", "replay", "gauss-seidel"])
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith(("native2 ", "native3 "))]
    assert code == 0, out
    for flavour in NATIVE:  # validate 5, replay 3 observers x 3 tools, closed loops 3
        assert len([r for r in rows if r.startswith(flavour)]) == 5 + 9 + 3, out
    ecos_fmi3 = [r for r in rows if r.startswith("native3") and " replay " in r and re.search(r"\secos\s", r)]
    assert len(ecos_fmi3) == 3 and all(re.search(r"\spass(\s|$)", r) for r in ecos_fmi3), out  # ecos runs FMI 3.0 too
    for r in rows:
        assert re.search(r"\spass(\s|$)", r) or (r.startswith("native3") and "skipped  libcosim runs FMI 2.0" in r), r


def test_an_fmu_that_refuses_to_instantiate_fails_the_run_in_one_line_with_its_log(native_dirs, tmp_path, capsys):
    """fmpy raises a bare Exception when fmi2Instantiate returns NULL: the master turns it into an error
    naming the component, the FMU and the FMU's own log message (here: a GUID edited in the archive)."""
    import shutil
    import zipfile

    for fmu in native_dirs["native2"].glob("*.fmu"):
        if fmu.name != "HPDOb2.fmu":
            shutil.copy(fmu, tmp_path / fmu.name)
    with zipfile.ZipFile(native_dirs["native2"] / "HPDOb2.fmu") as source, \
            zipfile.ZipFile(tmp_path / "HPDOb2.fmu", "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb'guid="\{.', b'guid="{X', data, count=1)
            target.writestr(item, data)
    code = cli.main(["simulate", str(MODELS / "hpdob2_g0.15.ssd"), "--fmu-dir", str(tmp_path), "--stop-time", "0.01"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert "component 'observer': cannot load or instantiate" in err and "fmuGUID does not match this binary" in err
