"""Long runs: samples through each observer FMU and a closed loop of macro steps with
decimated recording.  Memory stays flat (resident set size sampled during the run), every output
stays finite, and the final state equals the core's (the observers' full internal state, read back
through a serialized FMU state) or the monolithic reference's (the closed loop, every recorded row).

The CI variants run :data:`CI_SAMPLES`; the ``slow`` ones the full 10^6
(``python -m pytest -m slow tests/reliability/test_long_runs.py -s`` prints the numbers docs/reliability.md
reports).
"""

from __future__ import annotations

import ctypes
import json
import math
import time

import numpy as np
import pytest

from fmu_helpers import FMI_OK, OBSERVERS, TS
from hpdob_fmu.core import observers
from hpdob_fmu.core.fmu_records import run_core
from hpdob_fmu.cosim import master as master_module
from hpdob_fmu.loop.configurations import BY_KEY, loop_config
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.loop.monolithic import simulate
from .reliability_helpers import RssProbe, measurement_sequence

CI_SAMPLES = 100_000
FULL_SAMPLES = 1_000_000
RSS_GROWTH_MB = 20.0
"""Allowed growth of the resident set between 20 % and 100 % of a run (a leak of one float per
sample would grow it by 8 MB per 10^6 samples; of one small object, by 50 MB or more)."""
LOOP = "hpdob2_g0.15"
DECIMATION = 100  # record every 0.01 s


def core_final_state(name: str, q, qd, u) -> observers.ObserverState:
    """The core's state after the last sample of ``q(k)``, ``qd(k)``, ``u(k-1)`` (docs/design.md section 2)."""
    return run_core(name, None, {"q": q, "qd": qd, "u": u}, record=False).state


def run_observer(fmu, n: int) -> dict:
    """Feed ``n`` samples through an observer FMU with fmpy's C entry points; check and measure.

    Returns
    -------
    dict
        ``seconds``, the :class:`RssProbe`, the final outputs, the FMU's serialized internal state
        and the number of non-finite outputs seen.
    """
    q, qd, u = (x.tolist() for x in measurement_sequence(n))
    variables = fmu.variables
    outputs = [v.name for v in fmu.description.modelVariables if v.causality == "output"]
    f, c = fmu.fmu._functions, fmu.fmu.component
    set_real, do_step, get_real = f["fmi2SetReal"], f["fmi2DoStep"], f["fmi2GetReal"]
    in_vrs = (ctypes.c_uint * 3)(*(variables[x].valueReference for x in ("q", "qd", "u")))
    in_values = (ctypes.c_double * 3)()
    out_vrs = (ctypes.c_uint * len(outputs))(*(variables[x].valueReference for x in outputs))
    out_values = (ctypes.c_double * len(outputs))()
    probe, every = RssProbe(n), max(n // 50, 1)
    non_finite = 0
    began = time.perf_counter()
    for k in range(n):
        in_values[0], in_values[1], in_values[2] = q[k], qd[k], u[k]
        status = set_real(c, in_vrs, 3, in_values) | do_step(c, k * TS, TS, 1) | get_real(c, out_vrs, len(outputs),
                                                                                           out_values)
        if status != FMI_OK:
            raise AssertionError(f"sample {k}: status {status}: {fmu.messages()}")
        if not math.isfinite(out_values[0]):
            non_finite += 1
        if (k + 1) % every == 0:
            probe.sample((k + 1) / n)
    seconds = time.perf_counter() - began
    state = json.loads(fmu.fmu.serializeFMUstate(fmu.fmu.getFMUstate()))
    return {"seconds": seconds, "probe": probe, "outputs": dict(zip(outputs, out_values)), "state": state,
            "non_finite": non_finite, "inputs": (q, qd, u)}


def _check_observer(open_fmu, name: str, n: int) -> str:
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    run = run_observer(fmu, n)
    probe = run["probe"]
    assert run["non_finite"] == 0
    assert probe.growth(after=0.2) < RSS_GROWTH_MB, probe.summary()
    expected = core_final_state(name, *run["inputs"])
    internal = run["state"]["internal"]
    assert {**internal, "history": tuple(internal["history"])} == expected._asdict()  # every bit of state
    assert run["state"]["next_sample"] == n and expected.k == n - 1
    for output, value in run["outputs"].items():
        assert value == getattr(expected, output), output
    return f"{name}: {n} samples in {run['seconds']:.1f} s; {probe.summary()}"


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_long_run_is_flat_finite_and_ends_in_the_core_state(open_fmu, name):
    print(_check_observer(open_fmu, name, CI_SAMPLES))


def run_closed_loop(system, n_steps: int, monkeypatch) -> dict:
    """``n_steps`` macro steps of the loop through the master, RSS sampled every 1000 steps.

    The master's progress bar is the sampling hook (:class:`RssProbe` stands in for it).
    """
    probes = []

    def probe_bar(progress, total):
        probes.append(RssProbe(total))
        return probes[-1]

    monkeypatch.setattr(master_module, "_progress_bar", probe_bar)
    began = time.perf_counter()
    rows = Master(system(LOOP)).run(stop_time=n_steps * TS, output_interval=DECIMATION * TS, progress=True)
    return {"rows": rows, "seconds": time.perf_counter() - began, "probe": probes[0]}


def _check_closed_loop(system, monkeypatch, n_steps: int) -> str:
    run = run_closed_loop(system, n_steps, monkeypatch)
    rows, probe = run["rows"], run["probe"]
    assert len(rows) == n_steps // DECIMATION + 1
    for column in rows.dtype.names:
        assert np.all(np.isfinite(rows[column])), column
    assert probe.growth(after=0.2) < RSS_GROWTH_MB, probe.summary()
    began = time.perf_counter()
    reference = simulate(loop_config(BY_KEY[LOOP]), n_steps, "gauss-seidel", decimation=DECIMATION)
    reference_seconds = time.perf_counter() - began
    np.testing.assert_array_equal(rows["time"], reference["time"])
    for column, field in (("plant.q", "q"), ("plant.qd", "qd"), ("plant.u_applied", "u_applied"),
                          ("plant.tau_d", "tau_d"), ("controller.u", "u"), ("observer.tau_hat", "tau_hat"),
                          ("observer.tau_hat_p", "tau_hat_p"), ("observer.delta_hat", "delta_hat")):
        np.testing.assert_array_equal(rows[column], reference[field], err_msg=column)  # the final row too
    return (f"closed loop {LOOP}: {n_steps} macro steps, {len(rows)} rows, in {run['seconds']:.1f} s "
            f"(reference {reference_seconds:.1f} s); {probe.summary()}")


def test_closed_loop_long_run_is_flat_finite_and_equals_the_reference(system, monkeypatch):
    print(_check_closed_loop(system, monkeypatch, CI_SAMPLES))


@pytest.mark.slow
@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_million_samples(open_fmu, name):
    print(_check_observer(open_fmu, name, FULL_SAMPLES))


@pytest.mark.slow
def test_closed_loop_million_macro_steps(system, monkeypatch):
    print(_check_closed_loop(system, monkeypatch, FULL_SAMPLES))
