"""Catcher2d physics, respawns and reward and the code's quirks (docs/fidelity.md ENV1-3, ENV10), by hand."""

import math

import numpy as np
import pytest
import torch

from flowrl import keys
from flowrl.envs import make_env

from _stats import assert_uniform, reset_draws  # tests/envs/_stats.py

TASK = "catcher2d"
HEADING = (1.0833 * math.pi, 1.9167 * math.pi)
"""195 to 345 degrees: always downwards."""


def headings(velocities):
    return np.arctan2(velocities[:, 1], velocities[:, 0]) % (2 * math.pi)


# ---------------------------------------------------------------------------------------------- reset
def test_reset_draws_follow_the_spec(make):
    """x ~ U(0.05, 0.2), y = 0.25, heading U(195 deg, 345 deg), speed exactly v."""
    env = make(TASK, num_envs=200, seed=0)
    qpos, qvel = reset_draws(env, resets=2)  # 400 draws
    assert_uniform(qpos[:, 2], 0.05, 0.2)
    assert (qpos[:, 3] == 0.25).all()
    np.testing.assert_allclose(np.linalg.norm(qvel[:, 2:4], axis=1), 1.0, rtol=0, atol=1e-12)
    assert_uniform(headings(qvel[:, 2:4]), *HEADING)
    for joint in (0, 1):
        assert_uniform(qpos[:, joint], -0.1, 0.1)
        assert_uniform(qvel[:, joint], -0.005, 0.005)


# ---------------------------------------------------------------------------------------------- walls
# (x after the step, x-velocity, flipped?): walls at x = 0.028 and x = 0.207.
X_WALL_CASES = [(0.027, -1.0, True), (0.029, -1.0, False), (0.208, 1.0, True), (0.206, 1.0, False)]
# (y after the step, y-velocity): beyond Chaser's 0.205, but Catcher never reflects in y.
Y_CASES = [(-0.215, -1.0), (0.215, 1.0)]


def test_reflection_only_at_the_two_x_walls(make, arm2d):
    env = make(TASK, num_envs=len(X_WALL_CASES) + len(Y_CASES), seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    starts, velocities = [], []
    for x_after, vx, _ in X_WALL_CASES:
        starts.append(np.array([x_after - vx * arm2d.ENV_DT, 0.1])), velocities.append(np.array([vx, 0.0]))
    for y_after, vy in Y_CASES:
        starts.append(np.array([0.1, y_after - vy * arm2d.ENV_DT])), velocities.append(np.array([0.0, vy]))
    for i, (start, velocity) in enumerate(zip(starts, velocities)):
        probe.place(i, arm=(3.0, 0.0), ball=start, ball_velocity=velocity)  # fingertip far left, x < 0
    out = arm2d.step(env, td, np.zeros((env.num_envs, 2)))
    assert not out[keys.SCORE].any()
    for i, (start, velocity) in enumerate(zip(starts, velocities)):
        np.testing.assert_allclose(probe.ball_qpos(i), start + velocity * arm2d.ENV_DT, atol=1e-12)
        expected = velocity.copy()
        if i < len(X_WALL_CASES) and X_WALL_CASES[i][2]:
            expected[0] *= -1
        np.testing.assert_allclose(probe.ball_qvel(i), expected, atol=0)


# ---------------------------------------------------------------------------------------------- respawn
def test_ball_leaving_below_respawns_at_the_top_with_fresh_velocity(make, arm2d):
    """y < -0.25 after the step: x ~ U(0.035, 0.185) (not the reset range, ENV10), y = 0.25, new velocity."""
    n = 300
    env = make(TASK, num_envs=n, seed=3, target_velocity_delta=0.3)
    td = env.reset()
    probe = arm2d.Probe(env)
    for i in range(n):
        probe.place(i, arm=(3.0, 0.0), ball=(0.1, -0.245), ball_velocity=(0.0, -1.0))
    out = arm2d.step(env, td, np.zeros((n, 2)))
    ball = np.stack([probe.ball_qpos(i) for i in range(n)])
    velocity = np.stack([probe.ball_qvel(i) for i in range(n)])
    assert (ball[:, 1] == 0.25).all()
    assert_uniform(ball[:, 0], 0.035, 0.185)
    assert ball[:, 0].min() < 0.05  # below the reset range: the respawn range is the one in use
    assert_uniform(headings(velocity), *HEADING)
    assert_uniform(np.linalg.norm(velocity, axis=1), 0.7, 1.3)
    assert not out[keys.SCORE].any()
    # docs/fidelity.md ENV2: no mj_forward after the respawn, so the body still sits where the step left the old ball.
    stale = np.stack([probe.ball_xpos(i) for i in range(n)])
    np.testing.assert_allclose(stale, np.tile([0.1, -0.265, 0.02], (n, 1)), atol=1e-12)
    # The observation's object position is the physical (new) one.
    np.testing.assert_allclose(out[keys.OBJECT_POSITION].numpy(), ball, atol=1e-6)

    fixed = make(TASK, num_envs=1, seed=3, forward_after_respawn=True)
    td = fixed.reset()
    probe = arm2d.Probe(fixed)
    probe.place(0, arm=(3.0, 0.0), ball=(0.1, -0.245), ball_velocity=(0.0, -1.0))
    arm2d.step(fixed, td, [[0.0, 0.0]])
    np.testing.assert_allclose(probe.ball_xpos(0), [*probe.ball_qpos(0), 0.02], atol=1e-12)
    assert probe.ball_qpos(0)[1] == 0.25


# ---------------------------------------------------------------------------------------------- reward
def test_catch_radius_is_the_planar_equivalent_of_0_011(make, arm2d):
    """A catch (score 1, +2, respawn) iff the pre-step 3-D distance < 0.011: planar < 4.58 mm (ENV3)."""
    radius = arm2d.effective_radius(0.011)
    assert radius == pytest.approx(0.0045826, abs=1e-7)
    offsets = [radius - 1e-4, radius + 1e-4, 0.0, 0.05]
    targets = [(0.12, 0.05), (0.08, -0.15), (0.18, 0.0), (0.1, 0.1)]
    env = make(TASK, num_envs=len(offsets), seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    starts = []
    for i, (target, offset) in enumerate(zip(targets, offsets)):
        arm = arm2d.angles_for_fingertip(*target)
        starts.append(probe.place_ball_near_fingertip(i, arm, offset, angle=0.5 + i))
        np.testing.assert_allclose(probe.fingertip(i)[:2], target, atol=1e-12)
    out = arm2d.step(env, td, np.zeros((len(offsets), 2)))
    for i, offset in enumerate(offsets):
        caught = offset < radius
        expected = 0.25 * arm2d.shaping(arm2d.distance_3d(offset)) + (2.0 if caught else 0.0)
        assert out[keys.SCORE][i, 0].item() == float(caught)
        assert out[keys.REWARD][i, 0].item() == pytest.approx(expected, rel=1e-6)
        if caught:
            assert probe.ball_qpos(i)[1] == 0.25
            assert 0.035 <= probe.ball_qpos(i)[0] <= 0.185
            assert np.linalg.norm(probe.ball_qvel(i)) == pytest.approx(1.0, abs=1e-12)
        else:  # the ball was at rest and stays put
            np.testing.assert_allclose(probe.ball_qpos(i), starts[i], atol=1e-12)


def test_reward_is_a_quarter_of_shaping_minus_raw_control_cost_plus_two_per_catch(make, arm2d):
    cases = [  # (fingertip target, planar offset, action)
        ((0.12, 0.05), 0.05, (0.4, 0.2)),
        ((0.15, -0.1), 0.002, (1.5, 0.0)),    # a catch with an out-of-range action, penalised unclipped
        ((0.06, 0.12), 0.0046, (-1.2, -1.5)),  # just outside the catch radius
        ((0.2, 0.0), 0.32, (0.0, 0.0)),       # 3-D distance > 0.309: no shaping
    ]
    env = make(TASK, num_envs=len(cases), seed=0)
    td = env.reset()
    probe = arm2d.Probe(env)
    for i, (target, offset, _) in enumerate(cases):
        arm = arm2d.angles_for_fingertip(*target)
        angle = math.atan2(target[1], target[0]) + math.pi  # towards the base: stays in the arena
        probe.place_ball_near_fingertip(i, arm, offset, angle=angle)
    out = arm2d.step(env, td, [a for _, _, a in cases])
    for i, (_, offset, action) in enumerate(cases):
        d = arm2d.distance_3d(offset)
        catch = 2.0 if d < 0.011 else 0.0
        expected = 0.25 * (arm2d.shaping(d) - 0.1 * (action[0] ** 2 + action[1] ** 2)) + catch
        assert out[keys.REWARD][i, 0].item() == pytest.approx(expected, rel=1e-6, abs=1e-7)
        assert out[keys.SCORE][i, 0].item() == catch / 2
    assert out[keys.REWARD][3, 0].item() == 0.0


@pytest.mark.parametrize("after_step", [False, True])
def test_catch_decided_before_or_after_the_physics_step(make, arm2d, after_step):
    """A ball 2 cm away flying at the fingertip at 1 m/s reaches it during the step."""
    env = make(TASK, num_envs=1, seed=0, reward_after_step=after_step)
    td = env.reset()
    probe = arm2d.Probe(env)
    direction = np.array([math.cos(2.5), math.sin(2.5)])
    arm = arm2d.angles_for_fingertip(0.15, -0.05)
    start = probe.place_ball_near_fingertip(0, arm, 0.02, angle=2.5, ball_velocity=-direction)
    out = arm2d.step(env, td, [[0.0, 0.0]])
    d = arm2d.distance_3d(0.0 if after_step else 0.02)
    caught = d < 0.011
    assert caught == after_step
    assert out[keys.SCORE][0, 0].item() == float(caught)
    assert out[keys.REWARD][0, 0].item() == pytest.approx(0.25 * arm2d.shaping(d) + 2.0 * caught, rel=1e-6)
    if caught:
        assert probe.ball_qpos(0)[1] == 0.25
    else:
        np.testing.assert_allclose(probe.ball_qpos(0), start - direction * arm2d.ENV_DT, atol=1e-12)


@pytest.mark.parametrize("forward_after_respawn", [False, True])
def test_stale_ball_after_a_catch(make, arm2d, forward_after_respawn):
    """docs/fidelity.md ENV2: after a catch the frame and the next pre-step distance still see the caught ball.

    A resting ball right over a resting fingertip is caught; without mj_forward the renderer still draws
    it there and the next step catches it a second time (+2, score 1). With ``forward_after_respawn`` the
    frame shows no ball (the new one is at y = 0.25, just above the image) and there is no second catch.
    """
    env = make(TASK, num_envs=1, seed=0, forward_after_respawn=forward_after_respawn)
    td = env.reset()
    probe = arm2d.Probe(env)
    arm = arm2d.angles_for_fingertip(0.1, -0.08)
    ball = probe.place_ball_near_fingertip(0, arm, 0.0)
    first = arm2d.step(env, td, [[0.0, 0.0]])
    assert first[keys.SCORE][0, 0].item() == 1.0 and probe.ball_qpos(0)[1] == 0.25
    mask = arm2d.ball_mask(arm2d.frame_of(first, 0))
    if forward_after_respawn:
        assert not mask.any()
        np.testing.assert_allclose(probe.ball_xpos(0)[:2], probe.ball_qpos(0), atol=1e-12)
    else:
        np.testing.assert_allclose(probe.ball_xpos(0)[:2], ball, atol=1e-12)
        u, v = arm2d.pinhole_projection(np.array([*ball, 0.02]))
        np.testing.assert_allclose(arm2d.centroid(mask), (u, v), atol=1.0)
    # The next pre-step distance: 1 cm (the stale ball over the fingertip) or the distance to the new ball.
    d = float(np.linalg.norm(probe.fingertip(0) - probe.ball_xpos(0)))
    assert (d > 0.2) if forward_after_respawn else d == pytest.approx(0.01, abs=1e-12)
    second = arm2d.step(env, first, [[0.0, 0.0]])
    assert second[keys.SCORE][0, 0].item() == (0.0 if forward_after_respawn else 1.0)
    expected = 0.25 * arm2d.shaping(d) + (0.0 if forward_after_respawn else 2.0)
    assert second[keys.REWARD][0, 0].item() == pytest.approx(expected, rel=1e-6, abs=1e-7)


# ---------------------------------------------------------------------------------------------- rollout
@pytest.fixture(scope="module")
def scripted_rollout(arm2d):
    """A full episode of 4 envs at 0.3 m/s under the tracking script, recording the pre-step geometry."""
    env = make_env(TASK, num_envs=4, seed=1, target_velocity=0.3)
    yield arm2d.scripted_episode(env)
    env.close()


def test_score_counts_catches_from_the_pre_step_distance(scripted_rollout, arm2d):
    caught = scripted_rollout["planar"] < arm2d.effective_radius(0.011)
    np.testing.assert_array_equal(scripted_rollout["score"], caught.astype(np.float32))
    assert (scripted_rollout["score"].sum(0) >= 3).all()  # the script catches several balls per episode
    # Every catch respawns the ball at the top.
    np.testing.assert_allclose(scripted_rollout["ball"][caught][:, 1], 0.25)


def test_every_reward_of_the_rollout_matches_the_formula(scripted_rollout, arm2d):
    planar, action = scripted_rollout["planar"], scripted_rollout["action"]
    shaping = np.vectorize(lambda p: arm2d.shaping(arm2d.distance_3d(p)))(planar)
    expected = 0.25 * (shaping - 0.1 * (action ** 2).sum(-1)) + 2.0 * (planar < arm2d.effective_radius(0.011))
    np.testing.assert_allclose(scripted_rollout["reward"], expected, rtol=1e-6, atol=1e-6)


def test_ball_stays_between_the_walls(scripted_rollout):
    x = scripted_rollout["ball"][..., 0]
    # Reflection is checked once per step: the overshoot past a wall is at most v * dt = 6 mm.
    assert x.min() >= 0.028 - 0.006 and x.max() <= 0.207 + 0.006
    assert (scripted_rollout["ball"][..., 1] >= -0.25).all()  # a ball below -0.25 was respawned at once
    np.testing.assert_allclose(scripted_rollout["observed_ball"], scripted_rollout["ball"], atol=1e-6)


def test_no_movement_ignores_the_action(make, arm2d):
    """The same instances replayed under large random actions and under zeros give the same episode."""
    env = make(TASK, num_envs=2, seed=4, no_movement=True)
    probe = arm2d.Probe(env)
    actions = np.random.default_rng(1).uniform(-3, 3, size=(10, 2, 2))
    runs = []
    for scale in (1.0, 0.0):
        env.set_seed(4)
        td = env.reset()
        assert all((probe.arm_qvel(i) == 0).all() for i in range(2))
        outs = []
        for action in actions:
            td = arm2d.step(env, td, scale * action)
            assert all((d.ctrl == 0).all() for d in env.physics)
            outs.append(td.select(keys.PIXELS, keys.STATE, keys.REWARD, keys.SCORE).clone())
        runs.append(outs)
    for pushed, still in zip(*runs):
        for key in (keys.PIXELS, keys.STATE, keys.REWARD, keys.SCORE):
            assert torch.equal(pushed[key], still[key])
