"""One parametrized suite over every registered task (spec conformance, determinism, resets, errors)."""

import functools

import numpy as np
import pytest
import torch
from torchrl.envs import ParallelEnv, check_env_specs

from flowrl import keys
from flowrl.envs import TASKS, make_env

ALL_TASKS = sorted(TASKS)
NEVER_TERMINATE = {"chaser2d", "catcher2d", "chaser2d_multitexture", "catcher3d", "swimmer"}
"""Tasks whose episodes only end at the time limit."""


def scripted_actions(env, steps: int, seed: int) -> torch.Tensor:
    """Uniform actions in [-1.2, 1.2] (slightly out of bounds on purpose: the envs take raw actions)."""
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(steps, *env.action_spec.shape, generator=g) * 2.4 - 1.2)


def run(env, actions: torch.Tensor):
    """Returns the reset td and the list of per-step "next" tds under the given actions."""
    td = env.reset()
    first, out = td.clone(), []
    for a in actions:
        td[keys.ACTION] = a
        td = env.step(td)
        out.append(td["next"].clone())
        td = td["next"]
    return first, out


def test_unknown_task_lists_the_valid_names():
    with pytest.raises(ValueError, match="unknown task 'chaser3d'.*catcher2d.*chaser2d"):
        make_env("chaser3d")


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_envs=0), "num_envs must be a positive integer"),
    (dict(frame_gap=0), "frame_gap must be a positive integer"),
    (dict(render_size=-84), "render_size must be a positive integer"),
    (dict(render_quality="ultra"), "unknown render_quality 'ultra'.*fast.*paper"),
    (dict(target_velocity_delta=-0.1), "target_velocity_delta must be >= 0"),
])
def test_bad_kwargs_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_env("chaser2d", **kwargs)


@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("num_envs", [1, 3])
def test_check_env_specs(task, num_envs):
    env = make_env(task, num_envs=num_envs, seed=0, prev_pixels=True)
    check_env_specs(env, seed=0)
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_shapes_dtypes_and_finite_values(task):
    env = make_env(task, num_envs=2, seed=1)
    first, steps = run(env, scripted_actions(env, 20, seed=0))
    channels, state_dim = 3 * len(TASKS[task].CAMERAS), TASKS[task].STATE_DIM
    for td in [first, *steps]:
        assert td[keys.PIXELS].shape == (2, channels, 84, 84) and td[keys.PIXELS].dtype == torch.uint8
        assert td[keys.STATE].shape == (2, state_dim) and td[keys.STATE].dtype == torch.float32
        assert torch.isfinite(td[keys.STATE]).all()
        assert td[keys.SCORE].shape == (2, 1)
    for td in steps:
        assert td[keys.REWARD].shape == (2, 1) and td[keys.REWARD].dtype == torch.float32
        assert torch.isfinite(td[keys.REWARD]).all()
    # The image is not blank: the arm, the walls and the sky make several distinct colours.
    assert len(torch.unique(first[keys.PIXELS][0].reshape(3, -1), dim=1).T) > 10
    env.close()


def test_only_the_tasks_with_a_moving_object_emit_its_position_and_velocity():
    emitted = {}
    for task in ALL_TASKS:
        env = make_env(task, num_envs=1, seed=0)
        emitted[task] = {keys.OBJECT_POSITION, keys.OBJECT_VELOCITY} & set(env.observation_spec.keys())
        env.close()
    moving = {"chaser2d", "catcher2d", "chaser2d_multitexture", "catcher3d", "keepup3d", "keepup3d_high_penalty"}
    assert {task for task, found in emitted.items() if found == {keys.OBJECT_POSITION, keys.OBJECT_VELOCITY}} == moving
    assert all(not emitted[task] for task in set(ALL_TASKS) - moving)  # hopper, swimmer, walker: no object


@pytest.mark.parametrize("task", ALL_TASKS)
def test_same_seed_same_rollout_and_different_seeds_differ(task):
    rollouts = []
    for seed in (7, 7, 8):
        env = make_env(task, num_envs=2, seed=seed)
        first, steps = run(env, scripted_actions(env, 50, seed=3))
        rollouts.append((torch.stack([first[keys.PIXELS], *[s[keys.PIXELS] for s in steps]]),
                         torch.stack([first[keys.STATE], *[s[keys.STATE] for s in steps]]),
                         torch.stack([s[keys.REWARD] for s in steps])))
        env.close()
    (pa, sa, ra), (pb, sb, rb), (pc, sc, _) = rollouts
    assert torch.equal(pa, pb) and torch.equal(sa, sb) and torch.equal(ra, rb)
    assert not torch.equal(pa, pc)  # (the 3D arms start from one settled pose: only their ball differs)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_instance_i_of_a_batch_equals_a_single_env_seeded_seed_plus_i(task):
    batched = make_env(task, num_envs=3, seed=10)
    actions = scripted_actions(batched, 30, seed=5)
    _, steps = run(batched, actions)
    single = make_env(task, num_envs=1, seed=12)
    _, single_steps = run(single, actions[:, 2:3])
    for b, s in zip(steps, single_steps):
        assert torch.equal(b[keys.PIXELS][2:3], s[keys.PIXELS])
        assert torch.equal(b[keys.STATE][2:3], s[keys.STATE])


@pytest.mark.parametrize("task", ALL_TASKS)
def test_initial_state_is_randomized(task):
    env = make_env(task, num_envs=16, seed=0)
    td = env.reset()
    # What the authors randomise: the dynamic object (all dynamic tasks), the arm (2D: angles and velocities,
    # so no state component is constant), the body (locomotion). The 3D arms start from one settled pose.
    random_key = keys.OBJECT_POSITION if keys.OBJECT_POSITION in td.keys() else keys.PIXELS
    first = td[random_key]
    assert len(torch.unique(first.flatten(1), dim=0)) == 16
    if task.endswith("2d") or task == "chaser2d_multitexture":
        assert (td[keys.STATE].std(0) > 0).all()
    again = env.reset()
    assert not torch.equal(again[random_key], first)
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_partial_reset_only_resets_masked_instances(task):
    env = make_env(task, num_envs=3, seed=0, prev_pixels=True)
    td = env.reset()
    for a in scripted_actions(env, 5, seed=1):
        td[keys.ACTION] = a
        td = env.step(td)["next"]
    before = td.clone()
    physics_before = [d.qpos.copy() for d in env.physics]
    mask = torch.tensor([[False], [True], [False]])
    after = env.reset(td.clone().set(keys.RESET, mask))
    for i in (0, 2):  # untouched: same observation, same physics, same step count
        assert torch.equal(after[keys.PIXELS][i], before[keys.PIXELS][i])
        assert torch.equal(after[keys.STATE][i], before[keys.STATE][i])
        assert np.array_equal(env.physics[i].qpos, physics_before[i])
        assert env._steps[i] == 5
    assert not np.array_equal(env.physics[1].qpos, physics_before[1])
    assert env._steps[1] == 0
    # The reset instance's previous frame is its own first frame (zero motion), the others keep their history.
    assert torch.equal(after[keys.PIXELS_PREV][1], after[keys.PIXELS][1])
    assert torch.equal(after[keys.PIXELS_PREV][0], before[keys.PIXELS_PREV][0])
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_truncation_at_the_time_limit_with_auto_reset(task):
    env = make_env(task, num_envs=2, seed=0)
    limit = env.MAX_STEPS
    td = env.rollout(limit + 10, break_when_any_done=False)
    truncated, done = td["next", keys.TRUNCATED].squeeze(-1), td["next", keys.DONE].squeeze(-1)
    terminated = td["next", keys.TERMINATED].squeeze(-1)
    assert torch.equal(done, truncated | terminated)
    # Truncated exactly on the step that completes `limit` steps since the last episode start.
    since_start = torch.zeros(2, dtype=torch.long)
    for t in range(limit + 10):
        since_start += 1
        assert torch.equal(truncated[:, t], since_start == limit)
        since_start[done[:, t]] = 0
    if task in NEVER_TERMINATE:
        assert not terminated.any() and truncated[:, limit - 1].all()
    env.close()


@pytest.mark.parametrize("task", ALL_TASKS)
def test_parallel_env_of_batched_envs(task):
    """Two worker processes, each a batched env of 2: a [2, 2] batch that passes check_env_specs."""
    env = ParallelEnv(2, functools.partial(make_env, task, num_envs=2), create_env_kwargs=[{"seed": 0}, {"seed": 2}],
                      mp_start_method="spawn")
    try:
        td = env.rollout(3, break_when_any_done=False)
        check_env_specs(env, seed=None)
    finally:
        env.close()
    assert td[keys.PIXELS].shape == (2, 2, 3, 3 * len(TASKS[task].CAMERAS), 84, 84)
    # Worker 1 holds the instances seeded 2 and 3: its first instance starts as a single env seeded 2 does.
    single = make_env(task, num_envs=1, seed=2)
    assert torch.equal(single.reset()[keys.PIXELS][0], td[keys.PIXELS][1, 0, 0])
    assert not torch.equal(td[keys.PIXELS][0, 0, 0], td[keys.PIXELS][1, 0, 0])
