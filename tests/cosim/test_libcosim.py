"""The OSP importers (libcosim, ecos) on our FMUs and systems: docs/design.md section 5, items 2 and 4.

* Open-loop replay of each observer FMU = the core, sample by sample (row ``k + 1`` after the
  ``doStep`` from ``t_k`` is sample ``k``).
* Each observer configuration, Jacobi, 0.5 s: the importer on the SSP system = the fmpy master on
  the same file, within 1e-12 of the signals' size at ``Ts = 1e-4`` on the master's own times
  ``t0 + k h`` (the importers form their times differently and the plant integrates over the step
  it is given), bit for bit when the master repeats the importer's times and steps
  (``Master.run(timing=...)``), and bit for bit at the dyadic step ``2^-9 s``.
"""

import shutil
from dataclasses import replace

import numpy as np
import pytest

from conftest import MODELS
from hpdob_fmu.core.errors import CosimError, HpdobError
from hpdob_fmu.core.fmu_records import run_core
from hpdob_fmu.importers import osp
from hpdob_fmu.loop.configurations import NOMINAL, TS
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import read_ssd
from hpdob_fmu.verification.matrix import REPLAY_PARAMETERS, max_deviation, output_units

KEYS = ["dob_g0.15", "hpdob1_g0.15", "hpdob2_g0.15"]
TOOLS = [pytest.param(t, marks=pytest.mark.skipif(bool(osp.unavailable(t)), reason=str(osp.unavailable(t))))
         for t in osp.TOOLS]
JACOBI_JN = 0.25  # Jn/J = 2: stable under Jacobi delays
STOP_TIME = 0.5
DYADIC = 2.0 ** -9
PARAMETERS = REPLAY_PARAMETERS  # non-default gains and start, as in hpdob-fmu verify


def _measurements(n=1500, seed=11):
    """Seeded smooth q(k), qd(k) with noise and a random torque sequence u(k-1)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TS
    qd = 2.0 * np.sin(2 * np.pi * 3.0 * t) + rng.normal(0.0, 1e-3, n)
    q = 0.1 + np.cumsum(qd) * TS
    u = np.concatenate([[0.0], 0.8 * np.sin(2 * np.pi * 5.0 * t[:-1]) + rng.uniform(-0.2, 0.2, n - 1)])
    return {"q": q, "qd": qd, "u": u}


@pytest.mark.parametrize("tool", TOOLS)
@pytest.mark.parametrize("name", list(PARAMETERS))
def test_replay_of_each_observer_equals_the_core(fmu_dir, name, tool):
    seq = _measurements()
    parameters = dict(NOMINAL, **PARAMETERS[name])
    expected = {o: values[1:] for o, values in run_core(name, parameters, seq).outputs.items()}  # row k+1: sample k
    got = osp.replay(fmu_dir / f"{name}.fmu", seq, TS, parameters, tool=tool)
    assert len(got) == len(seq["q"]) + 1
    np.testing.assert_allclose(got["time"], np.arange(len(got)) * TS, rtol=1e-12, atol=1e-15)
    assert got["tau_hat"][0] == PARAMETERS[name]["tau_hat_start"]  # row 0: after initialisation
    for output in got.dtype.names[1:]:
        np.testing.assert_allclose(got[output][1:], expected[output], rtol=1e-12, atol=1e-15, err_msg=output)
    assert np.ptp(expected["tau_hat"]) > 0.1


@pytest.fixture(scope="module")
def jacobi_master(fmu_dir):
    """``(key, h) ->`` the fmpy master's Jacobi run of the system with the start values used."""
    runs = {}

    def run(key, h=TS):
        if (key, h) not in runs:
            system = read_ssd(MODELS / f"{key}.ssd", fmu_dir=fmu_dir)
            values = {"controller.Jn": JACOBI_JN, "observer.Jn": JACOBI_JN}
            if h != TS:
                values.update({"controller.Ts": h, "observer.Ts": h})
                system = replace(system, step_size=h)
            runs[key, h] = (Master(system, "jacobi", start_values=values).run(stop_time=STOP_TIME), values, system)
        return runs[key, h]

    return run


@pytest.mark.parametrize("tool", TOOLS)
@pytest.mark.parametrize("key", KEYS)
def test_jacobi_master_equals_the_importer_on_the_same_system(fmu_dir, jacobi_master, key, tool):
    expected, values, system = jacobi_master(key)
    got = osp.run_ssp(MODELS / f"{key}.ssd", len(expected) - 1, fmu_dir=fmu_dir, start_values=values, tool=tool)
    assert got.dtype.names[0] == "time" and set(got.dtype.names) == set(expected.dtype.names)
    units = output_units({c.name: c.fmu for c in system.components})
    deviation, where = max_deviation(got, expected, [(c, c) for c in got.dtype.names], units, got["time"])
    assert deviation <= 1e-12, where
    assert np.ptp(got["observer.tau_hat"]) > 0.1


@pytest.mark.parametrize("tool", TOOLS)
@pytest.mark.parametrize("key", KEYS)
def test_importer_equals_master_bit_for_bit_on_the_importers_times(fmu_dir, jacobi_master, key, tool):
    expected, values, system = jacobi_master(key)
    got = osp.run_ssp(MODELS / f"{key}.ssd", len(expected) - 1, fmu_dir=fmu_dir, start_values=values, tool=tool)
    timing = (got["time"], osp.step_sizes(tool, got["time"], TS))
    same = Master(system, "jacobi", start_values=values).run(timing=timing)
    np.testing.assert_array_equal(same["time"], got["time"])
    for column in expected.dtype.names:
        np.testing.assert_array_equal(got[column], same[column], err_msg=column)


@pytest.mark.parametrize("tool", TOOLS)
def test_importer_equals_master_bit_for_bit_at_a_dyadic_step(fmu_dir, jacobi_master, tool):
    expected, values, _ = jacobi_master("hpdob2_g0.15", DYADIC)
    got = osp.run_ssp(MODELS / "hpdob2_g0.15.ssd", len(expected) - 1, fmu_dir=fmu_dir, start_values=values,
                           step_size=DYADIC, tool=tool)
    for column in expected.dtype.names:
        np.testing.assert_array_equal(got[column], expected[column], err_msg=column)


def test_prepare_ssd_rewrites_sources_start_values_and_step(fmu_dir, tmp_path):
    moved = tmp_path / "elsewhere"
    shutil.copytree(fmu_dir, moved)
    ssd = osp.prepare_ssd(MODELS / "hpdob1_g0.15.ssd", tmp_path, fmu_dir=moved,
                               start_values={"observer.g_o": 0.3, "controller.use_dob": False, "plant.seed": 4},
                               step_size=2e-4)
    system = read_ssd(ssd)
    assert {c.fmu.parent for c in system.components} == {moved.resolve()}
    assert system.step_size == 2e-4
    assert system.component("observer").parameters["g_o"] == 0.3
    assert system.component("controller").parameters["use_dob"] is False
    assert system.component("plant").parameters["seed"] == 4
    assert system.component("plant").parameters["J"] == 0.125  # the rest is kept
    assert "ssd:Component" in ssd.read_text()  # libcosim matches the literal prefixes


def test_refused_step_is_a_cosim_error_naming_the_component_and_time(fmu_dir):
    with pytest.raises(CosimError, match="observer") as caught:
        osp.run_ssp(MODELS / "dob_g0.15.ssd", 20, fmu_dir=fmu_dir, start_values={"observer.Ts": 2e-4})
    assert caught.value.component == "observer" and caught.value.time == 0.0


@pytest.mark.parametrize("tool", TOOLS)
def test_broken_fmu_is_an_error_naming_it_not_a_crash(tmp_path, tool):
    (tmp_path / "ConventionalDOb.fmu").write_bytes(b"not a zip")  # a NULL libcosim slave: add_local_slave segfaults
    with pytest.raises(HpdobError, match="ConventionalDOb.fmu"):
        osp.replay(tmp_path / "ConventionalDOb.fmu", {"q": [0.0]}, TS, tool=tool)
