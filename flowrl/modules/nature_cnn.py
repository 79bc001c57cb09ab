"""NatureCNN: the default perception part of the RL network (paper Table S1)."""

from __future__ import annotations

import torch
from torch import nn

from flowrl.modules.orthogonal_init import SQRT2, orthogonal_init_

_LAYERS = ((32, 8, 4), (64, 4, 2), (64, 3, 1))
"""(channels, kernel, stride) of the three VALID convolutions."""


class NatureCNN(nn.Module):
    """The Nature DQN convolutions without their FC 512: conv 32 8x8/4, 64 4x4/2, 64 3x3/1, VALID, ReLU, flatten.

    The flattened conv output goes straight to the middle part (the authors' ``mujoco_cnn``); with 84x84 input
    that is 64·7·7 = 3136 features. Weights are orthogonal with gain √2, biases 0.
    The input must already be float and scaled (the trunk divides uint8 pixels by 255).

    Args:
        in_channels: channels of the perception input (3 image, 6 stack or difference, 5 flow + image in 2D).
        height, width: input size; fixes ``out_features`` (3136 at 84x84).
        generator: optional generator for the initial weights.

    Example:
        >>> cnn = NatureCNN(3)
        >>> cnn(torch.zeros(8, 3, 84, 84)).shape
        torch.Size([8, 3136])
    """

    def __init__(self, in_channels: int, height: int = 84, width: int = 84, generator: torch.Generator | None = None):
        super().__init__()
        if in_channels < 1:
            raise ValueError(f"NatureCNN needs at least one input channel, got in_channels={in_channels!r}")
        self.in_channels, self.height, self.width = in_channels, height, width
        self.out_features = _output_dim(height, width)
        layers: list[nn.Module] = []
        c = in_channels
        for out, kernel, stride in _LAYERS:
            layers += [orthogonal_init_(nn.Conv2d(c, out, kernel, stride=stride), SQRT2, generator), nn.ReLU()]
            c = out
        self.convs = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Maps float ``[N, in_channels, height, width]`` to ``[N, out_features]``."""
        if x.shape[-2:] != (self.height, self.width):
            raise ValueError(
                f"NatureCNN was built for {self.height}x{self.width} inputs, got {tuple(x.shape[-2:])}; "
                "pass height/width to the constructor"
            )
        return self.convs(x).flatten(1)


def _output_dim(height: int, width: int) -> int:
    """Number of features for a ``height`` x ``width`` input (3136 at 84x84)."""
    h, w = height, width
    for _, kernel, stride in _LAYERS:
        h, w = (h - kernel) // stride + 1, (w - kernel) // stride + 1
        if h < 1 or w < 1:
            raise ValueError(f"NatureCNN needs images of at least 36x36 pixels, got {height}x{width}")
    return _LAYERS[-1][0] * h * w
