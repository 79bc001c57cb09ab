"""What a task is (FlowMujocoEnv's docstring): class constants, an MJCF file and three required hooks; nothing else.

``ReachTheBall`` below is a new 2D task written from that contract alone, on Chaser2d's scene: the ball rests where
the reset puts it and the arm has to reach it. It overrides no optional hook, so it gets the default renderer of
2D tasks (the raster, ``RASTER = True``) and the exact flow of that renderer.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs import check_env_specs

import flowrl.envs
from flowrl import keys
from flowrl.envs import FlowMujocoEnv, StepOutcome
from flowrl.envs._arm2d import Arm2dEnv

ARENA = str(Path(flowrl.envs.__file__).with_name("chaser2d.xml"))
"""Chaser2d's MJCF (arm joints joint0, joint1, then the ball's slides target_x, target_y), by absolute path."""


class ReachTheBall(FlowMujocoEnv):
    XML, STATE_DIM, ACTION_DIM, RASTER = ARENA, 4, 2, True

    def _initialize_episode(self, i):
        self.physics[i].qpos[2:] = self.rngs[i].uniform(-0.15, 0.15, size=2)   # the ball, at rest
        mujoco.mj_forward(self.model, self.physics[i])

    def _advance(self, i, action):
        data = self.physics[i]
        data.ctrl[:] = action
        mujoco.mj_step(self.model, data, nstep=2)
        return StepOutcome(reward=-float(np.linalg.norm(data.xpos[3] - data.xpos[4])))   # fingertip to ball

    def _robot_state(self, i):
        return np.concatenate([self.physics[i].qpos[:2], self.physics[i].qvel[:2]])


def test_a_new_2d_task_needs_only_its_constants_an_mjcf_file_and_the_required_hooks():
    env = ReachTheBall(num_envs=2, seed=0, gt_flow=True, prev_pixels=True)
    try:
        assert (env.renderer, env.gt_flow_source) == ("raster", "raster")
        check_env_specs(env)
        start = td = env.reset()
        for _ in range(5):   # full torque on both joints
            td = env.step(td.set(keys.ACTION, torch.ones(2, 2)))["next"]
        assert td[keys.STATE].shape == (2, 4) and not torch.equal(td[keys.STATE], start[keys.STATE])
        assert torch.isfinite(td[keys.REWARD]).all() and (td[keys.REWARD] < 0).all()
        moved = td[keys.PIXELS] != td[keys.PIXELS_PREV]
        assert moved.any() and td[keys.FLOW_GT].abs().amax() > 0.1   # the arm swings, and the flow sees it
    finally:
        env.close()


def test_a_task_without_a_required_part_is_refused_with_what_it_lacks():
    class Unfinished(FlowMujocoEnv):
        XML, ACTION_DIM = ARENA, 2

        def _initialize_episode(self, i):
            pass

    with pytest.raises(TypeError, match=r"the task Unfinished lacks STATE_DIM, _advance\(\), _robot_state\(\): "
                                        r"a task sets STATE_DIM, ACTION_DIM and XML and implements"):
        Unfinished()
    with pytest.raises(TypeError, match=r"the task Arm2dEnv lacks XML, _advance\(\):"):   # a family, not a task
        Arm2dEnv()
