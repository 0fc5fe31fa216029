"""Master faults: an FMU that fails mid-run (refused step, Fatal, bad parameter), a disk
that cannot take the output file, Ctrl-C.  Each gives a clear error, frees every instance, keeps
the rows recorded up to the fault, and never leaves an output file half-written without saying so.

``tests/cosim/test_bad_systems.py`` covers the error messages of bad systems and of a plant that
fails mid-run; here: what is released and written around such faults.
"""

from __future__ import annotations

import errno
import functools
import os
import select
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

from hpdob_fmu import cli
from hpdob_fmu.core.errors import CosimError
from hpdob_fmu.cosim import instances as instances_module
from hpdob_fmu.cosim.master import Master
from .reliability_helpers import MODELS, command_output, hpdob_fmu, hpdob_fmu_command, read_csv

OVERFLOW = {"plant.step_load": 1e308, "plant.step_time": 0.05}  # the plant refuses its step at t = 0.05 s


@pytest.fixture
def calls(monkeypatch):
    """Counts of ``freeInstance`` and ``fmi2Terminate`` per instance name, and the extracted folders."""
    counts = {"free": [], "terminate": [], "extracted": []}
    free, terminate = FMU2Slave.freeInstance, FMU2Slave.fmi2Terminate

    def counting_free(self):
        counts["free"].append(self.instanceName)
        return free(self)

    @functools.wraps(terminate)  # fmpy reads the argument types from the signature
    def counting_terminate(self, c):
        counts["terminate"].append(self.instanceName)
        return terminate(self, c)

    import fmpy

    extract = fmpy.extract

    def recording_extract(*args, **kwargs):
        counts["extracted"].append(extract(*args, **kwargs))
        return counts["extracted"][-1]

    monkeypatch.setattr(FMU2Slave, "freeInstance", counting_free)
    monkeypatch.setattr(FMU2Slave, "fmi2Terminate", counting_terminate)
    monkeypatch.setattr(fmpy, "extract", recording_extract)
    return counts


def _terminated_by_master(calls) -> list:
    return sorted(set(calls["terminate"]))


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_fmu_failing_mid_run_frees_every_instance_and_keeps_the_rows(system, calls, schedule):
    master = Master(system("dob_g0.15"), schedule=schedule,
                    start_values={**OVERFLOW, "controller.Jn": 0.25, "observer.Jn": 0.25})
    with pytest.raises(CosimError) as info:
        master.run(stop_time=0.2)
    assert info.value.component == "plant"
    assert sorted(calls["free"]) == ["controller", "observer", "plant"]
    assert _terminated_by_master(calls) == ["controller", "observer"]  # not the failed plant: FMI says free only
    assert calls["extracted"] and not any(Path(d).exists() for d in calls["extracted"])
    rows = info.value.result
    assert 495 <= len(rows) <= 501 and all(np.all(np.isfinite(rows[c])) for c in rows.dtype.names)


def _failing_do_step(monkeypatch, component: str, at_step: int, status: int):
    """Make ``component``'s fmi2DoStep return ``status`` from macro step ``at_step`` on."""
    original = instances_module.Instance.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        if self.name == component:
            do_step, count = self.do_step, [0]

            def failing(*a):
                count[0] += 1
                return status if count[0] > at_step else do_step(*a)

            self.do_step = failing

    monkeypatch.setattr(instances_module.Instance, "__init__", init)


def test_fmu_fatal_mid_run_is_freed_without_other_calls(system, calls, monkeypatch):
    _failing_do_step(monkeypatch, "controller", at_step=300, status=4)
    with pytest.raises(CosimError) as info:
        Master(system("hpdob1_g0.15")).run(stop_time=0.1)
    assert "component 'controller': fmi2DoStep returned Fatal at t = 0.03" in str(info.value)
    assert sorted(calls["free"]) == ["controller", "observer", "plant"]
    assert "controller" not in calls["terminate"]
    assert len(info.value.result) == 301  # t = 0 .. 0.03, the rows before the failed macro step


def test_failure_at_initialization_frees_every_instance(system, calls):
    with pytest.raises(CosimError, match="g_o = 2.5"):
        Master(system("hpdob2_g0.15"), start_values={"observer.g_o": 2.5}).run(stop_time=0.01)
    assert sorted(calls["free"]) == ["controller", "observer", "plant"]
    assert calls["terminate"] == []  # none left initialization mode: nothing to terminate


# -- the output file ---------------------------------------------------------------------------------


def _files(folder: Path) -> list:
    return sorted(p.name for p in folder.iterdir())


def test_output_in_a_folder_that_is_a_file_fails_before_running_with_one_line(tmp_path, fmu_dir):
    (tmp_path / "afile").write_text("not a folder")
    result = hpdob_fmu("simulate", MODELS / "pd.ssd", "--fmu-dir", fmu_dir, "--stop-time", "0.01",
                       "--output-file", tmp_path / "afile" / "out.csv", cwd=tmp_path)
    assert result.returncode == 1, command_output(result)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0].startswith("hpdob-fmu simulate: error:") and str(tmp_path / "afile") in lines[0]
    assert "partial" not in lines[0]
    assert _files(tmp_path) == ["afile"] and (tmp_path / "afile").read_text() == "not a folder"


def _disk_full_after(monkeypatch, n_bytes: int):
    """Let every CSV write fail with ENOSPC after ``n_bytes`` of rows (a full disk)."""
    from hpdob_fmu.cosim import result_formats

    def full_disk_write(self, times, values):
        self.file.write(b"0.0,1.0\n"[:n_bytes])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.file.name)

    monkeypatch.setattr(result_formats.CsvEncoder, "write", full_disk_write)


def test_full_disk_leaves_no_half_written_output_and_says_so(tmp_path, fmu_dir, monkeypatch, capsys):
    _disk_full_after(monkeypatch, 12)
    out = tmp_path / "run.csv"
    out.write_text("the previous result\n")
    code = cli.main(["simulate", str(MODELS / "pd.ssd"), "--fmu-dir", str(fmu_dir), "--stop-time", "0.01",
                     "--output-file", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hpdob-fmu simulate: error:"), err
    assert "No space left on device" in lines[0] and str(out) in lines[0] and "left as it was" in lines[0]
    assert out.read_text() == "the previous result\n" and _files(tmp_path) == ["run.csv"]


def test_full_disk_while_saving_the_rows_of_a_failure_keeps_the_failure_message(tmp_path, fmu_dir, monkeypatch,
                                                                                capsys):
    _disk_full_after(monkeypatch, 5)
    out = tmp_path / "run.csv"
    code = cli.main(["simulate", str(MODELS / "pd.ssd"), "--fmu-dir", str(fmu_dir), "--stop-time", "0.2",
                     "--output-file", str(out), "--start-values", *[str(x) for kv in OVERFLOW.items() for x in kv]])
    err = capsys.readouterr().err
    assert code == 1
    assert "could not be written" in err and "No space left on device" in err
    assert err.strip().splitlines()[-1].startswith("hpdob-fmu simulate: error: component 'plant'"), err
    assert _files(tmp_path) == []


def test_output_to_a_device_is_written_in_place(tmp_path, fmu_dir):
    """A character device (here a private copy of /dev/full, which takes no data) is written directly:
    writing ``<name>.partial`` next to it and renaming would replace the device by a regular file."""
    device = tmp_path / "full"
    try:
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 7))  # /dev/full's numbers
    except PermissionError:
        pytest.skip("creating a device node needs root")
    result = hpdob_fmu("simulate", MODELS / "pd.ssd", "--fmu-dir", fmu_dir, "--stop-time", "0.01",
                       "--output-file", device, cwd=tmp_path)
    assert result.returncode == 1, command_output(result)
    assert "No space left on device" in result.stderr and "Traceback" not in result.stderr
    assert stat.S_ISCHR(device.stat().st_mode) and _files(tmp_path) == ["full"]


# -- Ctrl-C ----------------------------------------------------------------------------------------------


def test_ctrl_c_inside_an_fmu_interrupts_the_run_between_macro_steps(system, calls, monkeypatch):
    """A SIGINT that arrives while an FMU runs its Python code: the master stops after that macro step
    (before, PythonFMU turned the KeyboardInterrupt into fmi2Fatal: a misleading FMU error)."""
    original = instances_module.Instance.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        if self.name == "plant":  # the plant's slave class, in its private bundle (same interpreter)
            slave = next(m for n, m in sys.modules.items() if n.endswith("_ServoPlant_slave")).ServoPlant
            advance, count = slave.advance, [0]

            def advance_then_ctrl_c(fmu, *a):
                count[0] += 1
                if count[0] == 250:
                    signal.raise_signal(signal.SIGINT)  # handled while still inside the FMU's code
                return advance(fmu, *a)

            monkeypatch.setattr(slave, "advance", advance_then_ctrl_c)

    monkeypatch.setattr(instances_module.Instance, "__init__", init)
    with pytest.raises(KeyboardInterrupt) as info:
        Master(system("hpdob2_g0.15")).run(stop_time=0.1)
    assert len(info.value.result) == 251  # rows of t = 0 .. 0.025: the interrupted step completed
    assert sorted(calls["free"]) == ["controller", "observer", "plant"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _read_until(stream, marker: bytes, seconds: float) -> bytes:
    """Read ``stream`` until ``marker`` appears (bounded by ``seconds``, without sleeping)."""
    seen, deadline = b"", time.monotonic() + seconds
    while marker not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([stream], [], [], max(deadline - time.monotonic(), 0.0))
        chunk = os.read(stream.fileno(), 65536) if ready else b""
        if ready and not chunk:
            break  # the process ended
        seen += chunk
    return seen


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_ctrl_c_on_the_command_line(tmp_path, fmu_dir, schedule):
    out = tmp_path / "run.csv"
    command = hpdob_fmu_command("simulate", MODELS / "pd.ssd", "--fmu-dir", fmu_dir, "--stop-time", "100",
                                "--schedule", schedule, "--output-interval", "0.001", "--output-file", out,
                                "--progress")
    process = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        progress = _read_until(process.stderr, b"k/1.00M", 120)  # tqdm: 1000 macro steps done, or more
        assert b"k/1.00M" in progress, progress
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        process.kill()
    stderr = (progress + stderr).decode(errors="replace")
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "Fatal" not in stderr
    assert stderr.rstrip().endswith("hpdob-fmu simulate: interrupted")
    kept = tmp_path / "run_interrupted.csv"
    assert f"rows recorded before the interruption are in {kept}" in stderr
    n = int(stderr.split(" rows recorded before the interruption")[0].rsplit(" ", 1)[-1])
    data = read_csv(kept)
    assert len(data) == n >= 2
    np.testing.assert_allclose(data["time"], np.arange(n) * 1e-3, rtol=0, atol=1e-12)
    assert not out.exists() and _files(tmp_path) == ["run_interrupted.csv"]
