"""Teacher datasets: layout, pairs, resume after an interruption, atomic completion and clear errors."""

import h5py
import numpy as np
import pytest
import torch

from flowrl.flow import make_dataset
from flowrl.flow.dataset import DatasetMeta, load_pairs, partial_path, read_meta


def fake_rollout(task, num_envs, seed, steps, frame_gap, teacher, env_kwargs):
    """Deterministic stand-in for rendering: frame values encode (seed + instance, t)."""
    rng = np.random.default_rng(seed)
    frames = np.zeros((num_envs, steps + 1, 3, 4, 4), np.uint8)
    for i in range(num_envs):
        frames[i] = (np.arange(steps + 1)[:, None, None, None] + 10 * (seed + i)) % 256
    flow = rng.standard_normal((num_envs, steps + 1, 2, 4, 4)).astype(np.float32)
    return frames, flow, (flow + 1.0 if teacher == "classical" else None)


@pytest.fixture
def fast(monkeypatch):
    monkeypatch.setattr(make_dataset, "rollout_batch", fake_rollout)
    monkeypatch.setattr(make_dataset, "make_env", lambda *a, **k: _Probe())


class _Probe:
    observation_spec = {"pixels": torch.zeros(1, 3, 4, 4), "flow_gt": torch.zeros(1, 2, 4, 4)}

    def close(self):
        pass


def test_pairs_are_previous_then_current_frame_gap_apart(tmp_path, fast):
    path = make_dataset.generate(tmp_path / "d.h5", "chaser2d", pairs=2 * 249, frame_gap=2, batch=2, progress=False)
    pairs = load_pairs(path)
    meta = read_meta(path)
    assert meta == DatasetMeta("chaser2d", "gt", 2, 0, 2, 250, make_dataset.env_kwargs_json(
        make_dataset.dataset_env_kwargs("chaser2d")))
    assert len(pairs) == 2 * 249  # frames t = 2 .. 250 of each episode
    # Pair 0 of episode 1 (instance 1, seed 0): previous = frame 0, current = frame 2, values t + 10.
    first_of_episode_1 = pairs.pairs[249]
    assert first_of_episode_1[0, 0, 0] == 10 and first_of_episode_1[3, 0, 0] == 12
    expected_flow = fake_rollout("chaser2d", 2, 0, 250, 2, "gt", {})[1][1, 2]
    np.testing.assert_array_equal(pairs.flow[249].numpy(), expected_flow)


def test_validation_split_is_the_first_episodes(tmp_path, fast):
    path = make_dataset.generate(tmp_path / "d.h5", "chaser2d", pairs=40 * 250, batch=8, progress=False)
    val, train = load_pairs(path, split="val"), load_pairs(path, split="train")
    assert len(val) == 2 * 250 and len(train) == 38 * 250
    assert val.pairs[0, 3, 0, 0] == 1 and train.pairs[0, 3, 0, 0] == (1 + 20) % 256  # episode 2 starts at 10 * 2


def interrupt_on_second_batch(monkeypatch):
    """The dataset rollouts raise KeyboardInterrupt on their second batch, as a Ctrl-C mid-generation would."""
    calls = []

    def dies_on_second_batch(*args):
        calls.append(args)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return fake_rollout(*args)

    monkeypatch.setattr(make_dataset, "rollout_batch", dies_on_second_batch)


def test_interrupted_run_resumes_to_the_same_file(tmp_path, fast, monkeypatch):
    whole = make_dataset.generate(tmp_path / "whole.h5", "catcher2d", "classical", pairs=5 * 250, batch=2,
                                  progress=False)
    interrupt_on_second_batch(monkeypatch)
    out = tmp_path / "resumed.h5"
    with pytest.raises(KeyboardInterrupt):
        make_dataset.generate(out, "catcher2d", "classical", pairs=5 * 250, batch=2, progress=False)
    assert not out.exists() and partial_path(out).exists()  # never a half-written final file
    with h5py.File(partial_path(out)) as f:
        assert f.attrs["complete_episodes"] == 2
    monkeypatch.setattr(make_dataset, "rollout_batch", fake_rollout)
    make_dataset.generate(out, "catcher2d", "classical", pairs=5 * 250, batch=2, progress=False)
    assert not partial_path(out).exists()
    with h5py.File(whole) as a, h5py.File(out) as b:
        for name in ("frames", "flow", "flow_gt"):
            np.testing.assert_array_equal(a[name][:], b[name][:])
        assert b.attrs["teacher_epe_vs_gt"] == pytest.approx(np.sqrt(2))  # flow_gt = flow + 1 in both channels


def test_resume_with_other_settings_is_refused(tmp_path, fast, monkeypatch):
    out = tmp_path / "d.h5"
    monkeypatch.setattr(make_dataset, "rollout_batch", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        make_dataset.generate(out, "chaser2d", pairs=500, seed=0, progress=False)
    with pytest.raises(ValueError, match="cannot resume .* delete it or rerun with the same settings"):
        make_dataset.generate(out, "chaser2d", pairs=500, seed=1, progress=False)


def test_clear_errors(tmp_path, fast):
    with pytest.raises(FileNotFoundError, match="does not exist: create it with `flowrl-flow-data"):
        load_pairs(tmp_path / "missing.h5")
    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"not an hdf5 file at all")
    with pytest.raises(ValueError, match="corrupted or not HDF5"):
        load_pairs(broken)
    path = make_dataset.generate(tmp_path / "d.h5", "chaser2d", pairs=250, progress=False)
    with pytest.raises(ValueError, match="made for task 'chaser2d', not 'catcher2d'"):
        load_pairs(path, expected_task="catcher2d")
    with pytest.raises(FileExistsError, match="overwrite=true"):
        make_dataset.generate(path, "chaser2d", pairs=250, progress=False)
    with pytest.raises(ValueError, match="unknown teacher 'flownet2'"):
        make_dataset.generate(tmp_path / "e.h5", "chaser2d", "flownet2", pairs=250, progress=False)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(ValueError, match="corrupted"):
        load_pairs(truncated)


def test_real_generation_static_arm_and_moving_ball(tmp_path):
    """One real episode: the arm never moves, so flow is non-zero only on the ball (a few pixels)."""
    path = make_dataset.generate(tmp_path / "real.h5", "chaser2d", pairs=250, batch=1, progress=False)
    data = load_pairs(path, expected_task="chaser2d")
    assert data.pairs.shape == (250, 6, 84, 84) and data.pairs.dtype == torch.uint8
    moving = data.flow.norm(dim=1) > 0.1
    # The ball is ~3 px across: a handful of moving pixels per pair, never the arm or the background.
    assert 0 < moving.sum(dim=(1, 2)).float().mean() < 20
    # A speed in [0.4, 1.0] m/s is 0.7-1.75 px per step at 174.8 px/m and 0.02 s per step.
    speeds = data.flow.norm(dim=1)[moving]
    assert 0.4 * 0.02 * 174.8 * 0.9 < speeds.median() < 1.0 * 0.02 * 174.8 * 1.1


def test_max_flow_drops_the_pairs_across_a_teleport(tmp_path, fast):
    import h5py

    path = make_dataset.generate(tmp_path / "d.h5", "catcher2d", pairs=2 * 250, batch=2, progress=False)
    with h5py.File(path, "r+") as f:  # a respawn: one pixel of episode 0, step 7 jumps 30 px (flow[t] pairs t-1, t)
        f["flow"][0, 7, :, 1, 2] = [18.0, 24.0]
    every, kept = load_pairs(path), load_pairs(path, max_flow=20.0)
    assert kept.dropped == 1 and len(kept) == len(every) - 1
    keep = torch.ones(len(every), dtype=torch.bool)
    keep[6] = False  # pair index of step 7 in episode 0 (frame gap 1: steps 1..250 are pairs 0..249)
    torch.testing.assert_close(kept.pairs, every.pairs[keep])
    torch.testing.assert_close(kept.flow, every.flow[keep])
    assert load_pairs(path, max_flow=31.0).dropped == 0  # |(18, 24)| = 30 px
    with pytest.raises(ValueError, match="positive number of pixels"):
        load_pairs(path, max_flow=0)


@pytest.mark.parametrize("task", ["catcher3d", "keepup3d"])
def test_3d_datasets_hold_the_arm_still_under_random_actions(task):
    """The authors' 3D flow sets were made with the static arm: only the ball moves."""
    from flowrl import keys
    from flowrl.envs import make_env

    env = make_env(task, num_envs=2, seed=0, **make_dataset.dataset_env_kwargs(task))
    td = env.reset()
    grip = [td[keys.STATE][:, :3].clone()]
    for _ in range(5):
        td[keys.ACTION] = torch.ones(env.action_spec.shape)  # full push on every axis
        td = env.step(td)["next"]
        grip.append(td[keys.STATE][:, :3].clone())
    moved = (torch.stack(grip) - grip[0]).abs().max().item()
    assert moved < 1e-3, f"the grip site moved {moved:.4f} m under a flow-dataset rollout"


def test_a_half_written_file_is_refused_by_name(tmp_path, fast, monkeypatch):
    interrupt_on_second_batch(monkeypatch)
    out = tmp_path / "d.h5"
    with pytest.raises(KeyboardInterrupt):
        make_dataset.generate(out, "chaser2d", pairs=8 * 250, batch=2, progress=False)
    partial = partial_path(out)
    with pytest.raises(ValueError, match=f"{partial} is an unfinished flow dataset .* rerunning the same"):
        load_pairs(partial)
    renamed = tmp_path / "renamed.h5"  # the .partial moved by hand: its 6 unwritten episodes would read as zeros
    partial.rename(renamed)
    with pytest.raises(ValueError, match="holds 2 of its 8 episodes"):
        load_pairs(renamed)


def test_bad_sizes_are_refused_before_a_partial_file_exists(tmp_path, fast):
    for kwargs, name in ((dict(pairs=0), "pairs=0"), (dict(pairs=250, batch=0), "batch=0")):
        with pytest.raises(ValueError, match=f"{name} is not valid: expected a positive integer"):
            make_dataset.generate(tmp_path / "d.h5", "chaser2d", progress=False, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_damaged_data_in_a_file_that_opens_names_the_file(tmp_path, fast):
    path = make_dataset.generate(tmp_path / "d.h5", "chaser2d", pairs=250, progress=False)
    with h5py.File(path) as f:  # where the first frame's compressed chunk lives
        offset = f["frames"].id.get_chunk_info(0).byte_offset
    raw = bytearray(path.read_bytes())
    raw[offset:offset + 64] = b"\xff" * 64
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=f"flow dataset {path} is damaged"):
        load_pairs(path)
