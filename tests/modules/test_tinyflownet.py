"""TinyFlowNet: the authors' architecture (docs/fidelity.md TFN1), TF padding, init, input helper, checkpoints."""

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from flowrl.modules import TinyFlowNet, flow_net_input, load_tinyflownet, save_tinyflownet


# (in, out, kernel) of every layer as the authors' graph has them; "out" is the flow channel count.
def _layer_table(in_channels, variant):
    out = in_channels // 3
    last_in = 16 + 64 + (out if variant == "code" else 0)
    return [(in_channels, 64, 3), (64, 64, 3), (64, 128, 3), (128, 128, 3), (128, 128, 3),
            (128, 32, 4), (160, out, 3), (160, 16, 4), (last_in, out, 3)]


def _gen(seed=0):
    return torch.Generator().manual_seed(seed)


@pytest.mark.parametrize(
    "in_channels,variant,expected",
    [(6, "code", 520_376), (12, "code", 528_264),
     # Paper Table S3: the last conv lacks the upflow input, 2 (or 4) x out x 9 fewer weights.
     (6, "paper", 520_376 - 2 * 2 * 9), (12, "paper", 528_264 - 4 * 4 * 9)],
)
def test_parameter_count(in_channels, variant, expected):
    by_hand = sum(cin * cout * k * k + cout for cin, cout, k in _layer_table(in_channels, variant))
    assert by_hand == expected
    net = TinyFlowNet(in_channels, variant)
    assert sum(p.numel() for p in net.parameters()) == expected


@pytest.mark.parametrize("in_channels", [6, 12])
def test_shapes_and_leading_batch_dims(in_channels):
    net = TinyFlowNet(in_channels, generator=_gen())
    pair = torch.rand(2, 3, in_channels, 84, 84, generator=_gen(1))
    flow, upflow = net(pair)
    assert flow.shape == upflow.shape == (2, 3, in_channels // 3, 84, 84)
    flat_flow, flat_up = net(pair.reshape(6, in_channels, 84, 84))
    torch.testing.assert_close(flow.reshape(6, -1, 84, 84), flat_flow)
    torch.testing.assert_close(upflow.reshape(6, -1, 84, 84), flat_up)
    single, _ = net(pair[1, 2])  # no batch dim at all
    torch.testing.assert_close(single, flow[1, 2], rtol=1e-5, atol=1e-6)


def _reference_forward(net, x):
    """The §2 graph written independently: TF-SAME stride 2 = the stride-1 SAME conv sampled at odd positions."""
    leaky = lambda t: torch.where(t > 0, t, 0.1 * t)  # noqa: E731
    conv = lambda m, t, s=1: F.conv2d(t, m.weight, m.bias, padding=1)[..., (s - 1)::s, (s - 1)::s]  # noqa: E731
    up = lambda m, t: F.conv_transpose2d(t, m.weight, m.bias, stride=2, padding=1)  # noqa: E731
    skip1 = leaky(conv(net.conv_1, x))
    skip05 = leaky(conv(net.conv_3, leaky(conv(net.conv_2, skip1, 2))))
    h = leaky(conv(net.conv_5, leaky(conv(net.conv_4, skip05, 2))))
    tmp = torch.cat([leaky(up(net.upconv_6, h)), skip05], 1)
    flow05 = leaky(conv(net.flow05, tmp))
    upflow = flow05.repeat_interleave(2, dim=-2).repeat_interleave(2, dim=-1)
    last = [leaky(up(net.upconv_8, tmp)), skip1] + ([upflow] if net.variant == "code" else [])
    return leaky(conv(net.flow, torch.cat(last, 1))), upflow


@pytest.mark.parametrize("in_channels,variant", [(6, "code"), (6, "paper"), (12, "code")])
def test_forward_matches_reference_graph(in_channels, variant):
    net = TinyFlowNet(in_channels, variant, generator=_gen(2))
    x = torch.rand(2, in_channels, 84, 84, generator=_gen(3))
    flow, upflow = net(x)
    ref_flow, ref_up = _reference_forward(net, x)
    torch.testing.assert_close(flow, ref_flow, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(upflow, ref_up, rtol=1e-4, atol=1e-6)


def test_stride2_conv_pads_like_tf_same():
    """TF SAME, stride 2, even size: output o reads input rows/cols 2o, 2o+1, 2o+2 (0 pad before, 1 after)."""
    conv = TinyFlowNet(6, generator=_gen(4)).conv_2
    x = torch.rand(1, 64, 6, 6, generator=_gen(5))
    w, b = conv.weight.detach().numpy(), conv.bias.detach().numpy()
    padded = np.zeros((64, 7, 7), dtype=np.float64)
    padded[:, :6, :6] = x[0].numpy()
    expected = np.empty((64, 3, 3))
    for i in range(3):
        for j in range(3):
            patch = padded[:, 2 * i : 2 * i + 3, 2 * j : 2 * j + 3]
            expected[:, i, j] = np.einsum("oikl,ikl->o", w, patch) + b
    np.testing.assert_allclose(conv(x)[0].detach().numpy(), expected, rtol=1e-5, atol=1e-5)


def test_upconv_is_the_adjoint_of_a_tf_same_stride2_conv():
    """TF's conv2d_transpose is defined as the gradient of conv2d; for 4x4/2 SAME that conv pads 1 before, 1 after."""
    up = TinyFlowNet(6, generator=_gen(6)).upconv_6
    x = torch.rand(1, 128, 5, 5, generator=_gen(7), dtype=torch.float64)
    y = torch.rand(1, 32, 10, 10, generator=_gen(8), dtype=torch.float64)
    w = up.weight.detach().double()
    lhs = (F.conv_transpose2d(x, w, stride=2, padding=1) * y).sum()  # the module's layer, bias left out
    rhs = (x * F.conv2d(F.pad(y, (1, 1, 1, 1)), w, stride=2)).sum()
    torch.testing.assert_close(lhs, rhs)
    out = up(x.float())
    torch.testing.assert_close(out, F.conv_transpose2d(x.float(), up.weight, up.bias, stride=2, padding=1))
    assert out.shape == (1, 32, 10, 10)


def test_both_flow_outputs_are_leaky_rectified():
    net = TinyFlowNet(6, generator=_gen(9))
    with torch.no_grad():
        for layer in (net.flow05, net.flow):
            layer.weight.zero_()
            layer.bias.fill_(-1.0)
    flow, upflow = net(torch.rand(1, 6, 84, 84, generator=_gen(10)))
    torch.testing.assert_close(flow, torch.full_like(flow, -0.1))
    torch.testing.assert_close(upflow, torch.full_like(upflow, -0.1))


def test_upflow_is_nearest_upsampled_and_feeds_the_last_layer_only_in_code_variant():
    x = torch.rand(1, 6, 84, 84, generator=_gen(11))
    for variant, should_change in (("code", True), ("paper", False)):
        net = TinyFlowNet(6, variant, generator=_gen(12))
        with torch.no_grad():
            net.flow05.bias.fill_(1.0)  # keep flow05 in the linear part of its LeakyReLU
        flow_a, upflow = net(x)
        blocks = upflow.unflatten(-1, (42, 2)).unflatten(-3, (42, 2))  # [1, 2, 42, 2, 42, 2]
        torch.testing.assert_close(blocks, blocks[:, :, :, :1, :, :1].expand_as(blocks))
        with torch.no_grad():
            net.flow05.bias.add_(0.5)
        flow_b, _ = net(x)
        assert (not torch.equal(flow_a, flow_b)) == should_change


def test_glorot_uniform_init_and_zero_bias():
    net = TinyFlowNet(6, generator=_gen(13))
    # conv_1's limit as the TF graph has it.
    assert math.sqrt(6 / (9 * 6 + 9 * 64)) == pytest.approx(0.0976, abs=5e-5)
    for name, (cin, cout, k) in zip(
        ["conv_1", "conv_2", "conv_3", "conv_4", "conv_5", "upconv_6", "flow05", "upconv_8", "flow"],
        _layer_table(6, "code"),
    ):
        layer = getattr(net, name)
        limit = math.sqrt(6 / (k * k * cin + k * k * cout))
        w = layer.weight.detach()
        assert w.abs().max() <= limit
        assert w.abs().max() > 0.9 * limit  # uniform on [-limit, limit]: thousands of draws reach the edge
        assert w.std().item() == pytest.approx(limit / math.sqrt(3), rel=0.1)
        assert torch.count_nonzero(layer.bias) == 0
    again = TinyFlowNet(6, generator=_gen(13))
    for a, b in zip(net.parameters(), again.parameters()):
        assert torch.equal(a, b)


def test_gradients_reach_every_parameter():
    net = TinyFlowNet(6, generator=_gen(14))
    flow, upflow = net(torch.rand(2, 6, 84, 84, generator=_gen(15)))
    (flow.sum() + upflow.sum()).backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name


@pytest.mark.parametrize(
    "kwargs,match",
    [({"in_channels": 3}, "in_channels must be 6"), ({"in_channels": 9}, "in_channels must be 6"),
     ({"in_channels": 6, "variant": "tf"}, "unknown TinyFlowNet variant")],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TinyFlowNet(**kwargs)


def test_bad_forward_inputs():
    net = TinyFlowNet(6)
    with pytest.raises(ValueError, match="flow_net_input"):
        net(torch.zeros(1, 6, 84, 84, dtype=torch.uint8))
    with pytest.raises(ValueError, match=r"expects \[\*B, 6, H, W\]"):
        net(torch.zeros(1, 12, 84, 84))
    with pytest.raises(ValueError, match="divisible by 4"):
        net(torch.zeros(1, 6, 82, 84))


def test_flow_net_input_orders_previous_first_and_scales():
    prev = torch.tensor([0, 51, 255], dtype=torch.uint8).view(1, 3, 1, 1).expand(2, 3, 4, 4)
    cur = torch.full((2, 3, 4, 4), 102, dtype=torch.uint8)
    pair = flow_net_input(prev, cur)
    assert pair.dtype == torch.float32 and pair.shape == (2, 6, 4, 4)
    torch.testing.assert_close(pair[0, :, 0, 0], torch.tensor([0.0, 0.2, 1.0, 0.4, 0.4, 0.4]))
    with pytest.raises(ValueError, match="uint8"):
        flow_net_input(prev.float(), cur)
    with pytest.raises(ValueError, match="one shape"):
        flow_net_input(prev, cur[:1])


def test_checkpoint_round_trip(tmp_path):
    net = TinyFlowNet(12, "paper", generator=_gen(16))
    meta = {"steps": 600_000, "lr": 1e-4, "dataset": {"pairs": 14_940, "views": ["top", "side"]}, "note": None}
    path = tmp_path / "flow.pt"
    save_tinyflownet(path, net, "catcher3d", meta)
    loaded = load_tinyflownet(path, expected_task="catcher3d", expected_in_channels=12)
    assert loaded.task == "catcher3d" and loaded.meta == meta
    assert loaded.net.in_channels == 12 and loaded.net.variant == "paper" and not loaded.net.training
    x = torch.rand(1, 12, 84, 84, generator=_gen(17))
    torch.testing.assert_close(loaded.net(x)[0], net(x)[0], rtol=0, atol=0)
    assert not (tmp_path / "flow.pt.tmp").exists()


def test_checkpoint_mismatch_and_damage(tmp_path):
    path = tmp_path / "flow.pt"
    save_tinyflownet(path, TinyFlowNet(6), "chaser2d", {"steps": 10})
    with pytest.raises(ValueError, match="task 'chaser2d', not 'catcher2d'"):
        load_tinyflownet(path, expected_task="catcher2d")
    with pytest.raises(ValueError, match="6 input channels, not 12"):
        load_tinyflownet(path, expected_in_channels=12)
    with pytest.raises(FileNotFoundError, match="no TinyFlowNet checkpoint"):
        load_tinyflownet(tmp_path / "missing.pt")
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ValueError, match="truncated or corrupted") as excinfo:
        load_tinyflownet(truncated)
    assert "\n" not in str(excinfo.value)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, foreign)
    with pytest.raises(ValueError, match="not a TinyFlowNet checkpoint"):
        load_tinyflownet(foreign)


def test_checkpoint_save_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="plain Python values"):
        save_tinyflownet(tmp_path / "a.pt", TinyFlowNet(6), "chaser2d", {"generator": torch.Generator()})
    with pytest.raises(ValueError, match="task name"):
        save_tinyflownet(tmp_path / "a.pt", TinyFlowNet(6), "", {})
    with pytest.raises(TypeError, match="expects a TinyFlowNet"):
        save_tinyflownet(tmp_path / "a.pt", torch.nn.Linear(1, 1), "chaser2d", {})
    assert not (tmp_path / "a.pt").exists()
