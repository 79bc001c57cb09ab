"""ReturnScalingTransform: the authors' reward scaling by the running standard deviation of a discounted return."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._running_moments import RunningMoments, RunningStatsTransform


class ReturnScalingTransform(RunningStatsTransform):
    """Replaces ``reward`` by ``clip(r / sqrt(Var(ret) + 1e-8), -10, 10)``, ``ret <- gamma * ret + r`` per env.

    The reward half of the authors' ``ImVecNormalize``: each env keeps a running discounted
    return that is **never reset at episode ends** (nor by any env reset), the variance of those returns is tracked
    over every step's batch (float64, initial mean 0, var 1, count 1e-4, updated before scaling) and the reward is
    divided by its square root, with **no mean subtraction**. TorchRL's ``RewardScaling`` is a fixed affine map and
    ``VecNorm``/``VecNormV2`` standardise the reward itself (mean subtracted, reward variance), so neither matches
    (tests/transforms/test_return_scaling.py shows both differences).

    The reward is replaced in place: put ``RewardSum`` before this transform to log raw returns (the paper's score
    is the ``score`` key, untouched). Place it on the outer batched env for one set of statistics over all envs.

    State: ``stats`` (mean, var, count of the returns) and ``ret`` (``[*B, 1]`` float64, one running return per env)
    are in ``state_dict``, so a training checkpoint resumes exactly; ``ret`` must then be used with the same batch
    shape. ``freeze()`` stops updating both (evaluation; ``ret`` is then unused), ``frozen_copy()`` returns a frozen
    independent copy, ``clone()`` copies the state. On stored data (``forward``) rewards at the root and at
    ``next`` are scaled with the current variance, without updates.

    Args:
        gamma: discount of the running return (0.99, the PPO gamma). clip, eps: 10 and 1e-8 as in the original.
        in_key: the reward key. init_count: the statistics' prior count (1e-4).

    Example:
        >>> from torchrl.envs import Compose, RewardSum, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8), Compose(RewardSum(), ReturnScalingTransform()))
        >>> env.rollout(5)["next", "reward"].shape
        torch.Size([8, 5, 1])
    """

    def __init__(self, gamma: float = 0.99, in_key: NestedKey = keys.REWARD, clip: float = 10.0, eps: float = 1e-8,
                 init_count: float = 1e-4):
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
        if not clip > 0 or not eps >= 0:
            raise ValueError(f"clip must be positive and eps non-negative, got clip={clip!r}, eps={eps!r}")
        super().__init__(in_keys=[in_key], out_keys=[in_key])
        self.stats = RunningMoments(shape=(), init_count=init_count)
        self.register_buffer("ret", torch.zeros(0, dtype=torch.float64))
        self.gamma, self.clip, self.eps = float(gamma), float(clip), float(eps)

    def clone(self) -> ReturnScalingTransform:
        out = super().clone()  # the statistics (RunningStatsTransform), then the per-env return
        out._buffers["ret"] = self.ret.clone()
        return out

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        saved = state_dict.get(prefix + "ret")
        if saved is not None and saved.shape != self.ret.shape:  # the per-env return takes the saved batch shape
            self.ret = torch.empty_like(saved, device=self.ret.device)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    # ------------------------------------------------------------------ env hooks
    def _scale(self, reward: torch.Tensor) -> torch.Tensor:
        return F.scale_reward(reward, self.stats.var.to(reward.device), self.eps, self.clip)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        reward = next_tensordict.get(self.in_keys[0])
        if not self.frozen:
            ret = self.ret
            if ret.numel() == 0:
                ret = torch.zeros(reward.shape, dtype=torch.float64, device=reward.device)
            elif ret.shape != reward.shape:
                raise ValueError(f"ReturnScalingTransform keeps returns for rewards of shape {tuple(ret.shape)} but "
                                 f"got {tuple(reward.shape)} (state loaded from another batch size?); build a fresh "
                                 f"transform or freeze() it for evaluation")
            self.ret = F.discounted_return(ret.to(reward.device), reward, self.gamma)
            self.stats.update(self.ret.reshape(-1))
        next_tensordict.set(self.out_keys[0], self._scale(reward))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset  # the running return carries over resets by design (see the class docstring)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Stored data: scales the rewards at the root and at ``next`` with the current statistics (no update)."""
        for node in (tensordict, tensordict.get("next", None)):
            if node is not None and self.in_keys[0] in node.keys(True, True):
                node.set(self.out_keys[0], self._scale(node.get(self.in_keys[0])))
        return tensordict

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        if self.in_keys[0] not in reward_spec.keys(True, True):
            raise KeyError(f"ReturnScalingTransform scales {self.in_keys[0]!r}, which is not among the env's rewards "
                           f"{sorted(map(str, reward_spec.keys(True, True)))}")
        return reward_spec
