"""Hopper, Swimmer and Walker from pixels: models, rewards, terminations, camera, frame gap, TorchRL plumbing.

Expectations come from the authors' scenes and gym v2 (global-coordinate geometry, gym's rewards and health tests, reset
noise), from gymnasium's own copies of gym's v2 models (an independent conversion to local coordinates),
and from physics read before/after a step; never from the env's own constants.
"""

import math
import os

import gymnasium
import mujoco
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs import check_env_specs

from flowrl import keys
from flowrl.envs import TASKS
from flowrl.envs.hopper import HopperEnv
from flowrl.envs.swimmer import SwimmerEnv
from flowrl.envs.walker import WalkerEnv

ENVS = {"hopper": HopperEnv, "swimmer": SwimmerEnv, "walker": WalkerEnv}
NAMES = sorted(ENVS)
SPEC = {
    # dt = timestep x frame_skip 4; reward = dx/dt + alive - ctrl * sum(a^2); U(+-noise) reset.
    "hopper": dict(dt=0.008, alive=1.0, ctrl=1e-3, gear=200.0, nu=3, vector=11, noise=0.005, paper_gap=1,
                   gymnasium_xml="hopper.xml"),
    "walker": dict(dt=0.008, alive=1.0, ctrl=1e-3, gear=100.0, nu=6, vector=17, noise=0.005, paper_gap=4,
                   gymnasium_xml="walker2d.xml"),
    "swimmer": dict(dt=0.04, alive=0.0, ctrl=1e-4, gear=150.0, nu=2, vector=8, noise=0.1, paper_gap=1,
                    gymnasium_xml="swimmer.xml"),
}
FOVY_DEG, SIZE = 45.0, 84


@pytest.fixture(scope="module")
def shared():
    """One env of 2 instances per task (with ``pixels_prev``), reused across tests: a GL context costs ~1 s.

    A test that uses one re-seeds or resets it first and leaves nothing else changed.
    """
    envs = {name: cls(num_envs=2, seed=0, prev_pixels=True) for name, cls in ENVS.items()}
    yield envs
    for env in envs.values():
        env.close()


@pytest.fixture
def make():
    """``make(name, **kwargs)`` builds a task env and closes it after the test."""
    built = []

    def _make(name, **kwargs):
        env = ENVS[name](**kwargs)
        built.append(env)
        return env

    yield _make
    for env in built:
        env.close()


def step(env, td, actions):
    td[keys.ACTION] = torch.as_tensor(np.asarray(actions), dtype=torch.float32).reshape(env.action_spec.shape)
    return env.step(td)["next"]


def periodic_action(k: int, dt: float, nu: int, frequency: float = 1.5, phase: float = 0.5) -> np.ndarray:
    """A fixed gait: joint j gets sin(2 pi f t + j * phase) at env step k."""
    return np.sin(2 * np.pi * frequency * k * dt + phase * np.arange(nu))


def robot_mask(frame: np.ndarray) -> np.ndarray:
    """Pixels of the sandy robot colour (0.8, 0.6, 0.4): red above green and well above blue.

    The sky is blue above red, the DeepMind grid floor is dark with blue above red and the swimmer's
    floor is grey (red ~ blue), so only the robot's sandy geoms pass.
    """
    r, g, b = (frame[..., c].astype(int) for c in range(3))
    return (r > b + 40) & (r > g)


def frame_of(td, i: int = 0) -> np.ndarray:
    return td[keys.PIXELS][i].permute(1, 2, 0).numpy()


def capsule_ends(model, data, geom: str) -> set:
    """The world end points of a capsule's axis, rounded to 1e-9 m (order-free)."""
    g = model.geom(geom).id
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g, 1]
    return {tuple(np.round(data.geom_xpos[g] + s * axis, 9) + 0.0) for s in (-1, 1)}


# ---------------------------------------------------------------------------------------------- models
LEG = {  # the authors' XMLs in global coordinates at qpos0: joint anchor z, capsule ends, radius, friction
    "thigh": (1.05, {(0, 0, 1.05), (0, 0, 0.6)}, 0.05, 0.9),
    "leg": (0.6, {(0, 0, 0.6), (0, 0, 0.1)}, 0.04, 0.9),
}
FEET = {"hopper": {"foot": ({(-0.13, 0, 0.1), (0.26, 0, 0.1)}, 2.0)},
        "walker": {"foot": ({(0, 0, 0.1), (0.2, 0, 0.1)}, 0.9), "foot_left": ({(0, 0, 0.1), (0.2, 0, 0.1)}, 1.9)}}


@pytest.mark.parametrize("name", ["hopper", "walker"])
def test_local_model_compiles_to_the_spec_global_coordinates(name):
    m = mujoco.MjModel.from_xml_path(str(ENVS[name]._xml_path()))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert capsule_ends(m, d, "torso_geom") == {(0, 0, 1.45), (0, 0, 1.05)}
    assert np.allclose(d.xanchor[m.joint("rooty").id], [0, 0, 1.25])
    sides = ["", "_left"] if name == "walker" else [""]
    for side in sides:
        for part, (joint_z, ends, radius, friction) in LEG.items():
            assert np.allclose(d.xanchor[m.joint(f"{part}{side}_joint").id], [0, 0, joint_z], atol=1e-12)
            assert capsule_ends(m, d, f"{part}{side}_geom") == ends
            assert m.geom(f"{part}{side}_geom").size[0] == pytest.approx(radius)
            assert m.geom(f"{part}{side}_geom").friction[0] == pytest.approx(friction)
    for foot, (ends, friction) in FEET[name].items():
        assert np.allclose(d.xanchor[m.joint(f"{foot}_joint").id], [0, 0, 0.1], atol=1e-12)
        assert capsule_ends(m, d, f"{foot}_geom") == ends
        assert m.geom(f"{foot}_geom").size[0] == pytest.approx(0.06)
        assert m.geom(f"{foot}_geom").friction[0] == pytest.approx(friction)
    for joint in ("thigh_joint", "leg_joint"):
        assert np.degrees(m.joint(joint).range) == pytest.approx([-150, 0])
    assert np.degrees(m.joint("foot_joint").range) == pytest.approx([-45, 45])
    assert np.allclose(d.cam_xpos[m.camera("track").id], [0, -3, 1])
    assert np.allclose(d.light_xpos[m.light("light").id], [0, 0, 2])
    assert np.allclose(m.actuator_gear[:, 0], SPEC[name]["gear"])
    assert m.opt.timestep == 0.002 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


def test_scene_style_is_the_deepmind_control_suite():
    """Headlight (0.4, 0.8, 0.1), znear 0.01 (Hopper 0.02), shadowsize 2048, `grid` floor."""
    for cls, znear in ((HopperEnv, 0.02), (WalkerEnv, 0.01), (SwimmerEnv, 0.01)):
        m = mujoco.MjModel.from_xml_path(str(cls._xml_path()))
        assert np.allclose(m.vis.headlight.ambient, 0.4) and np.allclose(m.vis.headlight.diffuse, 0.8)
        assert np.allclose(m.vis.headlight.specular, 0.1) and m.vis.quality.shadowsize == 2048
        assert m.vis.map.znear == pytest.approx(znear)
        assert sum(m.tex_type == mujoco.mjtTexture.mjTEXTURE_SKYBOX) == 1  # docs/fidelity.md ENV18: one sky only
    for cls in (HopperEnv, WalkerEnv):
        m = mujoco.MjModel.from_xml_path(str(cls._xml_path()))
        assert m.geom("ground").matid == m.material("grid").id
        assert np.allclose(m.geom("ground").pos, [58, 0, 0]) and np.allclose(m.geom("ground").size[:2], [140, 0.8])


@pytest.mark.parametrize("name", NAMES)
def test_dynamics_match_gymnasium_copies_of_the_gym_v2_models(shared, name):
    """gymnasium ships gym's v2 models converted to local coordinates: same masses, same trajectories."""
    ours = shared[name].model
    path = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets", SPEC[name]["gymnasium_xml"])
    ref = mujoco.MjModel.from_xml_path(path)
    np.testing.assert_allclose(ours.body_mass, ref.body_mass, atol=1e-12)
    np.testing.assert_allclose(ours.body_inertia, ref.body_inertia, atol=1e-12)
    np.testing.assert_allclose(ours.dof_armature, ref.dof_armature)
    np.testing.assert_allclose(ours.dof_damping, ref.dof_damping)
    a, b = mujoco.MjData(ours), mujoco.MjData(ref)
    start = ours.qpos0 + np.random.default_rng(0).uniform(-0.005, 0.005, ours.nq)
    a.qpos[:], b.qpos[:] = start, start
    for k in range(600):  # 1.2 s (hopper, walker) or 6 s (swimmer) with contacts and joint limits
        a.ctrl[:] = b.ctrl[:] = periodic_action(k, ours.opt.timestep, ours.nu, frequency=2.0)
        mujoco.mj_step(ours, a)
        mujoco.mj_step(ref, b)
    np.testing.assert_allclose(a.qpos, b.qpos, atol=1e-6)
    assert abs(a.qpos[0] - start[0]) > 0.05  # it did move


# ---------------------------------------------------------------------------------------------- reward
@pytest.mark.parametrize("name", NAMES)
def test_reward_is_forward_velocity_plus_alive_minus_raw_control_cost(shared, name):
    spec = SPEC[name]
    env = shared[name]
    env.set_seed(3)
    td = env.reset()
    rng = np.random.default_rng(1)
    for _ in range(5):
        actions = rng.uniform(-1.5, 1.5, size=(2, spec["nu"])).astype(np.float32)  # beyond ctrlrange on purpose
        x_before = [d.qpos[0] for d in env.physics]
        td = step(env, td, actions)
        for i, data in enumerate(env.physics):
            raw = actions[i].astype(np.float64)
            expected = (data.qpos[0] - x_before[i]) / spec["dt"] + spec["alive"] - spec["ctrl"] * np.sum(raw ** 2)
            assert float(td[keys.REWARD][i]) == pytest.approx(expected, rel=1e-5, abs=1e-5)
            assert float(td[keys.SCORE][i]) == float(td[keys.REWARD][i])
            # MuJoCo, not the env, clamps the torque: force = gear * clip(a, -1, 1).
            dofs = env.model.jnt_dofadr[env.model.actuator_trnid[:, 0]]
            np.testing.assert_allclose(data.qfrc_actuator[dofs], spec["gear"] * np.clip(raw, -1, 1), rtol=1e-6)


# ---------------------------------------------------------------------------------------------- termination
HOPPER_STATES = [  # (qpos index or qvel index, value, healthy), from gym Hopper-v2's done test
    ("qpos", 1, 0.71, True), ("qpos", 1, 0.69, False),
    ("qpos", 2, 0.19, True), ("qpos", 2, -0.21, False),
    ("qvel", 3, 99.0, True), ("qvel", 3, -101.0, False), ("qpos", 4, np.nan, False),
    ("qpos", 0, 500.0, True), ("qpos", 1, 500.0, True),  # s[0], s[1] (x, height) are not range-checked
]
WALKER_STATES = [("qpos", 1, 0.81, True), ("qpos", 1, 0.79, False), ("qpos", 1, 1.99, True),
                 ("qpos", 1, 2.01, False), ("qpos", 2, 0.99, True), ("qpos", 2, -1.01, False),
                 ("qvel", 3, 1e3, True)]


@pytest.mark.parametrize("name, field, index, value, healthy",
                         [("hopper", *s) for s in HOPPER_STATES] + [("walker", *s) for s in WALKER_STATES])
def test_health_test_on_scripted_states(shared, name, field, index, value, healthy):
    env = shared[name]
    data = env.physics[0]
    data.qpos[:], data.qvel[:] = env.model.qpos0, 0.0
    getattr(data, field)[index] = value
    assert env.is_healthy(0) is healthy


@pytest.mark.parametrize("name, pose", [("hopper", {1: 0.5}), ("hopper", {2: 0.4}),
                                        ("walker", {1: 0.6}), ("walker", {2: -1.3})])
def test_unhealthy_pose_terminates_on_that_step(shared, name, pose):
    env = shared[name]
    td = env.reset()
    data = env.physics[1]
    for index, value in pose.items():
        data.qpos[index] = value
    mujoco.mj_forward(env.model, data)
    x_before = data.qpos[0]
    td = step(env, td, np.zeros((2, SPEC[name]["nu"])))
    assert td[keys.TERMINATED].squeeze(-1).tolist() == [False, True]
    assert td[keys.DONE].squeeze(-1).tolist() == [False, True] and not td[keys.TRUNCATED].any()
    # The terminal step is still rewarded as usual, alive bonus included (gym's step returns it with done).
    expected = (data.qpos[0] - x_before) / SPEC[name]["dt"] + 1.0
    assert float(td[keys.REWARD][1]) == pytest.approx(expected, rel=1e-5)


def test_swimmer_never_terminates_and_truncates_at_1000_steps(make):
    env = make("swimmer", seed=0, render_size=8)  # small images: only the step count matters here
    td = env.rollout(1002, break_when_any_done=False)
    assert not td["next", keys.TERMINATED].any()
    assert td["next", keys.TRUNCATED].squeeze(-1).nonzero().tolist() == [[0, 999]]
    assert torch.equal(td["next", keys.DONE], td["next", keys.TRUNCATED])


# ---------------------------------------------------------------------------------------------- friction fix
def hopper_com_displacement(env, steps: int = 250) -> float:
    """COM x displacement of instance 0 after ``steps`` env steps (2 s) of the fixed gait, from rest."""
    td = env.reset()
    data, torso = env.physics[0], env.model.body("torso").id
    data.qvel[:] = 0.0  # start at rest: without friction the horizontal COM then has nothing to move it
    mujoco.mj_forward(env.model, data)
    start = data.subtree_com[torso, 0]
    for k in range(steps):
        td = step(env, td, periodic_action(k, 0.008, 3))
    mujoco.mj_forward(env.model, data)
    return float(data.subtree_com[torso, 0] - start)


def test_hopper_floor_has_friction_by_default_and_the_authors_frictionless_floor_on_request(make):
    fixed, original = (make("hopper", seed=0, render_size=8, frictionless_floor=flag) for flag in (False, True))
    assert fixed.model.geom("ground").condim == 3 and original.model.geom("ground").condim == 1
    assert abs(hopper_com_displacement(fixed)) > 0.1  # ~3 m
    assert abs(hopper_com_displacement(original)) < 0.01  # 3 mm in 6 s: no grip to push with
    assert make("hopper", seed=0).model.geom("ground").condim == 3  # the flag does not leak into other envs


# ---------------------------------------------------------------------------------------------- camera
@pytest.mark.parametrize("name, shift", [("hopper", (25.0, 0.0)), ("walker", (-12.0, 0.0)),
                                         ("swimmer", (7.0, -3.0))])
def test_tracking_camera_draws_the_robot_at_the_same_place_wherever_it_is(shared, name, shift):
    env = shared[name]
    frame = frame_of(env.reset())
    data = env.physics[0]
    data.qpos[: len(shift)] += shift  # rootx (and the swimmer's slider2 in the image plane)
    mujoco.mj_forward(env.model, data)
    moved = np.empty_like(frame)
    env._renderer.render(data, "track", moved)
    assert robot_mask(frame).sum() > 50
    assert np.array_equal(robot_mask(moved), robot_mask(frame))


def test_tracking_camera_keeps_the_hopping_torso_near_the_centre_column(shared):
    """Pinhole projection (fovy 45 deg, the camera 3 m behind, looking +y): while the hopper travels metres,
    its torso stays within a few pixels of the centre column, and lies on the robot in the rendered image."""
    env = shared["hopper"]
    env.set_seed(0)
    td = env.reset()
    data, torso = env.physics[0], env.model.body("torso").id
    focal = (SIZE / 2) / math.tan(math.radians(FOVY_DEG) / 2)
    seen = []
    for k in range(251):
        if k in (0, 250):
            cam = data.cam_xpos[0]
            depth = data.xpos[torso, 1] - cam[1]
            col = SIZE / 2 + focal * (data.xpos[torso, 0] - cam[0]) / depth
            row = SIZE / 2 - focal * (data.xpos[torso, 2] - cam[2]) / depth
            mask = robot_mask(frame_of(td))
            c, r = int(col), int(row)
            assert mask[r - 1:r + 2, c - 1:c + 2].any()
            assert abs(col - SIZE / 2) < 15  # torso within 0.45 m of the centre of mass
            assert abs(np.nonzero(mask)[1].mean() + 0.5 - SIZE / 2) < 3
            seen.append(data.xpos[torso, 0])
        td = step(env, td, np.tile(periodic_action(k, 0.008, 3), (2, 1)))
    assert abs(seen[1] - seen[0]) > 1.0  # a fixed camera would have moved it > 33 px


# ---------------------------------------------------------------------------------------------- observations
@pytest.mark.parametrize("name", NAMES)
def test_frame_gap_defaults_to_the_released_code_and_paper_is_selectable(shared, make, name):
    assert make(name, seed=0).frame_gap == 3  # history of 4 frames
    assert make(name, seed=0, frame_gap="paper").frame_gap == SPEC[name]["paper_gap"]
    assert make(name, seed=0, frame_gap=2).frame_gap == 2
    with pytest.raises(ValueError, match="frame_gap must be a positive integer, None or 'paper', got 'papers'"):
        make(name, frame_gap="papers")
    env = shared[name]
    env.set_seed(0)
    assert env.frame_gap == 3
    td = env.rollout(7, break_when_any_done=False)
    frames = torch.cat([td[keys.PIXELS][:, :1], td["next", keys.PIXELS]], dim=1)[0]  # reset frame, then 7 steps
    prev = torch.cat([td[keys.PIXELS_PREV][:, :1], td["next", keys.PIXELS_PREV]], dim=1)[0]
    for t in range(8):
        assert torch.equal(prev[t], frames[max(t - 3, 0)])
    assert not torch.equal(frames[7], frames[4])


@pytest.mark.parametrize("name", NAMES)
def test_state_is_the_dummy_zero_by_default_and_gym_vector_on_request(shared, make, name):
    dummy = shared[name].reset()
    assert torch.equal(dummy[keys.STATE], torch.zeros(2, 1))
    env = make(name, num_envs=2, seed=0, vector_output=True, render_size=8)
    td = env.reset()
    for _ in range(3):
        td = step(env, td, np.full((2, SPEC[name]["nu"]), 0.7))
    for i, data in enumerate(env.physics):
        if name == "swimmer":
            expected = np.concatenate([data.qpos[2:], data.qvel])
        else:
            expected = np.concatenate([data.qpos[1:], np.clip(data.qvel, -10, 10)])
        assert expected.shape == (SPEC[name]["vector"],)
        np.testing.assert_allclose(td[keys.STATE][i].numpy(), expected, rtol=1e-6, atol=1e-6)
    assert env.observation_spec[keys.STATE].shape == (2, SPEC[name]["vector"])


@pytest.mark.parametrize("name", NAMES)
def test_reset_draws_gym_noise_from_the_instance_generator(shared, name):
    env = shared[name]
    env.set_seed(5)
    env.reset()
    noise = SPEC[name]["noise"]
    for i, data in enumerate(env.physics):
        rng = np.random.default_rng(5 + i)
        np.testing.assert_array_equal(data.qpos, env.model.qpos0 + rng.uniform(-noise, noise, env.model.nq))
        np.testing.assert_array_equal(data.qvel, rng.uniform(-noise, noise, env.model.nv))


@pytest.mark.parametrize("name", NAMES)
def test_the_robot_is_drawn_in_the_middle_of_the_image(shared, name):
    frame = frame_of(shared[name].reset())
    rows, cols = np.nonzero(robot_mask(frame))
    assert abs(cols.mean() + 0.5 - SIZE / 2) < 3 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 10


# ---------------------------------------------------------------------------------------------- TorchRL plumbing
@pytest.mark.parametrize("name", NAMES)
def test_check_env_specs(shared, make, name):
    check_env_specs(shared[name], seed=0)
    check_env_specs(make(name, num_envs=3, seed=0, vector_output=True, frame_gap="paper", render_size=8), seed=0)


def run(env, steps: int, seed: int, env_seed: int):
    """Re-seeds ``env`` with ``env_seed`` and steps it under uniform actions in [-1.2, 1.2] drawn from ``seed``."""
    env.set_seed(env_seed)
    g = torch.Generator().manual_seed(seed)
    actions = torch.rand(steps, *env.action_spec.shape, generator=g) * 2.4 - 1.2
    td, out = env.reset(), []
    for a in actions:
        td[keys.ACTION] = a
        td = env.step(td)["next"]
        out.append(td.select(keys.PIXELS, keys.REWARD, keys.TERMINATED).clone())
    return torch.stack(out)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_rollout_different_seed_differs_and_instance_i_is_seed_plus_i(shared, make, name):
    env = shared[name]
    a, b, c = (run(env, 20, seed=3, env_seed=s) for s in (7, 7, 8))
    for key in (keys.PIXELS, keys.REWARD, keys.TERMINATED):
        assert torch.equal(a[key], b[key])
    assert not torch.equal(a[keys.PIXELS], c[keys.PIXELS])
    # Instance 1 of the batch seeded 7 is a single env seeded 8 under the same actions.
    g = torch.Generator().manual_seed(3)
    actions = torch.rand(20, 2, SPEC[name]["nu"], generator=g) * 2.4 - 1.2
    env = make(name, num_envs=1, seed=8)
    td = env.reset()
    for t, action in enumerate(actions[:, 1:2]):
        td[keys.ACTION] = action
        td = env.step(td)["next"]
        assert torch.equal(td[keys.PIXELS][0], a[keys.PIXELS][t, 1])
        assert torch.equal(td[keys.REWARD][0], a[keys.REWARD][t, 1])


@pytest.mark.parametrize("name", NAMES)
def test_partial_reset_only_resets_masked_instances(shared, name):
    env = shared[name]
    env.set_seed(0)
    td = env.reset()
    for k in range(5):
        td = step(env, td, np.tile(periodic_action(k, 0.01, SPEC[name]["nu"]), (2, 1)))
    before, qpos = td.clone(), [d.qpos.copy() for d in env.physics]
    after = env.reset(td.clone().set(keys.RESET, torch.tensor([[False], [True]])))
    for i in (0,):
        assert torch.equal(after[keys.PIXELS][i], before[keys.PIXELS][i])
        assert np.array_equal(env.physics[i].qpos, qpos[i]) and env._steps[i] == 5
    assert env._steps[1] == 0 and not np.array_equal(env.physics[1].qpos, qpos[1])
    assert torch.equal(after[keys.PIXELS_PREV][1], after[keys.PIXELS][1])


@pytest.mark.parametrize("name", NAMES)
def test_gymnasium_adapter_serves_the_task(monkeypatch, name):
    import flowrl.envs.gymnasium_adapter as adapter

    monkeypatch.setitem(TASKS, name, ENVS[name])  # a no-op once the lead registers the task
    env = adapter.FlowrlGymnasiumEnv(name, seed=0)
    check_env(env, skip_render_check=True)
    assert env.metadata["render_fps"] == round(1 / SPEC[name]["dt"])
    env.close()
