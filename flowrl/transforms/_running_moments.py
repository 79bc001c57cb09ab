"""RunningMoments: float64 running mean/variance/count buffers, as baselines' RunningMeanStd keeps them; and the
base of the transforms that learn them."""

from __future__ import annotations

import copy

import torch
from torch import nn
from torchrl.envs import Transform

from flowrl.transforms import functional as F


class RunningMoments(nn.Module):
    """Running statistics of a stream of batches: mean 0, var 1 and count ``init_count`` before any data.

    Those initial values and the float64 precision are baselines' ``RunningMeanStd(epsilon=1e-4)`` defaults
    (the authors' normaliser). With ``shape=None`` the per-feature shape is taken from the first batch. The buffers are
    in ``state_dict``; loading one into a fresh, still unshaped instance adopts the saved shapes.
    """

    def __init__(self, shape: tuple[int, ...] | None = None, init_count: float = 1e-4):
        super().__init__()
        if not init_count > 0:
            raise ValueError(f"init_count must be positive (baselines uses 1e-4), got {init_count!r}")
        self.init_count = float(init_count)
        self.register_buffer("count", torch.tensor(self.init_count, dtype=torch.float64))
        self.register_buffer("initialized", torch.tensor(shape is not None))
        shape = () if shape is None else tuple(shape)
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))

    def _ensure_shape(self, feature_shape: torch.Size) -> None:
        if not bool(self.initialized):
            device = self.mean.device
            self.mean = torch.zeros(feature_shape, dtype=torch.float64, device=device)
            self.var = torch.ones(feature_shape, dtype=torch.float64, device=device)
            self.initialized = torch.tensor(True, device=device)
        elif self.mean.shape != feature_shape:
            raise ValueError(f"running statistics are for features of shape {tuple(self.mean.shape)}, got "
                             f"{tuple(feature_shape)}; use one normaliser per observation layout")

    def update(self, batch: torch.Tensor) -> None:
        """Merges ``batch`` ``[N, *shape]`` (N may be 0) into the statistics."""
        self._ensure_shape(batch.shape[1:])
        batch = batch.to(self.mean.device)
        self.mean, self.var, self.count = F.running_moments_update(self.mean, self.var, self.count, batch)

    def prepare(self, feature_shape: torch.Size) -> None:
        """Shapes unshaped statistics for ``feature_shape`` (mean 0, var 1) without counting any data."""
        self._ensure_shape(feature_shape)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        for name in ("mean", "var"):
            saved = state_dict.get(prefix + name)
            if saved is not None and saved.shape != getattr(self, name).shape and not bool(self.initialized):
                setattr(self, name, torch.empty_like(saved, device=self.mean.device))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


class RunningStatsTransform(Transform):
    """Base of the transforms that learn ``self.stats`` (a RunningMoments) from the data they see.

    ``freeze()`` stops the updates (evaluation), ``unfreeze()`` resumes them, ``frozen_copy()`` is an independent
    frozen copy, ``clone()`` copies the statistics (TorchRL's clone alone would share them), and
    ``load_stats_from(other)`` takes another's.
    """

    frozen: bool = False

    def freeze(self):
        """Stops updating the statistics (evaluation); returns self."""
        self.frozen = True
        return self

    def unfreeze(self):
        self.frozen = False
        return self

    def frozen_copy(self):
        """An independent copy of the statistics that never updates (for an evaluation env)."""
        return self.clone().freeze()

    def _stats_modules(self) -> dict[str, nn.Module]:
        """The submodules holding statistics (``stats``, and ``more_stats`` of a several-key transform)."""
        return {name: m for name, m in self._modules.items()
                if any(isinstance(sub, RunningMoments) for sub in m.modules())}

    def load_stats_from(self, other: RunningStatsTransform) -> None:
        """Copies ``other``'s statistics (every key's) into this transform, leaving the rest of its state alone."""
        for name, module in self._stats_modules().items():
            module.load_state_dict(other._modules[name].state_dict())

    def clone(self):
        out = super().clone()
        for name, module in self._stats_modules().items():
            out._modules[name] = copy.deepcopy(module)
        return out
