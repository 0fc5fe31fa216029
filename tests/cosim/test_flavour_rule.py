"""One flavour option, one default: every command that builds or picks FMUs takes ``--flavour`` with
the same names and the same default (native FMI 2.0 with a C compiler, else PythonFMU), decided in
one place, and says which and why on its first line; ``build``'s old spellings stay as aliases."""

from __future__ import annotations

import argparse

import pytest

from hpdob_fmu import cli, pytest_plugin
from hpdob_fmu.commands import build as build_command
from hpdob_fmu.core.errors import UsageError
from hpdob_fmu.fmus import flavours
from hpdob_fmu import toolchain

COMMANDS = ("build", "paper", "sweep", "cross-check")  # the commands that build or pick FMUs


def _no_compiler(monkeypatch):
    def find_cc(cc=None):
        raise UsageError("no C compiler: neither 'cc' on PATH nor the ziglang package (pip install ziglang)")

    monkeypatch.setattr(toolchain, "find_cc", find_cc)


def _subcommands() -> dict:
    parser = cli.make_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_the_default_is_native2_with_a_c_compiler_else_pythonfmu_with_the_reason(monkeypatch):
    assert toolchain.find_cc()  # this machine has one (the native tests need it too)
    flavour, why = flavours.default()
    assert flavour == "native2" and "C compiler" in why and toolchain.find_cc()[0] in why
    _no_compiler(monkeypatch)
    assert flavours.choose(None) == (
        "pythonfmu", "flavour: pythonfmu (the default without a C compiler (no C compiler: neither 'cc' on PATH "
        "nor the ziglang package (pip install ziglang)); native2 needs one)")
    assert flavours.choose("native3") == ("native3", "flavour: native3 (given)")


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_the_one_flavour_option_with_the_same_names_and_default(command):
    option = next(a for a in _subcommands()[command]._actions if "--flavour" in a.option_strings)
    assert option.default is None  # None: flavours.default() decides
    assert set(option.choices) <= set(flavours.KNOWN_FLAVOURS) and "pythonfmu" in option.choices
    assert "native2" in option.choices and flavours.DEFAULT_RULE in option.help


def test_the_plugin_names_the_same_flavours_and_the_same_rule(pytestconfig):
    assert pytest_plugin.DEFAULT_RULE == flavours.DEFAULT_RULE
    assert pytest_plugin.FLAVOUR_NAMES == ", ".join(flavours.KNOWN_FLAVOURS)
    assert pytestconfig.getini("hpdob_fmu_flavour") in (None, "")  # no ini value: the rule decides
    assert pytest_plugin.chosen_flavour(pytestconfig) == flavours.choose(None)


@pytest.mark.parametrize("words, flavour", [
    ([], None),
    (["--native"], "native2"),
    (["--native", "--fmi-version", "3"], "native3"),
    (["--native", "--fmi-version", "3", "--clocked"], "native3-clocked"),
    (["--flavour", "pythonfmu"], "pythonfmu"),
    (["--flavour", "native3-clocked"], "native3-clocked"),
], ids=["default", "native", "native-fmi3", "native-fmi3-clocked", "pythonfmu", "clocked"])
def test_builds_old_spellings_are_aliases(words, flavour):
    args = _subcommands()["build"].parse_args(["--dest", "x", *words])
    assert build_command._flavour_asked(args) == flavour


@pytest.mark.parametrize("words, message", [
    (["--flavour", "native2", "--native"], "--flavour native2 says it all"),
    (["--fmi-version", "3"], "apply to the native flavour only"),
    (["--native", "--clocked"], "--clocked needs --fmi-version 3"),
], ids=["both-spellings", "fmi3-alone", "clocked-fmi2"])
def test_contradicting_spellings_are_refused_in_one_line(tmp_path, capsys, words, message):
    assert cli.main(["build", "--dest", str(tmp_path / "out"), *words]) == 1
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_build_says_the_flavour_first_on_stderr_and_lists_the_fmus_on_stdout(tmp_path, capsys, monkeypatch):
    _no_compiler(monkeypatch)
    assert cli.main(["build", "--dest", str(tmp_path), "ConventionalDOb"]) == 0
    out, err = capsys.readouterr()
    assert err.splitlines()[0].startswith("flavour: pythonfmu (the default without a C compiler")
    assert out.split() == [str(tmp_path / "ConventionalDOb.fmu")]
    assert flavours.flavour_of(tmp_path / "ConventionalDOb.fmu") == "pythonfmu"
