"""RolloutValueGAE: the advantages of make_gae, from the values the collection policy wrote."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs import StepCounter, TransformedEnv
from torchrl.modules import ValueOperator

from flowrl import keys
from flowrl.envs import make_env
from flowrl.modules.actor_critic import make_actor_critic
from flowrl.ppo_loss import make_gae
from flowrl.rollout_gae import RolloutValueGAE, collection_policy


class _CountingIdentity(nn.Module):
    """V(obs) = obs; remembers how many observations it was asked about."""

    def __init__(self):
        super().__init__()
        self.rows = 0

    def forward(self, x):
        self.rows += x.shape[0]
        return x


def _rollout():
    """Two envs, T = 4, r = 1, V(s) = s stored with the actions. Env 0 is truncated after step 1 (final obs 3),
    env 1 terminates after step 2 (final obs 40); both reset (obs 10 and 4). Every other next obs is the next
    row's obs, as in a real rollout."""
    obs = torch.tensor([[1.0, 2.0, 10.0, 20.0], [1.0, 2.0, 3.0, 4.0]])
    nxt = torch.tensor([[2.0, 3.0, 20.0, 30.0], [2.0, 3.0, 40.0, 5.0]])
    truncated = torch.tensor([[False, True, False, False], [False, False, False, False]])
    terminated = torch.tensor([[False, False, False, False], [False, False, True, False]])
    return TensorDict({
        "obs": obs.unsqueeze(-1), keys.STATE_VALUE: obs.unsqueeze(-1),
        "next": {"obs": nxt.unsqueeze(-1), keys.REWARD: torch.ones(2, 4, 1),
                 keys.DONE: (truncated | terminated).unsqueeze(-1), keys.TERMINATED: terminated.unsqueeze(-1),
                 keys.TRUNCATED: truncated.unsqueeze(-1)},
    }, batch_size=[2, 4], names=[None, "time"])


# γ = λ = 0.5 by hand (tests/test_ppo_loss.py derives the same numbers for make_gae):
# code (time-out terminal) A = [[0.75, -1, 0, -4], [1, 0, -2, -0.5]]; bootstrapped A_0,1 of env 0 = 1.125, 0.5.
@pytest.mark.parametrize("bootstrap,expected", [
    (False, [[0.75, -1.0, 0.0, -4.0], [1.0, 0.0, -2.0, -0.5]]),
    (True, [[1.125, 0.5, 0.0, -4.0], [1.0, 0.0, -2.0, -0.5]]),
], ids=["code_timeout_terminal", "bootstrap_truncation"])
def test_hand_computed_advantages_and_critic_only_on_unheld_next_observations(bootstrap, expected):
    net = _CountingIdentity()
    critic = ValueOperator(net, in_keys=["obs"], out_keys=[keys.STATE_VALUE])
    data = RolloutValueGAE(critic, gamma=0.5, lmbda=0.5, bootstrap_truncation=bootstrap)(_rollout())
    expected = torch.tensor(expected).unsqueeze(-1)
    torch.testing.assert_close(data[keys.ADVANTAGE], expected)
    torch.testing.assert_close(data[keys.VALUE_TARGET], expected + data["obs"])
    # The critic saw the two episode-end observations and the two last steps, nothing else.
    assert net.rows == 4
    torch.testing.assert_close(data["next", keys.STATE_VALUE], data["next", "obs"])


def test_needs_the_values_in_the_rollout():
    critic = ValueOperator(_CountingIdentity(), in_keys=["obs"], out_keys=[keys.STATE_VALUE])
    with pytest.raises(KeyError, match="collection_policy"):
        RolloutValueGAE(critic)(_rollout().exclude(keys.STATE_VALUE))


@pytest.mark.parametrize("bootstrap", [False, True])
def test_equals_make_gae_on_a_real_rollout_with_episode_ends(bootstrap):
    torch.manual_seed(0)
    env = TransformedEnv(make_env("chaser2d", num_envs=2, seed=3), StepCounter(max_steps=5))
    agent = make_actor_critic(env.observation_spec, env.action_spec, generator=torch.Generator().manual_seed(0))
    data = env.rollout(12, collection_policy(agent.actor, agent.value_head), break_when_any_done=False)
    env.close()
    assert data["next", keys.DONE].sum() >= 4  # episode ends at steps 5 and 10 of both rows
    ours = RolloutValueGAE(agent.critic, bootstrap_truncation=bootstrap)(data.clone())
    reference = make_gae(agent.critic, bootstrap_truncation=bootstrap)(data.exclude(keys.STATE_VALUE).clone())
    torch.testing.assert_close(ours[keys.ADVANTAGE], reference[keys.ADVANTAGE], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(ours[keys.VALUE_TARGET], reference[keys.VALUE_TARGET], rtol=1e-5, atol=1e-5)
