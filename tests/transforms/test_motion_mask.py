"""MotionMaskTransform: per-component thresholds at 0.1, the [mask, image] layout, and the env checklist."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, TransformedEnv, UnaryTransform, check_env_specs

from _transform_tools import DiffFlow, actions_for, play
from flowrl import keys
from flowrl.modules import TinyFlowNet
from flowrl.transforms import FlowTransform, MotionMaskTransform


def hand_td(batch=()):
    flow = torch.tensor([[[0.1, 0.2]], [[-0.3, 0.05]]]).expand(*batch, 2, 1, 2)      # [*B, 2, 1, 2]
    image = torch.tensor([[[0, 255]], [[51, 51]], [[102, 0]]], dtype=torch.uint8).expand(*batch, 3, 1, 2)
    return TensorDict({keys.FLOW: flow, keys.PIXELS: image}, batch_size=batch)


@pytest.mark.parametrize("batch", [(), (2,), (1, 2)])
def test_transform_no_env_by_hand(batch):
    out = MotionMaskTransform()._call(hand_td(batch))[keys.MOTION_MASK]
    torch.testing.assert_close(out, torch.tensor([[[0.0, 1.0]], [[1.0, 0.0]]]).expand(*batch, 2, 1, 2))
    with_image = MotionMaskTransform(with_image=True)._call(hand_td(batch))[keys.MOTION_MASK_IMAGE]
    expected = torch.tensor([[[0.0, 1.0]], [[1.0, 0.0]], [[0.0, 1.0]], [[0.2, 0.2]], [[0.4, 0.0]]])
    torch.testing.assert_close(with_image, expected.expand(*batch, 5, 1, 2))
    higher = MotionMaskTransform(threshold=0.25)._call(hand_td(batch))[keys.MOTION_MASK]
    torch.testing.assert_close(higher[..., 1, 0, 0], torch.ones(batch))             # |-0.3| > 0.25
    torch.testing.assert_close(higher[..., 0, 0, 1], torch.zeros(batch))            # 0.2 <= 0.25


def test_transform_compose_and_env(envs):
    """After a FlowTransform on the env, the mask is the thresholded flow key, at reset, step and partial reset."""
    chain = Compose(FlowTransform(DiffFlow(), precision="float32"), MotionMaskTransform(threshold=0.02),
                    MotionMaskTransform(threshold=0.02, with_image=True))
    env = TransformedEnv(envs(num_envs=2), chain)
    check_env_specs(env)
    spec = env.observation_spec[keys.MOTION_MASK_IMAGE]
    assert spec.shape == (2, 5, 84, 84) and spec.dtype == torch.float32
    moving = 0
    for _, td in play(env, actions_for(env, 3), resets={0: [False, True]}):
        mask = (td[keys.FLOW].abs() > 0.02).float()
        torch.testing.assert_close(td[keys.MOTION_MASK], mask, rtol=0, atol=0)
        torch.testing.assert_close(td[keys.MOTION_MASK_IMAGE], torch.cat([mask, td[keys.PIXELS] / 255], -3))
        moving += int(mask.sum())
    assert moving > 0


def test_transform_rb_applies_to_root_and_next(envs):
    env = TransformedEnv(envs(num_envs=2), Compose(FlowTransform(TinyFlowNet(6)), MotionMaskTransform()))
    online = env.rollout(2)
    rb = ReplayBuffer(storage=LazyTensorStorage(2), transform=MotionMaskTransform(), batch_size=2)
    rb.extend(online.exclude(keys.MOTION_MASK, ("next", keys.MOTION_MASK)))
    assert keys.MOTION_MASK not in rb.storage[:].keys()        # no inverse: stored as given
    sample = rb.sample()
    torch.testing.assert_close(sample[keys.MOTION_MASK], (sample[keys.FLOW].abs() > 0.1).float())
    torch.testing.assert_close(sample["next", keys.MOTION_MASK], (sample["next", keys.FLOW].abs() > 0.1).float())


def test_bad_arguments_raise_actionable_errors(envs):
    with pytest.raises(ValueError, match="threshold must be a non-negative"):
        MotionMaskTransform(threshold=-0.1)
    with pytest.raises(KeyError, match="reads 'flow', which the env does not emit"):
        TransformedEnv(envs(), MotionMaskTransform()).reset()


def test_several_flow_keys_are_each_masked_as_alone():
    """Two views' flows with their own images: each output is what a one-key transform writes, by hand for view a."""
    td = hand_td((2,))
    td["a_flow"], td["a"] = td[keys.FLOW], td[keys.PIXELS]
    td["b_flow"], td["b"] = -3 * td[keys.FLOW], 255 - td[keys.PIXELS]
    both = MotionMaskTransform(in_keys=["a_flow", "b_flow"], with_image=True, image_keys=["a", "b"])
    assert both.out_keys == ["a_flow_mask_image", "b_flow_mask_image"]
    assert both.in_keys == ["a_flow", "b_flow", "a", "b"]                       # everything it reads
    out = both._call(td.clone())
    expected_a = torch.tensor([[[0.0, 1.0]], [[1.0, 0.0]], [[0.0, 1.0]], [[0.2, 0.2]], [[0.4, 0.0]]])
    torch.testing.assert_close(out["a_flow_mask_image"], expected_a.expand(2, 5, 1, 2))
    alone = MotionMaskTransform(in_keys=["b_flow"], out_keys=["m"], with_image=True, image_keys=["b"])._call(td.clone())
    torch.testing.assert_close(out["b_flow_mask_image"], alone["m"])
    # |-3 * flow| > 0.1: all four components; the image is 255 - pixels
    torch.testing.assert_close(out["b_flow_mask_image"][:, :2], torch.ones(2, 2, 1, 2))
    shared = MotionMaskTransform(in_keys=["a_flow", "b_flow"], out_keys=["ma", "mb"])._call(td.clone())
    torch.testing.assert_close(shared["mb"], torch.ones(2, 2, 1, 2))           # no image: the masks alone
    assert MotionMaskTransform(in_keys=["a_flow", "b_flow"], with_image=True).image_keys == [keys.PIXELS] * 2


def test_several_flow_keys_on_the_env(envs):
    """One FlowTransform per camera key feeding one two-key mask: the specs declare both, check_env_specs agrees."""
    views = ["view_a", "view_b"]
    copy_views = [UnaryTransform(in_keys=[keys.PIXELS], out_keys=[v], fn=lambda x: x.clone()) for v in views]
    env = TransformedEnv(envs(num_envs=2), Compose(*copy_views, FlowTransform(DiffFlow(), in_keys=views,
                                                                                 precision="float32"),
                                                   MotionMaskTransform(in_keys=["view_a_flow", "view_b_flow"],
                                                                       threshold=0.02)))
    check_env_specs(env)
    td = env.rollout(3)["next"]
    for v in views:
        torch.testing.assert_close(td[f"{v}_flow_mask"], (td[f"{v}_flow"].abs() > 0.02).float(), rtol=0, atol=0)


def test_mismatched_key_lists_are_refused_in_one_line():
    with pytest.raises(ValueError, match="needs one out_key per in_key, got in_keys=\\['a', 'b'\\] and out_keys=\\['c'\\]"):
        MotionMaskTransform(in_keys=["a", "b"], out_keys=["c"])
    with pytest.raises(ValueError, match="needs one image_key per in_key"):
        MotionMaskTransform(in_keys=["a", "b", "c"], with_image=True, image_keys=["x", "y"])
