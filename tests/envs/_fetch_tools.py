"""Facts and lookups shared by the Fetch task tests."""

import numpy as np
import torch
from tensordict import TensorDict

from flowrl import keys

G, H = 9.81, 0.002  # gravity, MuJoCo timestep
BALL_ORIGIN = np.array([2.2, 0.75, 1.0])  # the ball body; its slides add (q_x, q_y, q_z)


def ball_dofs(env):
    """qpos and qvel indices of the ball slides tar:x, tar:y, tar:z."""
    joints = [env.model.joint(name) for name in ("tar:x", "tar:y", "tar:z")]
    return [j.qposadr[0] for j in joints], [j.dofadr[0] for j in joints]


def grip_site(env):
    return env.model.site("robot0:grip").id


def step(env, action):
    """Steps with ``action`` (broadcast to the batch) and returns the "next" tensordict."""
    action = torch.as_tensor(np.asarray(action), dtype=torch.float32).expand(env.action_spec.shape)
    return env.step(TensorDict({keys.ACTION: action}, batch_size=env.batch_size))["next"]
