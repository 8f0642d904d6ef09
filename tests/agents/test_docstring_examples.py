"""The ``Examples:`` blocks of the agents modules run and print what they claim."""
import doctest
import importlib

import pytest

MODULES = [
    "torchrl_bier.agents.networks",
    "torchrl_bier.agents.sac",
    "torchrl_bier.agents.fast_sac_loss",
    "torchrl_bier.agents.soft_update",
    "torchrl_bier.agents.tanh_normal",
    "torchrl_bier.agents.parameter_noise",
]


@pytest.mark.filterwarnings("ignore:No target network updater")
@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0, result
