"""GroundTruthFlowTransform: [flow_gt, image] in FlowTransform's layout, by hand and on an env with gt_flow=True."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv, check_env_specs

from _transform_tools import DiffFlow, actions_for, play
from flowrl import keys
from flowrl.transforms import FlowTransform, GroundTruthFlowTransform, MotionMaskTransform


def gt_env(envs, **kwargs):
    try:
        return envs(gt_flow=True, **kwargs)
    except TypeError as e:
        pytest.skip(f"make_env has no gt_flow option yet ({e})")


@pytest.mark.parametrize("batch", [(), (2,), (2, 2)])
def test_transform_no_env_by_hand(batch):
    flow = torch.tensor([[[1.5, -2.0]], [[0.0, 3.25]]]).expand(*batch, 2, 1, 2)
    image = torch.tensor([[[255, 0]], [[51, 102]], [[0, 0]]], dtype=torch.uint8).expand(*batch, 3, 1, 2)
    td = TensorDict({keys.FLOW_GT: flow, keys.PIXELS: image}, batch_size=batch)
    out = GroundTruthFlowTransform()._call(td.clone())[keys.FLOW_IMAGE]
    expected = torch.tensor([[[1.5, -2.0]], [[0.0, 3.25]], [[1.0, 0.0]], [[0.2, 0.4]], [[0.0, 0.0]]])
    torch.testing.assert_close(out, expected.expand(*batch, 5, 1, 2))
    alone = Compose(GroundTruthFlowTransform(with_image=False), MotionMaskTransform(threshold=1.0))._call(td.clone())
    torch.testing.assert_close(alone[keys.FLOW], flow)
    expected_mask = torch.tensor([[[1.0, 1.0]], [[0.0, 1.0]]]).expand(*batch, 2, 1, 2)
    torch.testing.assert_close(alone[keys.MOTION_MASK], expected_mask)


def test_same_layout_as_the_flow_agent(envs):
    """Same key, shape and channel order as FlowTransform(with_image=True); values are the env's flow_gt."""
    env = TransformedEnv(gt_env(envs, num_envs=2),
                         Compose(GroundTruthFlowTransform(),
                                 FlowTransform(DiffFlow(), with_image=True, out_keys=["pred"])))
    check_env_specs(env)
    assert env.observation_spec[keys.FLOW_IMAGE].shape == env.observation_spec["pred"].shape == (2, 5, 84, 84)
    for kind, td in play(env, actions_for(env, 3), resets={1: [False, True]}):
        torch.testing.assert_close(td[keys.FLOW_IMAGE][:, :2], td[keys.FLOW_GT], rtol=0, atol=0)
        torch.testing.assert_close(td[keys.FLOW_IMAGE][:, 2:], td["pred"][:, 2:], rtol=0, atol=0)


def test_forward_on_stored_data(envs):
    rollout = gt_env(envs, num_envs=2).rollout(2)
    out = GroundTruthFlowTransform()(rollout)
    torch.testing.assert_close(out["next", keys.FLOW_IMAGE][..., :2, :, :], rollout["next", keys.FLOW_GT])
    assert out[keys.FLOW_IMAGE][:, 0, :2].abs().max() == 0          # first frame of an episode: no motion


def test_missing_env_key_raises(envs):
    with pytest.raises(KeyError, match="reads 'flow_gt', which the env does not emit"):
        TransformedEnv(envs(), GroundTruthFlowTransform()).reset()


def test_several_flow_keys_are_each_handled_as_alone():
    flow = torch.tensor([[[1.5, -2.0]], [[0.0, 3.25]]])
    image = torch.tensor([[[255, 0]], [[51, 102]], [[0, 0]]], dtype=torch.uint8)
    td = TensorDict({"top_flow_gt": flow, "side_flow_gt": 2 * flow, "top": image, "side": 255 - image}, batch_size=())
    both = GroundTruthFlowTransform(in_keys=["top_flow_gt", "side_flow_gt"], image_keys=["top", "side"])
    assert both.out_keys == ["top_flow_gt_image", "side_flow_gt_image"]
    out = both._call(td.clone())
    torch.testing.assert_close(out["top_flow_gt_image"], torch.cat([flow, image / 255], 0))
    torch.testing.assert_close(out["side_flow_gt_image"], torch.cat([2 * flow, (255 - image) / 255], 0))
    plain = GroundTruthFlowTransform(in_keys=["top_flow_gt", "side_flow_gt"], out_keys=["top_flow", "side_flow"],
                                     with_image=False)._call(td.clone())
    torch.testing.assert_close(plain["side_flow"], 2 * flow)
    with pytest.raises(ValueError, match="has no default out_keys for in_keys=\\['top_flow_gt'\\].*pass out_keys="):
        GroundTruthFlowTransform(in_keys=["top_flow_gt"], with_image=False)
