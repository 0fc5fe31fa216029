"""FMI call sequences (``call_scripts.py``) on every native FMU, FMI 2.0 and 3.0, Co-Simulation and
Model Exchange instances, replayed by the C host with no Python in the process: under AddressSanitizer + UBSan (host and FMU binary, the latter
compiled from the FMU's own ``sources/``) and under valgrind (the FMU's shipped binary), with zero
findings and every hand-written call returning the status it expects.  The counts are printed
(``-s``)."""

from __future__ import annotations

import re
import shutil

import pytest
from fmpy import read_model_description

from call_scripts import Fmu, script
from host_helpers import SANITIZE, SANITIZER_ENV, clean_env, compile_host, compile_sanitized_binary, run_host
from hpdob_fmu.core.fmu_variables import FMU_NAMES, FMUS

CASES = [pytest.param(name, version, id=f"{name}-fmi{version}") for version in (2, 3) for name in FMU_NAMES]
N_RANDOM = 40  # random Co-Simulation sequences per FMU and version, of 40 calls each
N_RANDOM_ME = 20  # random Model Exchange sequences, of 40 calls each
N_SEQUENCES = 5 + N_RANDOM + 3 + N_RANDOM_ME  # with the five (CS) and three (ME) hand-written ones
FINDINGS = re.compile(r"ERROR: AddressSanitizer|ERROR: LeakSanitizer|runtime error:|==\d+== (Invalid|Conditional|"
                      r"Use of uninitialised|Mismatched|Syscall param)|definitely lost in|indirectly lost in")


@pytest.fixture(scope="module")
def sanitized_host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("asan") / "fmi_host", flags=("-O1", *SANITIZE))


def _script(name: str, fmi_version: int, folder, tmp_path) -> str:
    fmu = Fmu(read_model_description(str(folder)))
    bound = "J" if name == "ServoPlant" else "Jn"
    assert fmu.me, f"{name} FMI {fmi_version} has no Model Exchange interface"
    text = script(fmu, FMUS[name].fixed_step, f"Set{fmu.parameters[0].type} 0 {bound} -1", N_RANDOM,
                  seed=sum(map(ord, name)) + fmi_version, n_random_me=N_RANDOM_ME)
    path = tmp_path / f"{name}{fmi_version}.script"
    path.write_text(text)
    return str(path)


def _check(result, what: str) -> int:
    output = result.stdout + result.stderr
    findings = FINDINGS.findall(output)
    assert not findings, f"{what}: {len(findings)} findings\n{output[-4000:]}"
    assert result.returncode == 0, f"{what}: exit {result.returncode}\n{output[-4000:]}"
    calls = int(re.search(r"calls: (\d+), status mismatches: 0", result.stdout).group(1))
    print(f"{what}: {N_SEQUENCES} sequences, {calls} calls, 0 findings")
    return calls


@pytest.mark.parametrize("name, fmi_version", CASES)
def test_call_sequences_under_asan_and_ubsan(name, fmi_version, sanitized_host, unpacked_native, tmp_path):
    folder = unpacked_native(name, fmi_version)
    binary = compile_sanitized_binary(folder, tmp_path / f"{name}_asan.so")
    path = _script(name, fmi_version, folder, tmp_path)
    result = run_host(sanitized_host, folder, ["--quiet", "--script", path, "--binary", str(binary)],
                      env=clean_env(**SANITIZER_ENV))
    calls = _check(result, f"{name} FMI {fmi_version} ASan+UBSan")
    assert calls > 1000


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed: apt-get install valgrind")
@pytest.mark.parametrize("name, fmi_version", CASES)
def test_call_sequences_under_valgrind(name, fmi_version, c_host, unpacked_native, tmp_path):
    folder = unpacked_native(name, fmi_version)
    path = _script(name, fmi_version, folder, tmp_path)
    result = run_host(c_host, folder, ["--quiet", "--script", path],
                      prefix=["valgrind", "-q", "--error-exitcode=99", "--leak-check=full",
                              "--errors-for-leak-kinds=definite,indirect"])
    calls = _check(result, f"{name} FMI {fmi_version} valgrind")
    assert calls > 1000
