"""FMI call sequences for the C host's ``--script`` mode (format: ``host_script.c``).

Hand-written sequences that expect given statuses (lifecycle of several instances, FMU states with
serialization and corrupted buffers, bad calls, refused steps, reset) and seeded random sequences
of any call in any state, with any status accepted: under AddressSanitizer + UBSan and valgrind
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


def script(fmu: Fmu, fixed_step: bool, bad_assignment: str, n_random: int, seed: int, length: int = 40) -> str:
    """Every hand-written sequence, then ``n_random`` random ones, as one script."""
    rng = random.Random(seed)
    sequences = [lifecycle(fmu), states(fmu), bad_calls(fmu), refused_steps(fmu, fixed_step), reset(fmu, bad_assignment)]
    sequences += [random_sequence(fmu, rng, length) for _ in range(n_random)]
    return "\n".join(f"# sequence {i}\n" + "\n".join(line for line in s if line) for i, s in enumerate(sequences)) + "\n"
