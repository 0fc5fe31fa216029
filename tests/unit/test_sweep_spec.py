"""The sweep file and its expansion into cells: the accepted format, every refusal, cell values and ids.

No FMU is built or run here; the expected values are written from the file's numbers by hand.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from hpdob_fmu import cli
from hpdob_fmu.core.parameters import DEFAULTS
from hpdob_fmu.loop.configurations import INERTIA_RATIO, PLANT
from hpdob_fmu.sweep.cells import cell_id, expand, start_values
from hpdob_fmu.sweep.spec import SweepError, load

MODELS = Path(__file__).resolve().parents[2] / "models"

PLANE = """
system = "hpdob2_g0.15"
stop_time = 0.01

[[axis]]
name = "gain"
parameters = ["observer.g_p", "observer.g_o"]
values = [0.1, 0.2]

[[axis]]
name = "Jn/J"
parameters = ["observer.Jn", "controller.Jn"]
times = "plant.J"
linspace = [1.0, 3.0, 3]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_a_gain_by_ratio_plane_gives_every_combination_with_linked_inertias(tmp_path):
    spec = load(write(tmp_path, PLANE))
    cells = expand(spec)
    J = PLANT["J"]
    assert [(c["gain"], c["Jn/J"]) for c in cells] == [(g, r) for g in (0.1, 0.2) for r in (1.0, 2.0, 3.0)]
    for c in cells:
        assert c["observer.g_p"] == c["observer.g_o"] == c["gain"]
        assert c["observer.Jn"] == c["controller.Jn"] == c["Jn/J"] * J
        assert c["plant.J"] == J and c["plant.coulomb"] == PLANT["coulomb"]  # the system's own values
        assert c["observer.tau_hat_start"] == DEFAULTS["tau_hat_start"]  # an FMU start value
        assert c["schedule"] == "gauss-seidel" and c["stop_time"] == 0.01
    assert spec.n_steps == 100
    assert start_values(spec, cells[0]) == {"observer.g_p": 0.1, "observer.g_o": 0.1,
                                            "observer.Jn": J, "controller.Jn": J}


def test_cell_ids_are_stable_and_tell_cells_apart(tmp_path):
    first = expand(load(write(tmp_path, PLANE)))
    again = expand(load(write(tmp_path, PLANE, "copy.toml")))
    assert [cell_id(c) for c in first] == [cell_id(c) for c in again]
    assert len({cell_id(c) for c in first}) == len(first)
    assert all(len(cell_id(c)) == 16 for c in first)


def test_logspace_runs_from_start_to_stop_on_a_log_scale(tmp_path):
    spec = load(write(tmp_path, """
        system = "dob_g0.15"
        stop_time = 0.001
        [[axis]]
        parameter = "observer.g"
        logspace = [0.01, 1.0, 3]
    """))
    values = [c["observer.g"] for c in expand(spec)]
    assert values == pytest.approx([0.01, 0.1, 1.0], rel=1e-12)


def test_random_axes_are_seeded_and_the_same_at_every_grid_point(tmp_path):
    text = """
        system = "dob_g0.15"
        stop_time = 0.001
        samples = 3
        seed = 7
        [[axis]]
        parameter = "observer.g"
        values = [0.1, 0.2]
        [[random]]
        parameter = "plant.b"
        uniform = [0.03, 0.06]
        [[random]]
        parameter = "plant.seed"
        integers = [0, 5]
    """
    cells = expand(load(write(tmp_path, text)))
    assert len(cells) == 6
    draws = [(c["plant.b"], c["plant.seed"]) for c in cells]
    assert draws[:3] == draws[3:]  # common random numbers over the grid
    assert all(0.03 <= b < 0.06 and isinstance(s, int) and 0 <= s <= 5 for b, s in draws)
    assert len(set(draws[:3])) == 3
    assert [(c["plant.b"], c["plant.seed"]) for c in expand(load(write(tmp_path, text, "again.toml")))] == draws
    reseeded = expand(load(write(tmp_path, text.replace("seed = 7", "seed = 8"), "other.toml")))
    assert [(c["plant.b"], c["plant.seed"]) for c in reseeded] != draws


def test_a_linked_axis_may_scale_by_a_drawn_parameter(tmp_path):
    cells = expand(load(write(tmp_path, """
        system = "dob_g0.15"
        stop_time = 0.001
        samples = 2
        [[axis]]
        name = "Jn/J"
        parameters = ["observer.Jn", "controller.Jn"]
        times = "plant.J"
        values = [2.0]
        [[random]]
        parameter = "plant.J"
        uniform = [0.1, 0.2]
    """)))
    assert [c["observer.Jn"] for c in cells] == [2.0 * c["plant.J"] for c in cells]


def test_an_ssd_file_relative_to_the_sweep_file_is_a_system(tmp_path):
    spec = load(write(tmp_path, f"""
        system = "{(MODELS / 'hpdob1_g0.15.ssd').as_posix()}"
        stop_time = 0.002
        [[axis]]
        parameter = "plant.coulomb"
        values = [0.0, 1.0]
    """))
    assert spec.components == {"observer": "HPDOb1", "controller": "PDController", "plant": "ServoPlant"}
    cells = expand(spec)
    assert [c["plant.coulomb"] for c in cells] == [0.0, 1.0]
    assert cells[0]["observer.Jn"] == INERTIA_RATIO * PLANT["J"]  # the file's binding


BAD = [
    pytest.param('system = "nope"\nstop_time = 1.0\n[[axis]]\nparameter = "plant.J"\nvalues = [1.0]',
                 "system = 'nope' is neither a configuration", id="unknown-system"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "motor.J"\nvalues = [1.0]',
                 "axis 'motor.J': unknown component 'motor' in 'motor.J'", id="unknown-component"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "observer.g_o"\nvalues = [0.1]',
                 "observer (ConventionalDOb) has no parameter 'g_o'", id="unknown-parameter"),
    pytest.param('system = "hpdob2_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "observer.g_o"\n'
                 'values = [0.1, 2.5]', "axis 'observer.g_o': observer.g_o = 2.5 must satisfy 0 < g_o < 2",
                 id="value-out-of-bounds"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "plant.J"\nlinspace = [-1.0, 1.0, 3]',
                 "axis 'plant.J': plant.J = -1.0 must be > 0", id="linspace-out-of-bounds"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "plant.seed"\nvalues = [1.5]',
                 "plant.seed = 1.5 must be an integer", id="non-integral-seed"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\nsamples = 2\n[[random]]\nparameter = "plant.b"\n'
                 'uniform = [-0.1, 0.1]', "axis 'plant.b': plant.b = -0.1 must be >= 0", id="range-out-of-bounds"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nname = "Jn/J"\n'
                 'parameters = ["observer.Jn"]\ntimes = "plant.J"\nvalues = [-2.0]',
                 "axis 'Jn/J' (-2.0 * plant.J = 0.125): observer.Jn = -0.25 must be > 0", id="linked-out-of-bounds"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "observer.g"\nvalues = []',
                 "axis 'observer.g': values gives no value: the grid would be empty", id="empty-values"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "observer.g"\nlinspace = [0.1, 0.2, 0]',
                 "linspace gives no value: the grid would be empty", id="empty-linspace"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0', "no axis: give at least one [[axis]]", id="no-axis"),
    pytest.param('system = "dob_g0.15"\nstop_time = 0.00015\n[[axis]]\nparameter = "observer.g"\nvalues = [0.1]',
                 "stop_time = 0.00015 s is not a whole number of steps of 0.0001 s", id="stop-time-off-grid"),
    pytest.param('system = "dob_g0.15"\nstop_time = -1.0\n[[axis]]\nparameter = "observer.g"\nvalues = [0.1]',
                 "stop_time = -1.0 must be a positive number of seconds", id="negative-stop-time"),
    pytest.param('system = "dob_g0.15"\n[[axis]]\nparameter = "observer.g"\nvalues = [0.1]',
                 "missing 'stop_time'", id="no-stop-time"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\nstoptime = 2.0\n[[axis]]\nparameter = "observer.g"\n'
                 'values = [0.1]', "unknown key(s) 'stoptime'", id="typo-key"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "observer.Ts"\nvalues = [0.001]',
                 "observer.Ts cannot be swept: it is the system's step", id="step-size"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "plant.J"\nvalues = [0.1]\n'
                 '[[axis]]\nparameter = "plant.J"\nvalues = [0.2]', "two axes are named 'plant.J'", id="axis-twice"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\nschedule = "parallel"\n[[axis]]\nparameter = "plant.J"\n'
                 'values = [0.1]', "schedule = 'parallel' must be one of gauss-seidel, jacobi", id="schedule"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "plant.J"\nvalues = [0.1]\n'
                 'linspace = [0.1, 0.2, 2]', "give exactly one of values, linspace, logspace", id="two-sources"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\n[[axis]]\nparameter = "plant.J"', "got none",
                 id="no-values"),
    pytest.param('system = "dob_g0.15"\nstop_time = 1.0\nsamples = 2\n[[axis]]\nparameter = "plant.J"\n'
                 'values = [0.1]', "samples = 2 needs at least one [[random]] axis", id="samples-without-random"),
    pytest.param('system = "dob_g0.15"\nstop_time = [1.0', "not valid TOML", id="not-toml"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_input_is_one_error_naming_the_file_and_the_problem(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(SweepError) as caught:
        expand(load(path))
    assert str(caught.value).startswith(f"{path}: "), caught.value
    assert message in str(caught.value)


def test_the_command_refuses_bad_input_in_one_line_before_building_anything(tmp_path, capsys):
    spec = write(tmp_path, BAD[3].values[0])
    code = cli.main(["sweep", str(spec), "--dest", str(tmp_path / "out"), "--workers", "0"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("hpdob-fmu sweep: error: ") and "observer.g_o = 2.5 must satisfy 0 < g_o < 2" in err
    assert not (tmp_path / "out").exists()


def test_a_missing_sweep_file_is_named(tmp_path):
    with pytest.raises(SweepError, match="cannot read the sweep file"):
        load(tmp_path / "absent.toml")

