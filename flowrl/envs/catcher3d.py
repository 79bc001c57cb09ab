"""Catcher3d: catch balls thrown on parabolas with the Fetch gripper (paper §4.2)."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np
from dm_control.utils import rewards

from flowrl.envs._base import StepOutcome
from flowrl.envs._fetch import CameraMount, FetchEnv


class Catcher3dEnv(FetchEnv):
    """The 3D Catcher task as the authors' ``Catcher3d-v1`` runs it.

    A ball is thrown from x = 2.2 towards the robot on a parabola aimed at a random landing point on the
    catch plane z = 0.66. The action is a 3-D grip increment of up to 5 cm per step (0.04 s), zeroed
    component-wise where it would push the grip site further out of the workspace box. After the physics
    step, reward = ``0.25 * shaping(|grip - landing point|) + 2 * [|grip - ball| < 0.05] - 0.05 * |a|^2``
    on the clipped action, where shaping is a linear tolerance (bounds 0-0.02, margin 0.8); ``score``
    counts catches. A caught ball, or one that falls below z = 0.1, is thrown again.

    Faithful quirk (docs/fidelity.md, ENV2): a re-throw writes qpos/qvel without ``mj_forward``, so the
    returned frame still shows the ball where it was; ``forward_after_respawn=True`` fixes it.

    Args:
        forward_after_respawn: call ``mj_forward`` after a re-throw inside the step.
        **kwargs: see :class:`FetchEnv`.

    Example:
        >>> env = Catcher3dEnv(num_envs=2, seed=0)
        >>> env.rollout(10)["next", "pixels"].shape
        torch.Size([2, 10, 6, 84, 84])
    """

    XML: ClassVar[str] = "catcher3d.xml"
    FRAME_SKIP: ClassVar[int] = 20
    ACTION_DIM: ClassVar[int] = 3
    CAMERA_MOUNTS: ClassVar[tuple[CameraMount, ...]] = (
        CameraMount("robot0:external_camera_body_0", "fixed", (1.0, -1.4, 0.8), quat=(1, 1, 0, 0)),
        CameraMount("robot0:external_camera_top", "top", (1.2, 0.0, 2.5), quat=(1, 0, 0, 0)),
        CameraMount("robot0:external_camera_top_wide", "top_w", (2.8, -1.3, 1.3), euler=(1.3, 1.0, 0.2)),
    )
    MOCAP_OFFSET: ClassVar[tuple[float, float, float]] = (-0.498, 0.005, -0.431 + 0.3)
    POSITION_STEP: ClassVar[float] = 0.05
    WORKSPACE: ClassVar[tuple[tuple[float, float], ...]] = ((1.3, 1.8), (0.4, 1.1), (0.47, 0.87))
    """Per axis (low, high): an action component pushing the grip site further out is zeroed."""
    ROTATION_DELTA: ClassVar[tuple[float, ...]] = (1.0, 0.0, 0.0, 0.0)
    """Added to the gripper's quaternion each step: normalise(q + identity) pulls it back towards level."""
    CONTROL_COST: ClassVar[float] = 0.05
    SHAPING_SCALE: ClassVar[float] = 0.25
    SHAPING_BOUNDS: ClassVar[tuple[float, float]] = (0.0, 0.02)
    SHAPING_MARGIN: ClassVar[float] = 0.8
    CATCH_DISTANCE: ClassVar[float] = 0.05
    CATCH_BONUS: ClassVar[float] = 2.0
    MISS_HEIGHT: ClassVar[float] = 0.1
    # Throws (joint coordinates of the ball, whose slides start at world (2.2, 0.75, 1.0)).
    LANDING_DEPTH: ClassVar[tuple[float, float]] = (0.52, 0.84)
    """Landing point x = 2.2 - depth."""
    LANDING_SIDE: ClassVar[tuple[float, float]] = (-0.23, 0.23)
    """Landing point y = 0.75 + side."""
    LANDING_HEIGHT: ClassVar[float] = 0.66
    LAUNCH_SIDE: ClassVar[tuple[float, float]] = (-0.5, 0.5)
    LAUNCH_DROP: ClassVar[tuple[float, float]] = (-0.15, 0.0)
    LAUNCH_HEIGHT_ABOVE_LANDING: ClassVar[float] = 0.34
    """Ball z-joint 0 (world z = 1.0) is this far above the catch plane."""
    LAUNCH_UP_SPEED: ClassVar[tuple[float, float]] = (1.9, 2.3)
    GRAVITY: ClassVar[float] = 9.81

    def __init__(self, forward_after_respawn: bool = False, **kwargs):
        self.forward_after_respawn = bool(forward_after_respawn)
        super().__init__(**kwargs)
        # Each instance's current aim: the shaping's reference point, never observed by the agent.
        self.landing_point = np.zeros((self.num_envs, 3))

    # ------------------------------------------------------------------ throws
    def _throw(self, i: int) -> None:
        """The authors' ``_restart_target``: a parabola from the launch point through the landing point.

        With launch height z_off above the catch plane and upward speed v_z, the ball is back on the plane
        after T = (v_z + sqrt(v_z^2 + 2 g z_off)) / g; the horizontal speed is the launch-to-landing
        distance over T.
        """
        rng, data = self.rngs[i], self.physics[i]
        depth, side = rng.uniform(*self.LANDING_DEPTH), rng.uniform(*self.LANDING_SIDE)
        self.landing_point[i] = self._ball_origin + (-depth, side, 0.0)
        self.landing_point[i, 2] = self.LANDING_HEIGHT
        launch_y, launch_z = rng.uniform(*self.LAUNCH_SIDE), rng.uniform(*self.LAUNCH_DROP)
        height = self.LAUNCH_HEIGHT_ABOVE_LANDING + launch_z
        up_speed = rng.uniform(*self.LAUNCH_UP_SPEED)
        flight_time = (up_speed + np.sqrt(up_speed ** 2 + 2 * self.GRAVITY * height)) / self.GRAVITY
        data.qpos[self._ball_qpos] = 0.0, launch_y, launch_z
        data.qvel[self._ball_qvel] = -depth / flight_time, -(launch_y - side) / flight_time, up_speed

    # ------------------------------------------------------------------ task hooks
    def _initialize_episode(self, i: int) -> None:
        self._restore_setup(i)
        self._throw(i)
        mujoco.mj_forward(self.model, self.physics[i])

    def _guarded_increment(self, i: int, action: np.ndarray) -> np.ndarray:
        """Returns 0.05 * action with the components that leave the workspace further zeroed."""
        grip = self.physics[i].site_xpos[self._grip]
        low, high = np.array(self.WORKSPACE).T
        outward = ((grip < low) & (action < 0)) | ((grip > high) & (action > 0))
        return self.POSITION_STEP * np.where(outward, 0.0, action)

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        action = np.clip(action, -1.0, 1.0)
        if not self.no_movement:
            self._move_mocap(i, self._guarded_increment(i, action), self.ROTATION_DELTA)
        data = self.physics[i]
        self._simulate(data)
        grip = data.site_xpos[self._grip].copy()
        reward = self.SHAPING_SCALE * self.shaping(float(np.linalg.norm(grip - self.landing_point[i])))
        if data.site_xpos[self._ball_site, 2] < self.MISS_HEIGHT:
            self._respawn(i)
        # After a miss re-throw this reads the stale ball site, as the authors' code does (it cannot fire).
        caught = np.linalg.norm(grip - data.site_xpos[self._ball_site]) < self.CATCH_DISTANCE
        if caught:
            reward += self.CATCH_BONUS
            self._respawn(i)
        reward -= self.CONTROL_COST * float(np.sum(np.square(action)))
        return StepOutcome(reward=reward, score=float(caught))

    def _respawn(self, i: int) -> None:
        self._throw(i)
        if self.forward_after_respawn:
            mujoco.mj_forward(self.model, self.physics[i])

    def shaping(self, distance: float) -> float:
        """The authors' dense reward: linear tolerance with bounds (0, 0.02) and margin 0.8."""
        return float(rewards.tolerance(distance, self.SHAPING_BOUNDS, self.SHAPING_MARGIN,
                                       sigmoid="linear", value_at_margin=0))
