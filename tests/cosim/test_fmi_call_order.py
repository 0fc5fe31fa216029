"""The master never calls fmi2Get* after fmi2Set* on an instance without an fmi2DoStep between them."""

import pytest

from hpdob_fmu.cosim import instances as instances_module
from hpdob_fmu.cosim.master import Master


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_no_get_after_set_without_do_step(system, monkeypatch, schedule):
    calls = {}
    original = instances_module.Instance.__init__

    def recording_init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        log = calls.setdefault(self.name, [])
        for attribute, label in (("set_real", "set"), ("get_real", "get"), ("do_step", "step")):
            function = getattr(self, attribute)

            def wrapped(*a, _f=function, _label=label):
                log.append(_label)
                return _f(*a)

            setattr(self, attribute, wrapped)

    monkeypatch.setattr(instances_module.Instance, "__init__", recording_init)
    Master(system("hpdob2_g0.15"), schedule=schedule).run(stop_time=0.01)
    assert set(calls) == {"observer", "controller", "plant"}
    for name, log in calls.items():
        assert log.count("step") == 100, name
        for before, after in zip(log, log[1:]):
            assert not (before == "set" and after == "get"), f"{name}: get after set without doStep"
