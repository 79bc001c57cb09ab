"""LocomotionEnv: what Hopper, Swimmer and Walker share (gym v2 dynamics seen by a tracking camera)."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from flowrl.envs._base import FlowMujocoEnv, StepOutcome

PAPER = "paper"
"""``frame_gap=PAPER`` selects the gap the paper states instead of the one the released code ran."""


class LocomotionEnv(FlowMujocoEnv):
    """A gym v2 locomotion robot rendered by the authors' tracking camera (paper §4.1).

    Per env step the raw action is written to ``ctrl`` (MuJoCo clamps it to [-1, 1]) and the physics
    runs FRAME_SKIP = 4 ``mj_step``; the reward is gym's

        (x_after - x_before) / dt + ALIVE_BONUS - CONTROL_COST * sum(a^2),

    with ``x`` the forward root coordinate (``qpos[0]``) and ``a`` the raw, unclipped action
    (docs/fidelity.md ENV6). ``score`` equals the reward, so its episode sum is the paper's return.
    ``terminated`` is set on the step whose resulting state fails the task's health test (gym's
    ``done``); episodes are truncated after MAX_STEPS = 1000 steps.

    Observations: ``pixels`` from camera ``track`` (id 0, mode trackcom: it follows the robot's centre
    of mass), and ``state``, which is the authors' dummy vector ``[0.]`` (registered
    ``vector_output=False``, ENV15), or gym's observation vector with
    ``vector_output=True``. Like the authors' renderer, the image shows the state as ``mj_step`` leaves
    its kinematics (no extra ``mj_forward``).

    Frame gap: the released code keeps a history of 4 frames, so ``pixels_prev`` is the frame 3 steps
    back for all three tasks (DEFAULT_FRAME_GAP = 3). The paper says
    successive frames, except 4 steps back for Walker (PAPER_FRAME_GAP; paper supplement, "Training
    TinyFlowNet details"; docs/fidelity.md ENV16):
    pass ``frame_gap="paper"`` (or any positive int) to choose.

    Args:
        vector_output: emit gym's observation vector as ``state`` instead of ``[0.]``.
        frame_gap: ``None`` (the released code's 3), ``"paper"`` (PAPER_FRAME_GAP) or a positive int.
        **base_kwargs: see :class:`FlowMujocoEnv`.
    """

    CAMERAS: ClassVar[tuple[str, ...]] = ("track",)
    MAX_STEPS: ClassVar[int] = 1000
    FRAME_SKIP: ClassVar[int] = 4
    DEFAULT_FRAME_GAP: ClassVar[int] = 3
    PAPER_FRAME_GAP: ClassVar[int] = 1
    """The paper's gap: successive frames (1), except Walker (4)."""
    STATE_DIM: ClassVar[int] = 1
    VECTOR_DIM: ClassVar[int]
    """Size of gym's observation vector (``vector_output=True``)."""
    FORWARD_JOINT: ClassVar[str]
    """The slide joint whose qpos is the forward coordinate ``x`` of the reward."""
    ALIVE_BONUS: ClassVar[float] = 0.0
    CONTROL_COST: ClassVar[float]
    RESET_NOISE: ClassVar[float]
    """Half-width of the uniform noise added to qpos0 and to the zero velocity at reset."""

    def __init__(self, vector_output: bool = False, frame_gap: int | str | None = None, **base_kwargs):
        if isinstance(frame_gap, str):
            if frame_gap != PAPER:
                raise ValueError(f"frame_gap must be a positive integer, None or {PAPER!r}, got {frame_gap!r}")
            frame_gap = self.PAPER_FRAME_GAP
        self.vector_output = bool(vector_output)
        # The base sizes the ``state`` spec from STATE_DIM; it is per instance here (dummy or gym vector).
        self.STATE_DIM = self.VECTOR_DIM if self.vector_output else 1
        super().__init__(frame_gap=frame_gap, **base_kwargs)
        self._forward_qpos = int(self.model.joint(self.FORWARD_JOINT).qposadr[0])

    # ------------------------------------------------------------------ named quantities
    def forward_position(self, i: int) -> float:
        """Returns instance ``i``'s forward coordinate ``x`` in metres (the reward's position)."""
        return float(self.physics[i].qpos[self._forward_qpos])

    def control_cost(self, action: np.ndarray) -> float:
        """gym's control penalty on the raw action: CONTROL_COST * sum(a^2)."""
        return self.CONTROL_COST * float(np.sum(np.square(action)))

    # ------------------------------------------------------------------ task hooks
    def _initialize_episode(self, i: int) -> None:
        """gym's ``reset_model``: qpos0 + U(+-noise), then qvel = U(+-noise), in that draw order."""
        data, rng, noise = self.physics[i], self.rngs[i], self.RESET_NOISE
        data.qpos[:] = self.model.qpos0 + rng.uniform(-noise, noise, size=self.model.nq)
        data.qvel[:] = rng.uniform(-noise, noise, size=self.model.nv)
        mujoco.mj_forward(self.model, data)  # gym's set_state ends with a forward pass

    def _advance(self, i: int, action: np.ndarray) -> StepOutcome:
        data = self.physics[i]
        x_before = self.forward_position(i)
        data.ctrl[:] = action
        for _ in range(self.FRAME_SKIP):
            mujoco.mj_step(self.model, data)
        velocity = (self.forward_position(i) - x_before) / self.dt
        reward = velocity + self.ALIVE_BONUS - self.control_cost(action)
        return StepOutcome(reward=reward, score=reward, terminated=not self.is_healthy(i))

    def is_healthy(self, i: int) -> bool:
        """Whether instance ``i``'s current state passes the task's health test (always, by default)."""
        return True

    def gym_observation(self, i: int) -> np.ndarray:
        """Returns gym's observation vector of instance ``i`` (``VECTOR_DIM`` values)."""
        raise NotImplementedError

    def _robot_state(self, i: int) -> np.ndarray:
        return self.gym_observation(i) if self.vector_output else np.zeros(1)
