"""KeepUp3d against hand computation: reset draws, bounce detection and apex correction, drop, pad motion."""

import mujoco
import numpy as np
import pytest

from flowrl import keys
from flowrl.envs.keepup3d import KeepUp3dEnv, KeepUp3dHighPenaltyEnv, roll_pitch

from _fetch_tools import BALL_ORIGIN, G, H, ball_dofs, grip_site, step  # tests/envs/_fetch_tools.py


@pytest.fixture(scope="module")
def env():
    env = KeepUp3dEnv(num_envs=1, seed=0)
    yield env
    env.close()


def drop_ball_at(env, planar_offset):
    """Resets, then puts the falling ball (z = 1.5, vz = -2.943) at ``planar_offset`` from the pad centre."""
    env.reset()
    data = env.physics[0]
    target = env.grip_position(0)[:2] + np.asarray(planar_offset)
    data.qpos[ball_dofs(env)[0][:2]] = target - BALL_ORIGIN[:2]
    data.qvel[ball_dofs(env)[1][:2]] = 0.0
    mujoco.mj_forward(env.model, data)


def planar_shaping(grip, ball):
    """Linear tolerance of the planar distance, bounds (0, 0.02), margin 0.5, by hand."""
    d = np.linalg.norm(np.asarray(grip[:2], float) - np.asarray(ball[:2], float))
    return 1.0 if d <= 0.02 else max(0.0, 1 - (d - 0.02) / 0.5)


def test_reset_draws_follow_the_spec_order_and_keep_the_setup_fall_speed():
    env = KeepUp3dEnv(num_envs=3, seed=11)
    td = env.reset()
    for i in range(3):
        rng = np.random.default_rng(11 + i)
        heading, radius = rng.uniform(0, 6.283), rng.uniform(0.06, 0.09)
        dx = radius * np.cos(heading) + rng.uniform(-0.11, 0.11)
        dy = radius * np.sin(heading) + rng.uniform(-0.11, 0.11)
        np.testing.assert_allclose(td[keys.OBJECT_POSITION][i].numpy(), [1.48 + dx, 0.75 + dy, 1.5], atol=1e-6)
        speed = radius / 0.11
        # z: 150 Euler substeps of free fall during the setup, never overwritten (docs/fidelity.md ENV4): -g h 150.
        np.testing.assert_allclose(td[keys.OBJECT_VELOCITY][i].numpy(),
                                   [-speed * np.cos(heading), -speed * np.sin(heading), -G * H * 150], atol=1e-6)
    env.close()


def test_a_bounce_is_counted_once_and_its_apex_is_corrected_to_1_2_m(env):
    drop_ball_at(env, (0.0, 0.0))
    heights, velocities, scores = [1.5], [], []
    for _ in range(22):
        td = step(env, np.zeros(4))
        heights.append(td[keys.OBJECT_POSITION][0, 2].item())
        velocities.append(td[keys.OBJECT_VELOCITY][0, 2].item())
        scores.append(td[keys.SCORE].item())
        assert not td[keys.TERMINATED].item()
    z = np.array(heights)
    # The bounce is decided before the step from the last height: the first step above 0.8 after being below.
    expected = [float(t >= 2 and z[t - 2] < 0.8 < z[t - 1]) for t in range(1, len(z))]
    assert scores == expected and sum(scores) == 1
    bounce = scores.index(1.0)  # 0-based step index; z[bounce] is the pre-step height
    assert np.any(z[:bounce] < 0.7)  # the ball came down to the pad (at 0.665) first
    # Corrected upward speed sqrt(2 g (1.2 - h)), then one step of Euler gravity (15 g h) in free flight.
    corrected = 4.429446918 * np.sqrt(1.2 - z[bounce])
    assert velocities[bounce] == pytest.approx(corrected - 15 * G * H, abs=1e-5)
    # Apex 1.2 m less semi-implicit Euler's g h t / 2 = v0 h / 2 (2.8 mm for v0 = sqrt(2 g 0.4)), less up to
    # g (0.015 s)^2 / 2 = 1.1 mm for sampling every 0.03 s.
    v0 = np.sqrt(2 * G * 0.4)
    assert 1.2 - v0 * H / 2 - 1.1e-3 - 5e-4 < z[bounce:].max() < 1.2 - v0 * H / 2 + 5e-4
    rising = np.diff(z[bounce:]) > 0
    assert rising[0] and not rising[-1]  # the apex is inside the window


def test_rewards_before_a_drop_are_planar_shaping_and_the_drop_step_gives_minus_one(env):
    drop_ball_at(env, (0.3, 0.0))  # misses the 15 cm pad
    td = None
    for t in range(1, 12):
        td = step(env, np.zeros(4))
        z = td[keys.OBJECT_POSITION][0, 2].item()
        if z < 0.4:
            break
        assert not td[keys.TERMINATED].item() and td[keys.SCORE].item() == 0.0
        shaping = planar_shaping(td[keys.STATE][0, :2], td[keys.OBJECT_POSITION][0, :2])
        assert td[keys.REWARD].item() == pytest.approx(0.2 * shaping, abs=1e-5)
    # From 1.5 m at -2.943 m/s: 1.1 = 2.943 t + g t^2 / 2 gives t = 0.261 s, inside step 9 (0.24-0.27 s).
    assert t == 9
    assert td[keys.TERMINATED].item() and td[keys.DONE].item()
    assert td[keys.REWARD].item() == -1.0


def test_pad_follows_xy_increments_and_is_held_at_0_665(env):
    env.reset()
    start = env.grip_position(0)
    track = [start]
    for _ in range(10):
        step(env, [1.0, 0.0, 0.0, 0.0])
        track.append(env.grip_position(0))
    track = np.array(track)
    dx = np.diff(track[:, 0])
    # 1.5 cm ahead each step; in T = 0.03 s = 1.5 tau the critically damped weld closes at least
    # 1 - 2.5 e^-1.5 = 44 % of the gap (from rest), never all of it.
    assert np.all(dx > 0.015 * (1 - 2.5 * np.exp(-1.5)) * 0.95) and np.all(dx < 0.015)
    assert np.abs(track[:, 1] - start[1]).max() < 1e-3
    # The setup leaves the pad at z = 0.735; the z-hold takes it to 0.665 (each step closes > 44 % again).
    assert start[2] == pytest.approx(0.735, abs=2e-3) and track[-1, 2] == pytest.approx(0.665, abs=5e-4)


@pytest.mark.parametrize("axis", [0, 1])
def test_tilt_stops_past_0_3_rad(env, axis):
    env.reset()
    action = np.zeros(4)
    action[2 + axis] = 1.0
    tilts = []
    for _ in range(32):
        step(env, action)
        tilts.append(roll_pitch(env.physics[0].site_xmat[grip_site(env)]))
    tilts = np.array(tilts)
    # Each step pushes a quaternion component by 0.015, a 0.03 rad target ahead of the pad; the weld
    # closes part of it (less about y, where the wrist sags under gravity). Past 0.3 the push is zeroed, so
    # the tilt overshoots by at most one step and then only sags back slowly.
    assert np.all(np.diff(tilts[:18, axis]) > 0.25 * 0.03)
    assert 0.3 < tilts[:, axis].max() < 0.3 + 0.03
    assert np.all(np.abs(np.diff(tilts[-5:, axis])) < 2e-3) and tilts[-1, axis] > 0.29
    assert np.abs(tilts[:, 1 - axis]).max() < 0.05


def test_roll_pitch_match_rotations_about_x_and_y():
    a, b = 0.2, -0.25
    about_x = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    about_y = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    assert roll_pitch(about_x.ravel()) == pytest.approx((a, 0.0))
    assert roll_pitch(about_y.ravel()) == pytest.approx((0.0, b))


def test_high_penalty_variant_differs_only_by_0_025_times_the_squared_clipped_action():
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, size=(6, 1, 4))
    rewards = []
    for cls in (KeepUp3dEnv, KeepUp3dHighPenaltyEnv):
        env = cls(num_envs=1, seed=3)
        env.reset()
        rewards.append([step(env, a)[keys.REWARD].item() for a in actions])
        env.close()
    expected = -0.025 * np.sum(np.clip(actions[:, 0], -1, 1) ** 2, axis=-1)
    np.testing.assert_allclose(np.subtract(*rewards[::-1]), expected, atol=1e-5)


def test_no_movement_holds_the_pad_but_still_corrects_the_energy():
    env = KeepUp3dEnv(num_envs=1, seed=0, no_movement=True)
    drop_ball_at(env, (0.0, 0.0))
    start = env.grip_position(0)
    data = env.physics[0]
    data.qpos[ball_dofs(env)[0][2]], data.qvel[ball_dofs(env)[1][2]] = 0.78 - 1.0, 1.0  # rising, 2 cm below 0.8
    mujoco.mj_forward(env.model, data)
    first, second = step(env, np.ones(4)), step(env, np.ones(4))
    assert first[keys.SCORE].item() == 0.0 and second[keys.SCORE].item() == 1.0
    height = first[keys.OBJECT_POSITION][0, 2].item()
    # One free-flight step: z += v T - g h^2 (1 + ... + 15); the next step resets v to sqrt(2 g (1.2 - z)).
    assert height == pytest.approx(0.78 + 1.0 * 0.03 - G * H ** 2 * 120, abs=1e-6)
    corrected = 4.429446918 * np.sqrt(1.2 - height)
    assert second[keys.OBJECT_VELOCITY][0, 2].item() == pytest.approx(corrected - 15 * G * H, abs=1e-5)
    assert np.linalg.norm(env.grip_position(0) - start) < 2e-3  # no motion, no z-hold: the pad stays at 0.735
    env.close()
