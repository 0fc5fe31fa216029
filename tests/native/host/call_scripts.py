"""FMI call sequences for the C host's ``--script`` mode (format: ``host_script.c``).

Hand-written sequences that expect given statuses (lifecycle of several instances, FMU states with
serialization and corrupted buffers, bad calls, refused steps, reset; the same for Model Exchange
instances: event iterations at the FMU's time events, continuous states and derivatives, calls the
Model Exchange state machine forbids, a skipped time event, the error state) and seeded random
sequences of any call in any state, with any status accepted: under AddressSanitizer + UBSan and valgrind
what counts is that no call reads or writes memory it does not own, leaks, or runs into undefined
behaviour.  The FMI call fuzzing of ``tests/reliability`` can write its sequences in this format."""

from __future__ import annotations

import random
from typing import List, Sequence

from fmpy.model_description import ModelDescription

Script = List[str]


class Fmu:
    """What the scripts need of one FMU: version, variables by causality, the sampling period."""

    def __init__(self, md: ModelDescription) -> None:
        self.version = int(md.fmiVersion[0])
        self.step = float(md.defaultExperiment.stepSize)
        self.variables = list(md.modelVariables)
        self.inputs = [v for v in self.variables if v.causality == "input"]
        self.outputs = [v for v in self.variables if v.causality == "output"]
        self.parameters = [v for v in self.variables if v.causality == "parameter"]
        self.stop = 1000 * self.step
        self.me = md.modelExchange is not None
        self.nx = len(md.derivatives)
        starts = {v.name: v.start for v in self.variables}
        # Model Exchange time events: every sensor_period (the plant), every Ts (the sampled FMUs)
        self.period = float(starts.get("sensor_period") or starts.get("Ts") or self.step)

    def get_outputs(self, slot: int, expect: str = "OK") -> str:
        return f"Get{self.outputs[0].type} {slot} " + " ".join(v.name for v in self.outputs) + f" -> {expect}"

    def set_inputs(self, slot: int, value: float, expect: str = "OK") -> List[str]:
        return [f"Set{v.type} {slot} {v.name} {value!r} -> {expect}" for v in self.inputs]

    def start(self, slot: int, name: str = "", assignments: Sequence[str] = ()) -> Script:
        """Instantiate (with debug logging on) and initialize instance ``slot``."""
        lines = [f"Instantiate {slot} {name or f'i{slot}'} - 1 -> OK"]
        if self.version == 2:
            lines.append(f"SetupExperiment {slot} 0 0 0 1 {self.stop!r} -> OK")
        lines += list(assignments)
        lines.append(f"EnterInitializationMode {slot}" + ("" if self.version == 2 else f" 0 0 0 1 {self.stop!r}")
                     + " -> OK")
        lines += self.set_inputs(slot, 0.0)
        lines.append(f"ExitInitializationMode {slot} -> OK")
        return lines

    def steps(self, slot: int, first: int, count: int, value: float = 0.01) -> Script:
        lines: Script = []
        for k in range(first, first + count):
            lines += self.set_inputs(slot, value * (k + 1))
            lines.append(f"DoStep {slot} {k * self.step!r} {self.step!r} -> OK")
            lines.append(self.get_outputs(slot))
        return lines


def lifecycle(fmu: Fmu) -> Script:
    """Three instances alive at once, stepped interleaved, freed in another order; a slot reused."""
    lines: Script = []
    for slot in range(3):
        lines += fmu.start(slot, f"instance{slot}")
    for k in range(5):
        for slot in (2, 0, 1):
            lines += fmu.steps(slot, k, 1)
    lines += [f"Terminate {slot} -> OK" for slot in range(3)]
    lines += ["FreeInstance 1 -> OK", "FreeInstance 0 -> OK", "FreeInstance 2 -> OK"]
    lines += fmu.start(0, "reused") + fmu.steps(0, 0, 3) + ["FreeInstance 0 -> OK"]
    return lines


def _names(fmu: Fmu):
    """(get, set, free, serialize, deserialize) FMU-state function names of the FMU's version."""
    if fmu.version == 2:
        return "GetFMUstate", "SetFMUstate", "FreeFMUstate", "SerializeFMUstate", "DeSerializeFMUstate"
    return "GetFMUState", "SetFMUState", "FreeFMUState", "SerializeFMUState", "DeserializeFMUState"


def states(fmu: Fmu) -> Script:
    """Get/set/free FMU states, serialize and deserialize them, and reject corrupt buffers."""
    get, set_, free, serialize, deserialize = _names(fmu)
    lines = fmu.start(0) + fmu.steps(0, 0, 3)
    lines += [f"{get} 0 0 -> OK", f"{get} 0 0 -> OK"]  # the second call overwrites the state in place
    lines += fmu.steps(0, 3, 3)
    lines += [f"{set_} 0 0 -> OK", fmu.get_outputs(0)] + fmu.steps(0, 3, 2)
    lines += [f"{serialize} 0 0 0 -> OK", f"{deserialize} 0 0 1 -> OK", f"{set_} 0 1 -> OK"]
    lines += fmu.steps(0, 3, 1)
    lines += [f"{serialize} 0 1 1 -> OK", "truncate 0 3", f"{deserialize} 0 0 2 -> ERROR", "Reset 0 -> OK"]
    lines += ["corrupt 1 0 255", "corrupt 1 1 255", f"{deserialize} 0 1 2 -> ERROR", "Reset 0 -> OK"]
    lines += [f"{free} 0 0 -> OK", f"{free} 0 1 -> OK", f"{free} 0 2 -> OK"]  # slot 2 empty: NULL is allowed
    lines += [f"{get} 0 3 -> OK", f"{free} 0 3 -> OK", "FreeInstance 0 -> OK"]
    return lines


def bad_calls(fmu: Fmu) -> Script:
    """Calls the state machine or the arguments forbid: Error (the instance then is in the error
    state, where Reset recovers it), and an unknown instantiation token: NULL."""
    real = fmu.outputs[0].type
    lines = ["Instantiate 0 wrong {00000000-0000-0000-0000-000000000000} -> NULL", "Instantiate 0 i0 - 1 -> OK"]
    for bad in ("DoStep 0 0 0.001", "ExitInitializationMode 0", f"Get{real} 0 999999"):
        lines += [f"{bad} -> ERROR", f"{bad} -> ERROR", "Reset 0 -> OK"]  # again in the error state
    init = fmu.start(0)[1:]
    lines += init + [f"Set{real} 0 {fmu.outputs[0].name} 1.0 -> ERROR", "Reset 0 -> OK"]
    lines += init + [f"Get{real} 0 999999 -> ERROR", "Reset 0 -> OK"]
    lines += init + fmu.steps(0, 0, 2) + ["EnterInitializationMode 0 -> ERROR", "FreeInstance 0 -> OK"]
    return lines


def refused_steps(fmu: Fmu, fixed_step: bool) -> Script:
    """Steps the FMU refuses (a skipped sample, a negative or NaN size, past the stop time, a wrong
    size for fixed-step FMUs, non-finite inputs), each followed by a recovery from a stored FMU
    state and an accepted step."""
    get, set_, free, _, _ = _names(fmu)
    h = fmu.step
    lines = fmu.start(0) + fmu.steps(0, 0, 2) + [f"{get} 0 0 -> OK"]
    refusals = [[f"DoStep 0 {5 * h!r} {h!r} -> ERROR"], [f"DoStep 0 {2 * h!r} {-h!r} -> ERROR"],
                [f"DoStep 0 {fmu.stop!r} {h!r} -> ERROR"], [f"DoStep 0 {2 * h!r} nan -> ERROR"]]
    if fixed_step:
        refusals.append([f"DoStep 0 {2 * h!r} {2 * h!r} -> ERROR"])
    for value in ("nan", "inf"):  # refused by the Set or by the step
        refusals.append([line.replace("-> OK", "-> OK|ERROR") for line in fmu.set_inputs(0, float(value))]
                        + [f"DoStep 0 {2 * h!r} {h!r} -> ERROR"])
    for refusal in refusals:
        lines += refusal + [f"{set_} 0 0 -> OK"] + fmu.steps(0, 2, 1) + [f"{set_} 0 0 -> OK"]
    return lines + [f"{free} 0 0 -> OK", "Terminate 0 -> OK", "FreeInstance 0 -> OK"]


def reset(fmu: Fmu, bad_assignment: str) -> Script:
    """A bad parameter fails initialization; Reset recovers, a good run follows, then Reset again."""
    lines = ["Instantiate 0 i0 - 1 -> OK"]
    if fmu.version == 2:
        lines.append(f"SetupExperiment 0 0 0 0 1 {fmu.stop!r} -> OK")
    lines += [bad_assignment, "EnterInitializationMode 0" + ("" if fmu.version == 2 else f" 0 0 0 1 {fmu.stop!r}")]
    lines += ["ExitInitializationMode 0 -> ERROR", "Reset 0 -> OK", "FreeInstance 0 -> OK"]
    lines += fmu.start(0) + fmu.steps(0, 0, 3) + ["Reset 0 -> OK"]
    lines += fmu.start(0)[1:]  # initialized again without a new instance
    return lines + fmu.steps(0, 0, 2) + ["FreeInstance 0 -> OK"]


# -- Model Exchange ----------------------------------------------------------------------------------------


def me_start(fmu: Fmu, slot: int, name: str = "", assignments: Sequence[str] = ()) -> Script:
    """Instantiate for Model Exchange, initialize, the initial event iteration, Continuous-Time Mode."""
    lines = [f"InstantiateModelExchange {slot} {name or f'm{slot}'} - 1 -> OK"]
    lines += fmu.start(slot, assignments=assignments)[1:]
    return lines + [f"NewDiscreteStates {slot} -> OK", f"EnterContinuousTimeMode {slot} -> OK"]


def me_events(fmu: Fmu, slot: int, first: int, count: int, value: float = 0.01) -> Script:
    """Events ``first + 1 ... first + count`` (t_j = j * period): between two, the continuous
    states set and their derivatives evaluated; at each, Event Mode, new inputs, the iteration."""
    lines: Script = []
    for j in range(first + 1, first + count + 1):
        if fmu.nx:
            lines += [f"SetTime {slot} {(j - 0.5) * fmu.period!r} -> OK",
                      f"SetContinuousStates {slot} " + " ".join(repr(0.001 * j * (i + 1)) for i in range(fmu.nx))
                      + " -> OK", f"GetDerivatives {slot} -> OK", f"CompletedIntegratorStep {slot} 1 -> OK"]
        lines += [f"SetTime {slot} {j * fmu.period!r} -> OK", f"EnterEventMode {slot} -> OK"]
        lines += fmu.set_inputs(slot, value * j)
        lines += [f"NewDiscreteStates {slot} -> OK", f"NewDiscreteStates {slot} -> OK",  # the second: no-op
                  f"EnterContinuousTimeMode {slot} -> OK", fmu.get_outputs(slot)]
    return lines


def me_lifecycle(fmu: Fmu) -> Script:
    """Two Model Exchange instances and a Co-Simulation one alive at once, advanced interleaved."""
    lines = me_start(fmu, 0, "me0") + fmu.start(1, "cs1") + me_start(fmu, 2, "me2")
    for k in range(4):
        lines += me_events(fmu, 2, k, 1) + fmu.steps(1, k, 1) + me_events(fmu, 0, k, 1)
    lines += ["GetContinuousStates 0 -> OK", "GetNominalsOfContinuousStates 0 -> OK", "GetEventIndicators 0 -> OK"]
    lines += ["Terminate 0 -> OK", "Terminate 2 -> OK", "GetContinuousStates 2 -> OK"]
    return lines + ["FreeInstance 2 -> OK", "FreeInstance 1 -> OK", "FreeInstance 0 -> OK"]


def me_states(fmu: Fmu) -> Script:
    """FMU states of a Model Exchange instance: saved in Continuous-Time Mode, restored after events,
    the same events again; serialized, deserialized, set; a corrupt buffer refused."""
    get, set_, free, serialize, deserialize = _names(fmu)
    lines = me_start(fmu, 0) + me_events(fmu, 0, 0, 2) + [f"{get} 0 0 -> OK"]
    lines += me_events(fmu, 0, 2, 2) + [f"{set_} 0 0 -> OK"] + me_events(fmu, 0, 2, 2)
    lines += [f"{serialize} 0 0 0 -> OK", f"{deserialize} 0 0 1 -> OK", f"{set_} 0 1 -> OK"] + me_events(fmu, 0, 2, 1)
    lines += ["corrupt 0 1 255", f"{deserialize} 0 0 2 -> ERROR", "Reset 0 -> OK"]
    return lines + [f"{free} 0 0 -> OK", f"{free} 0 1 -> OK", "FreeInstance 0 -> OK"]


def me_bad_calls(fmu: Fmu, bad_assignment: str) -> Script:
    """Calls the Model Exchange state machine forbids, wrong array lengths, a DoStep, a skipped time
    event: Error, then the error state (only reset, free, getters and FMU states answer) and Reset
    out of it; a bad parameter refused at ExitInitializationMode; a wrong token: NULL."""
    real = fmu.outputs[0].type
    n = fmu.nx
    lines = ["InstantiateModelExchange 0 wrong {00000000-0000-0000-0000-000000000000} -> NULL",
             "InstantiateModelExchange 0 m0 - 1 -> OK"]
    for bad in ("EnterEventMode 0", "NewDiscreteStates 0", "EnterContinuousTimeMode 0", "CompletedIntegratorStep 0",
                "Terminate 0", "DoStep 0 0 0.001", "SetContinuousStates 0" + " 0.0" * n):
        lines += [f"{bad} -> ERROR", "SetTime 0 0 -> ERROR", "Reset 0 -> OK"]  # the error state, then out
    init = fmu.start(0)[1:-1]  # in Initialization Mode
    lines += init + ["EnterContinuousTimeMode 0 -> ERROR", "Reset 0 -> OK"]
    running = me_start(fmu, 0)[1:]
    for bad in (f"GetDerivatives 0 {n + 1}", f"GetContinuousStates 0 {n + 1}", f"GetNominalsOfContinuousStates 0 {n + 1}",
                "SetContinuousStates 0" + " 0.0" * (n + 1), "NewDiscreteStates 0", "EnterContinuousTimeMode 0",
                "DoStep 0 0 0.001", f"Set{real} 0 {fmu.parameters[0].name} 1.0"):
        lines += running + [f"{bad} -> ERROR", "EnterEventMode 0 -> ERROR", f"Get{real} 0 {fmu.outputs[0].name} -> OK|ERROR",
                            "GetContinuousStates 0 -> OK|ERROR", "Reset 0 -> OK"]
    # a time event skipped: the sampled FMUs (no continuous states) refuse Event Mode, the plant at the
    # latest the event iteration
    skipped = "ERROR" if fmu.nx == 0 else "OK|ERROR"
    lines += running + [f"SetTime 0 {2.5 * fmu.period!r} -> OK", f"EnterEventMode 0 -> {skipped}",
                        "NewDiscreteStates 0 -> ERROR", "Reset 0 -> OK"]
    lines += running + me_events(fmu, 0, 0, 1) + ["Terminate 0 -> OK", "SetTime 0 1 -> ERROR", "Reset 0 -> OK"]
    lines += ["InstantiateModelExchange 1 m1 - 1 -> OK"]
    if fmu.version == 2:
        lines.append(f"SetupExperiment 1 0 0 0 1 {fmu.stop!r} -> OK")
    lines += [bad_assignment.replace(" 0 ", " 1 ", 1),
              "EnterInitializationMode 1" + ("" if fmu.version == 2 else f" 0 0 0 1 {fmu.stop!r}"),
              "ExitInitializationMode 1 -> ERROR", "Reset 1 -> OK", "FreeInstance 1 -> OK"]
    return lines + ["FreeInstance 0 -> OK"]


def me_random_sequence(fmu: Fmu, rng: random.Random, length: int) -> Script:
    """Any Model Exchange call (and the common ones) in any state with arbitrary arguments."""
    state = "FMUstate" if fmu.version == 2 else "FMUState"
    lines = [f"InstantiateModelExchange 0 r - {rng.randint(0, 1)}"]

    def time() -> str:
        return rng.choice((repr(rng.randrange(8) * fmu.period), repr((rng.randrange(8) + 0.5) * fmu.period),
                           repr(rng.uniform(-1, 2)), "nan", "inf", "0"))

    def length_() -> str:
        return rng.choice((str(fmu.nx), str(fmu.nx), "0", "1", "3", "256"))

    def states() -> str:
        return " ".join(rng.choice(SPECIAL) for _ in range(rng.choice((fmu.nx, fmu.nx, 0, 1, 5))))

    calls = [
        lambda: f"SetupExperiment 0 0 0 {time()} 0 0" if fmu.version == 2 else "EnterInitializationMode 0 0 0 0 0 0",
        lambda: "EnterInitializationMode 0" if fmu.version == 2 else f"EnterInitializationMode 0 0 0 {time()} 0 0",
        lambda: "ExitInitializationMode 0", lambda: "NewDiscreteStates 0", lambda: "NewDiscreteStates 0",
        lambda: "EnterContinuousTimeMode 0", lambda: "EnterEventMode 0", lambda: f"SetTime 0 {time()}",
        lambda: f"SetTime 0 {time()}", lambda: f"CompletedIntegratorStep 0 {rng.randint(0, 1)}",
        lambda: f"SetContinuousStates 0 {states()}", lambda: f"GetContinuousStates 0 {length_()}",
        lambda: f"GetDerivatives 0 {length_()}", lambda: f"GetNominalsOfContinuousStates 0 {length_()}",
        lambda: f"GetEventIndicators 0 {rng.choice(('0', '1', '4'))}", lambda: "Terminate 0", lambda: "Reset 0",
        lambda: f"DoStep 0 {time()} {fmu.step!r}",
        lambda: (lambda v: f"Set{v.type} 0 {v.valueReference} {rng.choice(SPECIAL)}")(rng.choice(fmu.inputs)),
        lambda: (lambda v: f"Set{v.type} 0 {v.valueReference} {rng.choice(SPECIAL)}")(
            rng.choice([v for v in fmu.variables if v.type in ("Real", "Float64")])),
        lambda: f"Get{fmu.outputs[0].type} 0 " + " ".join(v.name for v in fmu.outputs),
        lambda: f"Get{state} 0 {rng.randrange(4)}", lambda: f"Set{state} 0 {rng.randrange(4)}",
        lambda: f"Free{state} 0 {rng.randrange(4)}", lambda: f"Serialize{state} 0 {rng.randrange(4)} 0",
    ]
    lines += [rng.choice(calls)() for _ in range(length)]
    return lines + [f"Free{state} 0 {s}" for s in range(4)] + ["FreeInstance 0"]


SPECIAL = ("0", "-0", "1", "-1", "nan", "inf", "-inf", "1e308", "5e-324", "0.001", "1e-4", "2.5", "1000")


def random_sequence(fmu: Fmu, rng: random.Random, length: int) -> Script:
    """Any call in any state with arbitrary arguments; every status is accepted."""
    state = "FMUstate" if fmu.version == 2 else "FMUState"
    deserialize = "DeSerializeFMUstate" if fmu.version == 2 else "DeserializeFMUState"

    def value(v) -> str:
        if v.type in ("Real", "Float64"):
            return rng.choice(SPECIAL + (repr(rng.uniform(-10, 10)),))
        if v.type == "Boolean":
            return rng.choice(("0", "1", "true", "false"))
        return rng.choice(("0", "1", "-1", "7", "2147483647", "-2147483648", "64"))

    def time() -> str:
        return rng.choice((repr(rng.randrange(8) * fmu.step), repr(rng.uniform(-1, 2)), "nan", "0"))

    def step() -> str:
        return rng.choice((repr(fmu.step), repr(fmu.step), repr(2 * fmu.step), "0", repr(-fmu.step), "inf", "1e-12"))

    lines = [f"Instantiate 0 r - {rng.randint(0, 1)}"]
    calls = [
        lambda: f"SetupExperiment 0 {rng.randint(0, 1)} 1e-6 {time()} {rng.randint(0, 1)} {time()}"
        if fmu.version == 2 else f"EnterInitializationMode 0 {rng.randint(0, 1)} 1e-6 {time()} 1 {time()}",
        lambda: "EnterInitializationMode 0" if fmu.version == 2 else "EnterInitializationMode 0 0 0 0 0 0",
        lambda: "ExitInitializationMode 0",
        lambda: f"DoStep 0 {time()} {step()}",
        lambda: f"DoStep 0 {time()} {step()}",
        lambda: "Terminate 0",
        lambda: "Reset 0",
        lambda: (lambda v: f"Set{v.type} 0 {v.valueReference} {value(v)}")(rng.choice(fmu.variables)),
        lambda: (lambda v: f"Set{v.type} 0 {v.valueReference} {value(v)}")(rng.choice(fmu.inputs)),
        lambda: (lambda vs: f"Get{vs[0].type} 0 " + " ".join(str(v.valueReference) for v in vs))(
            [rng.choice(fmu.outputs)] * rng.randint(1, 3)),
        lambda: f"Get{rng.choice(fmu.variables).type} 0 {rng.choice((0, 1, 7, 4096, 4294967295))}",
        lambda: f"Get{state} 0 {rng.randrange(4)}",
        lambda: f"Set{state} 0 {rng.randrange(4)}",
        lambda: f"Free{state} 0 {rng.randrange(4)}",
        lambda: f"Serialize{state} 0 {rng.randrange(4)} {rng.randrange(2)}",
        lambda: f"{deserialize} 0 {rng.randrange(2)} {rng.randrange(4)}",
        lambda: f"corrupt {rng.randrange(2)} {rng.randrange(64)} {rng.randrange(256)}",
        lambda: f"truncate {rng.randrange(2)} {rng.randrange(64)}",
        lambda: f"SetDebugLogging 0 {rng.randint(0, 1)}" + rng.choice(("", " logAll", " logStatusError nosuch")),
    ]
    if fmu.version == 2:
        calls.append(lambda: f"Get{rng.choice(('Real', 'Boolean'))}Status 0 {rng.randrange(4)}")
    lines += [rng.choice(calls)() for _ in range(length)]
    # states before their instance (the host keeps states of a freed instance for dead)
    return lines + [f"Free{state} 0 {s}" for s in range(4)] + ["FreeInstance 0"]


def script(fmu: Fmu, fixed_step: bool, bad_assignment: str, n_random: int, seed: int, length: int = 40,
           n_random_me: int = 0) -> str:
    """Every hand-written sequence, then ``n_random`` random ones; with a Model Exchange interface
    also its hand-written sequences and ``n_random_me`` random ones; as one script."""
    rng = random.Random(seed)
    sequences = [lifecycle(fmu), states(fmu), bad_calls(fmu), refused_steps(fmu, fixed_step), reset(fmu, bad_assignment)]
    sequences += [random_sequence(fmu, rng, length) for _ in range(n_random)]
    if fmu.me:
        sequences += [me_lifecycle(fmu), me_states(fmu), me_bad_calls(fmu, bad_assignment)]
        sequences += [me_random_sequence(fmu, rng, length) for _ in range(n_random_me)]
    return "\n".join(f"# sequence {i}\n" + "\n".join(line for line in s if line) for i, s in enumerate(sequences)) + "\n"
