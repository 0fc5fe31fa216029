"""The C host (``fmi_host``, no Python in its process, no preload) runs every native FMU, FMI 2.0 and
3.0, and writes the same bits as fmpy's ``simulate_fmu`` of the same FMU; it exits non-zero with
the FMU's message on any status other than OK; the PythonFMU flavour cannot be loaded by it.  It
also runs a clocked FMI 3.0 FMU tick by tick (Event Mode, no Python) to the bits of the FMI 2.0 FMU."""

from __future__ import annotations

import lief
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from host_helpers import (N_STEPS, PARAMETERS, clean_env, input_table, parameter_text, read_csv, run_host, unpack,
                          write_csv)
from hpdob_fmu.core.fmu_variables import FMU_NAMES

CASES = [pytest.param(name, version, id=f"{name}-fmi{version}") for version in (2, 3) for name in FMU_NAMES]


def _bits(column) -> np.ndarray:
    return np.ascontiguousarray(column, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("name, fmi_version", CASES)
def test_host_output_equals_fmpy_bit_for_bit(name, fmi_version, c_host, native_fmus, unpacked_native, tmp_path):
    fmu = native_fmus(fmi_version)[name]
    md = read_model_description(str(fmu))
    step = float(md.defaultExperiment.stepSize)
    stop = N_STEPS * step
    inputs = input_table(name, step)
    parameters = PARAMETERS[name]
    *by_name, by_reference = parameters
    reference = {v.name: v.valueReference for v in md.modelVariables}[by_reference]
    assignments = [f"{n}={parameter_text(parameters[n])}" for n in by_name]
    assignments.append(f"{reference}={parameter_text(parameters[by_reference])}")
    out = tmp_path / "host.csv"
    result = run_host(c_host, unpacked_native(name, fmi_version),
                      ["--input", str(write_csv(tmp_path / "in.csv", inputs)), "--output", str(out),
                       "--stop", repr(stop), "--step", repr(step)], assignments)
    assert result.returncode == 0, result.stderr
    host = read_csv(out)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    expected = simulate_fmu(str(fmu), start_values=parameters, input=inputs, output=outputs, stop_time=stop,
                            output_interval=step)
    assert list(host.dtype.names) == ["time", *outputs]
    assert len(host) == len(expected) == N_STEPS + 1
    for column in host.dtype.names:
        differ = np.flatnonzero(_bits(host[column]) != _bits(expected[column]))
        assert differ.size == 0, (f"{name} FMI {fmi_version}: {column} differs from fmpy at {differ.size} rows, "
                                  f"first t = {host['time'][differ[0]]}: {host[column][differ[0]]!r} vs "
                                  f"{expected[column][differ[0]]!r}")


@pytest.mark.parametrize("name", ("HPDOb2", "PDController"))
def test_host_runs_a_clocked_fmu_tick_by_tick_to_the_bits_of_the_fmi2_fmu(name, c_host, unpacked_native, tmp_path):
    from hpdob_fmu.fmus.native.fmu import build_native

    clocked, = build_native(tmp_path / "clocked", names=[name], fmi_version=3, clocked=True)
    step = read_model_description(str(clocked)).defaultExperiment.stepSize
    options = ["--input", str(write_csv(tmp_path / "in.csv", input_table(name, float(step)))), "--stop",
               repr(N_STEPS * float(step)), "--step", repr(float(step))]
    assignments = [f"{n}={parameter_text(v)}" for n, v in PARAMETERS[name].items()]
    runs = {}
    for label, folder in (("clocked", unpack(clocked, tmp_path / "unpacked")), ("fmi2", unpacked_native(name, 2))):
        result = run_host(c_host, folder, [*options, "--output", str(tmp_path / f"{label}.csv")], assignments,
                          env=clean_env())
        assert result.returncode == 0, (label, result.stderr)
        runs[label] = (tmp_path / f"{label}.csv").read_text()
    assert len(runs["clocked"].splitlines()) == N_STEPS + 2  # header, the preview, one row per tick
    assert runs["clocked"] == runs["fmi2"]  # %.17g: the same doubles


@pytest.mark.parametrize("name, fmi_version", CASES)
def test_native_binary_needs_no_python(name, fmi_version, unpacked_native):
    """No NEEDED libpython and no undefined Python symbol: nothing but libc/libm comes with the FMU."""
    folder = unpacked_native(name, fmi_version)
    binaries = sorted((folder / "binaries").glob("*linux*/*.so"))  # x86_64, and aarch64 where zig builds it
    assert binaries
    for binary in binaries:
        elf = lief.parse(str(binary))
        assert not [lib for lib in elf.libraries if "python" in lib.lower()], (binary, elf.libraries)
        python_symbols = [s.name for s in elf.imported_symbols if s.name.startswith(("Py", "_Py"))]
        assert python_symbols == [], binary


def test_host_itself_needs_no_python(c_host):
    assert [lib for lib in lief.parse(str(c_host)).libraries if "python" in lib.lower()] == []


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_bad_parameter_exits_non_zero_with_the_message(fmi_version, c_host, unpacked_native):
    result = run_host(c_host, unpacked_native("ConventionalDOb", fmi_version), ["--quiet"], ["Jn=-1"])
    assert result.returncode == 1
    assert "ERROR" in result.stderr and "Jn" in result.stderr and "-1" in result.stderr, result.stderr


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_refused_step_exits_non_zero_with_the_message(fmi_version, c_host, unpacked_native):
    """A doStep of twice the sampling period is refused (Error): the host stops and says so; it does
    not read the refusal as a normal end of the simulation."""
    folder = unpacked_native("HPDOb1", fmi_version)
    step = float(read_model_description(str(folder)).defaultExperiment.stepSize)
    result = run_host(c_host, folder, ["--quiet", "--step", repr(2 * step), "--stop", repr(10 * step)])
    assert result.returncode == 1
    assert "DoStep at t = 0 returned ERROR" in result.stderr, result.stderr


def test_pythonfmu_flavour_cannot_be_loaded_known_limitation(c_host, tmp_path):
    """Known limitation of the PythonFMU flavour, not a failure of ours: its binary leaves the CPython
    API to be resolved by the host process and has no NEEDED libpython, so a host without Python
    (this one, Reference-FMUs' fmusim, most FMI tools) cannot load it without an LD_PRELOAD."""
    from hpdob_fmu.fmus.pythonfmu import build_all

    (fmu,) = build_all(tmp_path / "pythonfmu", names=["ConventionalDOb"])
    result = run_host(c_host, unpack(fmu, tmp_path / "unpacked"), env=clean_env())
    assert result.returncode == 2
    assert "undefined symbol: _Py_NoneStruct" in result.stderr, result.stderr
