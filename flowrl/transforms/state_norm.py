"""StateNormTransform: running normalisation of the robot state as the authors' ImVecNormalize ran it."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs.transforms.utils import _get_reset, _set_missing_tolerance

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._common import reset_key_of, spec_of
from flowrl.transforms._running_moments import RunningMoments, RunningStatsTransform


class StateNormTransform(RunningStatsTransform):
    """Normalises ``state`` in place: ``clip((x - mean) / sqrt(var + 1e-8), -10, 10)`` with running statistics.

    The authors' ``ImVecNormalize`` (baselines' VecNormalize): only the vector observation is
    normalised (images are not); float64 statistics start at mean 0, var 1, count 1e-4 and are updated before
    normalising with every batch of observations the agent sees, reset observations included, for the whole run.
    Each batch is merged exactly (its mean and population variance over all env rows, Chan et al.'s formula).

    TorchRL's ``VecNorm``/``VecNormV2`` differ (tests/transforms/test_state_norm.py shows it on a hand-built
    sequence): they start from empty statistics (no mean-0/var-1 prior), track E[x^2] in float32, floor the scale at
    ``eps`` instead of adding 1e-8 to the variance, and do not clip; hence this transform.

    Which rows count: at a step, the observations of envs that are not done (a done env's last observation is
    replaced by its reset observation in the authors' vectorised env, so the agent never acts on it); at a reset,
    the rows in ``"_reset"``. So every observation the policy acts on is counted once, as in the original. The
    terminal observations are still normalised (with the current statistics). Place it on the outer env
    (``TransformedEnv(ParallelEnv(...), ...)``) for one set of statistics over all workers, as the authors had;
    inside each worker every worker keeps its own.

    Checkpoints and evaluation: the statistics (``stats.mean``, ``stats.var``, ``stats.count``) are in
    ``state_dict`` and load into a fresh transform; ``freeze()`` stops updates (evaluation), ``unfreeze()``
    resumes them, ``frozen_copy()`` returns an independent frozen copy. ``clone()`` copies the statistics.
    On stored data (``forward``: replay buffers, ``nn.Sequential``) it normalises the root and ``next`` states
    with the current statistics and never updates them.

    Args:
        in_key: the vector to normalise (in place). clip, eps: as in the original (10, 1e-8).
        init_count: the prior's count (1e-4). done_key, reset_key: which rows are counted (see above).

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8, seed=0), StateNormTransform())
        >>> _ = env.rollout(10)
        >>> env.transform.stats.count.item()    # 8 reset observations + 10 steps of 8
        88.0001
    """

    def __init__(self, in_key: NestedKey = keys.STATE, clip: float = 10.0, eps: float = 1e-8,
                 init_count: float = 1e-4, done_key: NestedKey = keys.DONE, reset_key: NestedKey | None = None):
        if not clip > 0 or not eps >= 0:
            raise ValueError(f"clip must be positive and eps non-negative, got clip={clip!r}, eps={eps!r}")
        super().__init__(in_keys=[in_key], out_keys=[in_key])
        self.stats = RunningMoments(init_count=init_count)
        self.clip, self.eps, self.done_key, self._reset_key = float(clip), float(eps), done_key, reset_key

    @property
    def reset_key(self) -> NestedKey:
        return reset_key_of(self, self._reset_key)

    # ------------------------------------------------------------------ maths
    def _check(self, x: torch.Tensor) -> None:
        if not x.is_floating_point() or x.dim() < 1:
            raise ValueError(f"StateNormTransform normalises a float vector [*B, D]; {self.in_keys[0]!r} is "
                             f"{x.dtype} {tuple(x.shape)} (add DoubleToFloat or pick the vector key)")

    def _count(self, x: torch.Tensor, rows: torch.Tensor | None) -> None:
        if self.frozen:
            return
        flat = x.reshape(-1, x.shape[-1])
        if rows is not None:
            flat = flat[rows.reshape(-1).to(flat.device)]
        self.stats.update(flat)

    def _normalize(self, x: torch.Tensor) -> torch.Tensor:
        self._check(x)
        self.stats.prepare(x.shape[-1:])
        return F.normalize(x, self.stats.mean.to(x.device), self.stats.var.to(x.device), self.eps, self.clip)

    # ------------------------------------------------------------------ env hooks
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        x = next_tensordict.get(self.in_keys[0])
        self._check(x)
        done = next_tensordict.get(self.done_key, None)
        self._count(x, None if done is None else ~done.reshape(x.shape[:-1]))
        next_tensordict.set(self.out_keys[0], self._normalize(x))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        with _set_missing_tolerance(self, True):
            if self.in_keys[0] in tensordict_reset.keys(True, True):
                x = tensordict_reset.get(self.in_keys[0])
                self._check(x)
                self._count(x, _get_reset(self.reset_key, tensordict).reshape(x.shape[:-1]))
                tensordict_reset.set(self.out_keys[0], self._normalize(x))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Stored data: normalises the root and ``next`` states with the current statistics (no update)."""
        for node in (tensordict, tensordict.get("next", None)):
            if node is not None and self.in_keys[0] in node.keys(True, True):
                node.set(self.out_keys[0], self._normalize(node.get(self.in_keys[0])))
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = spec_of(observation_spec, self.in_keys[0], type(self).__name__)
        if not spec.dtype.is_floating_point or len(spec.shape) < 1:
            raise ValueError(f"StateNormTransform normalises a float vector [*B, D]; {self.in_keys[0]!r} is "
                             f"{spec.dtype} {tuple(spec.shape)} (add DoubleToFloat or pick the vector key)")
        return observation_spec
