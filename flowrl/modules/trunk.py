"""ActorCriticTrunk: perception + state branch + middle FC, shared by policy and value."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from flowrl.modules.orthogonal_init import SQRT2, orthogonal_init_
from flowrl.modules.precision import PRECISIONS, autocast, memory_format, resolve_precision  # noqa: F401

STATE_UNITS = 64
"""Width of the state (``vector``) branch, FC + tanh."""
MIDDLE_UNITS = 64
"""Width of the middle FC + tanh (replaced by a 64-unit LSTM in the recurrent agent)."""


class ActorCriticTrunk(nn.Module):
    """Everything of the authors' ``MImVecPolicy`` below the two heads.

    ``forward(*pair, *images, *states)`` takes, in this order:

    * ``pair`` (only with ``flow_net``): the previous and the current frame. Each is cast to float and multiplied
      by its entry of ``pair_scales``, the two are concatenated [prev, cur] on channels and ``flow_net`` maps
      them to ``(flow, upflow)``; the full-resolution ``flow`` is put *in front of* the images, with gradients
      (the authors' TinyFlowNet trained from scratch).
    * ``images``: image-like tensors ``[*B, C_i, H, W]``, each cast to float and multiplied by its entry of
      ``image_scales`` (1/255 for uint8 pixels, as the authors' net divides; 1 for inputs a transform already scaled,
      such as a frame difference or a pretrained net's flow), then concatenated on channels in the given order.
    * ``states``: vectors ``[*B, D_j]``, concatenated (e.g. [normalised robot state, flow summary]).

    The image tensor goes through ``perception`` (a CNN mapping float ``[N, C, H, W]`` to ``[N, feature_dim]``),
    the state through FC 64 + tanh; the two are concatenated and, unless ``middle=False``, go through the
    middle FC 64 + tanh. With ``middle=False`` the trunk returns the concatenation (``feature_dim + 64``), the
    input of the LSTM that replaces the middle FC. Both FCs are orthogonal with gain √2, biases 0.

    Args:
        perception: the CNN (``NatureCNN``, ``ResidualCNN``); its input channels must equal the flow channels
            plus the sum of the image channels.
        feature_dim: size of the perception output.
        image_scales: one factor per image input.
        state_dim: total size of the state inputs.
        flow_net: optional flow network called on the [prev, cur] pair; it returns ``(flow, upflow)``.
        pair_scales: factors for the previous and current frames fed to ``flow_net``.
        middle: keep the middle FC (``False`` for the LSTM agent).
        precision: ``"float32"`` (the code's) or ``"bf16"``: the perception CNN (and the from-scratch
            ``flow_net``) runs under CPU bf16 autocast with channels-last weights and input, its features (and
            flow) cast back to float32 (the FCs, heads, log-probs
            and losses stay float32). On CPUs with bf16 matrix units (AVX512-BF16/AMX) the CNN is the largest
            cost of a PPO update and this makes the whole update ~14% faster (bench/train.py), at a feature
            error of ~0.4% relative. The parameters stay float32, so checkpoints do not depend on it.
        generator: optional generator for the initial weights of the two FCs.

    Example:
        >>> from flowrl.modules.nature_cnn import NatureCNN
        >>> trunk = ActorCriticTrunk(NatureCNN(3), 3136, image_scales=[1 / 255], state_dim=8)
        >>> pixels = torch.zeros(4, 3, 84, 84, dtype=torch.uint8)
        >>> trunk(pixels, torch.zeros(4, 8)).shape
        torch.Size([4, 64])
    """

    def __init__(
        self,
        perception: nn.Module,
        feature_dim: int,
        image_scales: Sequence[float],
        state_dim: int,
        *,
        flow_net: nn.Module | None = None,
        pair_scales: Sequence[float] = (1 / 255, 1 / 255),
        middle: bool = True,
        precision: str = "float32",
        generator: torch.Generator | None = None,
    ):
        super().__init__()
        if len(image_scales) < 1:
            raise ValueError("ActorCriticTrunk needs at least one image input; pass one scale per image key")
        if len(pair_scales) != 2:
            raise ValueError(f"pair_scales needs two factors (previous, current frame), got {list(pair_scales)}")
        if state_dim < 1:
            raise ValueError(f"ActorCriticTrunk needs a state vector, got state_dim={state_dim!r}")
        if precision not in PRECISIONS:
            raise ValueError(f"unknown precision {precision!r}; expected one of {list(PRECISIONS)}")
        self.perception, self.flow_net, self.precision = perception, flow_net, precision
        if precision == "bf16":  # in place: the Parameters stay the same objects
            self.perception.to(memory_format=torch.channels_last)
            if flow_net is not None:
                flow_net.to(memory_format=torch.channels_last)
        self.image_scales = tuple(float(s) for s in image_scales)
        self.pair_scales = tuple(float(s) for s in pair_scales)
        self.state_fc = orthogonal_init_(nn.Linear(state_dim, STATE_UNITS), SQRT2, generator)
        self.output_dim = feature_dim + STATE_UNITS
        self.middle_fc = None
        if middle:
            self.middle_fc = orthogonal_init_(nn.Linear(self.output_dim, MIDDLE_UNITS), SQRT2, generator)
            self.output_dim = MIDDLE_UNITS

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        n_pair = 0 if self.flow_net is None else 2
        n_images = len(self.image_scales)
        if len(inputs) <= n_pair + n_images:
            raise ValueError(
                f"ActorCriticTrunk expects {n_pair} flow-pair, {n_images} image and at least one state input, "
                f"got {len(inputs)} tensors"
            )
        images = [_scaled(x, s) for x, s in zip(inputs[n_pair:n_pair + n_images], self.image_scales)]
        if self.flow_net is not None:
            prev, cur = (_scaled(x, s) for x, s in zip(inputs[:2], self.pair_scales))
            pair = torch.cat([prev, cur], dim=-3).contiguous(memory_format=memory_format(self.precision))
            with autocast(self.precision, pair.device):
                flow, _ = self.flow_net(pair)  # the half-resolution output is unused
            images.insert(0, flow.float())
        x = images[0] if len(images) == 1 else torch.cat(images, dim=-3)
        batch = x.shape[:-3]
        features = self._perceive(x.reshape(-1, *x.shape[-3:])).reshape(*batch, -1)
        states = inputs[n_pair + n_images:]
        state = torch.tanh(self.state_fc(states[0] if len(states) == 1 else torch.cat(states, dim=-1)))
        h = torch.cat([features, state], dim=-1)
        return h if self.middle_fc is None else torch.tanh(self.middle_fc(h))

    def _perceive(self, x: torch.Tensor) -> torch.Tensor:
        if self.precision == "float32":
            return self.perception(x)
        with autocast(self.precision, x.device):
            return self.perception(x.contiguous(memory_format=memory_format(self.precision))).float()


def _scaled(x: torch.Tensor, scale: float) -> torch.Tensor:
    """``x`` as float32 times ``scale``; scales in place when the cast made a new tensor (uint8 pixels)."""
    y = x.to(torch.float32)
    if scale == 1.0:
        return y
    return y.mul_(scale) if y is not x else y * scale
