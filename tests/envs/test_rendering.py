"""What the 2D tasks' frames show: objects where the camera model projects them, and the frame history.

The expected image positions come from a pinhole model of camera ``fixed`` written from the authors' XML
(conftest.pinhole_projection), never from MuJoCo's own projection.
"""

import math

import numpy as np
import pytest
import torch

from flowrl import keys

POSE_CASES = [  # (arm angles, ball (x, y)); the last ones put the ball or the fingertip near the image edge
    ((0.0, 0.0), (0.1, -0.1)),
    ((0.7, -1.2), (-0.2, 0.2)),
    ((2.5, 0.4), (0.2, 0.2)),
    ((-1.0, -0.3), (-0.205, -0.205)),
    ((3.0, 0.0), (0.0, 0.15)),
    ((-1.5, 0.1), (0.215, -0.02)),
]
RENDERERS = ["raster", "mujoco"]
"""Both renderers of the 2D tasks must draw the objects where the camera model puts them."""
PIXEL_TOLERANCE = 1.0
"""The ball and fingertip are ~3 px discs sampled at pixel centres (no multisampling), so the centroid of
their pixels is within half a pixel of the disc's centre per axis; the forearm capsule hides the
fingertip's inner side, which moves its visible centroid outwards by about 0.3 of its radius (0.5 px at
84 px, measured at 512 px where it is resolved, see the high-res test)."""


def test_camera_is_the_one_the_projection_assumes(make, arm2d):
    env = make("chaser2d", num_envs=1, seed=0)
    camera = env.model.camera("fixed")
    np.testing.assert_allclose(camera.pos, [0.0, 0.0, arm2d.CAMERA_HEIGHT])
    np.testing.assert_allclose(camera.quat, [1.0, 0.0, 0.0, 0.0])
    assert env.model.cam_fovy[camera.id] == arm2d.CAMERA_FOVY_DEG


@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("task", ["chaser2d", "catcher2d"])
def test_ball_and_fingertip_appear_at_their_projection(make, arm2d, task, renderer):
    env = make(task, num_envs=len(POSE_CASES), seed=0, renderer=renderer)
    td = env.reset()
    probe = arm2d.Probe(env)
    for i, (arm, ball) in enumerate(POSE_CASES):
        probe.place(i, arm=arm, ball=ball)  # everything at rest: a zero-action step renders this scene
    out = arm2d.step(env, td, np.zeros((env.num_envs, 2)))
    for i, (arm, ball) in enumerate(POSE_CASES):
        frame = arm2d.frame_of(out, i)
        tip = np.array([*arm2d.fingertip_from_angles(*arm), arm2d.FINGERTIP_Z])
        for mask, world in ((arm2d.ball_mask(frame), np.array([*ball, arm2d.BALL_Z])),
                            (arm2d.fingertip_mask(frame), tip)):
            assert 3 <= mask.sum() <= 16, f"case {i}: {mask.sum()} pixels"  # a ~3 px disc, found once
            np.testing.assert_allclose(arm2d.centroid(mask), arm2d.pinhole_projection(world), atol=PIXEL_TOLERANCE,
                                       err_msg=f"{task} case {i}")


@pytest.mark.parametrize("renderer", RENDERERS)
@pytest.mark.parametrize("size", [64, 512])
def test_projection_scales_with_the_render_size(make, arm2d, size, renderer):
    """render_size=64 for the agent's images, and the 512 px high-res images of the same camera."""
    kwargs = dict(high_res=True) if size == 512 else dict(render_size=size)
    env = make("chaser2d", num_envs=1, seed=0, renderer=renderer, **kwargs)
    td = env.reset()
    probe = arm2d.Probe(env)
    arm, ball = (0.9, -0.6), (-0.12, -0.15)
    probe.place(0, arm=arm, ball=ball)
    out = arm2d.step(env, td, [[0.0, 0.0]])
    frame = arm2d.frame_of(out, 0, keys.PIXELS_HIGH_RES if size == 512 else keys.PIXELS)
    assert frame.shape == (size, size, 3)
    ball_mask, tip_mask = arm2d.ball_mask(frame), arm2d.fingertip_mask(frame)
    assert ball_mask.sum() >= 2 and tip_mask.sum() >= 2
    np.testing.assert_allclose(arm2d.centroid(ball_mask),
                               arm2d.pinhole_projection(np.array([*ball, arm2d.BALL_Z]), size), atol=PIXEL_TOLERANCE)
    tip = np.array([*arm2d.fingertip_from_angles(*arm), arm2d.FINGERTIP_Z])
    offset = np.subtract(arm2d.centroid(tip_mask), arm2d.pinhole_projection(tip, size))
    if size == 512:
        # ~18 px discs: the link hides the fingertip's inner side, so its visible centre lies outwards along
        # the forearm (image direction (cos, -sin) of q0 + q1), by less than half the disc's radius.
        radius_px = 0.01 * (size / 2) / math.tan(math.radians(arm2d.CAMERA_FOVY_DEG) / 2) / (0.6 - 0.01)
        outward = np.array([math.cos(sum(arm)), -math.sin(sum(arm))])
        assert 0 < offset @ outward < radius_px / 2
        assert abs(offset @ np.array([outward[1], -outward[0]])) < PIXEL_TOLERANCE
    else:
        assert np.abs(offset).max() <= PIXEL_TOLERANCE


@pytest.mark.parametrize("renderer", RENDERERS)
def test_moving_ball_is_drawn_at_each_steps_position(make, arm2d, renderer):
    """A ball at 1 m/s moves 2 cm per step; each returned frame shows it where the physics left it."""
    env = make("chaser2d", num_envs=1, seed=0, renderer=renderer)
    td = env.reset()
    probe = arm2d.Probe(env)
    start, velocity = np.array([-0.15, 0.1]), np.array([math.cos(-0.4), math.sin(-0.4)])
    probe.place(0, arm=(1.5, 1.0), ball=start, ball_velocity=velocity)
    for t in range(1, 9):
        td = arm2d.step(env, td, [[0.0, 0.0]])
        ball = start + t * arm2d.ENV_DT * velocity
        mask = arm2d.ball_mask(arm2d.frame_of(td, 0))
        u, v = arm2d.pinhole_projection(np.array([*ball, arm2d.BALL_Z]))
        np.testing.assert_allclose(arm2d.centroid(mask), (u, v), atol=PIXEL_TOLERANCE)


@pytest.mark.parametrize("gap", [1, 3])
def test_previous_pixels_lag_by_the_frame_gap_within_each_episode(make, gap):
    """pixels_prev at step k is pixels at step max(k - gap, 0) of the same episode."""
    env = make("chaser2d", num_envs=2, seed=0, frame_gap=gap, prev_pixels=True)
    td = env.reset()
    pixels, previous = [td[keys.PIXELS].clone()], [td[keys.PIXELS_PREV].clone()]
    episode_start = [0, 0]
    for k in range(1, 13):
        td[keys.ACTION] = torch.zeros(2, 2)
        td = env.step(td)["next"]
        if k == 6:  # instance 0 starts a new episode here: its history restarts from the reset frame
            td = env.reset(td.clone().set(keys.RESET, torch.tensor([[True], [False]])))
            episode_start[0] = len(pixels)
        pixels.append(td[keys.PIXELS].clone()), previous.append(td[keys.PIXELS_PREV].clone())
    for k in range(len(pixels)):
        for i in range(2):
            expected = pixels[max(k - gap, episode_start[i] if k >= episode_start[i] else 0)][i]
            assert torch.equal(previous[k][i], expected), f"step {k}, instance {i}"
    # The ball moves ~3.5 px per step, so the check above can tell the gap apart.
    assert all(not torch.equal(pixels[k][1], pixels[k - 1][1]) for k in range(1, len(pixels)))
