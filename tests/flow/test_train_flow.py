"""TinyFlowNet training: the code's schedule, deterministic sampling, exact resume, and the NaN guard."""

import numpy as np
import pytest
import torch

from flowrl.flow import train_flow
from flowrl.flow.dataset import DatasetMeta, DatasetWriter
from flowrl.flow.train_flow import FlowSchedule, NonFiniteLossError, batch_indices, train
from flowrl.modules.tinyflownet import load_tinyflownet
from flowrl.run_logger import RunLogger


def square_dataset(path, episodes=4, steps=6, size=8):
    """A 2x2 white square moving one pixel right per step on black frames; backward flow dx = -1 on it."""
    meta = DatasetMeta("chaser2d", "gt", 1, 0, episodes, steps)
    writer = DatasetWriter(path, meta, (3, size, size), (2, size, size), with_gt=False)
    frames = np.zeros((episodes, steps + 1, 3, size, size), np.uint8)
    flow = np.zeros((episodes, steps + 1, 2, size, size), np.float32)
    for e in range(episodes):
        for t in range(steps + 1):
            x, y = t % (size - 1), e % (size - 1)
            frames[e, t, :, y:y + 2, x:x + 2] = 255
            if t:
                flow[e, t, 0, y:y + 2, x:x + 2] = -1.0
    writer.write(0, frames, flow)
    return writer.finish()


def test_schedule_is_the_codes_piecewise_constant_halving():
    s = FlowSchedule()
    assert [s.lr_at(k) for k in (1, 200_000, 200_001, 300_000, 300_001, 400_001, 500_001, 600_000)] == pytest.approx(
        [1e-4, 1e-4, 5e-5, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6, 6.25e-6])


def test_each_epoch_visits_every_pair_once_in_a_seeded_order():
    epoch = torch.cat([batch_indices(24, 8, k, seed=3) for k in range(3)])
    assert sorted(epoch.tolist()) == list(range(24))
    assert torch.equal(epoch, torch.cat([batch_indices(24, 8, k, seed=3) for k in range(3)]))
    assert not torch.equal(epoch, torch.cat([batch_indices(24, 8, k, seed=3) for k in range(3, 6)]))


def test_resume_continues_exactly(tmp_path):
    data = square_dataset(tmp_path / "d.h5")
    kwargs = dict(batch_size=4, val_every=2, checkpoint_every=2, progress=False)
    train("chaser2d", data, tmp_path / "straight", FlowSchedule(steps=6, first_halving=2, halving_every=2), **kwargs)
    # A run killed after step 4: its last checkpoint is step 4 and it logged a step-5 row nobody will keep.
    killed = tmp_path / "killed"
    train("chaser2d", data, killed, FlowSchedule(steps=4, first_halving=2, halving_every=2), **kwargs)
    RunLogger(killed, "logs").log_metrics({"train/loss": 123.0}, 5)
    train("chaser2d", data, killed, FlowSchedule(steps=6, first_halving=2, halving_every=2), **kwargs)
    a = load_tinyflownet(tmp_path / "straight" / "tinyflownet.pt", expected_task="chaser2d")
    b = load_tinyflownet(killed / "tinyflownet.pt")
    for (name, x), y in zip(a.net.state_dict().items(), b.net.state_dict().values()):
        torch.testing.assert_close(x, y, rtol=0, atol=0, msg=name)
    rows = RunLogger(killed, "logs").read_scalar("train/loss")
    assert [step for step, _ in rows] == [2, 4, 6]
    assert rows == RunLogger(tmp_path / "straight", "logs").read_scalar("train/loss")[:1] + rows[1:]
    assert a.meta["train_pairs"] == 3 * 6 and a.meta["val_pairs"] == 6 and a.meta["steps"] == 6


def test_non_finite_loss_stops_with_the_last_good_checkpoint(tmp_path, monkeypatch):
    data = square_dataset(tmp_path / "d.h5")
    out = tmp_path / "run"
    train("chaser2d", data, out, FlowSchedule(steps=2), batch_size=4, checkpoint_every=2, progress=False)
    good = torch.load(out / "train_state.pt", weights_only=True)
    monkeypatch.setattr(train_flow, "flow_loss", lambda *a, **k: torch.tensor(float("nan")))
    with pytest.raises(NonFiniteLossError, match="loss is nan at step 3; the last good checkpoint .* is kept"):
        train("chaser2d", data, out, FlowSchedule(steps=4), batch_size=4, checkpoint_every=2, progress=False)
    assert torch.load(out / "train_state.pt", weights_only=True)["step"] == good["step"] == 2


def test_wrong_task_dataset_is_refused(tmp_path):
    data = square_dataset(tmp_path / "d.h5")
    with pytest.raises(ValueError, match="made for task 'chaser2d', not 'catcher2d'"):
        train("catcher2d", data, tmp_path / "run", FlowSchedule(steps=1), progress=False)


def test_eval_reports_the_metrics_of_the_checkpoint_and_draws_panels(tmp_path):
    from flowrl.flow.eval_flow import evaluate_checkpoint
    from flowrl.flow.losses import flow_metrics
    from flowrl.flow.dataset import load_pairs

    data = square_dataset(tmp_path / "d.h5", episodes=20)
    train("chaser2d", data, tmp_path / "run", FlowSchedule(steps=2), batch_size=4, progress=False)
    # float32 pinned: "auto" runs bf16 on a CPU with native bf16 units, whose rounding the plain forward below lacks
    metrics = evaluate_checkpoint(tmp_path / "run" / "tinyflownet.pt", data, tmp_path / "eval", panels=1,
                                  precision="float32")
    val = load_pairs(data, split="val")
    net = load_tinyflownet(tmp_path / "run" / "tinyflownet.pt").net
    with torch.no_grad():
        expected = flow_metrics(net(val.pairs.float() / 255)[0], val.flow)
    assert metrics["pairs"] == len(val) == 6 and metrics["precision"] == "float32"
    assert metrics["epe"] == pytest.approx(expected["epe"]) and metrics["epe_zero_moving"] == pytest.approx(1.0)
    assert (tmp_path / "eval" / "pair_0_view0.png").exists() and (tmp_path / "eval" / "metrics.json").exists()
    from flowrl.modules.tinyflownet import TinyFlowNet, save_tinyflownet

    save_tinyflownet(tmp_path / "other.pt", TinyFlowNet(6), "catcher2d")
    with pytest.raises(ValueError, match="TinyFlowNet for task 'catcher2d', not 'chaser2d'"):
        evaluate_checkpoint(tmp_path / "other.pt", data, tmp_path / "eval2")


def test_a_garbage_train_state_and_a_batch_larger_than_the_data_are_one_line_errors(tmp_path):
    data = square_dataset(tmp_path / "d.h5")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "train_state.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match=r"train_state.pt is not a readable checkpoint .*: not a torch checkpoint"):
        train("chaser2d", data, tmp_path / "run", FlowSchedule(steps=1), progress=False)
    with pytest.raises(ValueError, match=r"batch_size=100 is not valid: expected 1 to the 18 training pairs"):
        train("chaser2d", data, tmp_path / "other", FlowSchedule(steps=1), batch_size=100, progress=False)
    assert not (tmp_path / "other").exists()
