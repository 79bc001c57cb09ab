"""The shipped TinyFlowNets (package data) predict the exact flow of episodes they were never trained on."""

import pytest
import torch

from flowrl.envs import TASKS
from flowrl.flow.losses import flow_metrics
from flowrl.flow.make_dataset import dataset_env_kwargs, rollout_batch
from flowrl.flow.train_flow import predict_flow
from flowrl.modules import load_tinyflownet
from flowrl.modules.precision import resolve_precision
from flowrl.transforms.flow import CHECKPOINT_DIR

SHIPPED = sorted(p.stem for p in CHECKPOINT_DIR.glob("*.pt"))
TWO_D = {"chaser2d", "catcher2d", "chaser2d_multitexture"}
MAX_FLOW = 20.0  # px: pairs across a respawn teleport, left out as flowrl-flow-train and -eval do


def test_every_2d_task_has_a_shipped_net():
    assert TWO_D <= set(SHIPPED)


@pytest.mark.parametrize("task", SHIPPED)
def test_shipped_net_beats_zero_flow_on_unseen_episodes(task):
    loaded = load_tinyflownet(CHECKPOINT_DIR / f"{task}.pt", expected_task=task)
    gap = TASKS[task].DEFAULT_FRAME_GAP
    # Seed 10**6: far from the datasets' seeds 0..episodes, so these episodes are new to the net
    frames, flow, _ = rollout_batch(task, num_envs=2, seed=10**6, steps=40, frame_gap=gap, teacher="gt",
                                    env_kwargs=dataset_env_kwargs(task))
    frames, flow = torch.from_numpy(frames), torch.from_numpy(flow)
    prev, cur, target = frames[:, :-gap].flatten(0, 1), frames[:, gap:].flatten(0, 1), flow[:, gap:].flatten(0, 1)
    keep = target.flatten(1).abs().amax(1) <= MAX_FLOW
    assert loaded.net.in_channels == 2 * cur.shape[1]
    # In the precision FlowTransform runs it in on this machine (bf16 only with native bf16 units)
    pred = predict_flow(loaded.net, torch.cat([prev[keep], cur[keep]], dim=1), resolve_precision("auto"))
    m = flow_metrics(pred, target[keep])
    assert m["moving_fraction"] > 0
    # 2D: the README's 0.3x target on the held-out split, with slack for 80 fresh pairs; 3D and locomotion
    # (short CPU training, no target to meet): at least 10% better than predicting no motion
    bound = 0.4 if task in TWO_D else 0.9
    assert m["epe_moving"] <= bound * m["epe_zero_moving"], m
