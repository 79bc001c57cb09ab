"""TinyFlowNet: the small FlowNetS-style optical-flow network of Amiranashvili et al. (CoRL 2018), Table S3.

Built layer for layer as the authors' TensorFlow code builds it, with TF "SAME" padding
semantics so that a ported TF checkpoint would give identical outputs. Checkpoint helpers save the weights
together with the task, the channel count, the variant and free-form training metadata.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

from flowrl.errors import UserFileNotFoundError, UserValueError, one_line, torch_load_reason

VARIANTS = ("code", "paper")
"""``code``: the released code's graph; ``paper``: Table S3 as printed (no upsampled flow into the last layer)."""

_LEAK = 0.1  # LeakyReLU slope after every layer, both flow outputs included
_FORMAT = "flowrl.tinyflownet"
_FORMAT_VERSION = 1


class _SameConv2d(nn.Conv2d):
    """3x3 convolution with TF "SAME" zero padding.

    Stride 1 pads 1 on every side, as PyTorch ``padding=1`` does. For stride 2 on an even size TF pads 0 before
    and 1 after; PyTorch ``padding=1`` would shift the sampling grid by one pixel, so the
    asymmetric pad is applied explicitly.
    """

    def __init__(self, in_channels: int, out_channels: int, stride: int):
        super().__init__(in_channels, out_channels, 3, stride=stride, padding=1 if stride == 1 else 0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.stride[0] == 2:
            x = F.pad(x, (0, 1, 0, 1))
        return super().forward(x)


def _upconv(in_channels: int, out_channels: int) -> nn.ConvTranspose2d:
    # TF conv2d_transpose 4x4, stride 2, SAME is the adjoint of a conv padded 1/1: exactly padding=1 here.
    return nn.ConvTranspose2d(in_channels, out_channels, 4, stride=2, padding=1)


class TinyFlowNet(nn.Module):
    """Predicts optical flow from a pair of frames (paper Table S3, as the authors' graph; docs/fidelity.md TFN1).

    Units and conventions of the output: **pixels of the input image**, **backward flow** (current → previous, so
    the flow sits on the object where it is in the current frame, paper §3): for a pixel p = (column, row) of the
    current frame, p + flow(p) is where that scene point was in the previous frame. Channel 0 is dx along image
    columns (x to the right), channel 1 is dy along image rows (y downwards, row 0 at the top of the image). With
    12 input channels (3D tasks) the output has 4 channels: 0:2 = top view (dx, dy), 2:4 = side view (dx, dy),
    following the [top, side] order of the views (the authors' 3D handling). The network only learns
    these units from its training targets; an untrained net outputs arbitrary values.

    Args:
        in_channels: 6 (2D: [prev RGB, cur RGB]) or 12 (3D: [prev top, prev side, cur top, cur side]).
            The output has ``in_channels // 3`` channels: 2 or 4.
        variant: ``"code"`` (default) as the released code builds it: the upsampled half-resolution flow is
            concatenated into the last layer's input. ``"paper"``: Table S3 as printed, where the last layer sees
            only [upconv_8, skip_1.0]. Everything else (channels, kernels, strides, LeakyReLU 0.1 after every
            layer, which the paper does not mention) is the same in both.
        generator: optional generator for the initial weights (TF default: Glorot-uniform kernels, zero biases).

    Example:
        >>> net = TinyFlowNet(6)
        >>> prev = cur = torch.zeros(8, 3, 84, 84, dtype=torch.uint8)   # e.g. env pixels of 8 envs
        >>> flow, upflow = net(flow_net_input(prev, cur))
        >>> flow.shape, upflow.shape
        (torch.Size([8, 2, 84, 84]), torch.Size([8, 2, 84, 84]))
    """

    def __init__(self, in_channels: int, variant: str = "code", generator: torch.Generator | None = None):
        super().__init__()
        if in_channels not in (6, 12):
            raise ValueError(
                f"TinyFlowNet in_channels must be 6 (2D: two RGB frames) or 12 (3D: two frames of two RGB views), "
                f"got {in_channels!r}"
            )
        if variant not in VARIANTS:
            raise ValueError(f"unknown TinyFlowNet variant {variant!r}; expected one of {list(VARIANTS)}")
        self.in_channels, self.variant = in_channels, variant
        self.out_channels = out = in_channels // 3
        # Variable names as in the authors' checkpoints (conv_1 ... flow), so a port maps name to name.
        self.conv_1 = _SameConv2d(in_channels, 64, 1)  # skip_1.0, full resolution
        self.conv_2 = _SameConv2d(64, 64, 2)
        self.conv_3 = _SameConv2d(64, 128, 1)  # skip_0.5, half resolution
        self.conv_4 = _SameConv2d(128, 128, 2)
        self.conv_5 = _SameConv2d(128, 128, 1)
        self.upconv_6 = _upconv(128, 32)
        self.flow05 = _SameConv2d(32 + 128, out, 1)
        self.upconv_8 = _upconv(32 + 128, 16)
        last_in = 16 + 64 + (out if variant == "code" else 0)
        self.flow = _SameConv2d(last_in, out, 1)
        self.reset_parameters(generator)

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """TF defaults: Glorot-uniform kernels (limit √(6 / (fan_in + fan_out)), k·k in both fans), zero biases."""
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.xavier_uniform_(m.weight, generator=generator)
                nn.init.zeros_(m.bias)

    def forward(self, pair: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Maps ``[*B, in_channels, H, W]`` floats in [0, 1] ([previous, current]) to ``(flow, upflow)``.

        ``flow`` is the full-resolution prediction and ``upflow`` the half-resolution one upsampled (nearest, ×2);
        both are ``[*B, in_channels // 3, H, W]``. H and W must be multiples of 4 (84 in the paper).
        """
        if not pair.is_floating_point():
            raise ValueError(
                f"TinyFlowNet expects a float pair in [0, 1], got dtype {pair.dtype}; build it with flow_net_input()"
            )
        if pair.dim() < 3 or pair.shape[-3] != self.in_channels:
            raise ValueError(
                f"TinyFlowNet({self.in_channels}) expects [*B, {self.in_channels}, H, W], got shape {tuple(pair.shape)}"
            )
        h, w = pair.shape[-2:]
        if h % 4 or w % 4:
            raise ValueError(f"TinyFlowNet needs H and W divisible by 4 (two stride-2 levels), got {h}x{w}")
        batch = pair.shape[:-3]
        x = pair.reshape(-1, *pair.shape[-3:])
        # In place: every activation input is a fresh conv output that autograd does not keep (~5% faster on CPU).
        act = lambda t: F.leaky_relu(t, _LEAK, inplace=True)  # noqa: E731 - one activation for every layer
        skip1 = act(self.conv_1(x))
        skip05 = act(self.conv_3(act(self.conv_2(skip1))))
        x = act(self.conv_5(act(self.conv_4(skip05))))
        tmp = torch.cat([act(self.upconv_6(x)), skip05], dim=1)
        flow05 = act(self.flow05(tmp))
        upflow = F.interpolate(flow05, scale_factor=2, mode="nearest")
        last = [act(self.upconv_8(tmp)), skip1] + ([upflow] if self.variant == "code" else [])
        flow = act(self.flow(torch.cat(last, dim=1)))
        return flow.reshape(*batch, *flow.shape[1:]), upflow.reshape(*batch, *upflow.shape[1:])


def flow_net_input(prev_uint8: torch.Tensor, cur_uint8: torch.Tensor) -> torch.Tensor:
    """Builds TinyFlowNet's input ``[prev, cur] / 255`` (float32) from two uint8 ``[*B, C, H, W]`` frames.

    Previous frame first, as the authors feed it. With two-view frames ([top, side], C = 6)
    this gives [prev top, prev side, cur top, cur side], the 12-channel 3D layout.
    """
    if prev_uint8.dtype != torch.uint8 or cur_uint8.dtype != torch.uint8:
        raise ValueError(f"flow_net_input expects uint8 frames, got {prev_uint8.dtype} and {cur_uint8.dtype}")
    if prev_uint8.shape != cur_uint8.shape or prev_uint8.dim() < 3:
        raise ValueError(
            f"flow_net_input expects two [*B, C, H, W] frames of one shape, got {tuple(prev_uint8.shape)} "
            f"and {tuple(cur_uint8.shape)}"
        )
    return torch.cat([prev_uint8, cur_uint8], dim=-3).float().div_(255.0)


class TinyFlowNetCheckpoint(NamedTuple):
    """What ``load_tinyflownet`` returns: the rebuilt net (eval mode) and what was saved with it."""

    net: TinyFlowNet
    task: str
    meta: dict[str, Any]


def save_tinyflownet(path: str | os.PathLike, net: TinyFlowNet, task: str, meta: dict[str, Any] | None = None) -> None:
    """Writes ``net``'s weights with its task name, in_channels, variant and training ``meta`` to ``path``.

    ``meta`` must hold plain Python values (numbers, strings, bools, None, lists/tuples/dicts of them) so that the
    file loads with ``torch.load(weights_only=True)``. The file is written atomically (temp file + rename).
    """
    if not isinstance(net, TinyFlowNet):
        raise TypeError(f"save_tinyflownet expects a TinyFlowNet, got {type(net).__name__}")
    if not isinstance(task, str) or not task:
        raise ValueError(f"save_tinyflownet needs the task name as a non-empty string, got {task!r}")
    meta = {} if meta is None else meta
    if not isinstance(meta, dict):
        raise ValueError(f"save_tinyflownet meta must be a dict, got {type(meta).__name__}")
    payload = {
        "format": _FORMAT,
        "format_version": _FORMAT_VERSION,
        "task": task,
        "in_channels": net.in_channels,
        "variant": net.variant,
        "meta": meta,
        "state_dict": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()},
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    try:  # refuse now what load_tinyflownet (weights_only) would refuse later
        torch.load(io.BytesIO(buffer.getvalue()), weights_only=True)
    except Exception as e:
        raise ValueError(f"save_tinyflownet meta must contain only plain Python values: {one_line(e)}") from e
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(buffer.getvalue())
    os.replace(tmp, path)


def load_tinyflownet(
    path: str | os.PathLike, expected_task: str | None = None, expected_in_channels: int | None = None
) -> TinyFlowNetCheckpoint:
    """Reads a ``save_tinyflownet`` file and rebuilds the net on CPU in eval mode.

    Raises FileNotFoundError for a missing file, ValueError for a corrupted or foreign file, and ValueError when
    the checkpoint's task or channel count differs from ``expected_task`` / ``expected_in_channels``.
    """
    path = Path(path)
    if not path.is_file():
        raise UserFileNotFoundError(f"no TinyFlowNet checkpoint at {path}; train one first or fix the path")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise UserValueError(
            f"{path} is not a readable TinyFlowNet checkpoint (truncated or corrupted?): {torch_load_reason(e)}"
        ) from e
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise UserValueError(f"{path} is not a TinyFlowNet checkpoint written by save_tinyflownet")
    if payload.get("format_version") != _FORMAT_VERSION:
        version = payload.get("format_version")
        raise UserValueError(f"{path} has checkpoint format {version!r}; this code reads format {_FORMAT_VERSION}")
    task, in_channels = payload["task"], payload["in_channels"]
    if expected_task is not None and task != expected_task:
        raise UserValueError(
            f"{path} holds a TinyFlowNet for task {task!r}, not {expected_task!r}; use {expected_task!r}'s checkpoint"
        )
    if expected_in_channels is not None and in_channels != expected_in_channels:
        raise UserValueError(
            f"{path} holds a TinyFlowNet for {in_channels} input channels, not {expected_in_channels}; "
            f"use a checkpoint trained on {'2D' if expected_in_channels == 6 else '3D'} pairs"
        )
    net = TinyFlowNet(in_channels, variant=payload["variant"])
    try:
        net.load_state_dict(payload["state_dict"])
    except RuntimeError as e:
        raise UserValueError(
            f"{path} has weights that do not fit TinyFlowNet({in_channels}, {payload['variant']!r}): {one_line(e)}"
        ) from e
    return TinyFlowNetCheckpoint(net.eval(), task, payload["meta"])
