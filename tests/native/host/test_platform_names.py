"""``--platforms`` / ``--all-platforms`` of ``hpdob-fmu build --native``: names to target triples."""

from __future__ import annotations

import re

import pytest

from hpdob_fmu.core.errors import UsageError
from hpdob_fmu.fmus.native.platforms import parse_platforms

HOST = "x86_64-linux-gnu"


@pytest.mark.parametrize("text, all_platforms, fmi_version, expected", [
    pytest.param(None, False, 2, [HOST], id="default-this-machine-only"),
    pytest.param("win64,darwin64", False, 2, [HOST, "x86_64-windows-gnu", "x86_64-macos"], id="list"),
    pytest.param("linux64, win64,win64", False, 3, [HOST, "x86_64-windows-gnu"], id="host-and-repeats-once"),
    pytest.param(None, True, 2, [HOST, "x86_64-windows-gnu", "x86_64-macos"], id="all-fmi2-no-arm64-macos"),
    pytest.param(None, True, 3, [HOST, "x86_64-windows-gnu", "x86_64-macos", "aarch64-macos", "aarch64-linux-gnu"],
                 id="all-fmi3"),
])
def test_parse_platforms(text, all_platforms, fmi_version, expected):
    assert parse_platforms(text, all_platforms, fmi_version) == expected


@pytest.mark.parametrize("text, fmi_version, message", [
    pytest.param("win32", 2, "unknown platform(s) ['win32']", id="unknown"),
    pytest.param("darwin-arm64", 2, "FMI 2.0 has no binary folder for aarch64-macos", id="arm64-macos-fmi2"),
    pytest.param("linux-arm64", 2,
                 "FMI 2.0 has no binary folder for aarch64-linux-gnu; use --fmi-version 3 (aarch64-linux)",
                 id="arm64-linux-fmi2"),
])
def test_bad_platforms_are_named(text, fmi_version, message):
    with pytest.raises(UsageError, match=re.escape(message)):
        parse_platforms(text, False, fmi_version)
