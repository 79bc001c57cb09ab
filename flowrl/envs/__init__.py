"""flowrl's tasks: an explicit registry and ``make_env``."""

from __future__ import annotations

import torch
from torchrl.envs import EnvBase

from flowrl.envs._base import FlowMujocoEnv, StepOutcome
from flowrl.envs.catcher2d import Catcher2dEnv
from flowrl.envs.catcher3d import Catcher3dEnv
from flowrl.envs.chaser2d import Chaser2dEnv
from flowrl.envs.chaser2d_multitexture import Chaser2dMultiTextureEnv
from flowrl.envs.hopper import HopperEnv
from flowrl.envs.keepup3d import KeepUp3dEnv, KeepUp3dHighPenaltyEnv
from flowrl.envs.swimmer import SwimmerEnv
from flowrl.envs.walker import WalkerEnv

TASKS: dict[str, type[FlowMujocoEnv]] = {
    "chaser2d": Chaser2dEnv,
    "catcher2d": Catcher2dEnv,
    "chaser2d_multitexture": Chaser2dMultiTextureEnv,
    "catcher3d": Catcher3dEnv,
    "keepup3d": KeepUp3dEnv,
    "keepup3d_high_penalty": KeepUp3dHighPenaltyEnv,
    "hopper": HopperEnv,
    "swimmer": SwimmerEnv,
    "walker": WalkerEnv,
}
"""Task name -> env class. Names are what configs and ``make_env`` accept."""


def make_env(task: str, num_envs: int = 1, seed: int | None = None, device: str | torch.device = "cpu",
             **task_kwargs) -> EnvBase:
    """Builds ``num_envs`` instances of ``task`` as one batched TorchRL env.

    Example:
        >>> env = make_env("chaser2d", num_envs=8, seed=0)
        >>> env.batch_size
        torch.Size([8])
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    return TASKS[task](num_envs=num_envs, seed=seed, device=device, **task_kwargs)


__all__ = ["TASKS", "make_env", "FlowMujocoEnv", "StepOutcome", "Chaser2dEnv", "Catcher2dEnv", "Chaser2dMultiTextureEnv",
           "Catcher3dEnv", "KeepUp3dEnv", "KeepUp3dHighPenaltyEnv", "HopperEnv", "SwimmerEnv", "WalkerEnv"]
