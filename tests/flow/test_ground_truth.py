"""Ground-truth backward flow against analytic expectations (ray casting of known shapes, rigid motion, pinhole).

The expected fields below never read the renderer's depth or segmentation: each pixel's 3-D point comes from
intersecting its ray with the known analytic shape (sphere, capsule, plane), is moved back by the known motion,
and is projected with a pinhole model written here from MuJoCo's conventions (camera looks along -z, +y up,
pixel centres at +0.5, f = (H/2) / tan(fovy/2)), which ``test_pinhole_model_matches_mujoco_rendering`` checks
against MuJoCo's own rasterisation.
"""

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs import check_env_specs

from flowrl import keys
from flowrl.envs import TASKS, make_env
from flowrl.flow.ground_truth import ground_truth_flow
from flowrl.render import RENDER_QUALITY, MujocoRenderer
from flowrl.render.camera import PinholeCamera
from flowrl.render.segmentation_flow import GroundTruthFlow, Poses, backward_flow

TOLERANCE_PX = 0.02  # 0.1 px would be enough; the renderer's depth is good to ~1e-4 px here
CHASER_CAMERA = (np.array([0.0, 0.0, 0.6]), np.eye(3), 45.0)  # chaser2d.xml: straight down from 0.6 m, default fovy
BALL_RADIUS, BALL_HEIGHT = 0.009, 0.02

# ----------------------------------------------------------------------------------------------- analytic tools


def axes_to_matrix(x_axis, y_axis) -> np.ndarray:
    """MJCF ``xyaxes`` -> the camera's rotation matrix (columns: camera x, y, z in world)."""
    x = np.asarray(x_axis, float) / np.linalg.norm(x_axis)
    y = np.asarray(y_axis, float) - x * np.dot(x, y_axis)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def focal(fovy_deg: float, size: int) -> float:
    return (size / 2) / np.tan(np.deg2rad(fovy_deg) / 2)


def pixel_rays(cam_mat, fovy_deg, size):
    """World directions through every pixel centre, scaled so that the ray parameter is the z-depth."""
    f = focal(fovy_deg, size)
    v, u = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5, indexing="ij")
    in_camera = np.stack([(u - size / 2) / f, -(v - size / 2) / f, -np.ones_like(u)], axis=-1)
    return in_camera @ np.asarray(cam_mat).T


def project(points, cam_pos, cam_mat, fovy_deg, size):
    """Image (column, row) coordinates of world points."""
    q = (points - cam_pos) @ cam_mat
    f = focal(fovy_deg, size)
    return size / 2 + f * q[..., 0] / -q[..., 2], size / 2 - f * q[..., 1] / -q[..., 2]


def pixel_centres(size):
    v, u = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5, indexing="ij")
    return u, v


def ray_sphere(origin, dirs, centre, radius):
    """Smallest ray parameter t >= 0 hitting the sphere, NaN where the ray misses it."""
    oc = origin - centre
    a, b, c = np.sum(dirs * dirs, -1), 2 * np.sum(dirs * oc, -1), np.dot(oc, oc) - radius ** 2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore"):
        return np.where(disc >= 0, (-b - np.sqrt(disc)) / (2 * a), np.nan)


def ray_plane_z0(origin, dirs):
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / dirs[..., 2]
    return np.where(t > 0, t, np.nan)


def segment_distance(points, a, b):
    ab = b - a
    s = np.clip(np.sum((points - a) * ab, -1) / np.dot(ab, ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[..., None] * ab), axis=-1), s


def ray_capsule(origin, dirs, a, b, radius, t_max=3.0):
    """First ray parameter t hitting a capsule (NaN where the ray misses it).

    The distance to a segment is convex along a line: ternary search finds its minimum, then bisection
    finds the entry point before it.
    """
    def distance(t):
        return segment_distance(origin + t[..., None] * dirs, a, b)[0]

    lo, hi = np.zeros(dirs.shape[:-1]), np.full(dirs.shape[:-1], t_max)
    for _ in range(120):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        left = distance(m1) < distance(m2)
        lo, hi = np.where(left, lo, m1), np.where(left, m2, hi)
    closest = (lo + hi) / 2
    lo, hi = np.zeros_like(closest), closest
    for _ in range(80):
        mid = (lo + hi) / 2
        out = distance(mid) > radius
        lo, hi = np.where(out, mid, lo), np.where(out, hi, mid)
    return np.where(distance(closest) < radius, hi, np.nan)


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ----------------------------------------------------------------------------------------------- env helpers


def place_chaser(env, arm_q, arm_qvel, ball, ball_vel):
    """Writes instance 0's arm and ball state (qpos = world x, y for the ball) and runs mj_forward."""
    data = env.physics[0]
    data.qpos[:] = [*arm_q, *ball]
    data.qvel[:] = [*arm_qvel, *ball_vel]
    mujoco.mj_forward(env.model, data)


def step(env, td, n):
    for _ in range(n):
        td[keys.ACTION] = torch.zeros(env.action_spec.shape)
        td = env.step(td)["next"]
    return td


# ----------------------------------------------------------------------------------------------- camera model


def test_depth_is_z_depth_and_matches_mujoco_renderer():
    """A plane seen by a tilted camera: depth = distance along the view axis, and = mujoco.Renderer's output."""
    xml = """<mujoco><worldbody><geom name="floor" type="plane" size="5 5 0.1"/>
      <camera name="tilted" pos="0.1 -0.8 0.9" xyaxes="1 0 0 0 0.6 0.8" fovy="55"/>
      <body pos="0.1 0 0.1"><geom name="ball" type="sphere" size="0.1"/></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    size = 64
    renderer = MujocoRenderer(model, size, RENDER_QUALITY["fast"])
    ids, depth = np.empty((size, size, 2), np.int32), np.empty((size, size), np.float32)
    renderer.render_segmentation_depth(data, "tilted", ids, depth)
    renderer.close()

    cam_pos, cam_mat = np.array([0.1, -0.8, 0.9]), axes_to_matrix([1, 0, 0], [0, 0.6, 0.8])
    dirs = pixel_rays(cam_mat, 55, size)
    t_floor = ray_plane_z0(cam_pos, dirs)
    floor_only = np.isfinite(t_floor) & np.isnan(ray_sphere(cam_pos, dirs, np.array([0.1, 0.0, 0.1]), 0.12))
    assert floor_only.sum() > 1000
    np.testing.assert_allclose(depth[floor_only], t_floor[floor_only], rtol=1e-4)
    assert np.all(ids[floor_only] == [model.geom("floor").id, mujoco.mjtObj.mjOBJ_GEOM])
    assert np.all(ids[np.isfinite(ray_sphere(cam_pos, dirs, np.array([0.1, 0.0, 0.1]), 0.08))][:, 0]
                  == model.geom("ball").id)

    reference = mujoco.Renderer(model, size, size)
    reference.update_scene(data, camera="tilted")
    reference.enable_segmentation_rendering()
    np.testing.assert_array_equal(ids, reference.render())
    reference.enable_depth_rendering()
    np.testing.assert_array_equal(depth, reference.render())
    reference.close()


def test_pinhole_model_matches_mujoco_rendering():
    """A sphere's rendered mask under a tilted, in-plane rotated camera sits where the pinhole model casts it."""
    cam_pos, cam_mat = np.array([0.3, -0.5, 1.0]), axes_to_matrix([0.8, 0.6, 0], [-0.3, 0.4, 0.866])
    centre = cam_pos + cam_mat @ [0.12, -0.07, -1.0]  # off-axis: right of and below the image centre
    xml = f"""<mujoco><worldbody>
      <camera name="cam" pos="0.3 -0.5 1.0" xyaxes="0.8 0.6 0 -0.3 0.4 0.866" fovy="48"/>
      <body pos="{centre[0]} {centre[1]} {centre[2]}"><geom name="ball" type="sphere" size="0.06"/></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.cam_xmat[0].reshape(3, 3), cam_mat, atol=1e-6)
    size = 128
    renderer = MujocoRenderer(model, size, RENDER_QUALITY["fast"])
    ids, depth = np.empty((size, size, 2), np.int32), np.empty((size, size), np.float32)
    renderer.render_segmentation_depth(data, "cam", ids, depth)
    renderer.close()
    rendered = ids[..., 0] == model.geom("ball").id

    hits = np.isfinite(ray_sphere(cam_pos, pixel_rays(cam_mat, 48, size), centre, 0.06))
    u, v = pixel_centres(size)
    assert hits.sum() > 200 and abs(int(rendered.sum()) - int(hits.sum())) < 0.05 * hits.sum()
    assert u[hits].mean() > size / 2 + 10 and v[hits].mean() > size / 2 + 5  # right and down in the image
    assert abs(u[rendered].mean() - u[hits].mean()) < 0.05 and abs(v[rendered].mean() - v[hits].mean()) < 0.05

    camera = PinholeCamera.from_model(model, "cam", size, size)
    assert camera.focal == pytest.approx(focal(48, size))
    centre_u, centre_v, in_front = camera.project((centre - cam_pos) @ cam_mat)
    expected_u, expected_v = project(centre, cam_pos, cam_mat, 48, size)
    assert in_front and centre_u == pytest.approx(expected_u) and centre_v == pytest.approx(expected_v)


# ----------------------------------------------------------------------------------------------- chaser2d env


@pytest.mark.parametrize("frame_gap, size", [(1, 84), (2, 84), (1, 168)])
def test_translating_ball_flow_is_analytic(frame_gap, size):
    """A ball at constant velocity: flow = -v * dt * gap * f / depth on its pixels; zero everywhere else."""
    env = make_env("chaser2d", seed=0, no_movement=True, gt_flow=True, frame_gap=frame_gap, render_size=size)
    td = env.reset()
    start, velocity = np.array([-0.08, 0.1]), np.array([0.6, -0.35])
    place_chaser(env, arm_q=(0.4, 0.0), arm_qvel=(0.0, 0.0), ball=start, ball_vel=velocity)
    steps = frame_gap + 1  # history holds the placed state from step 1 on
    td = step(env, td, steps)
    flow = td[keys.FLOW_GT][0].numpy()
    assert flow.shape == (2, size, size) and flow.dtype == np.float32

    # Constant velocity: RK4's last stage draws the body at exactly x0 + v * h after every mj_step.
    centre = np.array([*(start + steps * env.dt * velocity), BALL_HEIGHT])
    shift = np.array([*(frame_gap * env.dt * velocity), 0.0])
    cam_pos, cam_mat, fovy = CHASER_CAMERA
    dirs = pixel_rays(cam_mat, fovy, size)
    t = ray_sphere(cam_pos, dirs, centre, BALL_RADIUS)
    inside = np.isfinite(ray_sphere(cam_pos, dirs, centre, 0.7 * BALL_RADIUS))
    px = 0.6 / focal(fovy, size)  # metres per pixel at the ball's depth
    outside = np.isnan(ray_sphere(cam_pos, dirs, centre, BALL_RADIUS + 2 * px))
    assert inside.sum() >= 3

    u_prev, v_prev = project(cam_pos + t[..., None] * dirs - shift, cam_pos, cam_mat, fovy, size)
    u, v = pixel_centres(size)
    np.testing.assert_allclose(flow[0][inside], (u_prev - u)[inside], atol=TOLERANCE_PX)
    np.testing.assert_allclose(flow[1][inside], (v_prev - v)[inside], atol=TOLERANCE_PX)
    # The textbook form: image x follows world x, image rows follow world -y, scale f / depth.
    depth = 0.6 - (BALL_HEIGHT + BALL_RADIUS)  # the ball's top, at the middle of its pixels
    centre_pixel = np.unravel_index(np.nanargmin(np.where(inside, t, np.nan)), t.shape)
    expected = np.array([-shift[0], shift[1]]) * focal(fovy, size) / depth
    np.testing.assert_allclose(flow[:, centre_pixel[0], centre_pixel[1]], expected, atol=0.01 * np.abs(expected).max())
    assert np.all(flow[:, outside] == 0.0)
    env.close()


def test_displacement_scales_with_frame_gap_and_render_size():
    means = {}
    for frame_gap, size in [(1, 84), (2, 84), (1, 168)]:
        env = make_env("chaser2d", seed=0, no_movement=True, gt_flow=True, frame_gap=frame_gap, render_size=size)
        td = env.reset()
        place_chaser(env, (0.4, 0.0), (0.0, 0.0), ball=(-0.08, 0.1), ball_vel=(0.6, -0.35))
        flow = step(env, td, frame_gap + 1)[keys.FLOW_GT][0].numpy()
        moving = np.any(flow != 0, axis=0)
        means[frame_gap, size] = flow[:, moving].mean(axis=1)
        env.close()
    np.testing.assert_allclose(means[2, 84], 2 * means[1, 84], rtol=0.02)
    np.testing.assert_allclose(means[1, 168], 2 * means[1, 84], rtol=0.02)


def test_rotating_link_gives_rigid_rotation_field():
    """link0 turning at omega about the z joint axis: flow = projection of R_z(-omega dt) p, pixel by pixel."""
    env = make_env("chaser2d", seed=0, no_movement=True, gt_flow=True)
    env.model.dof_damping[:] = 0.0  # constant angular velocity (a straight arm feels no coupling torque)
    td = env.reset()
    angle0, omega = 0.7, 5.0
    place_chaser(env, arm_q=(angle0, 0.0), arm_qvel=(omega, 0.0), ball=(-0.15, -0.15), ball_vel=(0.0, 0.0))
    td = step(env, td, 2)
    flow = td[keys.FLOW_GT][0].numpy()

    angle = angle0 + 2 * env.dt * omega
    np.testing.assert_allclose(env.physics[0].qpos[0], angle, atol=1e-9)
    axis = np.array([np.cos(angle), np.sin(angle), 0.0])
    joint = np.array([0.0, 0.0, 0.01])  # body0's origin, on the hinge axis
    cam_pos, cam_mat, fovy = CHASER_CAMERA
    size = env.render_size
    dirs = pixel_rays(cam_mat, fovy, size)
    t = ray_capsule(cam_pos, dirs, joint, joint + 0.1 * axis, 0.01)
    points = cam_pos + t[..., None] * dirs
    # Pixels well inside link0, away from the root cylinder (r = 11 mm) and link1's end cap.
    link0 = np.isfinite(ray_capsule(cam_pos, dirs, joint + 0.025 * axis, joint + 0.085 * axis, 0.007))
    assert link0.sum() >= 10

    previous = (points - joint) @ rotation_z(-env.dt * omega).T + joint
    u_prev, v_prev = project(previous, cam_pos, cam_mat, fovy, size)
    u, v = pixel_centres(size)
    np.testing.assert_allclose(flow[0][link0], (u_prev - u)[link0], atol=TOLERANCE_PX)
    np.testing.assert_allclose(flow[1][link0], (v_prev - v)[link0], atol=TOLERANCE_PX)
    assert np.abs(flow[:, link0]).max() > 0.5  # the rotation is visible, not a trivially small field
    # Away from the whole (straight) arm, nothing moves.
    near_arm = np.isfinite(ray_capsule(cam_pos, dirs, joint, joint + 0.21 * axis, 0.01 + 2 * 0.6 / focal(fovy, size)))
    assert np.all(flow[:, ~near_arm] == 0.0)
    env.close()


def test_first_frame_and_partial_reset_zero_only_the_reset_instance():
    env = make_env("chaser2d", num_envs=3, seed=1, gt_flow=True)
    td = env.reset()
    assert torch.all(td[keys.FLOW_GT] == 0)
    td = step(env, td, 3)
    before = td[keys.FLOW_GT].clone()
    assert all(before[i].abs().max() > 0.1 for i in range(3))  # the ball and the arm move in every instance
    td[keys.RESET] = torch.tensor([[False], [True], [False]])
    after = env.reset(td)[keys.FLOW_GT]
    assert torch.all(after[1] == 0)
    torch.testing.assert_close(after[[0, 2]], before[[0, 2]], rtol=0, atol=0)
    env.close()


@pytest.mark.parametrize("task", sorted(TASKS))
def test_check_env_specs_with_gt_flow(task):
    env = make_env(task, num_envs=2, seed=0, gt_flow=True, frame_gap=2)
    check_env_specs(env, seed=0)
    channels = 2 * len(env.CAMERAS)
    assert env.observation_spec[keys.FLOW_GT].shape == (2, channels, 84, 84)
    assert env.observation_spec[keys.FLOW_GT].dtype == torch.float32
    rollout = env.rollout(4)
    assert rollout["next", keys.FLOW_GT].shape == (2, 4, channels, 84, 84)
    assert rollout["next", keys.FLOW_GT][:, 1:].abs().amax() > 0.1  # the ball moves in every task
    env.close()


def test_env_flow_equals_flow_of_its_stored_states():
    """Plain steps: the env's flow (poses mj_step left) ~ the stored-state flow (poses from mj_forward)."""
    env = make_env("chaser2d", num_envs=2, seed=3, gt_flow=True, frame_gap=2)
    size = mujoco.mj_stateSize(env.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)

    def states():
        out = np.empty((2, size))
        for i, data in enumerate(env.physics):
            mujoco.mj_getState(env.model, data, out[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        return out

    td = env.reset()
    history, flows = [states()], [td[keys.FLOW_GT].numpy()]
    generator = torch.Generator().manual_seed(0)
    for _ in range(4):
        td[keys.ACTION] = torch.rand(2, 2, generator=generator) * 2 - 1
        td = env.step(td)["next"]
        history.append(states())
        flows.append(td[keys.FLOW_GT].numpy())
    for n in (2, 3, 4):
        recomputed = ground_truth_flow(env, history[n], history[n - 2])
        assert recomputed.shape == flows[n].shape
        assert np.abs(flows[n]).max() > 0.5
        # RK4 leaves the drawn poses micrometres from mj_forward's: < 1e-3 px, and rarely one edge pixel flips.
        close = np.abs(recomputed - flows[n]) < 2e-3
        assert close.mean() > 0.999, f"step {n}: {np.count_nonzero(~close)} pixels differ"
    env.close()


def test_render_quality_does_not_change_the_flow():
    """The "paper" preset multisamples its RGB; segmentation mode does not, so the flow is identical."""
    flows = []
    for quality in ("fast", "paper"):
        env = make_env("chaser2d", seed=4, gt_flow=True, render_quality=quality)
        flows.append(step(env, env.reset(), 2)[keys.FLOW_GT])
        env.close()
    assert flows[0].abs().max() > 0.1
    torch.testing.assert_close(flows[0], flows[1], rtol=0, atol=0)


# ------------------------------------------------------------------------------------ two views + moving camera

TWO_VIEW_XML = """
<mujoco>
  <option gravity="0 0 0"/>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1"/>
    <camera name="top" pos="0 0 1.6" xyaxes="1 0 0 0 1 0" fovy="50"/>
    <camera name="side" pos="0 -1.5 0.3" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <body name="ball" pos="0 0 0.3">
      <joint name="bx" type="slide" axis="1 0 0"/>
      <joint name="by" type="slide" axis="0 1 0"/>
      <joint name="bz" type="slide" axis="0 0 1"/>
      <geom name="ball" type="sphere" size="0.08"/>
    </body>
    <body name="rig" pos="0.2 0.1 1.1">
      <joint name="rig_x" type="slide" axis="1 0 0"/>
      <joint name="rig_yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="0.01 0.01 0.01"/>
      <camera name="rig" xyaxes="0 -1 0 1 0 0" fovy="60"/>
    </body>
  </worldbody>
</mujoco>"""
CAMERA_DEFS = {"top": ([0, 0, 1.6], [1, 0, 0], [0, 1, 0], 50.0),
               "side": ([0, -1.5, 0.3], [1, 0, 0], [0, 0, 1], 40.0),
               "rig": ([0.2, 0.1, 1.1], [0, -1, 0], [1, 0, 0], 60.0)}


def two_view_state(model, ball, rig_x, rig_yaw):
    data = mujoco.MjData(model)
    data.qpos[:] = [*ball, rig_x, rig_yaw]
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return state


def camera_pose(name, rig_x, rig_yaw):
    pos, x_axis, y_axis, fovy = CAMERA_DEFS[name]
    pos, mat = np.array(pos, float), axes_to_matrix(x_axis, y_axis)
    if name == "rig":  # the rig body slides along x and turns about its own z
        pos = pos + [rig_x, 0.0, 0.0]
        mat = rotation_z(rig_yaw) @ mat
    return pos, mat, fovy


def expected_scene_flow(name, size, ball_t, ball_tm, rig_t, rig_tm):
    """Casts every pixel at t into the floor + ball scene, moves ball points with the ball, projects at t - gap."""
    pos_t, mat_t, fovy = camera_pose(name, *rig_t)
    pos_tm, mat_tm, _ = camera_pose(name, *rig_tm)
    dirs = pixel_rays(mat_t, fovy, size)
    centre = np.array([0.0, 0.0, 0.3]) + ball_t
    t_ball, t_floor = ray_sphere(pos_t, dirs, centre, 0.08), ray_plane_z0(pos_t, dirs)
    on_ball = np.isfinite(t_ball)
    t = np.where(on_ball, t_ball, t_floor)
    points = pos_t + t[..., None] * dirs - np.where(on_ball[..., None], np.asarray(ball_t) - ball_tm, 0.0)
    u_prev, v_prev = project(points, pos_tm, mat_tm, fovy, size)
    u, v = pixel_centres(size)
    # Reliable pixels: clearly on the ball, or clearly off it (within 2 px of the silhouette is left out).
    f = focal(fovy, size)
    margin = 2 * np.linalg.norm(centre - pos_t) / f
    inside = np.isfinite(ray_sphere(pos_t, dirs, centre, 0.08 - margin))
    outside = np.isnan(ray_sphere(pos_t, dirs, centre, 0.08 + margin)) & np.isfinite(t_floor)
    return np.stack([u_prev - u, v_prev - v]), inside, outside


def test_two_views_and_a_moving_camera_from_stored_states():
    """Top, side and a sliding + turning rig camera see one ball move in 3-D; each view matches its projection."""
    model = mujoco.MjModel.from_xml_string(TWO_VIEW_XML)
    ball_tm, ball_t = np.array([0.02, -0.03, 0.0]), np.array([0.06, -0.01, 0.05])
    rig_tm, rig_t = (0.0, 0.0), (0.03, 0.05)
    size = 96
    flow = ground_truth_flow(model, two_view_state(model, ball_t, *rig_t), two_view_state(model, ball_tm, *rig_tm),
                             cameras=("top", "side", "rig"), size=size)
    assert flow.shape == (6, size, size) and flow.dtype == np.float32
    for k, name in enumerate(("top", "side", "rig")):
        expected, inside, outside = expected_scene_flow(name, size, ball_t, ball_tm, rig_t, rig_tm)
        assert inside.sum() > 20 and outside.sum() > 1000
        got = flow[2 * k:2 * k + 2]
        np.testing.assert_allclose(got[:, inside], expected[:, inside], atol=TOLERANCE_PX, err_msg=name)
        np.testing.assert_allclose(got[:, outside], expected[:, outside], atol=TOLERANCE_PX, err_msg=name)
        if name != "rig":  # static floor under a fixed camera
            assert np.all(got[:, outside] == 0.0)
        else:
            assert np.linalg.norm(got[:, outside], axis=0).mean() > 1.0  # the floor moves with the camera
    # Views agree on the one motion: the ball's x shift moves it right in both fixed views.
    assert flow[0][expected_scene_flow("top", size, ball_t, ball_tm, rig_t, rig_tm)[1]].mean() < -1
    assert flow[2][expected_scene_flow("side", size, ball_t, ball_tm, rig_t, rig_tm)[1]].mean() < -1


def test_stored_state_batches_match_single_pairs():
    model = mujoco.MjModel.from_xml_string(TWO_VIEW_XML)
    s0, s1, s2 = (two_view_state(model, [0.01 * i, 0.0, 0.02 * i], 0.01 * i, 0.0) for i in range(3))
    batch = ground_truth_flow(model, np.stack([s1, s2]), np.stack([s0, s1]), cameras=("top",), size=48)
    assert batch.shape == (2, 2, 48, 48)
    np.testing.assert_array_equal(batch[1], ground_truth_flow(model, s2, s1, cameras=("top",), size=48))
    assert np.all(ground_truth_flow(model, s1, s1, cameras=("top",), size=48) == 0.0)


# ----------------------------------------------------------------------------------------------- pure maths and errors


def test_backward_flow_of_a_hand_built_pixel():
    """One pixel, one body translated by 0.1 m along world x, camera 1 m above: dx = -f * 0.1 / 1."""
    camera = PinholeCamera(focal=50.0, height=2, width=2)

    def poses(body_x):
        return Poses(np.array([[[body_x, 0.0, 0.0]]]), np.eye(3)[None, None], np.array([[[0.0, 0.0, 1.0]]]),
                     np.eye(3)[None, None])

    bodies = np.array([[[[0, -1], [0, 0]]]])
    depth = np.ones((1, 1, 2, 2))
    flow = backward_flow([camera], bodies, depth, poses(0.1), poses(0.0))
    assert flow.shape == (1, 2, 2, 2)
    np.testing.assert_allclose(flow[0, 0], [[-5.0, 0.0], [-5.0, -5.0]])
    np.testing.assert_allclose(flow[0, 1], 0.0)


def test_bad_inputs_raise_clear_errors():
    model = mujoco.MjModel.from_xml_string(TWO_VIEW_XML)
    state = two_view_state(model, [0, 0, 0], 0, 0)
    with pytest.raises(ValueError, match="needs cameras="):
        ground_truth_flow(model, state, state)
    with pytest.raises(ValueError, match=r"mjSTATE_FULLPHYSICS arrays.*got \(3,\)"):
        ground_truth_flow(model, state[:3], state[:3], cameras=("top",))
    ortho = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><camera name="o" projection="orthographic" fovy="1"/></worldbody></mujoco>')
    with pytest.raises(ValueError, match="orthographic"):
        PinholeCamera.from_model(ortho, "o", 84, 84)
    renderer = MujocoRenderer(model, 64, RENDER_QUALITY["fast"])
    with pytest.raises(ValueError, match="renderer draws 64x64 but flow was asked at 84x84"):
        GroundTruthFlow(model, ("top",), 84, 1, 1, renderer)
    camera = PinholeCamera(focal=10.0, height=4, width=4)
    poses = Poses(np.zeros((1, 3)), np.eye(3)[None], np.zeros((1, 3)), np.eye(3)[None])
    with pytest.raises(ValueError, match=r"must both be \[\*B, 1, H, W\]"):
        backward_flow([camera], np.zeros((1, 4, 4), int), np.ones((1, 4, 3)), poses, poses)
    with pytest.raises(ValueError, match="build the PinholeCameras at the render size"):
        backward_flow([camera], np.zeros((1, 8, 8), int), np.ones((1, 8, 8)), poses, poses)
