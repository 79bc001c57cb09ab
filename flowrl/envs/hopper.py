"""Hopper: gym's one-legged hopper learning to hop forward from pixels (paper §4.1)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from flowrl.envs._locomotion import LocomotionEnv


class HopperEnv(LocomotionEnv):
    """The authors' ``HopperImg-v2``: gym Hopper-v2 dynamics, DeepMind-style scene.

    Reward ``dx/dt + 1 - 1e-3 * sum(a^2)`` with dt = 4 x 2 ms; terminated unless the state is finite,
    every component after the first two is below 100 in magnitude, the height ``qpos[1]`` exceeds 0.7
    and the pitch ``|qpos[2]|`` is below 0.2 (gym's Hopper-v2).

    Deviation from the authors' code, on purpose: their ground strip set no condim, inherited condim 1
    and so made every foot contact **frictionless** (docs/fidelity.md ENV5; the hopper then cannot
    move its centre of mass horizontally). Here the ground has gym's condim 3, i.e. normal friction
    (coefficient 2.0 from the foot). ``frictionless_floor=True`` restores the authors' condim 1.

    Args:
        frictionless_floor: give the ground condim 1, as the authors' hopper_img.xml did.
        **kwargs: see :class:`LocomotionEnv` and :class:`FlowMujocoEnv`.

    Example:
        >>> env = HopperEnv(num_envs=2, seed=0)
        >>> env.rollout(3)["next", "pixels"].shape
        torch.Size([2, 3, 3, 84, 84])
    """

    XML: ClassVar[str] = "hopper.xml"
    ACTION_DIM: ClassVar[int] = 3
    VECTOR_DIM: ClassVar[int] = 11
    PAPER_FRAME_GAP: ClassVar[int] = 1
    FORWARD_JOINT: ClassVar[str] = "rootx"
    ALIVE_BONUS: ClassVar[float] = 1.0
    CONTROL_COST: ClassVar[float] = 1e-3
    RESET_NOISE: ClassVar[float] = 0.005
    MIN_HEIGHT: ClassVar[float] = 0.7
    MAX_PITCH: ClassVar[float] = 0.2
    STATE_LIMIT: ClassVar[float] = 100.0
    VELOCITY_CLIP: ClassVar[float] = 10.0
    AUTHORS_GROUND_CONDIM: ClassVar[int] = 1

    def __init__(self, frictionless_floor: bool = False, **kwargs):
        super().__init__(**kwargs)
        self.frictionless_floor = bool(frictionless_floor)
        if self.frictionless_floor:
            self.model.geom_condim[self.model.geom("ground").id] = self.AUTHORS_GROUND_CONDIM

    def is_healthy(self, i: int) -> bool:
        data = self.physics[i]
        state = np.concatenate([data.qpos, data.qvel])
        height, pitch = data.qpos[1], data.qpos[2]
        return bool(np.isfinite(state).all() and (np.abs(state[2:]) < self.STATE_LIMIT).all()
                    and height > self.MIN_HEIGHT and abs(pitch) < self.MAX_PITCH)

    def gym_observation(self, i: int) -> np.ndarray:
        """[qpos[1:], clip(qvel, +-10)]: height, pitch, 3 joint angles, then 6 velocities."""
        data = self.physics[i]
        return np.concatenate([data.qpos[1:], np.clip(data.qvel, -self.VELOCITY_CLIP, self.VELOCITY_CLIP)])
