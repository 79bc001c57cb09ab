"""FlowTransform: the flow-net call (pair order, batching, precision, devices), checkpoints, and the env checklist."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, StepCounter, TransformedEnv, check_env_specs

import flowrl.transforms.flow as flow_module
from _transform_tools import DiffFlow, actions_for, play
from flowrl import keys
from flowrl.modules import TinyFlowNet, save_tinyflownet
from flowrl.transforms import FlowTransform, load_flow_net, shipped_flow_checkpoints
from flowrl.transforms import functional as F


def frames(prev_values, cur_values, batch):
    """uint8 [*batch, 3, 2, 2] frames with the given per-channel values."""
    def make(values):
        return torch.tensor(values, dtype=torch.uint8).reshape(3, 1, 1).expand(*batch, 3, 2, 2).clone()
    return make(prev_values), make(cur_values)


def test_transform_no_env_by_hand_and_one_forward_for_all_envs():
    net = DiffFlow()
    t = FlowTransform(net, precision="float32")
    prev, cur = frames((0, 51, 255), (102, 0, 255), batch=(2, 3))
    t._reset(TensorDict(batch_size=(2, 3)), TensorDict({keys.PIXELS: prev}, batch_size=(2, 3)))
    out = t._call(TensorDict({keys.PIXELS: cur}, batch_size=(2, 3)))[keys.FLOW]
    assert out.shape == (2, 3, 2, 2, 2) and out.dtype == torch.float32
    torch.testing.assert_close(out[..., 0, :, :], torch.full((2, 3, 2, 2), 0.4))      # (102 - 0) / 255
    torch.testing.assert_close(out[..., 1, :, :], torch.full((2, 3, 2, 2), -0.2))     # (0 - 51) / 255
    assert net.calls == [6, 6]                                                        # reset + step, 6 envs each


def test_with_image_is_flow_then_current_image():
    t = FlowTransform(DiffFlow(), precision="float32", with_image=True)
    prev, cur = frames((0, 0, 0), (51, 102, 255), batch=())
    t._reset(TensorDict(), TensorDict({keys.PIXELS: prev}))
    out = t._call(TensorDict({keys.PIXELS: cur}))[keys.FLOW_IMAGE]
    torch.testing.assert_close(out[:, 0, 0], torch.tensor([0.2, 0.4, 0.2, 0.4, 1.0]))


def test_output_is_an_ordinary_tensor_a_trained_network_can_use():
    t = FlowTransform(TinyFlowNet(6, generator=torch.Generator().manual_seed(0)))
    x = torch.randint(0, 256, (2, 3, 8, 8), dtype=torch.uint8, generator=torch.Generator().manual_seed(1))
    flow = t._reset(TensorDict(batch_size=(2,)), TensorDict({keys.PIXELS: x}, batch_size=(2,)))[keys.FLOW]
    assert not flow.is_inference() and not flow.requires_grad and flow.is_contiguous()
    conv = nn.Conv2d(2, 1, 3)
    conv(flow).sum().backward()                      # would raise for an inference tensor
    assert conv.weight.grad is not None


def test_bf16_is_within_one_percent_of_float32(envs):
    env = envs(num_envs=4)
    td = env.reset()
    nxt = env.step(td.set(keys.ACTION, actions_for(env, 1)[0]))["next"]
    pair = F.flow_net_pair(td[keys.PIXELS], nxt[keys.PIXELS])
    net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0))
    fast = FlowTransform(net, precision="bf16").predict(pair)
    exact = FlowTransform(net, precision="float32", channels_last=False).predict(pair)
    assert (fast - exact).norm() / exact.norm() <= 0.01


def test_net_stays_on_its_device_and_out_of_the_state_dict():
    net = TinyFlowNet(6)
    t = FlowTransform(net, device="cpu")
    t.to("meta")                                        # what TransformedEnv does with the env's device
    assert t.flownet is net and next(net.parameters()).device.type == "cpu"
    assert t.state_dict() == {} and not net.training and not any(p.requires_grad for p in net.parameters())


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_flow_on_cpu_images_comes_back_on_cpu():
    net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0))
    x = torch.rand(8, 6, 84, 84, generator=torch.Generator().manual_seed(1))
    exact = FlowTransform(net, precision="float32", channels_last=False).predict(x)
    gpu = FlowTransform(net, device="cuda", precision="float32").predict(x)
    assert gpu.device.type == "cpu"
    torch.testing.assert_close(gpu, exact, rtol=1e-3, atol=1e-4)


def test_checkpoints_by_path_and_by_task(tmp_path, monkeypatch):
    net = TinyFlowNet(6, generator=torch.Generator().manual_seed(0))
    path = tmp_path / "chaser2d.pt"
    save_tinyflownet(path, net, task="chaser2d", meta={})
    loaded = FlowTransform(checkpoint=path, task="chaser2d").flownet
    torch.testing.assert_close(loaded.conv_1.weight, net.conv_1.weight)
    with pytest.raises(ValueError, match="holds a TinyFlowNet for task 'chaser2d', not 'catcher2d'"):
        FlowTransform(checkpoint=path, task="catcher2d")
    with pytest.raises(ValueError, match="for 6 input channels, not 12"):
        load_flow_net(checkpoint=path, in_channels=12)
    monkeypatch.setattr(flow_module, "CHECKPOINT_DIR", tmp_path)
    assert shipped_flow_checkpoints() == ["chaser2d"]
    torch.testing.assert_close(FlowTransform(task="chaser2d").flownet.flow.weight, net.flow.weight)
    with pytest.raises(FileNotFoundError, match=r"no shipped TinyFlowNet for task 'catcher2d'.*: \['chaser2d'\]"):
        FlowTransform(task="catcher2d")
    monkeypatch.setattr(flow_module, "CHECKPOINT_DIR", tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="available: none"):
        FlowTransform(task="chaser2d")


def test_keepup3d_high_penalty_shares_keepup3ds_net(tmp_path, monkeypatch):
    net = TinyFlowNet(12, generator=torch.Generator().manual_seed(1))
    save_tinyflownet(tmp_path / "keepup3d.pt", net, task="keepup3d", meta={})
    monkeypatch.setattr(flow_module, "CHECKPOINT_DIR", tmp_path)
    assert shipped_flow_checkpoints() == ["keepup3d", "keepup3d_high_penalty"]
    shared = load_flow_net(task="keepup3d_high_penalty", in_channels=12)
    torch.testing.assert_close(shared.flow.weight, net.flow.weight)
    by_path = load_flow_net(task="keepup3d_high_penalty", checkpoint=tmp_path / "keepup3d.pt")
    torch.testing.assert_close(by_path.flow.weight, net.flow.weight)
    with pytest.raises(ValueError, match="not 'catcher3d'"):
        load_flow_net(task="catcher3d", checkpoint=tmp_path / "keepup3d.pt")
    own = TinyFlowNet(12, generator=torch.Generator().manual_seed(2))  # one trained on the variant itself also fits
    save_tinyflownet(tmp_path / "own.pt", own, task="keepup3d_high_penalty", meta={})
    torch.testing.assert_close(load_flow_net(task="keepup3d_high_penalty", checkpoint=tmp_path / "own.pt").flow.weight,
                               own.flow.weight)
    save_tinyflownet(tmp_path / "other.pt", own, task="catcher3d", meta={})
    with pytest.raises(ValueError, match="for task 'catcher3d', not 'keepup3d_high_penalty'"):
        load_flow_net(task="keepup3d_high_penalty", checkpoint=tmp_path / "other.pt")


def test_bad_arguments_raise_actionable_errors(envs):
    with pytest.raises(ValueError, match="either flownet or checkpoint/task"):
        FlowTransform(TinyFlowNet(6), task="chaser2d")
    with pytest.raises(ValueError, match="unknown precision 'fp16'"):
        FlowTransform(TinyFlowNet(6), precision="fp16")
    with pytest.raises(TypeError, match="must be an nn.Module"):
        FlowTransform(lambda pair: pair)
    with pytest.raises(ValueError, match="takes 12 input channels but 'pixels' pairs have 6"):
        TransformedEnv(envs(), FlowTransform(TinyFlowNet(12))).reset()


def test_transform_env_specs_and_partial_reset(envs):
    """TinyFlowNet on the env passes check_env_specs; with DiffFlow the values follow the env's own history."""
    check_env_specs(TransformedEnv(envs(num_envs=2), FlowTransform(TinyFlowNet(6), with_image=True)))
    env = TransformedEnv(envs(num_envs=2, prev_pixels=True), FlowTransform(DiffFlow(), precision="float32"))
    assert env.observation_spec[keys.FLOW].shape == (2, 2, 84, 84)
    for _, td in play(env, actions_for(env, 3), resets={1: [True, False]}):
        prev, cur = F.to_unit_float(td[keys.PIXELS_PREV]), F.to_unit_float(td[keys.PIXELS])
        torch.testing.assert_close(td[keys.FLOW], cur[:, :2] - prev[:, :2])


def test_transform_rb_equals_online(envs):
    env = TransformedEnv(envs(num_envs=2), Compose(StepCounter(max_steps=2),
                                                   FlowTransform(DiffFlow(), precision="float32", with_image=True)))
    online = env.rollout(4, break_when_any_done=False)
    rb = ReplayBuffer(storage=LazyTensorStorage(2), transform=FlowTransform(DiffFlow(), with_image=True), batch_size=2)
    rb.extend(online.exclude(keys.FLOW_IMAGE, ("next", keys.FLOW_IMAGE)))
    sample = rb.sample()
    order = [0 if torch.equal(row[keys.PIXELS], online[0][keys.PIXELS]) else 1 for row in sample]
    torch.testing.assert_close(sample[keys.FLOW_IMAGE], online[order][keys.FLOW_IMAGE])
    torch.testing.assert_close(sample["next", keys.FLOW_IMAGE], online[order]["next", keys.FLOW_IMAGE])
