"""Fixtures of the native tests: the model library compiled once per session."""

from __future__ import annotations

import pytest

from . import model_lib as cmodel


@pytest.fixture(scope="session")
def model_lib(tmp_path_factory):
    """The model library and the test entry points as one shared object, bound with ctypes."""
    cc = cmodel.system_cc()
    if cc is None:
        pytest.skip("no system C compiler (cc) on PATH")
    return cmodel.build_and_load([cc], tmp_path_factory.mktemp("native_model"))
