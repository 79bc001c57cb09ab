"""KeepUp3d: keep a bouncing ball in the air with a pad on the Fetch gripper (paper §4.2, §4.4)."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np
from dm_control.utils import rewards

from flowrl.envs._base import StepOutcome
from flowrl.envs._fetch import CameraMount, FetchEnv


def roll_pitch(xmat: np.ndarray) -> tuple[float, float]:
    """Returns gym's ``rotations.mat2euler`` roll and pitch of a row-major 3x3 rotation."""
    r = xmat.reshape(3, 3)
    cos_pitch = np.hypot(r[2, 2], r[1, 2])
    roll = -np.arctan2(r[1, 2], r[2, 2]) if cos_pitch > 4 * np.finfo(np.float64).eps else 0.0
    return float(roll), float(-np.arctan2(-r[0, 2], cos_pitch))


class KeepUp3dEnv(FetchEnv):
    """The 3D KeepUp task as the authors' ``KeepUp3d-v1`` runs it.

    A 15 x 15 cm pad sits on the gripper, held level at grip height 0.665. The action is
    (x increment, y increment, tilt about x, tilt about y), scaled by 0.015: the pad moves up to 1.5 cm
    per step (0.03 s), each quaternion component is pushed by up to 0.015 (about 0.03 rad), and a tilt
    beyond +-0.3 rad (gym's mat2euler of the grip site) is not pushed further. Each time the ball comes back
    up through z = 0.8 after having been below it, its upward speed is reset so that its apex is exactly
    1.2 m, and that counts as a bounce (``score``). After the physics step,
    reward = ``0.2 * shaping(planar |grip - ball|) - 0.05 * |u|^2 + 0.2 * bounce`` on the clipped action,
    with a linear tolerance (bounds 0-0.02, margin 0.5). When the ball falls below z = 0.4 the episode
    terminates and the reward is -1 (+0.2 if that step also scored).

    Faithful quirks (docs/fidelity.md): the bounce is decided from the height before the physics step
    (ENV1), counts any upward crossing of 0.8 (ENV11), termination replaces the reward rather than
    adding to it (ENV11); every episode starts with the ball 1.5 m high already falling at the
    -2.943 m/s it gained during the setup (ENV4); the tilt is added to quaternion components (ENV11).

    Args:
        **kwargs: see :class:`FetchEnv`.

    Example:
        >>> env = KeepUp3dEnv(num_envs=2, seed=0)
        >>> env.rollout(10, break_when_any_done=False)["next", "state"].shape
        torch.Size([2, 10, 8])
    """

    XML: ClassVar[str] = "keepup3d.xml"
    FRAME_SKIP: ClassVar[int] = 15
    ACTION_DIM: ClassVar[int] = 4
    CAMERA_MOUNTS: ClassVar[tuple[CameraMount, ...]] = (
        CameraMount("robot0:external_camera_body_0", "fixed", (1.0, -1.4, 1.0), quat=(1, 1, 0, 0)),
        CameraMount("robot0:external_camera_top", "top", (1.0, 0.0, 2.5), quat=(1, 0, 0, 0)),
        CameraMount("robot0:external_camera_top_wide", "top_w", (2.8, -1.3, 1.3), euler=(1.3, 1.0, 0.2),
                    fovy=35.0),
    )
    GRIP_SITE_POS: ClassVar[tuple[float, float, float]] = (0.02, 0.0, 0.04)
    """The pad centre, in the gripper_link frame."""
    PAD_HALF_SIZE: ClassVar[tuple[float, float, float]] = (0.075, 0.075, 0.005)
    MOCAP_OFFSET: ClassVar[tuple[float, float, float]] = (-0.398, 0.005, -0.431 + 0.3)
    STEP_SCALE: ClassVar[float] = 0.015
    HOLD_HEIGHT: ClassVar[float] = 0.665
    TILT_LIMIT: ClassVar[float] = 0.3
    CONTROL_COST: ClassVar[float] = 0.05
    SHAPING_SCALE: ClassVar[float] = 0.2
    SHAPING_BOUNDS: ClassVar[tuple[float, float]] = (0.0, 0.02)
    SHAPING_MARGIN: ClassVar[float] = 0.5
    BOUNCE_BONUS: ClassVar[float] = 0.2
    BOUNCE_HEIGHT: ClassVar[float] = 0.8
    APEX_HEIGHT: ClassVar[float] = 1.2
    SQRT_2G: ClassVar[float] = 4.429446918
    DROP_HEIGHT: ClassVar[float] = 0.4
    DROP_REWARD: ClassVar[float] = -1.0
    # Reset draws.
    HEADING_RANGE: ClassVar[tuple[float, float]] = (0.0, 6.283)
    RADIUS_RANGE: ClassVar[tuple[float, float]] = (0.06, 0.09)
    POSITION_NOISE: ClassVar[float] = 0.11
    SPEED_PER_RADIUS: ClassVar[float] = 1 / 0.11
    START_QPOS: ClassVar[tuple[float, float, float]] = (-0.72, 0.0, 0.5)
    """Ball joint position before the offsets: world (1.48, 0.75, 1.5)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._energy_corrected = np.ones(self.num_envs, dtype=bool)
        self._bounced = np.zeros(self.num_envs, dtype=bool)

    def _edit_robot(self, spec: mujoco.MjSpec) -> None:
        """Adds the authors' pad: body ``blocker`` at the grip site, a frictionless, bouncy 1 cm plate."""
        pad = spec.body("robot0:gripper_link").add_body(name="blocker", pos=self.GRIP_SITE_POS)
        pad.add_geom(name="block", type=mujoco.mjtGeom.mjGEOM_BOX, size=self.PAD_HALF_SIZE, condim=1,
                     rgba=(0.356, 0.361, 0.376, 1.0), friction=(0, 0, 0), margin=0, solimp=(1, 1, 0, 0.5, 2),
                     solref=(0.1, 0.03), material="robot0:geomMat")

    # ------------------------------------------------------------------ task hooks
    def _initialize_episode(self, i: int) -> None:
        """Restores the setup state (ball z velocity included, ENV4) and drops the ball near the pad."""
        self._restore_setup(i)
        rng, data = self.rngs[i], self.physics[i]
        heading, radius = rng.uniform(*self.HEADING_RANGE), rng.uniform(*self.RADIUS_RANGE)
        direction = np.array([np.cos(heading), np.sin(heading)])
        offset = radius * direction + rng.uniform(-self.POSITION_NOISE, self.POSITION_NOISE, size=2)
        data.qpos[self._ball_qpos] = np.asarray(self.START_QPOS) + (*offset, 0.0)
        data.qvel[self._ball_qvel[:2]] = -radius * self.SPEED_PER_RADIUS * direction
        self._energy_corrected[i], self._bounced[i] = True, False
        mujoco.mj_forward(self.model, data)

    def _correct_energy(self, i: int) -> None:
        """On the first step above 0.8 m after being below: upward speed := sqrt(2 g (1.2 - h)), a bounce."""
        data = self.physics[i]
        height = data.site_xpos[self._ball_site, 2]
        if height < self.BOUNCE_HEIGHT:
            self._energy_corrected[i] = False
        if not self._energy_corrected[i] and height > self.BOUNCE_HEIGHT:
            # max(0, .): a ball above the apex in the first step past 0.8 m would need ~13 m/s; avoid a NaN.
            data.qvel[self._ball_qvel[2]] = self.SQRT_2G * np.sqrt(max(self.APEX_HEIGHT - height, 0.0))
            self._bounced[i] = self._energy_corrected[i] = True

    def _move_pad(self, i: int, action: np.ndarray) -> None:
        """Moves the mocap: x/y increments, the z-hold to HOLD_HEIGHT, quaternion x/y pushes (tilt-limited)."""
        data = self.physics[i]
        grip = data.site_xpos[self._grip]
        # float32 as in the authors' action vector.
        delta = np.zeros(7, dtype=np.float32)
        delta[0:2] = self.STEP_SCALE * action[0:2]
        delta[2] = self.HOLD_HEIGHT - grip[2]
        delta[4:6] = self.STEP_SCALE * action[2:4]
        for k, tilt in enumerate(roll_pitch(data.site_xmat[self._grip])):
            if (tilt > self.TILT_LIMIT and action[2 + k] > 0) or (tilt < -self.TILT_LIMIT and action[2 + k] < 0):
                delta[4 + k] = 0.0
        self._move_mocap(i, delta[:3], delta[3:])

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        action = np.clip(action, -1.0, 1.0)
        self._correct_energy(i)
        if not self.no_movement:
            self._move_pad(i, action)
        data = self.physics[i]
        self._simulate(data)
        grip, ball = data.site_xpos[self._grip], data.site_xpos[self._ball_site]
        reward = (self.SHAPING_SCALE * self.shaping(float(np.linalg.norm(grip[:2] - ball[:2])))
                  - self.CONTROL_COST * float(np.sum(np.square(action))))
        terminated = bool(ball[2] < self.DROP_HEIGHT)
        if terminated:
            reward = self.DROP_REWARD
        bounced = bool(self._bounced[i])
        self._bounced[i] = False
        reward += self.BOUNCE_BONUS * bounced
        return StepOutcome(reward=reward, score=float(bounced), terminated=terminated)

    def shaping(self, distance: float) -> float:
        """The authors' dense reward: linear tolerance with bounds (0, 0.02) and margin 0.5."""
        return float(rewards.tolerance(distance, self.SHAPING_BOUNDS, self.SHAPING_MARGIN,
                                       sigmoid="linear", value_at_margin=0))


class KeepUp3dHighPenaltyEnv(KeepUp3dEnv):
    """KeepUp3d with the motion penalty raised to 0.075 (``KeepUpHighMotionPenalty3d-v1``, paper §4.4)."""

    CONTROL_COST: ClassVar[float] = 0.075
