"""Catcher2d: catch balls that fall from the top of a walled half-arena (paper §4.2)."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from flowrl.envs._arm2d import Arm2dEnv
from flowrl.envs._base import StepOutcome


class Catcher2dEnv(Arm2dEnv):
    """The 2D Catcher task as the authors' ``Catcher2d-v2`` runs it.

    Balls enter at y = 0.25 (just above the image) heading 195-345 degrees, bounce off x = 0.028 and
    x = 0.207, and respawn when they leave below y = -0.25 or are caught. Reward per step:
    ``0.25 * (shaping(d) - 0.1 * |a|^2) + 2 * [d < 0.011]``, with the pre-step 3-D distance ``d``
    (an effective planar catch radius of 4.6 mm); ``score`` counts catches.

    Faithful quirks (docs/fidelity.md): a respawn writes qpos/qvel without ``mj_forward`` (ENV2), so the
    returned frame and the next pre-step distance still see the old ball, which allows a double catch;
    ``forward_after_respawn=True`` fixes it. Respawns draw x from U(0.035, 0.185), resets from
    U(0.05, 0.2) (ENV10).

    Example:
        >>> env = Catcher2dEnv(num_envs=2, seed=0, target_velocity=0.5)
        >>> env.rollout(250, break_when_any_done=False)["next", "score"].sum(1).shape
        torch.Size([2, 1])
    """

    XML: ClassVar[str] = "catcher2d.xml"
    REWARD_SCALE: ClassVar[float] = 0.25
    CATCH_DISTANCE: ClassVar[float] = 0.011
    CATCH_BONUS: ClassVar[float] = 2.0
    REFLECT_BELOW: ClassVar[float] = 0.028
    REFLECT_ABOVE: ClassVar[float] = 0.207
    SPAWN_Y: ClassVar[float] = 0.25
    EXIT_Y: ClassVar[float] = -0.25
    RESET_X_RANGE: ClassVar[tuple[float, float]] = (0.05, 0.2)
    RESPAWN_X_RANGE: ClassVar[tuple[float, float]] = (0.035, 0.185)
    HEADING_RANGE: ClassVar[tuple[float, float]] = (1.0833 * np.pi, 1.9167 * np.pi)

    def __init__(self, forward_after_respawn: bool = False, **kwargs):
        self.forward_after_respawn = bool(forward_after_respawn)
        super().__init__(**kwargs)

    def _spawn_position(self, i: int, x_range: tuple[float, float]) -> np.ndarray:
        # The authors draw two numbers and overwrite the second with the spawn height.
        position = self.rngs[i].uniform(*x_range, size=2)
        position[1] = self.SPAWN_Y
        return position

    def _initial_target_position(self, i: int) -> np.ndarray:
        return self._spawn_position(i, self.RESET_X_RANGE)

    def _respawn(self, i: int) -> None:
        self._launch_target(i, self._spawn_position(i, self.RESPAWN_X_RANGE))
        if self.forward_after_respawn:
            mujoco.mj_forward(self.model, self.physics[i])

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        action = self._task_action(action)
        distance = self.fingertip_to_target(i)
        self._simulate(i, action)
        data = self.physics[i]
        x_qpos, y_qpos = self._target_qpos
        if data.qpos[x_qpos] < self.REFLECT_BELOW or data.qpos[x_qpos] > self.REFLECT_ABOVE:
            data.qvel[self._target_qvel[0]] *= -1.0
        if self.reward_after_step:
            distance = self.fingertip_to_target(i)
        reward = self.REWARD_SCALE * (self.shaping(distance) - self.control_cost(action))
        if data.qpos[y_qpos] < self.EXIT_Y:
            self._respawn(i)
        caught = distance < self.CATCH_DISTANCE
        if caught:
            reward += self.CATCH_BONUS
            self._respawn(i)
        return StepOutcome(reward=reward, score=float(caught))
