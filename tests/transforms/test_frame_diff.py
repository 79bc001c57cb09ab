"""FrameDiffTransform through TorchRL's checks for a transform; also covers the shared history.

The history semantics (frame_gap steps back, clamped to the episode's first frame, partial resets, stored
trajectories) live in the base class shared with FrameStackTransform and FlowTransform, so they are tested here
in depth and only spot-checked in those files.
"""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer, Unbounded
from torchrl.envs import Compose, SerialEnv, StepCounter, TransformedEnv, check_env_specs

from _transform_tools import actions_for, play
from flowrl import keys
from flowrl.transforms import FrameDiffTransform
from flowrl.transforms import functional as F


def constant_frames(values, batch=()):
    """uint8 frames [*batch, 1, 2, 2] filled with each value in turn."""
    return [torch.full((*batch, 1, 2, 2), v, dtype=torch.uint8) for v in values]


def drive(transform, frames, batch=()):
    """Runs a standalone transform as an env would: reset on the first frame, then one step per frame."""
    td = TensorDict({keys.PIXELS: frames[0]}, batch_size=batch)
    outs = [transform._reset(td.empty(), td.clone())[keys.PIXELS_DIFF]]
    for f in frames[1:]:
        outs.append(transform._call(TensorDict({keys.PIXELS: f}, batch_size=batch))[keys.PIXELS_DIFF])
    return outs


@pytest.mark.parametrize("batch", [(), (1,), (2, 3)])
def test_transform_no_env_by_hand(batch):
    """Frames 10, 40, 100: the difference channel is (prev - cur) / 255 with prev one step back; zero at reset."""
    outs = drive(FrameDiffTransform(), constant_frames([10, 40, 100], batch), batch)
    for out, cur, prev in zip(outs, (10, 40, 100), (10, 10, 40)):
        assert out.shape == (*batch, 2, 2, 2) and out.dtype == torch.float32
        torch.testing.assert_close(out[..., 0, :, :], torch.full((*batch, 2, 2), cur / 255))
        torch.testing.assert_close(out[..., 1, :, :], torch.full((*batch, 2, 2), (prev - cur) / 255))


def test_frame_gap_means_steps_back_clamped_to_the_first_frame():
    outs = drive(FrameDiffTransform(frame_gap=2), constant_frames([0, 10, 30, 60, 100]))
    prev_expected = [0, 0, 0, 10, 30]           # max(t - 2, 0)
    cur = [0, 10, 30, 60, 100]
    for out, c, p in zip(outs, cur, prev_expected):
        torch.testing.assert_close(out[1], torch.full((2, 2), (p - c) / 255))


def test_transform_compose_by_hand():
    t = Compose(FrameDiffTransform(out_keys=["diff1"]), FrameDiffTransform(out_keys=["diff2"], frame_gap=2))
    td = TensorDict({keys.PIXELS: constant_frames([5])[0]}, batch_size=())
    t._reset(td.empty(), td)
    for v in (25, 65):
        out = t._call(TensorDict({keys.PIXELS: constant_frames([v])[0]}, batch_size=()))
    torch.testing.assert_close(out["diff1"][1], torch.full((2, 2), (25 - 65) / 255))
    torch.testing.assert_close(out["diff2"][1], torch.full((2, 2), (5 - 65) / 255))


def test_partial_reset_by_hand_keeps_the_other_rows_history():
    t = FrameDiffTransform()
    drive(t, [torch.tensor([10, 20], dtype=torch.uint8).reshape(2, 1, 1, 1)], batch=(2,))
    t._call(TensorDict({keys.PIXELS: torch.tensor([30, 50], dtype=torch.uint8).reshape(2, 1, 1, 1)}, batch_size=(2,)))
    reset_td = TensorDict({keys.RESET: torch.tensor([[True], [False]])}, batch_size=(2,))
    out = t._reset(reset_td, TensorDict({keys.PIXELS: torch.tensor([90, 50], dtype=torch.uint8).reshape(2, 1, 1, 1)},
                                        batch_size=(2,)))[keys.PIXELS_DIFF]
    torch.testing.assert_close(out[:, 1].flatten(), torch.tensor([0.0, (20 - 50) / 255]))   # row 1 still pairs with 20
    out = t._call(TensorDict({keys.PIXELS: torch.tensor([100, 60], dtype=torch.uint8).reshape(2, 1, 1, 1)},
                             batch_size=(2,)))[keys.PIXELS_DIFF]
    torch.testing.assert_close(out[:, 1].flatten(), torch.tensor([(90 - 100) / 255, (50 - 60) / 255]))


def test_transform_env_matches_the_envs_own_previous_frame(envs):
    """reset() and step() outputs against the env's independent pixels_prev history, through a partial reset."""
    env = TransformedEnv(envs(num_envs=2, frame_gap=2, prev_pixels=True), FrameDiffTransform(frame_gap=2))
    seen = play(env, actions_for(env, 6), resets={2: [True, False]})
    assert [kind for kind, _ in seen].count("reset") == 2
    for kind, td in seen:
        expected = F.frame_difference(td[keys.PIXELS_PREV], td[keys.PIXELS])
        torch.testing.assert_close(td[keys.PIXELS_DIFF], expected, rtol=0, atol=0)
        if kind == "reset" and td is seen[0][1]:
            assert td[keys.PIXELS_DIFF][:, 3:].abs().max() == 0      # first frame: zero motion
    after_reset = seen[4][1]                                        # reset of env 0 after step 2
    assert after_reset[keys.PIXELS_DIFF][0, 3:].abs().max() == 0
    assert after_reset[keys.PIXELS_DIFF][1, 3:].abs().max() > 0       # env 1 kept its history


def test_rand_reset_leaves_the_others_history_intact(envs):
    from torchrl.testing import rand_reset

    env = TransformedEnv(envs(num_envs=4, prev_pixels=True), FrameDiffTransform())
    td = env.reset()
    for a in actions_for(env, 2):
        td = env.step(td.set(keys.ACTION, a))["next"].clone()
    torch.manual_seed(3)
    reset = rand_reset(env)
    mask = reset[keys.RESET].clone().reshape(-1)
    td = env.reset(td.update(reset))
    torch.testing.assert_close(td[keys.PIXELS_DIFF], F.frame_difference(td[keys.PIXELS_PREV], td[keys.PIXELS]))
    motion = td[keys.PIXELS_DIFF][:, 3:].flatten(1).abs().amax(1)
    assert (motion[mask] == 0).all() and (motion[~mask] > 0).all()


def test_single_trans_env_check(envs):
    check_env_specs(TransformedEnv(envs(num_envs=2), FrameDiffTransform()))
    spec = TransformedEnv(envs(num_envs=2), FrameDiffTransform()).observation_spec[keys.PIXELS_DIFF]
    assert isinstance(spec, Unbounded) and spec.shape == (2, 6, 84, 84) and spec.dtype == torch.float32


def test_serial_trans_env_check_and_trans_serial_env_check():
    per_worker = SerialEnv(2, lambda: TransformedEnv(_chaser(), FrameDiffTransform()))
    outer = TransformedEnv(SerialEnv(2, _chaser), FrameDiffTransform())
    try:
        check_env_specs(per_worker)
        check_env_specs(outer)
        a, b = per_worker.rollout(3, break_when_any_done=False), outer.rollout(3, break_when_any_done=False)
    finally:
        per_worker.close(), outer.close()
    for r in (a, b):  # one step back within each worker's own frames
        expected = F.frame_difference(r[keys.PIXELS], r["next", keys.PIXELS])
        torch.testing.assert_close(r["next", keys.PIXELS_DIFF], expected)


def _chaser():
    from flowrl.envs import make_env
    return make_env("chaser2d", seed=0)


def test_offline_equals_online_across_episode_boundaries(envs):
    """StepCounter truncates every 3 steps, so an 8-step rollout holds 3 episodes per env."""
    env = TransformedEnv(envs(num_envs=2, frame_gap=2),
                         Compose(StepCounter(max_steps=3), FrameDiffTransform(frame_gap=2)))
    online = env.rollout(8, break_when_any_done=False)
    assert online["next", keys.DONE].sum() == 4
    stored = online.exclude(keys.PIXELS_DIFF, ("next", keys.PIXELS_DIFF))
    offline = FrameDiffTransform(frame_gap=2)(stored.clone())
    torch.testing.assert_close(offline[keys.PIXELS_DIFF], online[keys.PIXELS_DIFF], rtol=0, atol=0)
    torch.testing.assert_close(offline["next", keys.PIXELS_DIFF], online["next", keys.PIXELS_DIFF], rtol=0, atol=0)
    # A slice that starts mid-episode (step 1 of the first episode): the frames before it are unknown, so the slice's
    # first frame stands in for them. Roots differ for t < gap, next observations for t < gap - 1; the rest agree.
    sliced = FrameDiffTransform(frame_gap=2)(stored[:, 1:].clone())
    assert sliced.names[-1] == "time" and sliced[keys.PIXELS_DIFF][:, 0, 3:].abs().max() == 0
    assert online[keys.PIXELS_DIFF][:, 1, 3:].abs().max() > 0
    torch.testing.assert_close(sliced[keys.PIXELS_DIFF][:, 2:], online[keys.PIXELS_DIFF][:, 3:], rtol=0, atol=0)
    torch.testing.assert_close(sliced["next", keys.PIXELS_DIFF][:, 1:], online["next", keys.PIXELS_DIFF][:, 2:],
                               rtol=0, atol=0)


def test_transform_model_and_rb(envs):
    env = TransformedEnv(envs(num_envs=2), Compose(StepCounter(max_steps=2), FrameDiffTransform()))
    online = env.rollout(5, break_when_any_done=False)
    stored = online.exclude(keys.PIXELS_DIFF, ("next", keys.PIXELS_DIFF))
    # nn.Sequential(transform, module): the module sees the transform's output.
    model = nn.Sequential(FrameDiffTransform(), TensorDictModule(nn.Flatten(-3), [keys.PIXELS_DIFF], ["features"]))
    torch.testing.assert_close(model(stored.clone())["features"], online[keys.PIXELS_DIFF].flatten(-3))
    # Replay buffer of whole trajectories: the sample gets the online values.
    rb = ReplayBuffer(storage=LazyTensorStorage(4), transform=FrameDiffTransform(), batch_size=2)
    rb.extend(stored)
    sample = rb.sample()
    for i in range(2):
        row = [j for j in range(2) if torch.equal(online[j][keys.PIXELS], sample[i][keys.PIXELS])][0]
        torch.testing.assert_close(sample[i][keys.PIXELS_DIFF], online[row][keys.PIXELS_DIFF])
        torch.testing.assert_close(sample[i]["next", keys.PIXELS_DIFF], online[row]["next", keys.PIXELS_DIFF])


def test_transform_inverse_is_identity_on_extend(envs):
    """No inverse: rb.extend stores the data unchanged (the transform only acts on sampling)."""
    stored = TransformedEnv(envs(num_envs=2), FrameDiffTransform()).rollout(2)
    rb = ReplayBuffer(storage=LazyTensorStorage(2), transform=FrameDiffTransform())
    rb.extend(stored.exclude(keys.PIXELS_DIFF, ("next", keys.PIXELS_DIFF)))
    assert keys.PIXELS_DIFF not in rb.storage[:].keys()
    torch.testing.assert_close(rb.storage[:][keys.PIXELS], stored[keys.PIXELS])


def test_flat_samples_are_refused():
    flat = TensorDict({keys.PIXELS: torch.zeros(4, 1, 2, 2, dtype=torch.uint8),
                       "next": {keys.PIXELS: torch.zeros(4, 1, 2, 2, dtype=torch.uint8),
                                keys.DONE: torch.zeros(4, 1, dtype=torch.bool)}}, batch_size=(4,))
    with pytest.raises(ValueError, match="dim named 'time'"):
        FrameDiffTransform()(flat)
    with pytest.raises(KeyError, match="needs \\('next', 'done'\\)"):
        FrameDiffTransform()(flat.exclude(("next", keys.DONE)).refine_names("time"))


def test_prev_key_mode_is_stateless_and_equals_the_history_mode(envs):
    env = TransformedEnv(envs(num_envs=2, prev_pixels=True),
                         Compose(FrameDiffTransform(),
                                 FrameDiffTransform(out_keys=["from_env"], prev_keys=[keys.PIXELS_PREV])))
    seen = play(env, actions_for(env, 3), resets={1: [False, True]})
    for _, td in seen:
        torch.testing.assert_close(td["from_env"], td[keys.PIXELS_DIFF], rtol=0, atol=0)
    flat = torch.cat([td.select(keys.PIXELS, keys.PIXELS_PREV, keys.PIXELS_DIFF) for _, td in seen])  # flat is fine
    torch.testing.assert_close(FrameDiffTransform(out_keys=["x"], prev_keys=[keys.PIXELS_PREV])(flat.clone())["x"],
                               flat[keys.PIXELS_DIFF])


def test_to_and_clone(envs):
    t = FrameDiffTransform()
    assert t.to("cpu") is t
    env_a = TransformedEnv(envs(num_envs=2, seed=0, prev_pixels=True), t)
    env_b = TransformedEnv(envs(num_envs=2, seed=5, prev_pixels=True), t.clone())  # independent history
    ta, tb = env_a.reset(), env_b.reset()
    for a in actions_for(env_a, 2):
        ta = env_a.step(ta.set(keys.ACTION, a))["next"].clone()
        tb = env_b.step(tb.set(keys.ACTION, a))["next"].clone()
    for td in (ta, tb):
        torch.testing.assert_close(td[keys.PIXELS_DIFF], F.frame_difference(td[keys.PIXELS_PREV], td[keys.PIXELS]))


def test_bad_arguments_raise_actionable_errors(envs):
    for gap in (0, True, 1.5):
        with pytest.raises(ValueError, match="frame_gap must be a positive integer"):
            FrameDiffTransform(frame_gap=gap)
    with pytest.raises(ValueError, match="pass frame_gap=2"):
        TransformedEnv(envs(frame_gap=2), FrameDiffTransform()).reset()
    with pytest.raises(KeyError, match="reads 'camera'.*which the env does not emit"):
        TransformedEnv(envs(), FrameDiffTransform(in_keys=["camera"])).reset()
