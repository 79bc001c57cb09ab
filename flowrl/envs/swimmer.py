"""Swimmer: gym's three-link swimmer learning to swim forward from pixels (paper §4.1)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from flowrl.envs._locomotion import LocomotionEnv


class SwimmerEnv(LocomotionEnv):
    """The authors' ``SwimmerImg-v2``: gym Swimmer-v2 dynamics under a top-down camera.

    Reward ``dx/dt - 1e-4 * sum(a^2)`` with dt = 4 x 10 ms; no alive bonus, never terminated (episodes
    end by truncation at 1000 steps). There are no contacts: the swimmer moves through a viscous medium
    only. The camera looks straight down from 4 m and follows the centre of mass.

    Example:
        >>> env = SwimmerEnv(num_envs=2, seed=0, vector_output=True)
        >>> env.reset()["state"].shape
        torch.Size([2, 8])
    """

    XML: ClassVar[str] = "swimmer.xml"
    ACTION_DIM: ClassVar[int] = 2
    VECTOR_DIM: ClassVar[int] = 8
    PAPER_FRAME_GAP: ClassVar[int] = 1
    FORWARD_JOINT: ClassVar[str] = "slider1"
    ALIVE_BONUS: ClassVar[float] = 0.0
    CONTROL_COST: ClassVar[float] = 1e-4
    RESET_NOISE: ClassVar[float] = 0.1

    def gym_observation(self, i: int) -> np.ndarray:
        """[qpos[2:], qvel]: heading and 2 joint angles, then 5 velocities."""
        data = self.physics[i]
        return np.concatenate([data.qpos[2:], data.qvel])
