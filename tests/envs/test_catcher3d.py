"""Catcher3d against hand computation, plus the Fetch machinery both 3D tasks share (scene, setup, cameras)."""

import importlib.util

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs import check_env_specs

from flowrl import keys
from flowrl.envs import _fetch
from flowrl.envs._fetch import split_views
from flowrl.envs.catcher3d import Catcher3dEnv
from flowrl.envs.keepup3d import KeepUp3dEnv

from _fetch_tools import BALL_ORIGIN, G, H, ball_dofs, grip_site, step  # tests/envs/_fetch_tools.py

BASE = np.array([0.2869 + 0.4049, 0.2641 + 0.48, 0.0])  # base_link origin once its slides are set


@pytest.fixture(scope="module")
def env():
    env = Catcher3dEnv(num_envs=1, seed=0)
    yield env
    env.close()


@pytest.fixture(scope="module")
def keepup():
    env = KeepUp3dEnv(num_envs=1, seed=0)
    yield env
    env.close()


# ---------------------------------------------------------------------- scene (both tasks)
@pytest.mark.parametrize("task, fixed_z, top_x, top_w_fovy", [("env", 0.8, 1.2, 45.0), ("keepup", 1.0, 1.0, 35.0)])
def test_scene_cameras_joints_and_edits_match_the_authors_files(request, task, fixed_z, top_x, top_w_fovy):
    env = request.getfixturevalue(task)
    env.reset()
    m, data = env.model, env.physics[0]
    # Cameras in depth-first body order: ids 3, 4, 5 as in the authors' models; poses = base + local offset.
    assert [m.camera(i).name for i in range(m.ncam)] == [
        "head_camera_rgb", "gripper_camera_rgb", "lidar", "fixed", "top", "top_w"]
    np.testing.assert_allclose(data.cam_xpos[3], BASE + (1.0, -1.4, fixed_z), atol=1e-4)
    np.testing.assert_allclose(data.cam_xpos[4], BASE + (top_x, 0.0, 2.5), atol=1e-4)
    np.testing.assert_allclose(data.cam_xpos[5], BASE + (2.8, -1.3, 1.3), atol=1e-4)
    # fixed: image-right = +x, image-up = +z (looks along +y); top: right = +x, up = +y (looks down).
    np.testing.assert_allclose(data.cam_xmat[3].reshape(3, 3), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-6)
    np.testing.assert_allclose(data.cam_xmat[4].reshape(3, 3), np.eye(3), atol=1e-6)
    np.testing.assert_allclose(m.cam_fovy, [50, 50, 25, 45, 45, top_w_fovy])
    # 3 ball slides, 3 base slides, torso, head pan/tilt, 7 arm joints, 2 fingers; no actuators, one mocap.
    assert m.nq == m.nv == 18 and m.nu == 0 and m.nmocap == 1
    assert [m.joint(j).name for j in range(3)] == ["tar:x", "tar:y", "tar:z"]
    assert m.joint(16).name == "robot0:r_gripper_finger_joint" and m.joint(17).name == "robot0:l_gripper_finger_joint"
    assert m.body("robot0:mocap").geomnum[0] == 0  # the mocap's visual geoms are removed
    # MuJoCo 1.50 ignored ranges without limited="true": only the finger slides are limited.
    assert [m.joint(j).name for j in np.flatnonzero(m.jnt_limited)] == [
        "robot0:r_gripper_finger_joint", "robot0:l_gripper_finger_joint"]
    assert m.opt.timestep == H and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def test_masses_follow_the_inertials_in_catcher_and_the_geoms_in_keepup(env, keepup):
    catcher = env
    assert catcher.model.body("robot0:gripper_link").mass[0] == pytest.approx(1.5175)  # <inertial>
    assert catcher.model.body("robot0:r_gripper_finger_link").mass[0] == pytest.approx(4.0)
    # inertiafromgeom="true" at density 1000: pad 0.15 x 0.15 x 0.01 m, finger box 0.077 x 0.014 x 0.027 m.
    assert keepup.model.body("blocker").mass[0] == pytest.approx(1000 * 0.15 * 0.15 * 0.01)
    assert keepup.model.body("robot0:r_gripper_finger_link").mass[0] == pytest.approx(1000 * 0.077 * 0.014 * 0.027)
    # The pad centre is the KeepUp grip site: 4 cm above the Catcher grip site in the gripper frame.
    np.testing.assert_allclose(keepup.model.site("robot0:grip").pos, [0.02, 0, 0.04])
    np.testing.assert_allclose(keepup.model.body("blocker").pos, [0.02, 0, 0.04])


def test_joint_limits_flag_enforces_the_fetch_ranges():
    env = Catcher3dEnv(num_envs=1, seed=0, arm_joint_limits=True)
    limited = {env.model.joint(j).name for j in np.flatnonzero(env.model.jnt_limited)}
    assert {f"robot0:{n}" for n in _fetch.UNLIMITED_UNDER_MUJOCO_150} <= limited
    np.testing.assert_allclose(env.model.joint("robot0:elbow_flex_joint").range, [-2.251, 2.251])
    # With the ranges enforced we reproduce a MuJoCo 4.0.1 measurement of the authors' settled grip site.
    np.testing.assert_allclose(env.setup_state.site_xpos[grip_site(env)], [1.3627, 0.7490, 0.6541], atol=3e-4)
    env.close()


def test_setup_places_the_mocap_at_the_grip_site_plus_the_offset_and_settles_there(env):
    m = env.model
    data = mujoco.MjData(m)
    for name, value in env.BASE_QPOS.items():
        data.qpos[m.joint(name).qposadr[0]] = value
    mujoco.mj_forward(m, data)
    # Straight arm at zero joint angles: the chain of body offsets along x, shoulder heights along z.
    arm_x = -0.0869 + 0.1195 + 0.117 + 0.219 + 0.133 + 0.197 + 0.1245 + 0.1385 + 0.1664 + 0.02
    grip0 = BASE + (arm_x, 0.0, 0.3774 + 0.3486 + 0.06)
    np.testing.assert_allclose(data.site_xpos[grip_site(env)], grip0, atol=1e-9)
    np.testing.assert_allclose(env.setup_state.mocap_pos[0], grip0 + (-0.498, 0.005, -0.131), atol=1e-9)
    np.testing.assert_allclose(env.setup_state.mocap_quat[0], [1, 0, 0, 0])
    # 0.4 s of settling brings the grip site within ~2 cm of the target (the weld pulls gripper_link's origin
    # onto the mocap; the grip site is 2 cm ahead of it), as measured under MuJoCo 4.0.1: (1.3627, 0.7490, 0.6541).
    np.testing.assert_allclose(env.setup_state.site_xpos[grip_site(env)], [1.3627, 0.7490, 0.6541], atol=3e-3)
    # Every reset starts from that state: the arm where setup left it, the ball on a new throw.
    env.reset()
    np.testing.assert_array_equal(env.physics[0].qpos[3:], env.setup_state.qpos[3:])


# ---------------------------------------------------------------------- cameras (both tasks)
def project(point, cam_pos, right, up, fovy_deg=45.0, size=84):
    """Pinhole projection of a world point to (row, col) in pixel-edge units (0..size), top-left origin."""
    rel = np.asarray(point) - cam_pos
    forward = np.cross(up, right)  # MuJoCo cameras look along -z = right x up
    depth = rel @ forward
    focal = (size / 2) / np.tan(np.radians(fovy_deg) / 2)
    return size / 2 - focal * (rel @ up) / depth, size / 2 + focal * (rel @ right) / depth


def ball_centroid(env, camera, world):
    """Centroid (row, col) in pixel-edge units of the pixels that change when the ball is put at ``world``."""
    data = env.physics[0]
    images = []
    for where in (world, (2.0, 0.75, -5.0)):  # -5: under the floor (top view), below the side view
        data.qpos[ball_dofs(env)[0]] = np.asarray(where) - BALL_ORIGIN
        mujoco.mj_forward(env.model, data)
        images.append(env.render_view(0, camera, 84).astype(int))
    rows, cols = np.nonzero(np.abs(images[0] - images[1]).sum(-1))
    assert len(rows) >= 4, f"ball not visible in {camera}"
    return rows.mean() + 0.5, cols.mean() + 0.5


@pytest.mark.parametrize("task, fixed_z, top_x", [("env", 0.8, 1.2), ("keepup", 1.0, 1.0)])
def test_ball_appears_where_the_spec_camera_poses_project_it(request, task, fixed_z, top_x):
    env = request.getfixturevalue(task)
    env.reset()
    x, y, z = np.eye(3)
    for world in [(1.75, 0.95, 0.75), (2.05, 0.6, 0.95), (1.6, 0.7, 1.1)]:
        # Independent of the env's cameras: positions from the authors' XML, fovy 45, their axes.
        top = project(world, BASE + (top_x, 0, 2.5), right=x, up=y)
        side = project(world, BASE + (1.0, -1.4, fixed_z), right=x, up=z)
        np.testing.assert_allclose(ball_centroid(env, "top", world), top, atol=0.6)
        np.testing.assert_allclose(ball_centroid(env, "fixed", world), side, atol=0.6)


@pytest.mark.parametrize("task", ["env", "keepup"])
def test_pixels_are_top_then_side_and_split_views_separates_them(request, task):
    env = request.getfixturevalue(task)
    td = step(env, np.zeros(env.action_spec.shape))
    assert td[keys.PIXELS].shape == (1, 6, 84, 84) and td[keys.PIXELS].dtype == torch.uint8
    top, side = split_views(td[keys.PIXELS])
    for i in range(1):
        assert np.array_equal(top[i].permute(1, 2, 0).numpy(), env.render_view(i, "top", 84))
        assert np.array_equal(side[i].permute(1, 2, 0).numpy(), env.render_view(i, "fixed", 84))
    assert env.render_view(0, "top_w", 64).shape == (64, 64, 3)
    check_env_specs(env, seed=0)


def test_bad_inputs_raise_clear_errors(env, monkeypatch):
    with pytest.raises(ValueError, match="expected 6 channels"):
        split_views(torch.zeros(2, 3, 84, 84))
    with pytest.raises(ValueError, match="unknown camera 'side'.*top_w"):
        env.render_view(0, "side")
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    with pytest.raises(ModuleNotFoundError, match="pip install gymnasium-robotics"):
        _fetch.fetch_assets_dir()


# ---------------------------------------------------------------------- throws
def test_throw_lands_on_its_landing_point_when_the_arm_does_not_interfere():
    env = Catcher3dEnv(num_envs=4, seed=5, no_movement=True)
    td = env.reset()
    grip = np.stack([env.grip_position(i) for i in range(4)])
    pos, vel, aim = [td[keys.OBJECT_POSITION].numpy()], [td[keys.OBJECT_VELOCITY].numpy()], [env.landing_point.copy()]
    for _ in range(40):
        td = step(env, np.zeros((4, 3)))
        pos.append(td[keys.OBJECT_POSITION].numpy()), vel.append(td[keys.OBJECT_VELOCITY].numpy())
        aim.append(env.landing_point.copy())
    pos, vel, aim = np.array(pos), np.array(vel), np.array(aim)
    checked = 0
    for i in range(4):
        launches = [0] + [t for t in range(1, len(pos)) if not np.array_equal(aim[t, i], aim[t - 1, i])]
        for s in launches:
            assert pos[s, i, 0] == pytest.approx(2.2) and 0.85 <= pos[s, i, 2] <= 1.0  # launch plane x = 2.2
            if s > 0:
                assert pos[s - 1, i, 2] < 0.66  # re-thrown only after passing the catch plane (a miss)
            # The parabola through the observed launch state meets z = 0.66 at the landing point.
            p0, v0, target = pos[s, i].astype(float), vel[s, i].astype(float), aim[s, i]
            t_land = (v0[2] + np.sqrt(v0[2] ** 2 + 2 * G * (p0[2] - 0.66))) / G
            np.testing.assert_allclose(p0[:2] + v0[:2] * t_land, target[:2], atol=2e-5)
            assert 0.47 <= t_land <= 0.59 and target[2] == 0.66
            # The simulated ball crosses z = 0.66 there too. Semi-implicit Euler puts it g*h*t/2 ~ 5 mm low at
            # landing, i.e. ~2 ms early, a few mm short horizontally; tolerance 1 cm. Throws aimed at the
            # parked gripper (planar distance < 12 cm) may hit it and are skipped.
            following = [t for t in launches if t > s]
            seg = pos[s:following[0] if following else None, i]
            k = next((k for k in range(1, len(seg)) if seg[k - 1, 2] >= 0.66 > seg[k, 2]), None)
            if k is None or np.linalg.norm(target[:2] - grip[i, :2]) < 0.12:
                continue
            w = (seg[k - 1, 2] - 0.66) / (seg[k - 1, 2] - seg[k, 2])
            crossing = seg[k - 1, :2] + w * (seg[k, :2] - seg[k - 1, :2])
            np.testing.assert_allclose(crossing, target[:2], atol=0.01)
            checked += 1
    assert checked >= 6
    env.close()


# ---------------------------------------------------------------------- catch and reward
def shaping_of(grip, aim):
    """Linear tolerance, bounds (0, 0.02), margin 0.8, by hand."""
    d = np.linalg.norm(np.asarray(grip) - aim)
    return 1.0 if d <= 0.02 else max(0.0, 1 - (d - 0.02) / 0.8)


def place_ball_at_rest(env, world):
    data = env.physics[0]
    data.qpos[ball_dofs(env)[0]] = np.asarray(world) - BALL_ORIGIN
    data.qvel[ball_dofs(env)[1]] = 0.0
    mujoco.mj_forward(env.model, data)


@pytest.mark.parametrize("offset", [0.046, 0.052])
def test_catch_radius_is_5_cm_between_grip_site_and_ball_after_the_step(env, offset):
    env.reset()
    grip = env.grip_position(0)
    place_ball_at_rest(env, grip + (offset, 0, 0))  # ahead of the fingers: free fall, no contact
    aim = env.landing_point[0].copy()
    td = step(env, np.zeros(3))
    # The sites are stale after a re-throw (no mj_forward, ENV2): they are the post-step positions the env used.
    ball, grip_after = env.ball_site_position(0), env.grip_position(0)
    # Free fall over 20 semi-implicit Euler substeps from rest: g h^2 (1 + ... + 20) = 8.24 mm.
    assert grip[2] - ball[2] == pytest.approx(G * H ** 2 * 210, abs=2e-5)
    distance = np.linalg.norm(ball - grip_after)
    assert (distance < 0.05) == (offset < 0.05)  # the two offsets straddle the radius after the drop
    caught = offset < 0.05
    assert td[keys.SCORE].item() == float(caught)
    assert td[keys.REWARD].item() == pytest.approx(0.25 * shaping_of(grip_after, aim) + 2.0 * caught, abs=1e-5)
    if caught:  # re-thrown from the launch plane x = 2.2, aimed anew
        assert td[keys.OBJECT_POSITION][0, 0].item() == pytest.approx(2.2)
        assert not np.array_equal(env.landing_point[0], aim)
    else:
        np.testing.assert_allclose(td[keys.OBJECT_POSITION][0].numpy(), ball, atol=1e-6)


def test_reward_is_shaping_minus_penalty_on_the_clipped_action(env):
    env.reset()
    for action in ([1.5, -0.3, 0.2], [-2.0, 2.0, -0.5], [0.1, 0.0, 0.0]):
        aim = env.landing_point[0].copy()
        td = step(env, action)
        clipped = np.clip(action, -1, 1)
        expected = 0.25 * shaping_of(td[keys.STATE][0, :3].double().numpy(), aim) - 0.05 * np.sum(clipped ** 2)
        assert td[keys.SCORE].item() == 0.0
        assert td[keys.REWARD].item() == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("forward_after_respawn", [False, True])
def test_frame_after_a_catch_shows_the_old_ball_unless_forwarded(forward_after_respawn):
    env = Catcher3dEnv(num_envs=1, seed=2, forward_after_respawn=forward_after_respawn)
    env.reset()
    placed = env.grip_position(0) + (0.045, 0, 0)  # caught, and clear of the fingers (free fall)
    place_ball_at_rest(env, placed)
    td = step(env, np.zeros(3))
    assert td[keys.SCORE].item() == 1.0
    frame = split_views(td[keys.PIXELS])[0][0].permute(1, 2, 0).numpy()
    launch = td[keys.OBJECT_POSITION][0].numpy().astype(float)
    caught_at = placed - (0, 0, G * H ** 2 * 210)  # after one step of free fall
    assert launch[0] == pytest.approx(2.2)
    references = []
    for world in (caught_at, launch):  # renders of the ball where it was caught and where it is re-thrown
        place_ball_at_rest(env, world)
        references.append(env.render_view(0, "top", 84))
    assert not np.array_equal(*references)
    assert np.array_equal(frame, references[1 if forward_after_respawn else 0])
    env.close()


# ---------------------------------------------------------------------- actions
def test_gripper_follows_x_increments_and_stops_at_the_workspace_guard(env):
    env.reset()
    start = env.grip_position(0)
    track = [start]
    for _ in range(18):
        step(env, [1.0, 0.0, 0.0])
        track.append(env.grip_position(0))
    track = np.array(track)
    dx = np.diff(track[:, 0])
    # Each step re-seats the mocap 5 cm ahead of the gripper. The weld (solref 0.02, critically damped)
    # closes a gap L from rest to L (1 + T/tau) exp(-T/tau) in T = 0.04 s = 2 tau, i.e. covers
    # 1 - 3 e^-2 = 59 % of it; once moving it covers more, and never all of it (no overshoot).
    assert dx[0] == pytest.approx(0.05 * (1 - 3 * np.exp(-2)), rel=0.05)
    moving = dx[: np.argmax(track[1:, 0] > 1.8)]
    assert len(moving) >= 10 and np.all(moving >= 0.05 * (1 - 3 * np.exp(-2)) * 0.95) and np.all(moving < 0.05)
    # Past x = 1.8 a +x command is zeroed: the gripper stops within one increment of the guard and stays.
    assert 1.8 < track[-1, 0] < 1.8 + 0.05 and np.all(np.abs(dx[-3:]) < 1e-3)
    assert np.abs(track[:, 1:] - start[1:]).max() < 2e-3  # y and z held


def test_gripper_stops_at_the_lower_workspace_bound(env):
    env.reset()
    heights = [env.grip_position(0)[2]]
    for _ in range(10):
        step(env, [0.0, 0.0, -1.0])
        heights.append(env.grip_position(0)[2])
    assert heights[0] - heights[1] == pytest.approx(0.05 * (1 - 3 * np.exp(-2)), rel=0.05)
    assert 0.47 - 0.05 < heights[-1] < 0.47 and abs(heights[-1] - heights[-2]) < 1e-3


def test_no_movement_holds_the_arm_at_its_setup_pose():
    env = Catcher3dEnv(num_envs=1, seed=0, no_movement=True)
    td = env.reset()
    start = env.grip_position(0)
    for _ in range(5):
        td[keys.ACTION] = torch.ones(1, 3)
        td = env.step(td)["next"]
        assert td[keys.REWARD].item() <= 0.25 - 0.05 * 3 + 1e-6  # the penalty still applies
    assert np.linalg.norm(env.grip_position(0) - start) < 2e-3
    env.close()
