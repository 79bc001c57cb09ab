"""Chaser2d with Multi-Texture: seeded background draws and what the frames show (docs/fidelity.md ENV7, ENV8)."""

import numpy as np
import pytest
import torch
from scipy import stats

from flowrl import keys

TASK = "chaser2d_multitexture"
PAIRS = np.array([  # (rgb1, rgb2) of background k: 255 * the authors' float colours, truncated
    [(124, 155, 195), (72, 64, 83)],
    [(132, 75, 47), (36, 42, 245)],
    [(20, 188, 112), (244, 48, 6)],
    [(40, 224, 69), (52, 178, 198)],
], dtype=float)
EXPECTED_MEANS = PAIRS.mean(axis=1)
"""A one-texel checkerboard averages to the mean of its two colours; rendered, that is about
(98, 110, 139), (84, 59, 146), (132, 118, 59), (46, 201, 134) in MuJoCo 4.0.1."""
MEAN_TOLERANCE = 8.0
"""Per channel. The patch below spans about 14 checker cells per side, so an unbalanced row or column of
cells moves its mean by at most (largest colour gap 224 / 2) / 14 = 8; any two backgrounds differ by at
least 51 in some channel, so this cannot confuse them."""
PATCH = (slice(4, 38), slice(4, 38))
"""Rows/columns of the top-left quadrant inside the walls (the walls' inner edge is ~3 px from the border):
with the arm along +x and the ball placed at (0.1, -0.1) nothing but the sky is drawn there."""


BALL_TOLERANCE = MEAN_TOLERANCE + 3.0
"""For frames where the ball may cross the patch: it covers at most ~12 of the patch's 1156 pixels,
which moves the mean by at most 12 * 255 / 1156 = 2.7."""


def sky_mean(frame: np.ndarray) -> np.ndarray:
    """Mean colour of the top-left patch; the reset arm (angles within +-0.2 rad of +x) never reaches it."""
    return frame[PATCH].reshape(-1, 3).astype(float).mean(0)


def clear_view(env, arm2d, td, i_all):
    """Arm along +x, resting ball at (0.1, -0.1); one zero-action step renders that scene."""
    probe = arm2d.Probe(env)
    for i in i_all:
        probe.place(i, arm=(0.0, 0.0), ball=(0.1, -0.1))
    return arm2d.step(env, td, np.zeros((env.num_envs, 2)))


def test_background_draws_are_seeded_uniform_and_cover_all_four(make):
    """docs/fidelity.md ENV7 fix: k comes from the env's seeded generator, one draw per reset."""
    sequences = []
    for seed in (11, 11, 12):
        env = make(TASK, num_envs=8, seed=seed, render_size=16)
        draws = []
        for _ in range(20):
            env.reset()
            draws.append(env.background.copy())
        sequences.append(np.array(draws))
    same_a, same_b, other = sequences
    np.testing.assert_array_equal(same_a, same_b)
    assert (same_a != other).mean() > 0.5  # independent uniform draws differ 3/4 of the time
    counts = np.bincount(same_a.ravel(), minlength=4)
    assert (counts > 0).all() and len(counts) == 4
    assert stats.chisquare(counts).pvalue > 1e-3  # 160 draws, uniform over {0, 1, 2, 3}


@pytest.fixture
def batch_with_all_backgrounds(make):
    """4 instances whose first backgrounds are 4 different pairs, not in instance order.

    The first seed (searched in a fixed order) with that property makes the env render instance i while
    another instance's bitmap was uploaded last, which is what the texture swap must get right.
    """
    env = make(TASK, num_envs=4, seed=0)
    for seed in range(200):
        env.set_seed(seed)
        td = env.reset()
        if sorted(env.background) == [0, 1, 2, 3] and list(env.background) != [0, 1, 2, 3]:
            return env, td
    raise AssertionError("no seed in range(200) draws four different backgrounds")


def test_each_instance_shows_its_own_background(batch_with_all_backgrounds, arm2d):
    env, td = batch_with_all_backgrounds
    for i in range(4):  # the reset frames, with the ball anywhere
        np.testing.assert_allclose(sky_mean(arm2d.frame_of(td, i)), EXPECTED_MEANS[env.background[i]],
                                   atol=BALL_TOLERANCE)
    out = clear_view(env, arm2d, td, range(4))
    for i in range(4):
        np.testing.assert_allclose(sky_mean(arm2d.frame_of(out, i)), EXPECTED_MEANS[env.background[i]],
                                   atol=MEAN_TOLERANCE)


def test_high_res_frames_show_the_same_background(make, arm2d):
    """The texture swap reaches the 512 px renderer too: each instance's high-res sky is its own pair."""
    env = make(TASK, num_envs=2, seed=0, high_res=True)
    for seed in range(100):
        env.set_seed(seed)
        td = env.reset()
        if env.background[0] != env.background[1]:
            break
    scale = 512 / 84
    patch = tuple(slice(round(p.start * scale), round(p.stop * scale)) for p in PATCH)
    for i in range(2):
        frame = arm2d.frame_of(td, i, keys.PIXELS_HIGH_RES)
        np.testing.assert_allclose(frame[patch].reshape(-1, 3).astype(float).mean(0),
                                   EXPECTED_MEANS[env.background[i]], atol=BALL_TOLERANCE)


def test_background_every_must_be_minus_one_or_positive(make):
    with pytest.raises(ValueError, match="background_every must be -1"):
        make(TASK, background_every=0)


def test_background_every_f_steps(make, arm2d):
    """background_every=F re-paints before running steps F, 2F, ... (counted across episodes), not at reset."""
    env = make(TASK, num_envs=4, seed=3, background_every=3)
    td = env.reset()
    history = [env.background.copy()]
    for t in range(1, 25):
        td = arm2d.step(env, td, np.zeros((4, 2)))
        history.append(env.background.copy())
        for i in range(4):
            np.testing.assert_allclose(sky_mean(arm2d.frame_of(td, i)), EXPECTED_MEANS[env.background[i]],
                                       atol=BALL_TOLERANCE)
        if t == 10:  # a reset in the middle: no re-paint, and the step count runs on
            before = env.background.copy()
            td = env.reset()
            np.testing.assert_array_equal(env.background, before)
    history = np.array(history)
    changed = np.flatnonzero((history[1:] != history[:-1]).any(axis=1)) + 1  # steps whose draw changed k
    assert len(changed) > 0 and all(t % 3 == 0 for t in changed)


def test_background_every_first_episode_background_is_drawn_too(make):
    """The authors' construction-time step(0) already re-paints (n_total_steps = 0 is a multiple of F,
    in the code's step), so even the first frames show a randomly drawn pair, not a fixed one."""
    env = make(TASK, num_envs=16, seed=0, background_every=5, render_size=16)
    env.reset()
    assert len(set(env.background.tolist())) > 1


def test_same_physics_and_reward_as_chaser2d(make, arm2d):
    """Same seed, same first episode: the background draw comes after the initial state's draws."""
    runs = []
    for task in ("chaser2d", TASK):
        env = make(task, num_envs=2, seed=9)
        td = env.reset()
        out = [td.select(keys.STATE, keys.OBJECT_POSITION).clone()]
        actions = np.random.default_rng(0).uniform(-1, 1, size=(15, 2, 2))
        for action in actions:
            td = arm2d.step(env, td, action)
            out.append(td.select(keys.STATE, keys.OBJECT_POSITION, keys.REWARD, keys.SCORE).clone())
        runs.append(out)
    for a, b in zip(*runs):
        for key in a.keys():
            assert torch.equal(a[key], b[key])


def test_target_material_renders_a_deeper_red(make, arm2d):
    """docs/fidelity.md ENV8: the target material makes the ball about (198, 26, 26) instead of (151, 61, 61)."""
    ratios = []
    for task in ("chaser2d", TASK):
        env = make(task, num_envs=1, seed=0)
        td = env.reset()
        out = clear_view(env, arm2d, td, [0])
        u, v = arm2d.pinhole_projection(np.array([0.1, -0.1, 0.02]))
        centre = arm2d.frame_of(out, 0)[int(v), int(u)].astype(float)
        ratios.append(centre[1] / centre[0])
    # green / red at the ball's centre: 61/151 = 0.40 versus 26/198 = 0.13; 0.27 is halfway.
    assert ratios[0] > 0.27 > ratios[1]
