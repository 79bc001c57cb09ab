"""Arm2dEnv: what the three 2D tasks share (the gym 2-link reacher arm under a top-down camera)."""

from __future__ import annotations

import math
from typing import ClassVar

import mujoco
import numpy as np
import torch
from torchrl.data import Unbounded

from flowrl import keys
from flowrl.envs._base import FlowMujocoEnv


class Arm2dEnv(FlowMujocoEnv):
    """A torque-controlled 2-link arm and a ball moving in the plane (paper §4.2).

    Faithful to the authors' code by default (docs/fidelity.md):

    * the reward is computed from the positions *before* the physics step (ENV1), i.e. from the
      state the agent saw; ``reward_after_step=True`` measures after the step instead;
    * distances are 3-D between body origins, and the ball flies 1 cm above the fingertip (ENV3), so
      the effective planar radii are sqrt(r^2 - 0.01^2);
    * the control penalty uses the raw, unclipped action while MuJoCo clamps the torque (ENV6);
    * observations read ``data.xpos`` as ``mj_step`` leaves it (no extra ``mj_forward``), which is what
      both the renderer and the authors' reward saw.

    Args:
        target_velocity: ball speed in m/s.
        target_velocity_delta: half-width of a uniform jitter on the speed, drawn every (re)spawn.
        no_movement: freeze the arm (zero torques, random pose, zero arm velocity), for flow datasets.
        reward_after_step: measure the distance after the physics step (the paper's reading).
        **base_kwargs: see :class:`FlowMujocoEnv`.
    """

    FRAME_SKIP: ClassVar[int] = 2
    RASTER: ClassVar[bool] = True
    """A world-fixed top-down camera; the links are capsules, the fingertip and ball spheres: the default
    ``renderer="auto"`` draws them with the raster renderer (see :class:`FlowMujocoEnv`)."""
    STATE_DIM: ClassVar[int] = 8
    ACTION_DIM: ClassVar[int] = 2
    SHAPING_BOUNDS: ClassVar[tuple[float, float]] = (0.0, 0.009)
    SHAPING_MARGIN: ClassVar[float] = 0.3
    CONTROL_COST: ClassVar[float] = 0.1
    ARM_RESET_NOISE: ClassVar[float] = 0.1
    NO_MOVEMENT_ANGLE: ClassVar[float] = 3.14
    VELOCITY_RESET_NOISE: ClassVar[float] = 0.005
    HEADING_RANGE: ClassVar[tuple[float, float]]
    FLOW_DATASET_KWARGS: ClassVar[dict] = {"no_movement": True, "target_velocity": 0.7, "target_velocity_delta": 0.3}
    """How TinyFlowNet's data is rendered: a static arm and speeds uniform in [0.4, 1.0] (paper supplement)."""

    def __init__(self, target_velocity: float = 1.0, target_velocity_delta: float = 0.0,
                 no_movement: bool = False, reward_after_step: bool = False, **base_kwargs):
        if target_velocity_delta < 0:
            raise ValueError(f"target_velocity_delta must be >= 0, got {target_velocity_delta}")
        self.target_velocity, self.target_velocity_delta = float(target_velocity), float(target_velocity_delta)
        self.no_movement, self.reward_after_step = bool(no_movement), bool(reward_after_step)
        super().__init__(**base_kwargs)
        m = self.model
        self._fingertip, self._target = m.body("fingertip").id, m.body("target").id
        self._arm_qpos = [m.joint(j).qposadr[0] for j in ("joint0", "joint1")]
        self._arm_qvel = [m.joint(j).dofadr[0] for j in ("joint0", "joint1")]
        self._target_qpos = [m.joint(j).qposadr[0] for j in ("target_x", "target_y")]
        self._target_qvel = [m.joint(j).dofadr[0] for j in ("target_x", "target_y")]

    # ------------------------------------------------------------------ named quantities
    def fingertip_to_target(self, i: int) -> float:
        """Returns the 3-D distance between the fingertip and target body origins of instance ``i``."""
        xpos = self.physics[i].xpos
        return math.dist(xpos[self._fingertip], xpos[self._target])  # scalar maths: ~5x cheaper than numpy here

    def shaping(self, distance: float) -> float:
        """The authors' dense reward: cosine tolerance with bounds (0, 0.009) and margin 0.3.

        dm_control's ``rewards.tolerance(d, bounds, margin, sigmoid="cosine", value_at_margin=0)`` written out
        for a scalar: 1 inside the bounds, else ``(1 + cos(pi x)) / 2`` for
        ``x = distance to the nearest bound / margin < 1``, else 0 (its scale ``arccos(-1) / pi`` is 1). The
        numpy version costs ~40 us a call, a fifth of an env-step of the raster-rendered tasks.
        """
        lower, upper = self.SHAPING_BOUNDS
        if lower <= distance <= upper:
            return 1.0
        x = (lower - distance if distance < lower else distance - upper) / self.SHAPING_MARGIN
        return (1.0 + math.cos(math.pi * x)) / 2.0 if abs(x) < 1.0 else 0.0

    def control_cost(self, action: np.ndarray) -> float:
        return self.CONTROL_COST * sum(float(a) * float(a) for a in action)

    # ------------------------------------------------------------------ shared mechanics
    def _initialize_episode(self, i: int) -> None:
        """The authors' draw order: arm qpos noise, ball position, qvel noise, ball heading and speed."""
        data, rng = self.physics[i], self.rngs[i]
        scale = self.NO_MOVEMENT_ANGLE if self.no_movement else self.ARM_RESET_NOISE
        data.qpos[:] = self.model.qpos0 + rng.uniform(-scale, scale, size=self.model.nq)
        position = self._initial_target_position(i)
        data.qvel[:] = rng.uniform(-self.VELOCITY_RESET_NOISE, self.VELOCITY_RESET_NOISE, size=self.model.nv)
        if self.no_movement:
            data.qvel[self._arm_qvel] = 0.0
        self._launch_target(i, position)
        mujoco.mj_forward(self.model, data)

    def _initial_target_position(self, i: int) -> np.ndarray:
        raise NotImplementedError

    def _launch_target(self, i: int, position) -> None:
        """Places the ball; speed ``target_velocity (+ jitter)`` on a heading uniform in HEADING_RANGE."""
        rng, data = self.rngs[i], self.physics[i]
        heading = rng.uniform(*self.HEADING_RANGE)
        speed = self.target_velocity + rng.uniform(-self.target_velocity_delta, self.target_velocity_delta)
        data.qpos[self._target_qpos] = position
        data.qvel[self._target_qvel] = speed * np.cos(heading), speed * np.sin(heading)

    def _simulate(self, i: int, action: np.ndarray) -> None:
        """Writes the raw action as ctrl (MuJoCo clamps it to ctrlrange) and runs FRAME_SKIP mj_steps."""
        data = self.physics[i]
        data.ctrl[:] = action
        for _ in range(self.FRAME_SKIP):
            mujoco.mj_step(self.model, data)

    def _task_action(self, action: np.ndarray) -> np.ndarray:
        return np.zeros_like(action) if self.no_movement else action

    def _extra_specs(self) -> dict:
        shape = (self.num_envs, 2)
        return {keys.OBJECT_POSITION: Unbounded(shape=shape, device=self.device),
                keys.OBJECT_VELOCITY: Unbounded(shape=shape, device=self.device)}

    def _observations(self) -> dict[str, torch.Tensor]:
        """``state`` = [cos q0, cos q1, sin q0, sin q1, dq0, dq1, fingertip x, fingertip y] of every instance, and
        the ball's position and velocity, from one pass over the instances' qpos and qvel (instead of the
        per-instance ``_robot_state``, whose loop costs ~15 us an instance)."""
        qpos, qvel = np.array([d.qpos for d in self.physics]), np.array([d.qvel for d in self.physics])
        q, dq = qpos[:, self._arm_qpos], qvel[:, self._arm_qvel]
        tip = np.array([d.xpos[self._fingertip] for d in self.physics])[:, :2]
        state = np.concatenate([np.cos(q), np.sin(q), dq, tip], axis=1)
        # The physical state of the ball (qpos/qvel), also right after a respawn whose frame is stale (ENV2).
        return {keys.STATE: torch.as_tensor(state, dtype=torch.float32),
                keys.OBJECT_POSITION: torch.as_tensor(qpos[:, self._target_qpos], dtype=torch.float32),
                keys.OBJECT_VELOCITY: torch.as_tensor(qvel[:, self._target_qvel], dtype=torch.float32)}
