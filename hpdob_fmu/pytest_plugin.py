"""pytest plugin of hpdob-fmu (entry point ``pytest11``): co-simulation checks in users' own test suites.

Installed with the package, so any pytest run in the same environment loads it; it does nothing
until a test asks for one of its fixtures (importing it loads neither fmpy nor numpy).

Options (command line, or ``addopts`` in the user's ``pytest.ini``):

``--hpdob-fmu-dir DIR``
    Take the five FMUs from ``DIR`` (built earlier with ``hpdob-fmu build``) instead of building them.
``--hpdob-fmu-flavour FLAVOUR``
    ``pythonfmu``, ``native2``, ``native3`` or ``native3-clocked`` (also the ini value
    ``hpdob_fmu_flavour``): which FMUs the session builds when no folder is given (a given folder
    wins).  The default is every command's (:func:`hpdob_fmu.fmus.flavours.default`): ``native2``
    when a C compiler is available, else ``pythonfmu``; the session's header says which and why.

Fixtures:

``hpdob_fmu_dir`` (session)
    The folder of the five FMUs: the given one, or the chosen flavour built once per session
    into a temporary folder.
``hpdob_fmu_build`` (session)
    ``build(flavour) -> folder``: any flavour, each built at most once per session.
``hpdob_cosim``
    ``run(system, start_values=None, schedule="gauss-seidel", stop_time=None, fmu_dir=None)``:
    :func:`hpdob_fmu.testing.cosimulate` with the session's FMUs (``system``: a configuration key
    such as ``"hpdob2_g0.15"``, a ``Configuration`` or an ``.ssd``/``.ssp`` path).
``hpdob_monolithic``
    The same arguments: the monolithic loop's result (:func:`hpdob_fmu.testing.monolithic`).
``hpdob_reference``
    The former name of ``hpdob_monolithic``.

Assertions: :func:`hpdob_fmu.testing.assert_matches` (bit for bit, or ``rtol``/``atol``) and
:func:`hpdob_fmu.testing.assert_within_band` (a recorded result, the FMI cross-check band).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from .core.errors import HpdobError
from .core.fmu_variables import FMU_NAMES

DEFAULT_RULE = "native2 when a C compiler is available, else pythonfmu"  # hpdob_fmu.fmus.flavours.DEFAULT_RULE
FLAVOUR_NAMES = "pythonfmu, native2, native3, native3-clocked"  # not imported: loading the plugin loads nothing


def pytest_addoption(parser) -> None:
    """The plugin's options, all prefixed ``--hpdob-fmu-``."""
    group = parser.getgroup("hpdob-fmu", "hpdob-fmu co-simulation fixtures")
    group.addoption("--hpdob-fmu-dir", metavar="DIR", default=None,
                    help="folder of prebuilt FMUs for the hpdob_fmu_dir fixture (default: build them per session)")
    group.addoption("--hpdob-fmu-flavour", metavar="FLAVOUR", default=None,
                    help=f"flavour the hpdob_fmu_dir fixture builds: {FLAVOUR_NAMES} "
                    f"(default: the ini value hpdob_fmu_flavour, else {DEFAULT_RULE})")
    parser.addini("hpdob_fmu_flavour", f"flavour the hpdob_fmu_dir fixture builds (default: {DEFAULT_RULE})",
                  default=None)


def chosen_flavour(config) -> tuple:
    """``(flavour, line)`` of the session: the option, the ini value, else the default of every command."""
    from .fmus.flavours import choose  # loaded when asked: the plugin loads in every pytest session

    return choose(config.getoption("hpdob_fmu_flavour") or config.getini("hpdob_fmu_flavour") or None)


def pytest_report_header(config):
    """The session's flavour line (when no folder is given): which flavour the fixtures build and why."""
    if config.getoption("hpdob_fmu_dir") is not None:
        return None
    try:
        return f"hpdob-fmu {chosen_flavour(config)[1]}"
    except Exception as error:  # noqa: BLE001 - a header must not stop the session; the fixture reports it
        return f"hpdob-fmu flavour: {error}"


@pytest.fixture(scope="session")
def hpdob_fmu_build(tmp_path_factory):
    """``build(flavour) -> folder``: the five FMUs of ``flavour``, built at most once per session."""
    built = {}

    def build(flavour: str) -> Path:
        from .fmus import flavours  # a fixture's own imports: the plugin loads in every pytest session

        if flavour not in built:
            try:
                built[flavour] = flavours.build(flavours.parse(flavour)[0], tmp_path_factory.mktemp(f"hpdob_{flavour}"))
            except HpdobError as error:
                pytest.fail(f"hpdob-fmu: {error}", pytrace=False)
        return built[flavour]

    return build


@pytest.fixture(scope="session")
def hpdob_fmu_dir(pytestconfig, hpdob_fmu_build) -> Path:
    """The folder of the five FMUs (``--hpdob-fmu-dir``, else built once per session)."""
    given = pytestconfig.getoption("hpdob_fmu_dir")
    if given is None:
        try:
            flavour = chosen_flavour(pytestconfig)[0]
        except HpdobError as error:
            pytest.fail(f"hpdob-fmu: {error}", pytrace=False)
        return hpdob_fmu_build(flavour)
    from .fmus.flavours import detect  # a fixture's own imports: the plugin loads in every pytest session

    folder = Path(given)
    missing = [n for n in FMU_NAMES if not (folder / f"{n}.fmu").is_file()]
    if missing:
        pytest.fail(f"hpdob-fmu: --hpdob-fmu-dir {given}: no {', '.join(f'{n}.fmu' for n in missing)} "
                    f"(build them with hpdob-fmu build --dest {given})", pytrace=False)
    try:
        detect(folder)
    except HpdobError as error:
        pytest.fail(f"hpdob-fmu: --hpdob-fmu-dir {given}: {error}", pytrace=False)
    return folder


@pytest.fixture
def hpdob_cosim(hpdob_fmu_dir):
    """``run(system, start_values=None, schedule="gauss-seidel", stop_time=None, fmu_dir=None)``:
    the fmpy master's result with the session's FMUs."""
    from .testing import cosimulate  # a fixture's own imports: the plugin loads in every pytest session

    def run(system, start_values=None, schedule="gauss-seidel", stop_time=None, fmu_dir=None):
        return cosimulate(system, fmu_dir or hpdob_fmu_dir, start_values, schedule, stop_time)

    return run


@pytest.fixture
def hpdob_monolithic(hpdob_fmu_dir):
    """``monolithic(system, start_values=None, schedule="gauss-seidel", stop_time=None, fmu_dir=None)``:
    the monolithic loop's result for the same system and values, in the master's column names."""
    from .testing import monolithic  # a fixture's own imports: the plugin loads in every pytest session

    def run(system, start_values=None, schedule="gauss-seidel", stop_time=None, fmu_dir=None):
        return monolithic(system, fmu_dir or hpdob_fmu_dir, start_values, schedule, stop_time)

    return run


@pytest.fixture
def hpdob_reference(hpdob_monolithic):
    """The former name of :func:`hpdob_monolithic`, kept for existing tests."""
    return hpdob_monolithic
