"""``hpdob-fmu check``: the FMUs pass on their embedded references; tampered, truncated and foreign FMUs
give one clear line each and a failing exit code, never a traceback."""

import zipfile

import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.fmu_variables import FMU_NAMES, FMUS

FOLDER = "extra/org.fmi-standard.fmi-ls-ref"


def _copy(src, dest, drop=(), replace=None):
    """``src`` rewritten to ``dest`` without the members ``drop`` and with ``replace`` {member: bytes}."""
    replace = dict(replace or {})
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as b:
        for info in a.infolist():
            if info.filename not in drop:
                b.writestr(info.filename, replace.pop(info.filename, a.read(info)))
        for name, data in replace.items():
            b.writestr(name, data)
    return dest


def _check(capsys, *args):
    code = main(["check", *map(str, args)])
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    return code, out.out


def test_every_fmu_passes_bit_for_bit_in_fmpy_one_line_per_output(fmu_paths, capsys):
    code, out = _check(capsys, *fmu_paths.values())
    assert code == 0, out
    for name in FMU_NAMES:
        outputs = [v.name for v in FMUS[name].variables if v.causality == "output"]
        lines = [line for line in out.splitlines() if line.startswith(f"{fmu_paths[name]} [fmpy] ")]
        assert [line.split("] ")[1].split(":")[0] for line in lines] == outputs
        # the core wrote the result and the FMU calls the same core: no deviation at all
        assert all(" worst deviation 0 at " in line and line.endswith(": ok") for line in lines), lines
        assert f"{fmu_paths[name]}: model description: valid" in out


def test_an_edited_result_fails_naming_the_output_time_and_deviation(fmu_paths, tmp_path, capsys):
    path = f"{FOLDER}/HPDOb2_out.csv"
    with zipfile.ZipFile(fmu_paths["HPDOb2"]) as fmu:
        lines = fmu.read(path).decode().splitlines()
    for row in range(401, 601):  # tau_hat raised by 1 N.m from t = 0.04 s to 0.06 s
        cells = lines[row].split(",")
        cells[1] = repr(float(cells[1]) + 1.0)
        lines[row] = ",".join(cells)
    tampered = _copy(fmu_paths["HPDOb2"], tmp_path / "HPDOb2.fmu", replace={path: "\n".join(lines) + "\n"})
    code, out = _check(capsys, tampered)
    assert code == 1
    line = next(line for line in out.splitlines() if "[fmpy] tau_hat:" in line)
    assert line.startswith(f"{tampered} [fmpy] tau_hat: worst deviation 1 at t = 0.04") and line.endswith(": FAIL")
    outside = int(line.split(", ")[1].split(" of ")[0])
    assert 150 < outside <= 200 and "first outside at t = 0.04" in line  # the band is +-20 samples wide in time
    assert "tau_hat_p: worst deviation 0 " in out  # the untouched outputs still pass


@pytest.mark.parametrize("damage,message", [
    ("no manifest", f"no embedded references ({FOLDER}/fmi-ls-manifest.xml is missing)"),
    ("no result file", "the manifest names extra/org.fmi-standard.fmi-ls-ref/HPDOb1_out.csv, which the FMU lacks"),
    ("manifest not XML", "not well-formed XML"),
    ("result cut short", "has 501 rows, the default experiment of 1000 steps gives 1001"),
    ("input not a number", "not a number"),
    ("truncated", "not a readable FMU (zip archive damaged or truncated"),
])
def test_damaged_fmu_gives_one_clear_error(fmu_paths, tmp_path, capsys, damage, message):
    source, target = fmu_paths["HPDOb1"], tmp_path / "HPDOb1.fmu"
    with zipfile.ZipFile(source) as fmu:
        result = fmu.read(f"{FOLDER}/HPDOb1_out.csv").decode()
    if damage == "no manifest":
        _copy(source, target, drop={f"{FOLDER}/fmi-ls-manifest.xml"})
    elif damage == "no result file":
        _copy(source, target, drop={f"{FOLDER}/HPDOb1_out.csv"})
    elif damage == "manifest not XML":
        _copy(source, target, replace={f"{FOLDER}/fmi-ls-manifest.xml": b"<fmiReferences"})
    elif damage == "result cut short":
        _copy(source, target, replace={f"{FOLDER}/HPDOb1_out.csv": "\n".join(result.splitlines()[:502]) + "\n"})
    elif damage == "input not a number":
        _copy(source, target, replace={f"{FOLDER}/HPDOb1_in.csv": '"time","q","qd","u"\n0.0,0.0,x,0.0\n'})
    else:
        data = source.read_bytes()
        target.write_bytes(data[: len(data) // 2])
    code, out = _check(capsys, target)
    assert code == 1
    assert out.count("\n") == 1 and out.startswith(f"{target}: error: ") and message in out, out


def test_a_foreign_fmu_with_a_reference_fmus_manifest_is_refused(fmu_paths, tmp_path, capsys):
    # a Reference-FMUs-style manifest (result only) whose result names variables this FMU does not have
    manifest = (b'<?xml version="1.0" encoding="UTF-8"?>\n<fmiReferences xmlns:fmi-ls="http://fmi-standard.org/fmi-ls-manifest" '
                b'fmi-ls:fmi-ls-name="org.fmi-standard.fmi-ls-ref" fmi-ls:fmi-ls-version="1.0.0-alpha.1">\n'
                b'<Related type="text/csv" source="BouncingBall_out.csv" role="result" description="Output"/>\n'
                b'</fmiReferences>\n')
    drop = {f"{FOLDER}/{f}" for f in ("fmi-ls-manifest.xml", "HPDOb2_in.csv", "HPDOb2_out.csv")}
    foreign = _copy(fmu_paths["HPDOb2"], tmp_path / "BouncingBall.fmu", drop=drop, replace={
        f"{FOLDER}/fmi-ls-manifest.xml": manifest, f"{FOLDER}/BouncingBall_out.csv": b"time,h,v\n0,1,0\n0.01,0.99,-0.1\n"})
    code, out = _check(capsys, foreign, fmu_paths["PDController"])
    assert code == 1
    assert f"{foreign}: error: " in out and "names ['h', 'v'], which are not outputs of the FMU" in out
    assert f"{fmu_paths['PDController']} [fmpy] u: " in out  # the other FMU is still checked


def test_missing_file_and_unknown_importer(tmp_path, capsys):
    code, out = _check(capsys, tmp_path / "none.fmu")
    assert code == 1 and f"{tmp_path / 'none.fmu'}: error: no such file" in out
    with pytest.raises(SystemExit):
        main(["check", "x.fmu", "--importer", "dymola"])
    assert "invalid choice: 'dymola'" in capsys.readouterr().err


def test_libcosim_and_ecos_run_the_embedded_experiment_too(fmu_paths, capsys):
    from hpdob_fmu.importers.osp import unavailable

    code, out = _check(capsys, fmu_paths["HPDOb2"], "--importer", "libcosim", "--importer", "ecos")
    for tool in ("libcosim", "ecos"):
        reason = unavailable(tool)
        if reason:
            assert f"[{tool}]: skipped: {reason}" in out
        else:  # Jacobi importers with their own clocks: inside the band, not bit for bit
            assert all(f"HPDOb2.fmu [{tool}] {o}: " in out for o in ("tau_hat", "tau_hat_p", "delta_hat"))
    assert code == 0, out
