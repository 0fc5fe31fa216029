"""Build the native model library into a shared object and bind it with ctypes (test helper).

The ``ctypes`` structures below repeat the layouts of ``fmu_src/native/model_library/*.h``; the struct
sizes the C compiler reports (``hpdob_test_sizeof`` in ``tests/native/model_library/model_entry.c``) make a
drift fail loudly, and a field out of order fails the bit-for-bit comparisons.
"""

from __future__ import annotations

import ctypes
import importlib.util
import shutil
import struct
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
MODEL_LIBRARY_DIR = REPO / "fmu_src" / "native" / "model_library"
ENTRY = Path(__file__).resolve().parent / "model_entry.c"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2", "-ffp-contract=off"]

STATUS = {0: None, 1: "ParameterError", 2: "NonFiniteError", 3: "StepError"}
MAX_ORDER = 8
MT_N = 624

c_double, c_int, c_int32, c_int64, c_uint32, c_uint64 = (
    ctypes.c_double, ctypes.c_int, ctypes.c_int32, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint64)


def model_sources() -> list[Path]:
    return sorted(MODEL_LIBRARY_DIR.glob("*.c"))


def system_cc() -> str | None:
    return shutil.which("cc") or shutil.which("gcc")


def zig_cc() -> list[str] | None:
    """``python -m ziglang cc`` if the ziglang package is installed, else None."""
    if importlib.util.find_spec("ziglang") is None:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def compile_library(cc: list[str], out: Path, extra_sources=(), extra_flags=()) -> Path:
    """Compile every model source (and ``extra_sources``) into the shared object ``out``."""
    sources = [str(p) for p in model_sources()] + [str(p) for p in extra_sources]
    cmd = [*cc, *CFLAGS, *extra_flags, "-fPIC", "-shared", "-I", str(MODEL_LIBRARY_DIR), *sources, "-o", str(out), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return out


class Reason(ctypes.Structure):
    _fields_ = [("text", ctypes.c_char * 512)]


class DiscreteServo(ctypes.Structure):
    _fields_ = [(name, c_double) for name in ("a11", "a12", "a21", "a22", "b1", "b2")]


class LoopCoefficients(ctypes.Structure):
    _fields_ = [(name, c_double) for name in ("a", "c1", "c2", "lb", "l1", "l2")]


class ObserverParams(ctypes.Structure):
    _fields_ = [("order", c_int)] + [(n, c_double) for n in ("Jn", "bn", "Ts", "g_o", "g_p")] + [
        ("model", DiscreteServo), ("observer", LoopCoefficients), ("predictor", LoopCoefficients),
        ("weights", c_double * (MAX_ORDER + 1))]


class ObserverState(ctypes.Structure):
    _fields_ = [("k", c_int64)] + [(n, c_double) for n in ("z", "z_p", "tau_hat", "tau_hat_p", "delta_hat")] + [
        ("history", c_double * MAX_ORDER), ("q", c_double), ("qd", c_double)]


class Rng(ctypes.Structure):
    _fields_ = [("mt", c_uint32 * MT_N), ("index", c_int32), ("has_gauss_next", c_int32), ("gauss_next", c_double)]


DISTURBANCE_FIELDS = ("coulomb", "coulomb_velocity", "gravity", "periodic_amplitude", "periodic_frequency",
                      "periodic_phase", "step_load", "step_time")


class DisturbanceParams(ctypes.Structure):
    _fields_ = [(name, c_double) for name in DISTURBANCE_FIELDS]


class PlantParams(ctypes.Structure):
    _fields_ = [("J", c_double), ("b", c_double), ("disturbance", DisturbanceParams), ("n_substeps", c_int64)]


class SensorParams(ctypes.Structure):
    _fields_ = [("encoder_counts", c_int64), ("velocity_noise", c_double), ("seed", c_int64)]


REFERENCE_FIELDS = ("q_set", "t_track", "track_amplitude", "track_frequency", "blend_time")


class ReferenceParams(ctypes.Structure):
    _fields_ = [(name, c_double) for name in REFERENCE_FIELDS]


class ControllerParams(ctypes.Structure):
    _fields_ = [(n, c_double) for n in ("Kp", "Kd", "Jn", "bn", "Ts")] + [
        ("use_dob", c_int), ("reference", ReferenceParams)]


PLANT_SAMPLE_FIELDS = ("q_true", "qd_true", "q", "qd", "u_applied", "tau_d")


class PlantSample(ctypes.Structure):
    _fields_ = [(name, c_double) for name in PLANT_SAMPLE_FIELDS]


STRUCTS = {
    "HpdobReason": Reason, "HpdobDiscreteServo": DiscreteServo, "HpdobLoopCoefficients": LoopCoefficients,
    "HpdobObserverParams": ObserverParams, "HpdobObserverState": ObserverState, "HpdobRng": Rng,
    "HpdobDisturbanceParams": DisturbanceParams, "HpdobPlantParams": PlantParams,
    "HpdobSensorParams": SensorParams, "HpdobReferenceParams": ReferenceParams,
    "HpdobControllerParams": ControllerParams, "HpdobPlantSample": PlantSample,
}

P = ctypes.POINTER
SIGNATURES = {
    "hpdob_repr": (ctypes.c_char_p, [c_double, ctypes.c_char_p]),
    "hpdob_zoh_servo": (c_int, [c_double, c_double, c_double, P(DiscreteServo), P(Reason)]),
    "hpdob_loop_coefficients": (None, [P(DiscreteServo), c_double, P(LoopCoefficients)]),
    "hpdob_change_weights": (c_int, [c_int, P(c_double), P(Reason)]),
    "hpdob_make_observer_params": (c_int, [c_double] * 5 + [c_int, P(ObserverParams), P(Reason)]),
    "hpdob_observer_start": (c_int, [P(ObserverParams), c_double, c_double, c_double, P(ObserverState), P(Reason)]),
    "hpdob_observer_step": (c_int, [P(ObserverParams), P(ObserverState), c_double, c_double, c_double,
                                    P(ObserverState), P(Reason)]),
    "hpdob_rng_seed": (None, [P(Rng), c_uint64]),
    "hpdob_rng_genrand_uint32": (c_uint32, [P(Rng)]),
    "hpdob_rng_random": (c_double, [P(Rng)]),
    "hpdob_rng_gauss": (c_double, [P(Rng), c_double, c_double]),
    "hpdob_make_plant_params": (c_int, [c_double, c_double, P(DisturbanceParams), c_int64, P(PlantParams), P(Reason)]),
    "hpdob_make_sensor_params": (c_int, [c_int64, c_double, c_int64, P(SensorParams), P(Reason)]),
    "hpdob_make_rng": (None, [P(SensorParams), P(Rng)]),
    "hpdob_disturbance_torque": (c_int, [P(DisturbanceParams)] + [c_double] * 4 + [P(c_double), P(Reason)]),
    "hpdob_advance": (c_int, [P(PlantParams)] + [c_double] * 6 + [P(c_double), P(c_double), P(Reason)]),
    "hpdob_measure": (None, [P(SensorParams), c_double, c_double, P(Rng), P(c_double), P(c_double)]),
    "hpdob_nominal_disturbance": (c_double, [c_double] * 7),
    "hpdob_make_controller_params": (c_int, [c_double] * 5 + [c_int, P(ReferenceParams), P(ControllerParams),
                                                              P(Reason)]),
    "hpdob_reference": (c_int, [P(ReferenceParams), c_double, P(c_double), P(c_double), P(c_double), P(Reason)]),
    "hpdob_control": (c_int, [P(ControllerParams), c_int64, c_double, c_double, c_double, P(c_double), P(c_double),
                              P(c_double), P(Reason)]),
    "hpdob_plant_start": (c_int, [P(PlantParams), P(SensorParams), P(Rng)] + [c_double] * 4 + [P(PlantSample),
                                                                                             P(Reason)]),
    "hpdob_plant_step": (c_int, [P(PlantParams), P(SensorParams), P(Rng), P(PlantSample)] + [c_double] * 4 + [
        P(PlantSample), P(Reason)]),
    "hpdob_test_sizeof": (ctypes.c_size_t, [ctypes.c_char_p]),
    "hpdob_test_closed_loop": (c_int, [P(PlantParams), P(SensorParams), P(ControllerParams), P(ObserverParams)]
                               + [c_double] * 4 + [c_int64, c_int, P(c_double), P(Reason)]),
}


def build_and_load(cc: list[str], directory: Path) -> ctypes.CDLL:
    """The model library and the test entry points as one shared object, bound with ctypes."""
    return load(compile_library(cc, directory / "libhpdob_model.so", extra_sources=[ENTRY]))


def load(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    for name, (restype, argtypes) in SIGNATURES.items():
        function = getattr(lib, name)
        function.restype = restype
        function.argtypes = argtypes
    return lib


def bits(x: float) -> bytes:
    """The IEEE bytes of a double, so that NaNs and signed zeros compare exactly."""
    return struct.pack("<d", x)


def text(reason: Reason) -> str:
    return reason.text.decode()


def python_refusal(function, *args) -> tuple:
    """(class name, message) of what the Python core raises, (None, None) if it accepts.

    math's ValueError and ZeroDivisionError are the C library's HPDOB_NONFINITE_ERROR (its
    ArithmeticError class), so they read as "NonFiniteError"."""
    from hpdob_fmu.core import errors

    try:
        function(*args)
    except errors.HpdobError as exc:
        return type(exc).__name__, str(exc)
    except (ValueError, ZeroDivisionError) as exc:
        return "NonFiniteError", str(exc)
    return None, None


def c_refusal(status: int, why: Reason) -> tuple:
    """(class name, message) of a C status and reason, (None, None) for HPDOB_OK."""
    return (STATUS[status], text(why)) if status else (None, None)


# --- random.Random state <-> HpdobRng ------------------------------------------------------------

def rng_from_python(state: tuple) -> Rng:
    """``HpdobRng`` from ``random.Random.getstate()`` = ``(3, (mt[0..623], index), gauss_next)``."""
    version, internal, gauss_next = state
    assert version == 3 and len(internal) == MT_N + 1
    rng = Rng()
    for i, word in enumerate(internal[:MT_N]):
        rng.mt[i] = word
    rng.index = internal[MT_N]
    rng.has_gauss_next = gauss_next is not None
    rng.gauss_next = 0.0 if gauss_next is None else gauss_next
    return rng


def rng_to_python(rng: Rng) -> tuple:
    """The ``random.Random.getstate()`` tuple of an ``HpdobRng``."""
    return 3, tuple(rng.mt) + (rng.index,), rng.gauss_next if rng.has_gauss_next else None
