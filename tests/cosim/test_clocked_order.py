"""The clocked schedule's tick order and refusals, from model descriptions written here.

Each FMU of these tests is a zip with only a ``modelDescription.xml`` (FMI 3.0), so that the
dependency analysis of :mod:`hpdob_fmu.cosim.clocks` is tested against declarations chosen for
the case: the order comes from connections and ``<Output dependencies>``, not from names or from
the order in which the system lists its components; an algebraic loop at one tick is refused with
the loop named; systems the clocked master cannot run are refused before any FMU is loaded.
"""

from __future__ import annotations

import itertools
import re
import zipfile
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import pytest

from hpdob_fmu.core.errors import SystemDefinitionError
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import Component, Connection, System

STEP = 1e-3
CLOCK_VR = 100


def write_fmu(path: Path, name: str, inputs: Sequence[str], outputs: Dict[str, Optional[Sequence[str]]],
              clocked: bool = True, interval: Optional[float] = STEP, event_mode: bool = True,
              fixed_step: bool = False, variability: str = "constant") -> Path:
    """A model-description-only FMI 3.0 FMU: ``outputs`` maps each output to the inputs it depends on
    (``None``: no ``dependencies`` attribute)."""
    clock_ref = f' clocks="{CLOCK_VR}"' if clocked else ""
    lines, vr, vrs = [], 0, {}
    for inp in inputs:
        vrs[inp] = vr
        lines.append(f'<Float64 name="{inp}" valueReference="{vr}" causality="input" variability="discrete" '
                     f'start="0.0"{clock_ref}/>')
        vr += 1
    for out in outputs:
        vrs[out] = vr
        lines.append(f'<Float64 name="{out}" valueReference="{vr}" causality="output" variability="discrete" '
                     f'initial="calculated"{clock_ref}/>')
        vr += 1
    lines.append('<Float64 name="time" valueReference="99" causality="independent" variability="continuous"/>')
    if clocked:
        decimal = "" if interval is None else f' intervalDecimal="{interval!r}"'
        lines.append(f'<Clock name="tick" valueReference="{CLOCK_VR}" causality="input" variability="discrete" '
                     f'intervalVariability="{variability}"{decimal}/>')
    structure = []
    for out, deps in outputs.items():
        attribute = "" if deps is None else f' dependencies="{" ".join(str(vrs[d]) for d in deps)}"'
        structure.append(f'<Output valueReference="{vrs[out]}"{attribute}/>')
    experiment = f'<DefaultExperiment stepSize="{STEP!r}"/>' if fixed_step else ""
    xml = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{{{name}}}">
  <CoSimulation modelIdentifier="{name}" hasEventMode="{str(event_mode).lower()}"
    canHandleVariableCommunicationStepSize="{str(not (clocked or fixed_step)).lower()}"/>
  {experiment}
  <ModelVariables>
    {chr(10).join(lines)}
  </ModelVariables>
  <ModelStructure>
    {chr(10).join(structure)}
  </ModelStructure>
</fmiModelDescription>
"""
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", xml)
    return path


@pytest.fixture
def fmus(tmp_path):
    """The paper's three FMUs as declarations: a clocked observer and controller with feedthrough,
    and an unclocked plant."""
    return {
        "Observer": write_fmu(tmp_path / "Observer.fmu", "Observer", ["q", "qd", "u"],
                              {"tau_hat": ["q", "qd", "u"]}),
        "Controller": write_fmu(tmp_path / "Controller.fmu", "Controller", ["q", "qd", "tau_hat"],
                                {"u": ["q", "qd", "tau_hat"], "q_ref": []}),
        "Plant": write_fmu(tmp_path / "Plant.fmu", "Plant", ["u"], {"q": [], "qd": [], "u_applied": []},
                           clocked=False, event_mode=False),
    }


PAPER_WIRES = (("plant", "q", "ctl", "q"), ("plant", "qd", "ctl", "qd"), ("ctl", "u", "plant", "u"),
               ("plant", "q", "obs", "q"), ("plant", "qd", "obs", "qd"), ("plant", "u_applied", "obs", "u"),
               ("obs", "tau_hat", "ctl", "tau_hat"))


def make_system(fmus, names: Dict[str, str], wires: Sequence[Tuple[str, str, str, str]],
                listing: Optional[Sequence[str]] = None) -> System:
    """``names``: component -> FMU key; ``listing``: the order of the components in the system."""
    listing = list(listing or names)
    return System("test", tuple(Component(n, fmus[names[n]]) for n in listing),
                  tuple(Connection((a, b), (c, d)) for a, b, c, d in wires), STEP)


PAPER = {"obs": "Observer", "ctl": "Controller", "plant": "Plant"}


@pytest.mark.parametrize("listing", list(itertools.permutations(PAPER)))
def test_the_tick_order_is_observer_controller_plant_whatever_the_listing(fmus, listing):
    master = Master(make_system(fmus, PAPER, PAPER_WIRES, listing), "clocked")
    assert [c.component.name for c in master.plan.components] == ["obs", "ctl", "plant"]
    assert sorted(master.clocks) == ["ctl", "obs"]
    assert master.clocks["obs"].value_reference == CLOCK_VR and master.clocks["obs"].interval == STEP


def test_the_order_comes_from_the_connections_not_the_names(fmus):
    names = {"a_controller": "Controller", "z_observer": "Observer", "plant": "Plant"}
    wires = [tuple({"ctl": "a_controller", "obs": "z_observer"}.get(x, x) for x in w) for w in PAPER_WIRES]
    master = Master(make_system(fmus, names, wires), "clocked")
    assert [c.component.name for c in master.plan.components] == ["z_observer", "a_controller", "plant"]


def test_a_loop_through_feedthrough_outputs_is_refused_naming_the_loop(fmus):
    wires = [w for w in PAPER_WIRES if w[2:] != ("obs", "u")] + [("ctl", "u", "obs", "u")]
    with pytest.raises(SystemDefinitionError, match="algebraic loop at one tick") as error:
        Master(make_system(fmus, PAPER, wires), "clocked")
    loop = re.search(r"tick: (.*?) \(", str(error.value)).group(1).split(" -> ")
    assert loop[0] == loop[-1] and len(loop) == 5
    assert set(loop) == {"ctl.u", "obs.u", "obs.tau_hat", "ctl.tau_hat"}


def test_a_loop_of_fixed_step_clocked_fmus_is_reported_as_the_algebraic_loop_it_is(fmus, tmp_path):
    fmus["Observer"] = write_fmu(tmp_path / "Observer_fixed.fmu", "Observer", ["q", "qd", "u"],
                                 {"tau_hat": ["q", "qd", "u"]}, fixed_step=True)
    fmus["Controller"] = write_fmu(tmp_path / "Controller_fixed.fmu", "Controller", ["q", "qd", "tau_hat"],
                                   {"u": ["q", "qd", "tau_hat"], "q_ref": []}, fixed_step=True)
    wires = [w for w in PAPER_WIRES if w[2:] != ("obs", "u")] + [("ctl", "u", "obs", "u")]
    with pytest.raises(SystemDefinitionError, match="algebraic loop at one tick"):
        Master(make_system(fmus, PAPER, wires), "clocked")
    master = Master(make_system(fmus, PAPER, PAPER_WIRES, ["plant", "ctl", "obs"]), "clocked")
    assert [c.component.name for c in master.plan.components] == ["obs", "ctl", "plant"]
    assert [c.discrete for c in master.plan.components] == [True, True, False]


def test_an_output_without_a_dependencies_attribute_depends_on_every_input(fmus, tmp_path):
    fmus["Observer"] = write_fmu(tmp_path / "Observer_all.fmu", "Observer", ["q", "qd", "u"], {"tau_hat": None})
    wires = [w for w in PAPER_WIRES if w[2:] != ("obs", "u")] + [("ctl", "u", "obs", "u")]
    with pytest.raises(SystemDefinitionError, match="algebraic loop at one tick: .*obs.u -> obs.tau_hat"):
        Master(make_system(fmus, PAPER, wires), "clocked")


def test_a_loop_through_an_input_no_output_depends_on_is_not_algebraic_but_refused_on_its_own(fmus, tmp_path):
    fmus["Observer"] = write_fmu(tmp_path / "Observer_delay.fmu", "Observer", ["q", "qd", "u"],
                                 {"tau_hat": ["q", "qd"]})
    wires = [w for w in PAPER_WIRES if w[2:] != ("obs", "u")] + [("ctl", "u", "obs", "u")]
    with pytest.raises(SystemDefinitionError, match=r"\['ctl', 'obs'\] feed each other .* not an algebraic loop"):
        Master(make_system(fmus, PAPER, wires), "clocked")


def test_a_clocked_fmu_wired_to_itself_is_refused(fmus):
    wires = [w for w in PAPER_WIRES if w[2:] != ("ctl", "q")] + [("ctl", "q_ref", "ctl", "q")]
    with pytest.raises(SystemDefinitionError, match=r"\['ctl'\] feed each other \(or themselves\) .* not an algebraic loop"):
        Master(make_system(fmus, PAPER, wires), "clocked")


def test_a_fixed_step_discrete_fmu_without_a_clock_is_refused(fmus, tmp_path):
    fmus["Observer"] = write_fmu(tmp_path / "Observer_step.fmu", "Observer", ["q", "qd", "u"],
                                 {"tau_hat": []}, clocked=False, event_mode=False, fixed_step=True)
    with pytest.raises(SystemDefinitionError, match="'obs' .* fixed-step discrete FMU without an input clock"):
        Master(make_system(fmus, PAPER, PAPER_WIRES), "clocked")


def test_a_system_without_clocks_is_refused(fmus):
    with pytest.raises(SystemDefinitionError, match="has no clocked FMU"):
        Master(System("test", (Component("plant", fmus["Plant"], {"u": 0.0}),), (), STEP), "clocked")


def test_a_clock_of_another_interval_is_refused_naming_both(fmus, tmp_path):
    fmus["Controller"] = write_fmu(tmp_path / "Controller_slow.fmu", "Controller", ["q", "qd", "tau_hat"],
                                   {"u": ["q", "qd", "tau_hat"], "q_ref": []}, interval=2e-3)
    with pytest.raises(SystemDefinitionError, match=r"'ctl'.*interval 0\.002 s, but the system step is 0\.001 s"):
        Master(make_system(fmus, PAPER, PAPER_WIRES), "clocked")


def test_a_clock_of_a_fixed_interval_read_at_run_time_is_refused(fmus, tmp_path):
    fmus["Controller"] = write_fmu(tmp_path / "Controller_fixed.fmu", "Controller", ["q", "qd", "tau_hat"],
                                   {"u": ["q", "qd", "tau_hat"], "q_ref": []}, interval=None, variability="fixed")
    with pytest.raises(SystemDefinitionError, match=r"'ctl'.*intervalVariability = 'fixed' and intervalDecimal = None"):
        Master(make_system(fmus, PAPER, PAPER_WIRES), "clocked")


def test_a_clock_without_event_mode_is_refused(fmus, tmp_path):
    fmus["Observer"] = write_fmu(tmp_path / "Observer_noevent.fmu", "Observer", ["q", "qd", "u"],
                                 {"tau_hat": ["q", "qd", "u"]}, event_mode=False)
    with pytest.raises(SystemDefinitionError, match="'obs'.*no hasEventMode"):
        Master(make_system(fmus, PAPER, PAPER_WIRES), "clocked")


def test_an_explicit_order_is_refused_for_the_clocked_schedule(fmus):
    with pytest.raises(SystemDefinitionError, match="order = .*takes its order from the model descriptions"):
        Master(make_system(fmus, PAPER, PAPER_WIRES), "clocked", order=["obs", "ctl", "plant"])


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_the_step_schedules_refuse_clocked_fmus_before_loading_them(fmus, schedule):
    """A clocked FMU samples only at its ticks (it refuses to instantiate without Event Mode): the step
    schedules name every clocked component instead of failing at instantiation."""
    with pytest.raises(SystemDefinitionError, match=rf"schedule = '{schedule}': component\(s\) 'ctl' \(Controller\.fmu\), "
                                                    r"'obs' \(Observer\.fmu\) have an input clock"):
        Master(make_system(fmus, PAPER, PAPER_WIRES, ["plant", "ctl", "obs"]), schedule)


def test_the_scheduled_schedule_needs_a_scheduled_execution_interface(fmus):
    with pytest.raises(SystemDefinitionError, match="'obs'.*no <ScheduledExecution>.*use --schedule clocked"):
        Master(make_system(fmus, PAPER, PAPER_WIRES, ["obs", "ctl", "plant"]), "scheduled")
