"""StateNormTransform against a numpy port of the authors' ImVecNormalize, and against TorchRL's VecNormV2."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv, VecNormV2, check_env_specs

from _transform_tools import actions_for, play
from flowrl import keys
from flowrl.transforms import StateNormTransform


class BaselinesObsNorm:
    """baselines' VecNormalize observation path, from its published formulas: update with the batch, then normalise."""

    def __init__(self, dim):
        self.mean, self.var, self.count = np.zeros(dim), np.ones(dim), 1e-4

    def update(self, x):
        x = np.asarray(x, dtype=np.float64)  # the authors' vectors were float64
        b_mean, b_var, n = x.mean(0), x.var(0), x.shape[0]
        delta, tot = b_mean - self.mean, self.count + n
        self.mean = self.mean + delta * n / tot
        self.var = (self.var * self.count + b_var * n + delta ** 2 * self.count * n / tot) / tot
        self.count = tot

    def normalize(self, x):
        x = np.asarray(x, dtype=np.float64)
        return np.clip((x - self.mean) / np.sqrt(self.var + 1e-8), -10.0, 10.0)

    def __call__(self, x):
        self.update(x)
        return self.normalize(x)


def td_of(states, done=None, reset=None):
    td = TensorDict({keys.STATE: torch.tensor(states, dtype=torch.float32)}, batch_size=(len(states),))
    if done is not None:
        td[keys.DONE] = torch.tensor(done).reshape(-1, 1)
    if reset is not None:
        td[keys.RESET] = torch.tensor(reset).reshape(-1, 1)
    return td


def test_hand_built_sequence_matches_the_authors_normalizer():
    """Reset, two steps, the second ending env 1's episode, its partial reset, one more step (3 envs, D = 2)."""
    rng = np.random.default_rng(0)
    raw = [rng.normal(1.0, 3.0, size=(3, 2)).astype(np.float32) for _ in range(5)]
    t, ref = StateNormTransform(), BaselinesObsNorm(2)
    close = dict(rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(t._reset(td_of(raw[0]).empty(), td_of(raw[0]))[keys.STATE].numpy(), ref(raw[0]), **close)
    np.testing.assert_allclose(t._call(td_of(raw[1], done=[False] * 3))[keys.STATE].numpy(), ref(raw[1]), **close)
    # Step 2 ends env 1: the authors' batch is the step's observations with env 1's replaced by its reset one.
    step = t._call(td_of(raw[2], done=[False, True, False]))[keys.STATE].numpy()
    reset = t._reset(td_of(raw[3], reset=[False, True, False]), td_of(raw[3]))[keys.STATE].numpy()
    ref.update(raw[2][[0, 2]])                                                  # TorchRL counts the step rows first,
    np.testing.assert_allclose(step[[0, 2]], ref.normalize(raw[2][[0, 2]]), **close)   # then the reset row:
    ref.update(raw[3][[1]])
    np.testing.assert_allclose(reset[1], ref.normalize(raw[3][1]), rtol=1e-6, atol=1e-6)
    whole = BaselinesObsNorm(2)                                                 # ... which merges exactly into the
    for batch in (raw[0], raw[1], np.stack([raw[2][0], raw[3][1], raw[2][2]])):   # authors' single batch
        whole.update(batch)
    np.testing.assert_allclose(t.stats.mean.numpy(), whole.mean, rtol=1e-12)
    np.testing.assert_allclose(t.stats.var.numpy(), whole.var, rtol=1e-12)
    assert t.stats.count.item() == pytest.approx(whole.count, rel=1e-15)
    np.testing.assert_allclose(t._call(td_of(raw[4], done=[False] * 3))[keys.STATE].numpy(), whole(raw[4]), **close)


def test_torchrl_vecnorm_v2_behaves_differently_on_the_same_sequence():
    """8 envs whose state is 1.0 for 24 batches, then one env jumps to 100. VecNormV2 (its closest setting: no decay,
    eps 1e-8, batch-reduced) has no mean-0/var-1 prior, so the first batch differs, and no clip, so the jump does."""
    batches = [[[1.0]] * 8] * 24 + [[[1.0]] * 7 + [[100.0]]]
    ours, theirs = StateNormTransform(), VecNormV2(in_keys=[keys.STATE], decay=1.0, eps=1e-8, reduce_batch_dims=True)
    ref = BaselinesObsNorm(1)
    outs = []
    for i, b in enumerate(batches):
        if i == 0:
            mine, vn = ours._reset(td_of(b).empty(), td_of(b)), theirs._reset(td_of(b).empty(), td_of(b))
        else:
            mine, vn = ours._call(td_of(b, done=[False] * 8)), theirs._step(td_of(b), td_of(b))
        expected = ref(np.array(b))
        np.testing.assert_allclose(mine[keys.STATE].numpy(), expected, rtol=1e-5, atol=1e-6)
        outs.append((vn[keys.STATE].numpy()[-1, 0], expected[-1, 0]))
    (vn_first, ref_first), (vn_jump, ref_jump) = outs[0], outs[-1]
    assert vn_first == 0.0
    assert ref_first == pytest.approx((1 - 8 / 8.0001) / np.sqrt(_prior_var_after_one_batch() + 1e-8), rel=1e-6)
    unclipped = (100 - 1.495) / np.sqrt(99 ** 2 / 200 * (1 - 1 / 200))          # mean 1.495 over 200 samples
    assert ref_jump == 10.0 and vn_jump == pytest.approx(unclipped, rel=1e-3)


def _prior_var_after_one_batch():
    """Variance after merging 8 ones into (mean 0, var 1, count 1e-4): (1e-4 + 1 * 1e-4 * 8 / 8.0001) / 8.0001."""
    return (1e-4 * 1.0 + 1.0 ** 2 * 1e-4 * 8 / 8.0001) / 8.0001


def test_state_dict_round_trip_freeze_and_copies():
    t = StateNormTransform()
    t._reset(td_of([[0.0], [2.0]]).empty(), td_of([[0.0], [2.0]]))
    t._call(td_of([[4.0], [6.0]], done=[False, False]))
    fresh = StateNormTransform()
    fresh.load_state_dict(t.state_dict())
    assert set(t.state_dict()) == {"stats.mean", "stats.var", "stats.count", "stats.initialized"}
    probe = td_of([[1.0], [9.0]])
    torch.testing.assert_close(fresh(probe.clone())[keys.STATE], t(probe.clone())[keys.STATE])
    frozen, cloned = t.frozen_copy(), t.clone()
    count = t.stats.count.clone()
    frozen._call(td_of([[100.0], [100.0]], done=[False, False]))
    assert frozen.frozen and torch.equal(frozen.stats.count, count)
    t._call(td_of([[100.0], [100.0]], done=[False, False]))                   # the original moves on alone
    assert t.stats.count.item() == pytest.approx(count.item() + 2)
    assert torch.equal(cloned.stats.count, count) and torch.equal(frozen.stats.count, count)
    t(probe.clone())                                                          # forward never updates
    assert t.stats.count.item() == pytest.approx(count.item() + 2)


def test_transform_env_counts_what_the_policy_sees(envs):
    env = TransformedEnv(envs(num_envs=2), StateNormTransform())
    raw_env = envs(num_envs=2)
    actions = actions_for(env, 4)
    seen, raw = play(env, actions, resets={1: [True, False]}), play(raw_env, actions, resets={1: [True, False]})
    ref = BaselinesObsNorm(8)
    # TorchRL order: reset rows; per step the not-done rows; then the reset rows (here env 0 after step 1).
    for (kind, td), (_, r) in zip(seen, raw):
        x = r[keys.STATE].numpy().astype(np.float64)
        rows = [0] if (kind == "reset" and td is not seen[0][1]) else [0, 1]
        ref.update(x[rows])
        np.testing.assert_allclose(td[keys.STATE].numpy()[rows], ref.normalize(x[rows]), rtol=1e-5, atol=1e-6)
    assert env.transform.stats.count.item() == pytest.approx(1e-4 + 2 + 2 * 4 + 1)
    check_env_specs(env)


def test_bad_arguments_raise_actionable_errors(envs):
    with pytest.raises(ValueError, match="clip must be positive"):
        StateNormTransform(clip=0)
    with pytest.raises(ValueError, match="normalises a float vector"):
        TransformedEnv(envs(), StateNormTransform(in_keys=[keys.PIXELS])).reset()
    with pytest.raises(ValueError, match="features of shape \\(2,\\), got \\(3,\\)"):
        t = StateNormTransform()
        t(td_of([[1.0, 2.0]]))
        t(td_of([[1.0, 2.0, 3.0]]))


def two_vectors(states, goals, done=None, reset=None):
    td = td_of(states, done, reset)
    td["goal"] = torch.tensor(goals, dtype=torch.float32)
    return td


def test_several_keys_each_keep_their_own_statistics():
    """state and goal through one transform: each normalised as the authors' normaliser does it alone."""
    both, ref_state, ref_goal = StateNormTransform(in_keys=[keys.STATE, "goal"]), BaselinesObsNorm(2), BaselinesObsNorm(1)
    assert both.out_keys == [keys.STATE, "goal"]                                 # in place, as one key is
    batches = [([[1.0, 2.0], [3.0, -1.0]], [[10.0], [20.0]]), ([[0.0, 5.0], [2.0, 2.0]], [[-4.0], [40.0]])]
    out = both._reset(two_vectors(*batches[0]).empty(), two_vectors(*batches[0]))
    for i, (states, goals) in enumerate(batches):
        if i:
            out = both._call(two_vectors(states, goals, done=[False, False]))
        np.testing.assert_allclose(out[keys.STATE].numpy(), ref_state(states), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(out["goal"].numpy(), ref_goal(goals), rtol=1e-5, atol=1e-6)
    assert set(both.state_dict()) == {f"{prefix}.{name}" for prefix in ("stats", "more_stats.0")
                                      for name in ("mean", "var", "count", "initialized")}
    assert both.stats_of(1).mean.shape == (1,) and both.stats.mean.shape == (2,)
    fresh = StateNormTransform(in_keys=[keys.STATE, "goal"])
    fresh.load_stats_from(both)
    cloned, frozen = both.clone(), both.frozen_copy()
    both._call(two_vectors([[9.0, 9.0], [9.0, 9.0]], [[9.0], [9.0]], done=[False, False]))  # moves on alone
    for copy_ in (fresh, cloned, frozen):
        torch.testing.assert_close(copy_.stats_of(1).var, torch.tensor(ref_goal.var))
        assert copy_.stats_of(1).count.item() == pytest.approx(ref_goal.count)


def test_normalised_copy_to_other_out_keys_leaves_the_input(envs):
    env = TransformedEnv(envs(num_envs=2), StateNormTransform(in_keys=[keys.STATE], out_keys=["state_norm"]))
    td = env.reset()
    ref = BaselinesObsNorm(td[keys.STATE].shape[-1])
    np.testing.assert_allclose(td["state_norm"].numpy(), ref(td[keys.STATE].numpy()), rtol=1e-5, atol=1e-6)
    assert env.observation_spec["state_norm"].shape == env.observation_spec[keys.STATE].shape
    check_env_specs(env)


def test_mismatched_out_keys_are_refused_in_one_line():
    with pytest.raises(ValueError, match="needs one out_key per in_key, got in_keys=\\['state', 'goal'\\]"):
        StateNormTransform(in_keys=[keys.STATE, "goal"], out_keys=["x"])
