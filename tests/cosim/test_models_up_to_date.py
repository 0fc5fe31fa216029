"""models/*.ssd are generated from hpdob_fmu.loop.configurations: the committed files must match."""

import pytest

from conftest import MODELS
from hpdob_fmu.loop.configurations import CONFIGURATIONS
from hpdob_fmu.cosim.ssd_writer import ssd_text
from hpdob_fmu.cosim.system import read_ssd


@pytest.mark.parametrize("configuration", CONFIGURATIONS, ids=lambda c: c.key)
def test_committed_model_equals_generated(configuration):
    committed = (MODELS / f"{configuration.key}.ssd").read_text()
    assert committed == ssd_text(configuration, "../fmus"), (
        f"models/{configuration.key}.ssd is stale: run python build_scripts/write_models.py"
    )


@pytest.mark.parametrize("configuration", CONFIGURATIONS, ids=lambda c: c.key)
def test_model_reads_back_with_its_parameters(configuration):
    system = read_ssd(MODELS / f"{configuration.key}.ssd")
    assert system.step_size == 1e-4 and system.stop_time > 0
    for component in system.components:
        assert component.parameters == configuration.parameters()[component.name]
    assert len(system.connections) == len(configuration.connections())
