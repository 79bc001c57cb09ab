"""MuJoCo's renderer paints the background each instance asks for, in a batch and when renderers share a model."""

import mujoco
import numpy as np

from flowrl.render import MujocoRenderer, render_quality

SIZE = 32


def test_renderers_sharing_a_model_show_the_background_they_are_asked_for(make):
    env = make("chaser2d_multitexture", num_envs=1, seed=0, renderer="mujoco")   # its four skybox paintings
    data = mujoco.MjData(env.model)
    mujoco.mj_forward(env.model, data)
    first, second = (MujocoRenderer(env.model, SIZE, render_quality("fast"), env._paint_background) for _ in "ab")

    def frame(renderer, key):
        out = np.empty((SIZE, SIZE, 3), np.uint8)
        renderer.render(data, "fixed", out, background=key)
        return out

    try:
        alone = [frame(first, key) for key in range(4)]
        assert len({image.tobytes() for image in alone}) == 4
        # the other renderer paints the shared model between two frames of the first one
        for mine, other in [(1, 2), (1, 1), (3, 3), (0, 3)]:   # (3, 3): the model already shows 3, the GPU not
            np.testing.assert_array_equal(frame(second, other), alone[other])
            np.testing.assert_array_equal(frame(first, mine), alone[mine])
        batch = np.empty((5, 3, SIZE, SIZE), np.uint8)
        keys = [2, 0, 2, 1, 0]
        first.render_frames([data] * 5, ("fixed",), batch, keys)   # drawn grouped by background, stored in order
        for image, key in zip(batch, keys):
            np.testing.assert_array_equal(image.transpose(1, 2, 0), alone[key])
    finally:
        first.close(), second.close()
