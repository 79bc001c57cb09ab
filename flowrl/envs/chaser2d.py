"""Chaser2d: keep the fingertip on a ball that bounces around a square arena (paper §4.2)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from flowrl.envs._arm2d import Arm2dEnv
from flowrl.envs._base import StepOutcome


class Chaser2dEnv(Arm2dEnv):
    """The 2D Chaser task as the authors' ``Chaser2d-v2`` runs it.

    Reward per step: ``shaping(d) - 0.1 * |a|^2 + [d < 0.02]``, where ``d`` is the pre-step 3-D
    fingertip-ball distance; ``score = [d < 0.02]`` (an effective planar radius of 17.3 mm). The ball
    starts uniformly on the disk of radius 0.2, moves at ``target_velocity`` and has a velocity
    component negated whenever, after a step, that coordinate exceeds 0.205 in magnitude (a per-step
    sign flip, so it may overshoot into the walls, docs/fidelity.md ENV9). Episodes end only by truncation.

    Example:
        >>> env = Chaser2dEnv(num_envs=4, seed=0)
        >>> env.rollout(10)["next", "pixels"].shape
        torch.Size([4, 10, 3, 84, 84])
    """

    XML: ClassVar[str] = "chaser2d.xml"
    BONUS_DISTANCE: ClassVar[float] = 0.02
    REFLECT_AT: ClassVar[float] = 0.205
    SPAWN_RADIUS: ClassVar[float] = 0.2
    HEADING_RANGE: ClassVar[tuple[float, float]] = (0.0, 2 * np.pi)

    def _initial_target_position(self, i: int) -> np.ndarray:
        while True:  # rejection sampling: uniform on the disk of radius 0.2 around the arm base
            position = self.rngs[i].uniform(-self.SPAWN_RADIUS, self.SPAWN_RADIUS, size=2)
            if np.linalg.norm(position) <= self.SPAWN_RADIUS:
                return position

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        action = self._task_action(action)
        distance = self.fingertip_to_target(i)
        self._simulate(i, action)
        data = self.physics[i]
        for qpos, qvel in zip(self._target_qpos, self._target_qvel):
            if abs(data.qpos[qpos]) > self.REFLECT_AT:
                data.qvel[qvel] = -data.qvel[qvel]
        if self.reward_after_step:
            distance = self.fingertip_to_target(i)
        on_target = float(distance < self.BONUS_DISTANCE)
        reward = self.shaping(distance) - self.control_cost(action) + on_target
        return StepOutcome(reward=reward, score=on_target)
