"""EpisodeSumTransform: running per-episode sums of any per-step keys (the paper's score, the raw shaped return)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform
from torchrl.envs.transforms.utils import _get_reset

from flowrl import keys
from flowrl.transforms._common import reset_key_of

EPISODE_SCORE, EPISODE_RETURN = keys.EPISODE_SCORE, keys.EPISODE_RETURN  # re-exported: flowrl.transforms offers them


class EpisodeSumTransform(Transform):
    """Writes, at every step, the sum of each ``in_key`` since the episode began (zero at reset).

    Like TorchRL's ``RewardSum`` but for any ``[*B, 1]`` per-step key, rewards or observations: the authors' Monitor
    logged the episode sum of ``info["scoring_reward"]`` as the paper's score, which flowrl envs
    emit as the observation ``score``. Put it before any reward scaling to sum the raw reward. Sums restart per env
    on (partial) resets; the state is one buffer per key, not saved in ``state_dict``.

    Example:
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=2), EpisodeSumTransform())
        >>> td = env.rollout(250, break_when_any_done=False)
        >>> td["next", "episode_score"][:, -1]  # the episodes' scores
    """

    def __init__(self, in_keys: Sequence[NestedKey] = (keys.SCORE, keys.REWARD),
                 out_keys: Sequence[NestedKey] = (EPISODE_SCORE, EPISODE_RETURN), reset_key: NestedKey | None = None):
        if len(in_keys) != len(out_keys):
            raise ValueError(f"EpisodeSumTransform needs one out_key per in_key, got "
                             f"{list(in_keys)} -> {list(out_keys)}")
        super().__init__(in_keys=list(in_keys), out_keys=list(out_keys))
        self._reset_key = reset_key
        self._sums: dict[NestedKey, torch.Tensor] = {}

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        for in_key, out_key in zip(self.in_keys, self.out_keys):
            value = next_tensordict.get(in_key).to(torch.float32)
            total = self._sums.get(out_key, torch.zeros_like(value)) + value
            self._sums[out_key] = total
            next_tensordict.set(out_key, total.clone())
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        mask = _get_reset(reset_key_of(self, self._reset_key), tensordict)
        for out_key in self.out_keys:
            total = self._sums.get(out_key)
            if total is None:
                total = torch.zeros((*tensordict_reset.batch_size, 1), device=tensordict_reset.device)
            total = torch.where(mask.reshape(total.shape), torch.zeros_like(total), total)
            self._sums[out_key] = total
            tensordict_reset.set(out_key, total.clone())
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        for out_key in self.out_keys:
            observation_spec[out_key] = Unbounded(shape=(*observation_spec.shape, 1), device=observation_spec.device)
        return observation_spec
