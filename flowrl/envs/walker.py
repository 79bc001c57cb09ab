"""Walker: gym's planar biped learning to walk forward from pixels (paper §4.1)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from flowrl.envs._locomotion import LocomotionEnv


class WalkerEnv(LocomotionEnv):
    """The authors' ``Walker2dImg-v2``: gym Walker2d-v2 dynamics, DeepMind-style scene.

    Reward ``dx/dt + 1 - 1e-3 * sum(a^2)`` with dt = 4 x 2 ms; terminated unless the height ``qpos[1]``
    is strictly between 0.8 and 2.0 and the pitch ``qpos[2]`` strictly between -1 and 1 (gym's
    Walker2d-v2). Its ground has normal friction (condim 3), as in the authors' file. The paper's
    frame gap is 4 for Walker (``frame_gap="paper"``); the released code's is 3.

    Example:
        >>> env = WalkerEnv(num_envs=2, seed=0, frame_gap="paper")
        >>> env.frame_gap
        4
    """

    XML: ClassVar[str] = "walker.xml"
    ACTION_DIM: ClassVar[int] = 6
    VECTOR_DIM: ClassVar[int] = 17
    PAPER_FRAME_GAP: ClassVar[int] = 4
    FORWARD_JOINT: ClassVar[str] = "rootx"
    ALIVE_BONUS: ClassVar[float] = 1.0
    CONTROL_COST: ClassVar[float] = 1e-3
    RESET_NOISE: ClassVar[float] = 0.005
    HEIGHT_RANGE: ClassVar[tuple[float, float]] = (0.8, 2.0)
    PITCH_RANGE: ClassVar[tuple[float, float]] = (-1.0, 1.0)
    VELOCITY_CLIP: ClassVar[float] = 10.0

    def is_healthy(self, i: int) -> bool:
        height, pitch = self.physics[i].qpos[1], self.physics[i].qpos[2]
        return bool(self.HEIGHT_RANGE[0] < height < self.HEIGHT_RANGE[1]
                    and self.PITCH_RANGE[0] < pitch < self.PITCH_RANGE[1])

    def gym_observation(self, i: int) -> np.ndarray:
        """[qpos[1:], clip(qvel, +-10)]: height, pitch, 6 joint angles, then 9 velocities."""
        data = self.physics[i]
        return np.concatenate([data.qpos[1:], np.clip(data.qvel, -self.VELOCITY_CLIP, self.VELOCITY_CLIP)])
