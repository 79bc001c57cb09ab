"""ResidualCNN: the deep residual perception part (the authors' ``large_cnn``; paper Table S2)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from flowrl.modules.orthogonal_init import SQRT2, orthogonal_init_

VARIANTS = {"code": (32, 64), "paper": (64, 128)}
"""Channel widths (first conv, all later convs): ``code`` as released (~823k parameters in 2D with the heads),
``paper`` as Table S2 prints them (~2.1M; docs/fidelity.md NET1)."""

FC_FEATURES = 110
"""Width of the final FC + ReLU (both versions)."""


class ResidualCNN(nn.Module):
    """Eight 3x3 convolutions with two residual blocks, then FC 110 + ReLU.

    Layer by layer (VALID unless marked SAME; ``c`` = second width)::

        conv c0 s1 -> ReLU                                  84 -> 82
        conv c  s2 = skip1 -> ReLU                          82 -> 40   (the pre-activation is the skip)
        conv c  s1 SAME -> ReLU -> conv c s1 SAME + skip1 -> ReLU
        conv c  s2 = skip2 -> ReLU                          40 -> 19
        conv c  s1 SAME -> ReLU -> conv c s1 SAME + skip2 -> ReLU
        conv c  s2 -> ReLU -> flatten                       19 -> 9    (9·9·c features)
        FC 110 -> ReLU

    Every conv and the FC are orthogonal with gain √2, biases 0 (the authors' ``mujoco_cnn``). The input must
    already be float and scaled.

    Args:
        in_channels: channels of the perception input.
        variant: ``"code"`` (32/64 channels, the default) or ``"paper"`` (64/128, Table S2).
        height, width: input size, which fixes the FC's fan-in (9·9·64 = 5184 at 84x84 for ``code``).
        generator: optional generator for the initial weights.

    Example:
        >>> cnn = ResidualCNN(6)
        >>> cnn(torch.zeros(8, 6, 84, 84)).shape
        torch.Size([8, 110])
    """

    def __init__(self, in_channels: int, variant: str = "code", height: int = 84, width: int = 84,
                 generator: torch.Generator | None = None):
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"unknown ResidualCNN variant {variant!r}; expected one of {sorted(VARIANTS)}")
        if in_channels < 1:
            raise ValueError(f"ResidualCNN needs at least one input channel, got in_channels={in_channels!r}")
        if min(height, width) < 17:
            raise ValueError(f"ResidualCNN needs images of at least 17x17 pixels, got {height}x{width}")
        c0, c = VARIANTS[variant]
        self.in_channels, self.variant = in_channels, variant

        def conv(cin: int, cout: int, stride: int, same: bool = False) -> nn.Conv2d:
            # TF "SAME" with a 3x3 kernel at stride 1 is a symmetric pad of 1, exactly PyTorch's padding=1.
            return orthogonal_init_(nn.Conv2d(cin, cout, 3, stride=stride, padding=1 if same else 0), SQRT2, generator)

        self.c1, self.c2 = conv(in_channels, c0, 1), conv(c0, c, 2)
        self.c3, self.c4 = conv(c, c, 1, same=True), conv(c, c, 1, same=True)
        self.c5 = conv(c, c, 2)
        self.c6, self.c7 = conv(c, c, 1, same=True), conv(c, c, 1, same=True)
        self.c8 = conv(c, c, 2)
        self.fc = orthogonal_init_(nn.Linear(c * _conv_output_side(height) * _conv_output_side(width), FC_FEATURES),
                                   SQRT2, generator)
        self.height, self.width, self.out_features = height, width, FC_FEATURES

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Maps float ``[N, C, height, width]`` to ``[N, 110]``."""
        if x.shape[-2:] != (self.height, self.width):
            raise ValueError(
                f"ResidualCNN was built for {self.height}x{self.width} inputs, got {tuple(x.shape[-2:])}; "
                "pass height/width to the constructor"
            )
        h = F.relu(self.c1(x))
        skip = self.c2(h)
        h = F.relu(self.c4(F.relu(self.c3(F.relu(skip)))) + skip)
        skip = self.c5(h)
        h = F.relu(self.c7(F.relu(self.c6(F.relu(skip)))) + skip)
        h = F.relu(self.c8(h)).flatten(1)
        return F.relu(self.fc(h))


def _conv_output_side(n: int) -> int:
    """Side of the last conv's output for an input side ``n`` (84 -> 9): the four VALID convs shrink it."""
    for stride in (1, 2, 2, 2):
        n = (n - 3) // stride + 1
    return n
