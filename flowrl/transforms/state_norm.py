"""StateNormTransform: running normalisation of the robot state as the authors' ImVecNormalize ran it."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Composite, TensorSpec
from torchrl.envs.transforms.utils import _get_reset, _set_missing_tolerance

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._common import key_list, one_out_key_per_in_key, reject_singular_keys, reset_key_of, spec_of
from flowrl.transforms._running_moments import RunningMoments, RunningStatsTransform


class StateNormTransform(RunningStatsTransform):
    """Normalises ``state`` (each of ``in_keys``) in place: ``clip((x - mean) / sqrt(var + 1e-8), -10, 10)`` with running statistics.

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

    Several vectors: ``in_keys=["state", "goal"]`` gives each its own statistics, exactly as one transform per key
    would (``out_keys``, default the in_keys: normalised in place). The first key's statistics are ``stats`` (so a
    one-key transform's ``state_dict`` holds only ``stats.*``, the layout older checkpoints have); key ``i``'s
    are ``more_stats.<i - 1>`` (``stats_of(i)``).

    Args:
        in_keys: the vectors to normalise (default ``["state"]``). out_keys: one per in_key (default: in place).
        clip, eps: as in the original (10, 1e-8).
        init_count: the prior's count (1e-4). done_key, reset_key: which rows are counted (see above).

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8, seed=0), StateNormTransform())
        >>> _ = env.rollout(10)
        >>> env.transform.stats.count.item()    # 8 reset observations + 10 steps of 8
        88.0001
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, clip: float = 10.0, eps: float = 1e-8,
                 init_count: float = 1e-4, done_key: NestedKey = keys.DONE, reset_key: NestedKey | None = None,
                 **unexpected):
        who = type(self).__name__
        reject_singular_keys(who, unexpected, example="in_keys=['state']")
        if not clip > 0 or not eps >= 0:
            raise ValueError(f"clip must be positive and eps non-negative, got clip={clip!r}, eps={eps!r}")
        in_keys = key_list(keys.STATE if in_keys is None else in_keys)
        out_keys = one_out_key_per_in_key(who, in_keys, in_keys if out_keys is None else out_keys)
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.stats = RunningMoments(init_count=init_count)
        self.more_stats = nn.ModuleList(RunningMoments(init_count=init_count) for _ in in_keys[1:])
        self.clip, self.eps, self.done_key, self._reset_key = float(clip), float(eps), done_key, reset_key

    @property
    def reset_key(self) -> NestedKey:
        return reset_key_of(self, self._reset_key)

    def stats_of(self, i: int) -> RunningMoments:
        """The statistics of ``in_keys[i]``."""
        return self.stats if i == 0 else self.more_stats[i - 1]

    def _keys(self):
        """(index, in_key, out_key) for every normalised vector."""
        return ((i, k, o) for i, (k, o) in enumerate(zip(self.in_keys, self.out_keys)))

    # ------------------------------------------------------------------ maths
    @staticmethod
    def _check(x: torch.Tensor | TensorSpec, key: NestedKey) -> None:
        """A float vector ``[*B, D]`` (a tensor or its spec), or a one-line ValueError."""
        if not x.dtype.is_floating_point or len(x.shape) < 1:
            raise ValueError(f"StateNormTransform normalises a float vector [*B, D]; {key!r} is "
                             f"{x.dtype} {tuple(x.shape)} (add DoubleToFloat or pick the vector key)")

    def _count(self, i: int, x: torch.Tensor, rows: torch.Tensor | None) -> None:
        if self.frozen:
            return
        flat = x.reshape(-1, x.shape[-1])
        if rows is not None:
            flat = flat[rows.reshape(-1).to(flat.device)]
        self.stats_of(i).update(flat)

    def _normalize(self, i: int, x: torch.Tensor) -> torch.Tensor:
        self._check(x, self.in_keys[i])
        stats = self.stats_of(i)
        stats.prepare(x.shape[-1:])
        return F.normalize(x, stats.mean.to(x.device), stats.var.to(x.device), self.eps, self.clip)

    # ------------------------------------------------------------------ env hooks
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        done = next_tensordict.get(self.done_key, None)
        for i, in_key, out_key in self._keys():
            x = next_tensordict.get(in_key)
            self._check(x, in_key)
            self._count(i, x, None if done is None else ~done.reshape(x.shape[:-1]))
            next_tensordict.set(out_key, self._normalize(i, x))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        with _set_missing_tolerance(self, True):
            present = tensordict_reset.keys(True, True)
            for i, in_key, out_key in self._keys():
                if in_key in present:
                    x = tensordict_reset.get(in_key)
                    self._check(x, in_key)
                    self._count(i, x, _get_reset(self.reset_key, tensordict).reshape(x.shape[:-1]))
                    tensordict_reset.set(out_key, self._normalize(i, x))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Stored data: normalises the root and ``next`` vectors with the current statistics (no update)."""
        for node in (tensordict, tensordict.get("next", None)):
            if node is None:
                continue
            present = node.keys(True, True)
            for i, in_key, out_key in self._keys():
                if in_key in present:
                    node.set(out_key, self._normalize(i, node.get(in_key)))
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        for _, in_key, out_key in self._keys():
            spec = spec_of(observation_spec, in_key, type(self).__name__)
            self._check(spec, in_key)
            if out_key != in_key:
                observation_spec[out_key] = spec.clone()
        return observation_spec
