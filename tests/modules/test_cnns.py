"""Perception CNNs and the orthogonal init: sizes, counts, wiring, init law."""

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from flowrl.modules.nature_cnn import NatureCNN
from flowrl.modules.orthogonal_init import orthogonal_init_
from flowrl.modules.residual_cnn import ResidualCNN


def _conv_params(cin, cout, k):
    return cin * cout * k * k + cout


def _gen(seed=0):
    return torch.Generator().manual_seed(seed)


@pytest.mark.parametrize("in_channels", [3, 5, 6])
def test_nature_cnn_shape_and_parameter_count(in_channels):
    cnn = NatureCNN(in_channels, generator=_gen())
    expected = _conv_params(in_channels, 32, 8) + _conv_params(32, 64, 4) + _conv_params(64, 64, 3)
    assert sum(p.numel() for p in cnn.parameters()) == expected
    # 84 -> (84-8)/4+1 = 20 -> (20-4)/2+1 = 9 -> 9-3+1 = 7; 64·7·7 = 3136 (no FC 512)
    assert cnn.out_features == 3136
    assert cnn(torch.zeros(2, in_channels, 84, 84)).shape == (2, 3136)


def test_nature_cnn_other_sizes_and_errors():
    assert NatureCNN(3, height=36, width=36).out_features == 64  # 36 -> 8 -> 3 -> 1
    assert NatureCNN(3, height=64, width=64)(torch.zeros(1, 3, 64, 64)).shape == (1, 64 * 4 * 4)
    with pytest.raises(ValueError, match="at least 36x36"):
        NatureCNN(3, height=35, width=84)
    with pytest.raises(ValueError, match="built for 84x84"):
        NatureCNN(3)(torch.zeros(1, 3, 64, 64))
    with pytest.raises(ValueError, match="at least one input channel"):
        NatureCNN(0)


def _residual_count(cin, c0, c, spatial=9):
    convs = _conv_params(cin, c0, 3) + _conv_params(c0, c, 3) + 6 * _conv_params(c, c, 3)
    return convs + c * spatial * spatial * 110 + 110


@pytest.mark.parametrize("variant,c0,c,approx", [("code", 32, 64, 811_310), ("paper", 64, 128, 2_101_742)])
def test_residual_cnn_parameter_count(variant, c0, c, approx):
    cnn = ResidualCNN(3, variant=variant, generator=_gen())
    n = sum(p.numel() for p in cnn.parameters())
    assert n == _residual_count(3, c0, c) == approx
    assert cnn(torch.zeros(2, 3, 84, 84)).shape == (2, 110)


def test_residual_cnn_matches_a_reference_forward():
    """The authors' layer list written out with F.conv2d on the module's own weights."""
    torch.manual_seed(0)
    cnn = ResidualCNN(4, generator=_gen(1))
    for m in cnn.modules():  # non-zero biases so that bias handling is checked too
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.uniform_(m.bias, -0.1, 0.1)
    x = torch.rand(2, 4, 84, 84)

    def conv(name, h, stride, pad):
        layer = getattr(cnn, name)
        return F.conv2d(h, layer.weight, layer.bias, stride=stride, padding=pad)

    h = F.relu(conv("c1", x, 1, 0))
    assert h.shape[-1] == 82
    s1 = conv("c2", h, 2, 0)                       # pre-activation is the skip
    assert s1.shape[-1] == 40
    h = F.relu(conv("c3", F.relu(s1), 1, 1))
    h = F.relu(conv("c4", h, 1, 1) + s1)
    s2 = conv("c5", h, 2, 0)
    assert s2.shape[-1] == 19
    h = F.relu(conv("c6", F.relu(s2), 1, 1))
    h = F.relu(conv("c7", h, 1, 1) + s2)
    h = F.relu(conv("c8", h, 2, 0))
    assert h.shape[1:] == (64, 9, 9)
    expected = F.relu(F.linear(h.flatten(1), cnn.fc.weight, cnn.fc.bias))
    torch.testing.assert_close(cnn(x), expected)


def test_residual_cnn_errors():
    with pytest.raises(ValueError, match="unknown ResidualCNN variant 'big'"):
        ResidualCNN(3, variant="big")
    with pytest.raises(ValueError, match="at least 17x17"):
        ResidualCNN(3, height=16, width=84)
    with pytest.raises(ValueError, match="built for 84x84"):
        ResidualCNN(3)(torch.zeros(1, 3, 64, 64))


def _singular_values(weight):
    return torch.linalg.svdvals(weight.detach().reshape(weight.shape[0], -1))


@pytest.mark.parametrize("cnn_class", [NatureCNN, ResidualCNN])
def test_cnn_init_orthogonal_sqrt2_zero_bias(cnn_class):
    cnn = cnn_class(3, generator=_gen())
    layers = [m for m in cnn.modules() if isinstance(m, (nn.Conv2d, nn.Linear))]
    assert len(layers) == (3 if isinstance(cnn, NatureCNN) else 9)  # residual: 8 convs + FC 110
    for layer in layers:
        sv = _singular_values(layer.weight)
        # (Cout, Cin·kh·kw) has min(Cout, fan_in) singular values, all equal to the gain (this includes
        # the residual net's first conv, 27 inputs < 32 outputs).
        torch.testing.assert_close(sv, torch.full_like(sv, math.sqrt(2)), atol=1e-5, rtol=0)
        assert torch.count_nonzero(layer.bias) == 0


def test_orthogonal_init_errors():
    with pytest.raises(ValueError, match="positive gain"):
        orthogonal_init_(nn.Linear(2, 2), 0.0)
    with pytest.raises(TypeError, match="nn.Linear, nn.Conv2d and nn.LSTM"):
        orthogonal_init_(nn.ConvTranspose2d(2, 2, 3), 1.0)


def _tf_ortho_init(shape, gain, rng, random_signs):
    """The authors' a2c ``ortho_init`` for ``shape = (n, kh, kw, Cin, Cout)``: n TF kernels.

    Each kernel is drawn as a Gaussian (kh·kw·Cin, Cout) matrix and the SVD factor of that shape is kept. With
    ``random_signs`` each singular vector gets an independent random sign, which removes LAPACK's deterministic
    sign convention (see flowrl/modules/orthogonal_init.py).
    """
    n, flat_shape = shape[0], (int(np.prod(shape[1:-1])), shape[-1])
    a = rng.normal(0.0, 1.0, (n, *flat_shape))
    u, _, v = np.linalg.svd(a, full_matrices=False)
    if u.shape[1:] == flat_shape:
        q = u * rng.choice([-1.0, 1.0], (n, 1, u.shape[-1])) if random_signs else u
    else:
        q = v * rng.choice([-1.0, 1.0], (n, v.shape[1], 1)) if random_signs else v
    return gain * q.reshape(shape)


def _ks_statistic(a, b):
    a, b = np.sort(a), np.sort(b)
    grid = np.concatenate([a, b])
    cdf_a = np.searchsorted(a, grid, side="right") / a.size
    cdf_b = np.searchsorted(b, grid, side="right") / b.size
    return np.max(np.abs(cdf_a - cdf_b))


@pytest.mark.parametrize("cout,cin,kh,kw", [(2, 2, 1, 2), (4, 1, 1, 3), (2, 64, 1, 1)],
                         ids=["fan_in>fan_out", "fan_in<fan_out", "policy_head"])
def test_pytorch_orthogonal_has_the_tf_law_up_to_svd_signs(cout, cin, kh, kw):
    """nn.init.orthogonal_ on [Cout, Cin, kh, kw] vs the TF recipe on (kh, kw, Cin, Cout), singular-vector signs
    randomised: same law.

    Two-sample Kolmogorov-Smirnov test at level 1e-3 on two entries (first and last in both flattening orders),
    their product (a joint statistic across output channels and fan-in positions) and the largest |entry|,
    with fixed seeds. The
    control shows the test rejects a different initialiser (Glorot-uniform, TinyFlowNet's init).
    """
    n, gain = 2000, math.sqrt(2)
    rng = np.random.default_rng(0)
    gen = _gen(0)
    tf = _tf_ortho_init((n, kh, kw, cin, cout), gain, rng, random_signs=True).transpose(0, 4, 3, 1, 2)
    conv = nn.Conv2d(cin, cout, (kh, kw))
    pt = np.stack([orthogonal_init_(conv, gain, gen).weight.detach().numpy().copy() for _ in range(n)])
    glorot = np.stack([nn.init.xavier_uniform_(conv.weight, gain=gain, generator=gen).detach().numpy().copy()
                       for _ in range(n)])
    critical = 1.949 * math.sqrt(2 / n)  # KS critical value at alpha = 1e-3

    def stats(w):
        first, last = w[:, 0, 0, 0, 0], w[:, -1, -1, -1, -1]
        return [first, last, first * last, np.abs(w).reshape(n, -1).max(1)]

    for s_tf, s_pt in zip(stats(tf), stats(pt)):
        assert _ks_statistic(s_tf, s_pt) < critical
    assert max(_ks_statistic(s_tf, s_gl) for s_tf, s_gl in zip(stats(tf), stats(glorot))) > critical
