"""Bad actions and reset masks are refused before any physics is touched; MuJoCo's instabilities raise."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from flowrl import keys
from flowrl.envs import TASKS, make_env
from flowrl.envs._base import NonFiniteActionError, PhysicsInstabilityError

TASKS_2D_AND_3D = ["chaser2d", "keepup3d"]


@pytest.fixture
def env_of():
    made = []

    def make(task, num_envs=3):
        made.append(make_env(task, num_envs=num_envs, seed=0))
        return made[-1]

    yield make
    for env in made:
        env.close()


def physics_state(env):
    return [(d.time, d.qpos.copy(), d.qvel.copy()) for d in env.physics]


def assert_same_physics(a, b):
    for (time_a, qpos_a, qvel_a), (time_b, qpos_b, qvel_b) in zip(a, b):
        assert time_a == time_b
        np.testing.assert_array_equal(qpos_a, qpos_b)
        np.testing.assert_array_equal(qvel_a, qvel_b)


def zero_step(env, td):
    return env.step(td.set(keys.ACTION, torch.zeros(env.num_envs, env.ACTION_DIM)))["next"]


@pytest.mark.parametrize("task", TASKS_2D_AND_3D)
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_action_is_refused_naming_the_instance_and_step(task, bad, env_of):
    env = env_of(task)
    td = zero_step(env, zero_step(env, env.reset()))  # two steps in: every instance at episode step 2
    before = physics_state(env)
    action = torch.zeros(3, env.ACTION_DIM)
    action[1, 0] = bad
    with pytest.raises(NonFiniteActionError, match=r"instance\(s\) \[1\] at episode step\(s\) \[2\]"):
        env.step(td.set(keys.ACTION, action))
    assert_same_physics(physics_state(env), before)  # not one instance was stepped
    zero_step(env, td)  # the env goes on with a valid action
    assert all(d.time == pytest.approx(t + env.dt) for d, (t, _, _) in zip(env.physics, before))


@pytest.mark.parametrize("task", TASKS_2D_AND_3D)
def test_actions_of_the_wrong_size_are_refused_by_name(task, env_of):
    env = env_of(task)
    td = env.reset()
    before = physics_state(env)
    name = TASKS[task].__name__
    for shape in [(3, env.ACTION_DIM + 1), (3, env.ACTION_DIM - 1)]:
        with pytest.raises(ValueError, match=rf"{name} takes actions of shape \[3, {env.ACTION_DIM}\]"):
            env.step(td.set(keys.ACTION, torch.zeros(shape)))
    # A wrong batch TorchRL's step refuses first; the env's own hook refuses it too when called directly.
    with pytest.raises(ValueError, match=rf"got \[2, {env.ACTION_DIM}\]"):
        env._step(unbatched({keys.ACTION: torch.zeros(2, env.ACTION_DIM)}))
    assert_same_physics(physics_state(env), before)


def unbatched(entries: dict) -> TensorDict:
    return TensorDict(entries, batch_size=[])


@pytest.mark.parametrize("task", TASKS_2D_AND_3D)
def test_a_mujoco_instability_raises_instead_of_resetting_silently(task, env_of, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to MUJOCO_LOG.TXT in the working directory
    env = env_of(task)
    td = zero_step(env, env.reset())
    env.physics[2].qvel[0] = 1e11  # beyond MuJoCo's mjMAXVAL: its next step resets the instance and warns
    with pytest.raises(PhysicsInstabilityError, match=r"instance 2 became unstable at episode step 1 \(mjWARN_BADQVEL"):
        zero_step(env, td)
    env.reset()  # a reset clears the warning counters: the env steps again
    zero_step(env, env.reset())


@pytest.mark.parametrize("mask", [torch.ones(3, 1), torch.ones(3, 2, dtype=torch.bool),
                                  torch.ones(2, dtype=torch.bool)])
def test_a_malformed_reset_mask_is_refused_in_one_line(mask, env_of):
    env = env_of("chaser2d")
    env.reset()
    with pytest.raises(ValueError, match=r"'_reset' mask must be a bool tensor of shape \[3\] or \[3, 1\]"):
        env._reset(unbatched({keys.RESET: mask}))


def test_a_finite_action_whose_reward_overflows_is_refused_naming_the_instance(env_of):
    from flowrl.envs._base import NonFiniteRewardError

    env = env_of("chaser2d")  # its control penalty is on the raw action (docs/fidelity.md ENV6): 1e30 squared overflows
    td = zero_step(env, env.reset())
    action = torch.zeros(3, env.ACTION_DIM)
    action[2, 1] = 1e30
    with pytest.raises(NonFiniteRewardError, match=r"instance\(s\) \[2\] at episode step\(s\) \[1\]") as error:
        env.step(td.set(keys.ACTION, action))
    assert "\n" not in str(error.value)
    action[2, 1] = 1e3  # far beyond the bounds but a finite reward: passes, as in the authors' code
    reward = env.step(env.reset().set(keys.ACTION, action))["next", keys.REWARD]
    assert torch.isfinite(reward).all()
