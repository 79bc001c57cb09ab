"""The motion transforms on non-flowrl TorchRL envs: a mock env with float pixels and dm_control from pixels."""

import pytest
import torch
from torch import nn
from torchrl.envs import Compose, ToTensorImage, TransformedEnv, check_env_specs
from torchrl.testing.mocking_classes import ContinuousActionConvMockEnv

from flowrl import keys
from flowrl.transforms import (FlowTransform, FlowVectorTransform, FrameDiffTransform, FrameStackTransform,
                               GroundTruthFlowTransform, MotionMaskTransform, StateNormTransform,
                               TargetVelocityTransform)


def test_mock_env_with_float_pixels():
    """Float pixels ([1, 7, 7]) pass through unscaled; a generic conv stands in for the flow net."""
    torch.manual_seed(0)
    conv = nn.Conv2d(2, 2, 3, padding=1)
    env = TransformedEnv(ContinuousActionConvMockEnv(), Compose(
        FrameDiffTransform(), FrameStackTransform(), FlowTransform(conv, precision="float32"), MotionMaskTransform()))
    check_env_specs(env)
    r = env.rollout(4)
    cur, prev = r["next", keys.PIXELS], r[keys.PIXELS]
    torch.testing.assert_close(r["next", keys.PIXELS_DIFF], torch.cat([cur, prev - cur], -3))
    torch.testing.assert_close(r["next", keys.PIXELS_STACK], torch.cat([cur, prev], -3))
    with torch.no_grad():
        torch.testing.assert_close(r["next", keys.FLOW], conv(torch.cat([prev, cur], -3)))
    assert r[keys.PIXELS_DIFF][0, 1:].abs().max() == 0                       # reset: zero motion
    assert env.observation_spec[keys.FLOW].shape == (2, 7, 7)


@pytest.fixture
def cartpole_pixels():
    dm_control = pytest.importorskip("dm_control")  # noqa: F841
    from dm_control import suite
    from torchrl.envs import DMControlWrapper

    try:
        env = DMControlWrapper(suite.load("cartpole", "swingup", task_kwargs={"random": 0}), from_pixels=True,
                               pixels_only=False, render_kwargs={"height": 36, "width": 36})
    except Exception as e:  # no headless GL here
        pytest.skip(f"dm_control cannot render here: {e}")
    yield env
    env.close()


def test_dm_control_from_pixels_after_to_tensor_image(cartpole_pixels):
    env = TransformedEnv(cartpole_pixels, Compose(ToTensorImage(in_keys=[keys.PIXELS]), FrameDiffTransform(),
                                                  FrameStackTransform(frame_gap=2)))
    check_env_specs(env)
    r = env.rollout(4)
    cur, prev = r["next", keys.PIXELS], r[keys.PIXELS]                      # float CHW in [0, 1]
    torch.testing.assert_close(r["next", keys.PIXELS_DIFF], torch.cat([cur, prev - cur], -3))
    two_back = torch.cat([r[keys.PIXELS][:1], r[keys.PIXELS][:-1]])        # frame t - 1 for next t, clamped
    torch.testing.assert_close(r["next", keys.PIXELS_STACK], torch.cat([cur, two_back], -3))


def test_channels_last_pixels_need_to_tensor_image(cartpole_pixels):
    with pytest.raises(ValueError, match="looks channels-last.*ToTensorImage"):
        TransformedEnv(cartpole_pixels, FrameDiffTransform()).observation_spec


def _flipped_view(key_in: str, key_out: str):
    """A second "camera": the image mirrored left-right, a view whose motion differs from the first one's."""
    from torchrl.envs import UnaryTransform

    return UnaryTransform(in_keys=[key_in], out_keys=[key_out], fn=lambda x: x.flip(-1))


@pytest.fixture
def dmc_cartpole():
    pytest.importorskip("dm_control")
    from torchrl.envs import DMControlEnv

    try:
        env = DMControlEnv("cartpole", "swingup", from_pixels=True, pixels_only=False)
        env.set_seed(0)
    except Exception as e:  # no headless GL here
        pytest.skip(f"dm_control cannot render here: {e}")
    yield env
    env.close()


def test_in_keys_two_views_on_dm_control_env_each_with_its_own_history(dmc_cartpole):
    views = [keys.PIXELS, "pixels_mirrored"]
    env = TransformedEnv(dmc_cartpole, Compose(
        ToTensorImage(in_keys=[keys.PIXELS]), _flipped_view(keys.PIXELS, "pixels_mirrored"),
        FrameStackTransform(in_keys=views, frame_gap=2), FrameDiffTransform(in_keys=views)))
    check_env_specs(env)
    r = env.rollout(4)
    for view in views:
        cur, prev = r["next", view], r[view]
        two_back = torch.cat([r[view][:1], r[view][:-1]])                   # frame t - 1 for next t, clamped
        torch.testing.assert_close(r["next", f"{view}_diff"], torch.cat([cur, prev - cur], -3))
        torch.testing.assert_close(r["next", f"{view}_stack"], torch.cat([cur, two_back], -3))
    torch.testing.assert_close(r["next", "pixels_mirrored_stack"], r["next", "pixels_stack"].flip(-1))
    assert r["next", keys.PIXELS_DIFF][1:, 3:].abs().max() > 0                # the cart moves: real motion


@pytest.fixture
def gym_pendulum():
    pytest.importorskip("gymnasium")
    from torchrl.envs import GymEnv

    try:  # a gymnasium MuJoCo env renders headless through MUJOCO_GL (classic control needs pygame)
        env = GymEnv("InvertedPendulum-v5", from_pixels=True, pixels_only=False, width=84, height=84)
        env.set_seed(0)
    except Exception as e:
        pytest.skip(f"gymnasium cannot render InvertedPendulum-v5 here: {e}")
    yield env
    env.close()


def test_gym_env_after_to_tensor_image_with_the_shipped_flow_net(gym_pendulum):
    flow = FlowTransform(task="chaser2d", with_image=True, precision="float32")
    env = TransformedEnv(gym_pendulum, Compose(ToTensorImage(in_keys=[keys.PIXELS]),
                                               FrameDiffTransform(in_keys=[keys.PIXELS]), flow))
    check_env_specs(env)
    r = env.rollout(3)
    cur, prev = r["next", keys.PIXELS], r[keys.PIXELS]
    torch.testing.assert_close(r["next", keys.PIXELS_DIFF], torch.cat([cur, prev - cur], -3))
    with torch.no_grad():
        expected = flow.flownet(torch.cat([prev, cur], -3))[0]
    torch.testing.assert_close(r["next", keys.FLOW_IMAGE], torch.cat([expected, cur], -3))


@pytest.mark.parametrize("cls", [FrameDiffTransform, FrameStackTransform, FlowTransform, MotionMaskTransform,
                                 GroundTruthFlowTransform, FlowVectorTransform, TargetVelocityTransform,
                                 StateNormTransform])
def test_singular_key_arguments_point_to_in_keys(cls):
    with pytest.raises(TypeError, match=r"takes in_keys=\[\.\.\.\] .*not in_key=; e\.g\. \w+\(in_keys=\["):
        cls(in_key=keys.PIXELS)
    with pytest.raises(TypeError, match=r"out_keys=\[\.\.\.\]"):
        cls(out_key="motion")


@pytest.mark.parametrize("cls, old, new", [(MotionMaskTransform, "image_key", "image_keys"),
                                           (GroundTruthFlowTransform, "image_key", "image_keys"),
                                           (FlowVectorTransform, "state_key", "out_keys"),
                                           (TargetVelocityTransform, "state_key", "out_keys")])
def test_renamed_key_arguments_point_to_the_new_name(cls, old, new):
    with pytest.raises(TypeError, match=rf"takes {new}=\[\.\.\.\], not {old}=; e\.g\."):
        cls(**{old: "x"})


def test_one_out_key_and_prev_key_per_in_key():
    with pytest.raises(ValueError, match="one out_key per in_key"):
        FrameDiffTransform(in_keys=["a", "b"], out_keys=["c"])
    with pytest.raises(ValueError, match="one prev_key per in_key"):
        FrameStackTransform(in_keys=["a", "b"], prev_keys=["a_prev"])
    assert FrameDiffTransform(in_keys="cam").out_keys == ["cam_diff"]           # one key, as TorchRL takes it
    assert FlowTransform(nn.Conv2d(6, 2, 1), in_keys=[("views", "top")]).out_keys == [("views", "top_flow")]
