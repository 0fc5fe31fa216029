"""Every declared parameter bound walked across its edge: the FMU and the core give one verdict;
and the step tolerance the FMU's documentation quotes is the one it applies.

For each bound of each FMU parameter, three values: just inside (``math.nextafter`` towards the
allowed side; an Integer one step), on the bound, and just outside.  The expected verdict follows
from the declared bound alone: inside passes the bound, on passes it iff the bound is closed,
outside is refused.  The core (:func:`~hpdob_fmu.core.fmu_records.params_from_values`, i.e. the
``make_*`` validators) and the built FMU (``fmi2ExitInitializationMode``) must both reach it, and
when they refuse, the FMU's logged message must carry the core's word for word.

A value just inside a lower bound of 0 can pass the bound and still make what the core derives
from it overflow (``Jn = 5e-324`` in the discretisation, ``1 / coulomb_velocity``): both then
refuse it for that reason, with the same message.  ``coulomb_velocity`` is refused below
``parameters.SMALLEST`` (its inverse overflows), so the walk crosses that edge too; every ``min`` and
``max`` the built model descriptions declare is one of the walked values.
"""

import math
import re
import zipfile

import pytest
from fmpy import read_model_description

from fmu_helpers import FMI_DISCARD, FMI_FATAL, FMI_OK, TS
from hpdob_fmu.core import fmu_variables, parameters
from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.core.fmu_records import params_from_values

OVERFLOW = "overflow"  # the value passes its bound, but what the core derives from it would overflow


def _edges(v):
    """``(label, value, passes the bound)`` across each declared bound of variable ``v``."""
    for side, bound, is_open in (("low", v.low, v.low_open), ("high", v.high, v.high_open)):
        if bound is None:
            continue
        inward = 1 if side == "low" else -1
        if v.type == "Integer":
            inside, on, outside = int(bound) + inward, int(bound), int(bound) - inward
        else:
            bound = float(bound)
            inside, on, outside = (math.nextafter(bound, bound + inward), bound,
                                   math.nextafter(bound, bound - inward))
        yield f"{side}-inside", inside, True
        yield f"{side}-on", on, not is_open
        yield f"{side}-outside", outside, False
    smallest = parameters.SMALLEST.get(v.name)
    if smallest is not None:  # above the bound: below it the check refuses, as an overflow
        yield "smallest-on", smallest, True
        yield "smallest-below", math.nextafter(smallest, 0.0), True


EDGES = [
    pytest.param(name, v.name, value, passes, id=f"{name}-{v.name}-{label}={value!r}")
    for name in fmu_variables.FMU_NAMES
    for v in fmu_variables.FMUS[name].variables
    if v.causality == "parameter"
    for label, value, passes in _edges(v)
]


def _core_verdict(name, parameter, value):
    """``None`` if the core accepts ``{parameter: value}``, else its message."""
    try:
        params_from_values(name, {parameter: value})
    except ParameterError as error:
        return str(error)
    return None


@pytest.mark.parametrize("name, parameter, value, passes", EDGES)
def test_fmu_and_core_refuse_the_same_values_with_the_same_message(name, parameter, value, passes, open_fmu):
    core = _core_verdict(name, parameter, value)
    if passes:
        assert core is None or OVERFLOW in core, core
    else:
        assert core is not None and core.startswith(f"{parameter} = {value!r} must "), core
        assert fmu_variables.bound_text(fmu_variables.variable(name, parameter)) in core
    fmu = open_fmu(name)
    status = fmu.initialize(**{parameter: value})
    if core is None:
        assert status == FMI_OK, fmu.messages()
    else:
        assert status == FMI_FATAL
        logged_status, _, message = fmu.logs[-1]
        assert logged_status == FMI_FATAL
        assert f": {core} (fmi2ExitInitializationMode)" in message, message


@pytest.mark.parametrize("name", [n for n in fmu_variables.FMU_NAMES if fmu_variables.FMUS[n].fixed_step])
def test_documented_step_tolerance_is_the_one_applied(name, fmu_paths, open_fmu):
    with zipfile.ZipFile(fmu_paths[name]) as z:
        page = z.read("documentation/index.html").decode()
    (quoted,) = re.findall(r"the communication step must be Ts \(within a relative ([0-9.e+-]+)\)", page)
    rtol = float(quoted)
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK
    assert fmu.step(0.0, TS * (1 + 2 * rtol)) == FMI_DISCARD
    assert fmu.step(0.0, TS * (1 + rtol / 2)) == FMI_OK


@pytest.mark.parametrize("name", fmu_variables.FMU_NAMES)
def test_the_walk_covers_every_declared_min_and_max(name, fmu_paths):
    """Each ``min``/``max`` of the built FMU's model description is one of the walked values, one that passes."""
    walked = {(p.values[1], p.values[2]) for p in EDGES if p.values[0] == name and p.values[3]}
    declared = [(v.name, float(bound) if v.type == "Real" else int(bound))
                for v in read_model_description(str(fmu_paths[name])).modelVariables
                for bound in (v.min, v.max) if bound is not None]
    assert declared and [d for d in declared if d not in walked] == []
