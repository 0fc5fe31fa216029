"""The C model library's bounds are the table of ``hpdob_fmu.core.parameters``, its refusals Python's.

``hpdob_bounds.h`` is generated from the table (``build_scripts/write_bounds_header.py``); the tests
check that it is current, that its literals are the Python floats bit for bit, and, through the
library's ``hpdob_make_*``, that C and Python give the same verdict and the same message on both
sides of every bound (``nextafter`` of each end), for the Boolean, for the checks the core makes
beyond the table (the inverse of ``coulomb_velocity``, the order of the controller's checks) and for
the sample-0 guard of ``observers.start``.
"""

from __future__ import annotations

import ctypes
import importlib.util
import math
import re
import sys

import pytest

from hpdob_fmu.core import controller, fmu_variables, observers, parameters, plant

from . import model_lib as cm

GENERATOR = cm.REPO / "build_scripts" / "write_bounds_header.py"
HEADER = cm.MODEL_LIBRARY_DIR / "hpdob_bounds.h"
D = parameters.DEFAULTS


def load_generator():
    spec = importlib.util.spec_from_file_location("write_bounds_header", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bounds_header_is_current():
    assert HEADER.read_text() == load_generator().render(), (
        "fmu_src/native/model_library/hpdob_bounds.h is stale: run python build_scripts/write_bounds_header.py")


def test_generator_check_mode_reports_a_stale_header(tmp_path, monkeypatch, capsys):
    generator = load_generator()
    stale = tmp_path / "hpdob_bounds.h"
    stale.write_text(HEADER.read_text().replace("#define HPDOB_N_SUBSTEPS_MAX 10000", "#define HPDOB_N_SUBSTEPS_MAX 9"))
    monkeypatch.setattr(generator, "HEADER", stale)
    monkeypatch.setattr(generator, "ROOT", tmp_path)
    assert generator.main(["--check"]) == 1
    assert "stale" in capsys.readouterr().out
    assert generator.main([]) == 0 and generator.main(["--check"]) == 0


BOUND_LINE = re.compile(r"#define HPDOB_BOUND_(\w+) \(\(HpdobBound\)\{(\d), (\d), (\d), (\d), (\S+), (\S+)\}\)")


def test_header_literals_are_the_python_table_bit_for_bit():
    """Read back from the header text (not from the generator): every bound, every default."""
    text = HEADER.read_text()
    found = {}
    for name, has_low, low_open, has_high, high_open, low, high in BOUND_LINE.findall(text):
        found[name] = parameters.Bound(float.fromhex(low) if has_low == "1" else None,
                                       float.fromhex(high) if has_high == "1" else None,
                                       low_open == "1", high_open == "1")
    def exact(b):  # repr tells -0.0 from 0.0 and every last bit
        return tuple(repr(None if x is None else float(x)) for x in (b.low, b.high)) + (b.low_open, b.high_open)

    expected = {name: parameters.BOUNDS.get(name, parameters.Bound()) for name in D if parameters.kind(name) != "Boolean"}
    assert {n: exact(b) for n, b in found.items()} == {n: exact(b) for n, b in expected.items()}
    defaults = dict(re.findall(r"#define HPDOB_DEFAULT_(\w+) (\S+)", text))
    assert set(defaults) == set(D)
    for name, start in D.items():
        literal = defaults[name]
        value = float.fromhex(literal) if parameters.kind(name) == "Real" else int(literal)
        assert repr(value) == repr(float(start) if parameters.kind(name) == "Real" else int(start)), name
    assert f"#define HPDOB_N_SUBSTEPS_MAX {parameters.N_SUBSTEPS_MAX}\n" in text


# --- C against Python, through the library's builders ----------------------------------------------

def c_call(function, *args):
    why = cm.Reason()
    return cm.c_refusal(function(*args, ctypes.byref(why)), why)


def observer_verdicts(lib, v, order):
    observer_gain, predictor_gain = observers.gain_names(order)
    g_o, g_p = v[observer_gain], None if predictor_gain is None else v[predictor_gain]
    py = cm.python_refusal(observers.make_observer_params, v["Jn"], v["bn"], v["Ts"], g_o, g_p, order)
    c = c_call(lib.hpdob_make_observer_params, v["Jn"], v["bn"], v["Ts"], g_o, g_o if g_p is None else g_p, order,
               ctypes.byref(cm.ObserverParams()))
    return py, c


def plant_verdicts(lib, v):
    disturbance = plant.DisturbanceParams(**{name: v[name] for name in plant.DisturbanceParams._fields})
    py = cm.python_refusal(plant.make_plant_params, v["J"], v["b"], disturbance, v["n_substeps"])
    c = c_call(lib.hpdob_make_plant_params, v["J"], v["b"],
               ctypes.byref(cm.DisturbanceParams(*(v[name] for name in cm.DISTURBANCE_FIELDS))), v["n_substeps"],
               ctypes.byref(cm.PlantParams()))
    return py, c


def sensor_verdicts(lib, v):
    py = cm.python_refusal(plant.make_sensor_params, v["encoder_counts"], v["velocity_noise"], v["seed"])
    c = c_call(lib.hpdob_make_sensor_params, v["encoder_counts"], v["velocity_noise"], v["seed"],
               ctypes.byref(cm.SensorParams()))
    return py, c


def controller_verdicts(lib, v):
    reference = controller.ReferenceParams(**{name: v[name] for name in controller.ReferenceParams._fields})
    py = cm.python_refusal(controller.make_controller_params, v["Kp"], v["Kd"], v["Jn"], v["bn"], v["Ts"],
                           v["use_dob"], reference)
    c = c_call(lib.hpdob_make_controller_params, v["Kp"], v["Kd"], v["Jn"], v["bn"], v["Ts"], int(v["use_dob"]),
               ctypes.byref(cm.ReferenceParams(*(v[name] for name in cm.REFERENCE_FIELDS))),
               ctypes.byref(cm.ControllerParams()))
    return py, c


def every_builder(lib, changes):
    """(Python, C) verdict of each builder with the defaults and ``changes``: name -> (py, c)."""
    v = {**D, **changes}
    verdicts = {f"observer order {order}": observer_verdicts(lib, v, order) for order in (0, 1, 2)}
    verdicts.update(plant=plant_verdicts(lib, v), sensor=sensor_verdicts(lib, v),
                    controller=controller_verdicts(lib, v))
    return verdicts


def edge_values(name):
    """Both neighbours of each end of the bound and the end itself; far and non-finite values."""
    b = parameters.BOUNDS[name]
    ends = [e for e in (b.low, b.high) if e is not None]
    if parameters.kind(name) == "Integer":
        return sorted({int(e) + d for e in ends for d in (-1, 0, 1)} | {2**63 - 1, -2**63, 0})
    values = [x for e in ends for x in (math.nextafter(e, -math.inf), float(e), math.nextafter(e, math.inf))]
    return values + [-0.0, 5e-324, -5e-324, 1.0, -1.0, 1e300, -1e300, math.inf, -math.inf, math.nan]


MODEL_EXCHANGE_ONLY = {v.name for d in fmu_variables.FMUS.values() for v in d.model_exchange}
"""Parameters of the native FMUs' Model Exchange interface (the plant's sensor_period): no builder of the
model library takes them; the instance core checks their declared bounds (tests/native/test_native_model_exchange.py)."""


@pytest.mark.parametrize("name", sorted(set(parameters.BOUNDS) - MODEL_EXCHANGE_ONLY))
def test_every_bound_walked_across_its_edges_refuses_as_python(model_lib, name):
    checked = 0
    for value in edge_values(name):
        expected = cm.python_refusal(parameters.check, name, value)
        verdicts = every_builder(model_lib, {name: value})
        assert {k: c for k, (py, c) in verdicts.items()} == {k: py for k, (py, c) in verdicts.items()}, value
        if expected[0] is not None:  # the bound's own refusal reaches C through some builder
            assert expected in {c for _, c in verdicts.values()}, (value, expected)
            checked += 1
    assert checked >= 2  # the neighbour outside each end, and a far or non-finite value


def test_the_walk_crosses_each_end_as_the_table_says():
    """Independent of the code under test: the verdict beside each end follows from < or <= alone."""
    def refused(name, value):
        return cm.python_refusal(parameters.check, name, value)[0] is not None

    assert refused("g", 0.0) and not refused("g", 5e-324) and not refused("g", math.nextafter(2.0, 0.0))
    assert refused("g_p", 2.0) and refused("Jn", 0.0) and not refused("b", 0.0) and refused("b", -5e-324)
    assert not refused("n_substeps", 10_000) and refused("n_substeps", 10_001) and refused("n_substeps", 0)


MESSAGES = [  # the wording of parameters.check, typed here from its docstring and examples
    ({"g": 2.5}, "observer order 0", "g = 2.5 must satisfy 0 < g < 2"),
    ({"g_o": 0.0}, "observer order 1", "g_o = 0.0 must satisfy 0 < g_o < 2"),
    ({"Jn": 0.0}, "observer order 2", "Jn = 0.0 must be > 0"),
    ({"n_substeps": 0}, "plant", "n_substeps = 0 must satisfy 1 <= n_substeps <= 10000"),
    ({"n_substeps": 10_001}, "plant", "n_substeps = 10001 must satisfy 1 <= n_substeps <= 10000"),
    ({"seed": -1}, "sensor", "seed = -1 must be >= 0"),
    ({"encoder_counts": -3}, "sensor", "encoder_counts = -3 must be >= 0"),
    ({"coulomb_velocity": 0.0}, "plant", "coulomb_velocity = 0.0 must be > 0"),
    ({"blend_time": -0.5}, "controller", "blend_time = -0.5 must be > 0"),
    ({"use_dob": 2}, "controller", "use_dob = 2 must be a Boolean"),
    ({"Kp": -1.0, "use_dob": 2}, "controller", "Kp = -1.0 must be >= 0"),  # Python checks use_dob after Ts
    ({"Ts": math.nan, "use_dob": 2}, "controller", "Ts = nan must be finite"),
    ({"q_set": math.inf}, "controller", "q_set = inf must be finite"),
]


@pytest.mark.parametrize("changes, builder, message", MESSAGES, ids=[m for _, _, m in MESSAGES])
def test_messages_are_the_new_wording_in_c_and_python(model_lib, changes, builder, message):
    py, c = every_builder(model_lib, changes)[builder]
    assert c == py == ("ParameterError", message)


@pytest.mark.parametrize("use_dob", [0, 1, 2, -1, 7])
def test_use_dob_boolean_equals_python(model_lib, use_dob):
    py, c = controller_verdicts(model_lib, {**D, "use_dob": use_dob})
    assert c == py
    assert (py[0] is None) == (use_dob in (0, 1))


TINY = 1.0 / sys.float_info.max  # 5.562684646268003e-309: the largest coulomb_velocity whose inverse overflows


@pytest.mark.parametrize("velocity", [5e-324, math.nextafter(TINY, 0.0), TINY, math.nextafter(TINY, 1.0), 1e-300])
def test_coulomb_velocity_whose_inverse_overflows_is_refused_as_python(model_lib, velocity):
    py, c = plant_verdicts(model_lib, {**D, "coulomb_velocity": velocity})
    assert c == py
    overflows = math.isinf(1.0 / velocity)
    assert (py == ("ParameterError", f"coulomb_velocity = {velocity!r} must be >= 5.56268464626801e-309: "
                   "its inverse would overflow")) == overflows
    assert (py[0] is None) == (not overflows)


# --- the sample-0 guard of observers.start --------------------------------------------------------

def start_verdicts(lib, order, q0, qd0, tau_hat_start=0.0):
    p = observers.make_observer_params(D["Jn"], D["bn"], D["Ts"], 0.15, 0.15, order)
    py = cm.python_refusal(observers.start, p, q0, qd0, tau_hat_start)
    cp = cm.ObserverParams()
    assert lib.hpdob_make_observer_params(D["Jn"], D["bn"], D["Ts"], 0.15, 0.15, order, ctypes.byref(cp), None) == 0
    c = c_call(lib.hpdob_observer_start, ctypes.byref(cp), q0, qd0, tau_hat_start, ctypes.byref(cm.ObserverState()))
    return py, c


@pytest.mark.parametrize("order", [0, 1, 2, 8])
@pytest.mark.parametrize("q0, qd0", [(1e306, 0.0), (0.0, 1e308), (-1e307, 0.0), (1e305, 1e305), (1.0, -2.0),
                                     (sys.float_info.max, -sys.float_info.max), (1e300, 0.0)])
def test_observer_start_refuses_an_overflowing_sample_0_as_python(model_lib, order, q0, qd0):
    py, c = start_verdicts(model_lib, order, q0, qd0)
    assert c == py


def test_observer_start_guard_is_reached():
    """The start values above include overflowing ones (l1 of the defaults is ~190): the guard is exercised."""
    p = observers.make_observer_params(D["Jn"], D["bn"], D["Ts"], 0.15, 0.15, 1)
    assert math.isinf(p.observer.l1 * 1e307)
    kind, message = cm.python_refusal(observers.start, p, -1e307, 0.0, 0.0)
    assert kind == "NonFiniteError" and message.startswith("sample 0: the observer state is not finite (z = -inf")
