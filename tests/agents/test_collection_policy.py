"""TanhNormalCollectionPolicy acts exactly as the SAC actor it wraps."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_bier.agents.collection_policy import TanhNormalCollectionPolicy
from torchrl_bier.agents.parameter_noise import AdaptiveParameterNoise
from torchrl_bier.agents.sac import SACAgentConfig, make_actor

SPEC = Bounded(low=torch.full((18,), 0.025), high=torch.full((18,), 3.338), shape=(18,))


def _actor():
    torch.manual_seed(0)
    return make_actor(
        observation_dim=126, action_spec=SPEC, config=SACAgentConfig(num_cells=(32, 32))
    )


@pytest.mark.parametrize(
    "mode", [ExplorationType.RANDOM, ExplorationType.DETERMINISTIC]
)
def test_same_actions_as_the_actor(mode):
    actor = _actor()
    policy = TanhNormalCollectionPolicy(actor)
    td = TensorDict({"observation": torch.randn(7, 126)}, [7])
    with set_exploration_type(mode):
        torch.manual_seed(3)
        expected = actor(td.clone())["action"]
        torch.manual_seed(3)
        got = policy(td.clone())["action"]
    torch.testing.assert_close(got, expected, rtol=0, atol=0)
    assert ((got >= 0.025) & (got <= 3.338)).all()


def test_shares_parameters_with_the_actor_and_the_noise_copy():
    actor = _actor()
    noise = AdaptiveParameterNoise(actor, seed=0)
    policy = TanhNormalCollectionPolicy(noise.policy)
    td = TensorDict({"observation": torch.randn(5, 126)}, [5])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        before = policy(td.clone())["action"]
        noise.resample()  # new perturbation written into noise.policy
        after = policy(td.clone())["action"]
        torch.testing.assert_close(
            after, noise.policy(td.clone())["action"], rtol=0, atol=0
        )
    assert not torch.equal(before, after)


def test_rejects_a_non_probabilistic_actor():
    with pytest.raises(ValueError, match="actor must be a ProbabilisticActor"):
        TanhNormalCollectionPolicy(torch.nn.Linear(3, 2))
