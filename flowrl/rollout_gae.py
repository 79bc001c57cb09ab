"""GAE from the values the collection policy already computed (one critic pass per rollout saved twice over).

The code's ppo2 runner stores V(s_t) with every action and bootstraps the last step with V(s_T)
(baselines ppo2); TorchRL's ``GAE`` with a value network instead re-runs the critic over the whole rollout, on the root
observations and on ``next`` — two extra trunk passes over 1024 frames, a large share of a PPO iteration on a CPU
(bench/README.md measures it). Here the collection policy is the actor followed by the value head (the trunk output is
already there), so the rollout carries V(s_t); V(s'_t) is V(s_{t+1}) of the same row wherever the env went on
without a reset, and the critic runs only where it did not: after an episode end (s'_t is the final
observation, which the next row does not hold) and at the rollout's last step. The advantages equal
``make_gae``'s to float rounding (tests/test_rollout_gae.py compares them on a real rollout).

Feed-forward agents only: an LSTM agent's values depend on its recurrent state, which the library GAE handles in
recurrent mode.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential

from flowrl import keys
from flowrl.ppo_loss import GAMMA, LMBDA, make_gae


def collection_policy(actor: TensorDictModuleBase, value_head: TensorDictModuleBase) -> TensorDictSequential:
    """The actor followed by the value head: the collector's policy, writing ``state_value`` next to ``action``."""
    return TensorDictSequential(actor, value_head)


class RolloutValueGAE:
    """``make_gae``'s estimator, reading V(s) from the rollout and V(s') from the next row where one exists.

    Args:
        critic: the full critic (trunk + value head), run on the ``next`` observations that no row holds.
        gamma, lmbda, bootstrap_truncation: as ``make_gae``.
    """

    def __init__(self, critic: TensorDictModuleBase, *, gamma: float = GAMMA, lmbda: float = LMBDA,
                 bootstrap_truncation: bool = False):
        self.critic = critic
        # make_gae's estimator and keys, without a value network: the values come with the data
        self.gae = make_gae(None, gamma=gamma, lmbda=lmbda, bootstrap_truncation=bootstrap_truncation)

    @torch.no_grad()
    def __call__(self, data: TensorDictBase) -> TensorDictBase:
        """Writes ``advantage`` and ``value_target`` into a ``[*B, T]`` rollout that holds ``state_value``."""
        if keys.STATE_VALUE not in data.keys():
            raise KeyError(f"the rollout has no {keys.STATE_VALUE!r}; collect it with collection_policy(actor, "
                           "value_head) so the values come with the actions")
        value = data.get(keys.STATE_VALUE)
        fresh = data.get(("next", keys.DONE)).squeeze(-1).clone()  # rows whose s' the next row does not hold
        fresh[..., -1] = True
        next_value = torch.empty_like(value)
        next_value[..., :-1, :] = value[..., 1:, :]
        next_value[fresh] = self.critic(data.get("next")[fresh].select(*self.critic.in_keys)).get(keys.STATE_VALUE)
        data.set(("next", keys.STATE_VALUE), next_value)
        return self.gae(data)
