"""Chaser2d physics, reset distributions and reward as the authors' code has them (paper §4.2), by hand."""

import math

import numpy as np
import pytest
import torch

from flowrl import keys
from flowrl.envs import make_env

from _stats import assert_uniform, reset_draws  # tests/envs/_stats.py

TASK = "chaser2d"


# ---------------------------------------------------------------------------------------------- geometry
def test_fingertip_and_ball_positions_follow_the_joints(make, arm2d):
    env = make(TASK, num_envs=1, seed=0)
    env.reset()
    probe = arm2d.Probe(env)
    probe.place(0, arm=(0.0, 0.0), ball=(0.05, -0.12))
    np.testing.assert_allclose(probe.fingertip(0), [0.21, 0.0, 0.01], atol=1e-12)
    np.testing.assert_allclose(probe.ball_xpos(0), [0.05, -0.12, 0.02], atol=1e-12)
    for arm in [(0.7, -1.3), (-2.9, 2.5), (3.0, 0.4)]:
        probe.place(0, arm=arm, ball=(0.0, 0.0))
        np.testing.assert_allclose(probe.fingertip(0)[:2], arm2d.fingertip_from_angles(*arm), atol=1e-12)
        assert probe.fingertip(0)[2] == pytest.approx(0.01, abs=1e-12)


# ---------------------------------------------------------------------------------------------- reset
def test_reset_draws_follow_the_spec(make):
    """The code's reset: disk of radius 0.2, heading U[0, 2pi), speed exactly v, arm noise U(+-0.1), U(+-0.005)."""
    env = make(TASK, num_envs=200, seed=0)
    qpos, qvel = reset_draws(env, resets=2)  # 400 draws
    ball, velocity = qpos[:, 2:4], qvel[:, 2:4]

    np.testing.assert_allclose(np.linalg.norm(velocity, axis=1), 1.0, rtol=0, atol=1e-12)
    assert_uniform(np.arctan2(velocity[:, 1], velocity[:, 0]) % (2 * np.pi), 0.0, 2 * np.pi)

    radius = np.linalg.norm(ball, axis=1)
    assert radius.max() <= 0.2
    assert_uniform(radius ** 2 / 0.04, 0.0, 1.0)  # uniform on a disk: P(r <= s) = s^2 / 0.2^2
    assert_uniform(np.arctan2(ball[:, 1], ball[:, 0]), -np.pi, np.pi)

    for joint in (0, 1):
        assert_uniform(qpos[:, joint], -0.1, 0.1)
        assert_uniform(qvel[:, joint], -0.005, 0.005)


def test_speed_jitter_is_uniform_on_v_plus_minus_delta(make):
    env = make(TASK, num_envs=200, seed=1, target_velocity=1.0, target_velocity_delta=0.4)
    env.reset()
    speeds = np.array([np.linalg.norm(d.qvel[2:4]) for d in env.physics])
    assert_uniform(speeds, 0.6, 1.4)


# ---------------------------------------------------------------------------------------------- walls
# (axis, sign, position after the step relative to 0.205, flipped?)
REFLECTION_CASES = [(axis, sign, off, off > 0) for axis in (0, 1) for sign in (1, -1) for off in (1e-3, -1e-3)]


def test_reflection_flips_the_velocity_sign_past_0_205(make, arm2d):
    """The code's step: |q| > 0.205 after the step negates that velocity; the position is not mirrored."""
    env = make(TASK, num_envs=len(REFLECTION_CASES) + 1, seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    starts, velocities = [], []
    for i, (axis, sign, off, _) in enumerate(REFLECTION_CASES):
        start, velocity = np.array([0.05, 0.05]), np.zeros(2)
        start[axis] = sign * (0.205 + off - 1.0 * arm2d.ENV_DT)  # 1 m/s outwards: 2 cm per step
        velocity[axis] = sign * 1.0
        starts.append(start), velocities.append(velocity)
    # A corner: both coordinates cross in the same step, both flip.
    starts.append(np.array([0.19, -0.19])), velocities.append(np.array([1.0, -1.0]))
    for i, (start, velocity) in enumerate(zip(starts, velocities)):
        probe.place(i, arm=(2.0, 0.0), ball=start, ball_velocity=velocity)
    arm2d.step(env, td, np.zeros((env.num_envs, 2)))

    for i, (axis, sign, off, flipped) in enumerate(REFLECTION_CASES):
        expected_velocity = velocities[i].copy()
        if flipped:
            expected_velocity[axis] *= -1
        np.testing.assert_allclose(probe.ball_qvel(i), expected_velocity, atol=0)
        np.testing.assert_allclose(probe.ball_qpos(i), starts[i] + velocities[i] * arm2d.ENV_DT, atol=1e-12)
    np.testing.assert_allclose(probe.ball_qvel(len(REFLECTION_CASES)), [-1.0, 1.0], atol=0)


# ---------------------------------------------------------------------------------------------- reward
def test_bonus_radius_is_the_planar_equivalent_of_0_02(make, arm2d):
    """Score 1 and reward +1 iff the pre-step 3-D distance < 0.02, i.e. planar < sqrt(0.02^2 - 0.01^2)."""
    radius = arm2d.effective_radius(0.02)
    assert radius == pytest.approx(0.017320508, abs=1e-9)
    offsets = [radius - 1e-4, radius + 1e-4, 0.0, radius - 1e-4]
    arms = [(0.4, -0.9), (2.0, 1.2), (-2.5, 0.5), (1.0, -2.0)]
    env = make(TASK, num_envs=4, seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    for i, (arm, offset) in enumerate(zip(arms, offsets)):
        probe.place_ball_near_fingertip(i, arm, offset, angle=1.0 + i)
    out = arm2d.step(env, td, np.zeros((4, 2)))
    for i, offset in enumerate(offsets):
        inside = offset < radius
        expected = arm2d.shaping(arm2d.distance_3d(offset)) + (1.0 if inside else 0.0)
        assert out[keys.SCORE][i, 0].item() == float(inside)
        assert out[keys.REWARD][i, 0].item() == pytest.approx(expected, rel=1e-6)


def test_reward_is_shaping_minus_raw_control_cost_plus_bonus(make, arm2d):
    """Pre-step distance (docs/fidelity.md ENV1), -0.1 * sum(a^2) of the raw action (ENV6); MuJoCo clamps the torque."""
    cases = [  # (arm, planar offset, action)
        ((0.4, -0.9), 0.1, (0.3, -0.7)),
        ((2.0, 1.2), 0.25, (1.5, 0.0)),     # outside [-1, 1]: penalised unclipped
        ((-1.0, 0.3), 0.01, (-2.0, 1.5)),   # on target, both components out of range
        ((0.0, 0.0), 0.35, (0.0, 0.2)),     # 3-D distance > 0.309: no shaping at all
    ]
    env = make(TASK, num_envs=len(cases), seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    for i, (arm, offset, _) in enumerate(cases):
        # Offset the ball from the fingertip towards the arm base, which keeps it inside the arena.
        angle = math.atan2(*arm2d.fingertip_from_angles(*arm)[::-1]) + math.pi
        probe.place_ball_near_fingertip(i, arm, offset, angle=angle)
    out = arm2d.step(env, td, [a for _, _, a in cases])
    for i, (_, offset, action) in enumerate(cases):
        d = arm2d.distance_3d(offset)
        expected = arm2d.shaping(d) - 0.1 * (action[0] ** 2 + action[1] ** 2) + (1.0 if d < 0.02 else 0.0)
        assert out[keys.REWARD][i, 0].item() == pytest.approx(expected, rel=1e-6, abs=1e-7)
        # MuJoCo receives the raw ctrl, clamps it to [-1, 1] and applies gear 200 to the joints.
        np.testing.assert_allclose(env.physics[i].ctrl, action)
        np.testing.assert_allclose(env.physics[i].actuator_force, np.clip(action, -1, 1))
        np.testing.assert_allclose(env.physics[i].qfrc_actuator[probe.v[:2]], 200 * np.clip(action, -1, 1))
    assert arm2d.shaping(arm2d.distance_3d(0.35)) == 0.0
    assert out[keys.REWARD][3, 0].item() == pytest.approx(-0.1 * 0.2 ** 2, rel=1e-6)


@pytest.mark.parametrize("after_step", [False, True])
def test_reward_distance_before_or_after_the_physics_step(make, arm2d, after_step):
    """A ball 3 cm away flying at the fingertip at 1 m/s is 1 cm away after the step (2 cm per step)."""
    env = make(TASK, num_envs=1, seed=0, reward_after_step=after_step)
    td = env.reset()
    probe = arm2d.Probe(env)
    direction = np.array([math.cos(2.0), math.sin(2.0)])
    start = probe.place_ball_near_fingertip(0, (0.5, -1.0), 0.03, angle=2.0, ball_velocity=-direction)
    tip = probe.fingertip(0)
    out = arm2d.step(env, td, [[0.0, 0.0]])
    # Zero torque on a resting arm keeps it still; the ball moves in a straight line.
    np.testing.assert_allclose(probe.fingertip(0), tip, atol=1e-12)
    np.testing.assert_allclose(probe.ball_xpos(0)[:2], start - direction * arm2d.ENV_DT, atol=1e-12)
    planar = 0.01 if after_step else 0.03
    d = arm2d.distance_3d(planar)
    bonus = 1.0 if d < 0.02 else 0.0
    assert bonus == (1.0 if after_step else 0.0)
    assert out[keys.SCORE][0, 0].item() == bonus
    assert out[keys.REWARD][0, 0].item() == pytest.approx(arm2d.shaping(d) + bonus, rel=1e-6)


# ---------------------------------------------------------------------------------------------- rollout
@pytest.fixture(scope="module")
def scripted_rollout(arm2d):
    """A full episode of 4 envs under the tracking script; records what the env saw before each step."""
    env = make_env(TASK, num_envs=4, seed=1)
    yield arm2d.scripted_episode(env)
    env.close()


def test_score_counts_steps_with_the_pre_step_distance_inside_the_radius(scripted_rollout, arm2d):
    on_target = scripted_rollout["planar"] < arm2d.effective_radius(0.02)
    np.testing.assert_array_equal(scripted_rollout["score"], on_target.astype(np.float32))
    totals = scripted_rollout["score"].sum(0)
    # The script makes a non-trivial count: some steps on target, most not.
    assert (totals > 0).all() and (totals < 200).all()


def test_every_reward_of_the_rollout_matches_the_formula(scripted_rollout, arm2d):
    planar, action = scripted_rollout["planar"], scripted_rollout["action"]
    expected = np.vectorize(lambda p: arm2d.shaping(arm2d.distance_3d(p)))(planar)
    expected += -0.1 * (action ** 2).sum(-1) + (planar < arm2d.effective_radius(0.02))
    np.testing.assert_allclose(scripted_rollout["reward"], expected, rtol=1e-6, atol=1e-6)


def test_ball_never_escapes_the_arena(scripted_rollout):
    # The flip is checked once per step, so the ball overshoots 0.205 by at most v * dt = 2 cm (docs/fidelity.md ENV9).
    assert np.abs(scripted_rollout["ball"]).max() <= 0.205 + 0.02
    assert np.abs(scripted_rollout["ball"]).max() > 0.205  # it did reach the walls


# ---------------------------------------------------------------------------------------------- episode
def test_truncation_250_steps_after_each_instances_own_reset(make):
    """Instance 1 is reset by hand after 100 steps; each truncates exactly 250 steps after its reset."""
    env = make(TASK, num_envs=2, seed=0)
    td = env.reset()
    truncated = []
    for t in range(1, 351):
        td[keys.ACTION] = torch.zeros(2, 2)
        out = env.step(td)["next"]
        assert not out[keys.TERMINATED].any()
        assert torch.equal(out[keys.DONE], out[keys.TRUNCATED])
        truncated.append(out[keys.TRUNCATED][:, 0].clone())
        mask = out[keys.DONE].clone()
        mask[1, 0] |= t == 100
        td = env.reset(out.clone().set(keys.RESET, mask)) if mask.any() else out
    steps = torch.stack(truncated).nonzero()
    assert steps.tolist() == [[249, 0], [349, 1]]  # step 250 for instance 0, step 100 + 250 for instance 1


def test_no_movement_zero_torque_random_pose_whatever_the_action(make, arm2d):
    """The code's no_movement: zero torque every step, arm angles U(+-3.14), arm velocities 0; the ball moves."""
    many = make(TASK, num_envs=200, seed=2, no_movement=True)
    many.reset()
    probe = arm2d.Probe(many)
    angles = np.stack([probe.arm_qpos(i) for i in range(200)])
    assert all((probe.arm_qvel(i) == 0).all() for i in range(200))
    assert_uniform(angles[:, 0], -3.14, 3.14)
    assert_uniform(angles[:, 1], -3.14, 3.14)
    np.testing.assert_allclose([np.linalg.norm(probe.ball_qvel(i)) for i in range(200)], 1.0, atol=1e-12)

    # The same instances replayed: once under large random actions, once under zeros.
    env = make(TASK, num_envs=2, seed=5, no_movement=True)
    probe = arm2d.Probe(env)
    actions = np.random.default_rng(0).uniform(-3, 3, size=(10, 2, 2))
    runs = []
    for scale in (1.0, 0.0):
        env.set_seed(5)
        td = env.reset()
        planar = [probe.planar_distance(i) for i in range(2)]
        outs = []
        for action in actions:
            td = arm2d.step(env, td, scale * action)
            assert all((d.ctrl == 0).all() for d in env.physics)
            outs.append(td.select(keys.PIXELS, keys.STATE, keys.REWARD, keys.SCORE).clone())
        runs.append(outs)
        # No control penalty on the first step although the action was large.
        expected = [arm2d.shaping(arm2d.distance_3d(p)) + (p < arm2d.effective_radius(0.02)) for p in planar]
        np.testing.assert_allclose(outs[0][keys.REWARD][:, 0].numpy(), expected, rtol=1e-6)
    for pushed, still in zip(*runs):
        for key in (keys.PIXELS, keys.STATE, keys.REWARD, keys.SCORE):
            assert torch.equal(pushed[key], still[key])


def test_state_vector_layout(make, arm2d):
    """The code's vector: [cos q0, cos q1, sin q0, sin q1, dq0, dq1, fingertip x, fingertip y]; no ball in it."""
    env = make(TASK, num_envs=1, seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    arm, arm_velocity = (0.8, -1.1), (0.0, 0.0)
    probe.place(0, arm=arm, ball=(-0.1, 0.1), arm_velocity=arm_velocity, ball_velocity=(0.5, 0.0))
    out = arm2d.step(env, td, [[0.0, 0.0]])
    tip = arm2d.fingertip_from_angles(*arm)
    expected = [math.cos(arm[0]), math.cos(arm[1]), math.sin(arm[0]), math.sin(arm[1]), 0.0, 0.0, *tip]
    np.testing.assert_allclose(out[keys.STATE][0].numpy(), expected, atol=1e-6)
    # Moving only the ball changes nothing in the state.
    probe.place(0, arm=arm, ball=(0.15, -0.05), ball_velocity=(0.0, -0.7))
    again = arm2d.step(env, out, [[0.0, 0.0]])
    np.testing.assert_allclose(again[keys.STATE][0].numpy(), expected, atol=1e-6)
