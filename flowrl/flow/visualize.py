"""Flow pictures: a colour wheel, the paper's red/blue rendering (Fig. S3) and side-by-side PNG panels.

Every image here is uint8 channels-first ``[*B, 3, H, W]`` like the envs' ``pixels``; flows are ``[*B, 2, H, W]``
(dx along columns, dy along rows, in pixels; the TinyFlowNet convention).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from PIL import Image

_EPS = 1e-8


def _check_flow(flow: torch.Tensor, name: str) -> None:
    if flow.dim() < 3 or flow.shape[-3] != 2 or not flow.is_floating_point():
        raise ValueError(f"{name} expects a float flow [*B, 2, H, W] (one view), got {flow.dtype} {tuple(flow.shape)}")


def _max_over_image(x: torch.Tensor) -> torch.Tensor:
    """Max of ``x`` [*B, ..., H, W] over its last three dims, kept for broadcasting."""
    return x.flatten(-3).amax(dim=-1)[..., None, None, None]


def _to_uint8(x: torch.Tensor) -> torch.Tensor:
    return (x.clamp(0.0, 1.0) * 255.0).round().to(torch.uint8)


def flow_to_color(flow: torch.Tensor, max_magnitude: float | None = None) -> torch.Tensor:
    """Colour-wheel picture of a flow: hue = direction, saturation = magnitude, value = 1 (an HSV mapping).

    Hue is the angle of (dx, dy) in image axes (x right, y down), so it turns clockwise on screen: +x → red
    (0°), +y (down) → chartreuse (90°, RGB 128/255/0), −x → cyan (180°), −y (up) → violet (270°, RGB 128/0/255).
    Saturation is |flow| / ``max_magnitude`` clipped to 1, so zero flow is **white** and a vector of length
    ``max_magnitude`` or more has the fully saturated hue. ``max_magnitude`` defaults to each image's own
    largest magnitude (an all-zero flow stays white).
    """
    _check_flow(flow, "flow_to_color")
    flow = flow.float()
    dx, dy = flow[..., 0:1, :, :], flow[..., 1:2, :, :]
    mag = torch.sqrt(dx * dx + dy * dy)
    scale = _max_over_image(mag) if max_magnitude is None else torch.tensor(float(max_magnitude))
    if max_magnitude is not None and not max_magnitude > 0:
        raise ValueError(f"flow_to_color max_magnitude must be > 0 pixels, got {max_magnitude}")
    sat = (mag / scale.clamp_min(_EPS)).clamp(0.0, 1.0)
    hue = torch.remainder(torch.atan2(dy, dx), 2 * math.pi) / (math.pi / 3)  # in [0, 6): sextant of the wheel
    # HSV -> RGB with V = 1: channel n gets 1 - S·clip(min(k, 4 - k), 0, 1), k = (n + hue) mod 6, n = 5, 3, 1.
    rgb = [1.0 - sat * torch.clamp(torch.minimum(k, 4.0 - k), 0.0, 1.0)
           for k in (torch.remainder(n + hue, 6.0) for n in (5.0, 3.0, 1.0))]
    return _to_uint8(torch.cat(rgb, dim=-3))


def flow_to_red_blue(flow: torch.Tensor, scale: float | None = None) -> torch.Tensor:
    """The paper's rendering of a two-channel net output (Fig. S3): channel 0 → red, channel 1 → blue.

    The paper only says the two channels are "assigned to two color channels of an RGB image: red and blue";
    our choice: intensity = value / ``scale`` clipped to [0, 1], green stays 0, so zero is **black** and
    negative values are black too (TinyFlowNet's outputs pass a LeakyReLU, so they are rarely and only slightly
    negative). ``scale`` defaults to each image's largest |value| over both channels.
    """
    _check_flow(flow, "flow_to_red_blue")
    flow = flow.float()
    if scale is not None and not scale > 0:
        raise ValueError(f"flow_to_red_blue scale must be > 0, got {scale}")
    s = _max_over_image(flow.abs()).clamp_min(_EPS) if scale is None else scale
    red, blue = flow[..., 0:1, :, :] / s, flow[..., 1:2, :, :] / s
    return _to_uint8(torch.cat([red, torch.zeros_like(red), blue], dim=-3))


def difference_to_red_blue(prev_uint8: torch.Tensor, cur_uint8: torch.Tensor) -> torch.Tensor:
    """The paper's "Difference img" of Fig. S3: grayscale difference, positive part red, negative part blue.

    The caption does not say which frame is subtracted from which; we use previous − current, the sign of the
    paper's image-difference input. Grayscale is ITU-R 601 luma (0.299 R + 0.587 G +
    0.114 B); a difference of 255 gray levels is full intensity.
    """
    if prev_uint8.dtype != torch.uint8 or cur_uint8.dtype != torch.uint8 or prev_uint8.shape != cur_uint8.shape:
        raise ValueError(
            f"difference_to_red_blue expects two uint8 frames of one shape, got {prev_uint8.dtype} "
            f"{tuple(prev_uint8.shape)} and {cur_uint8.dtype} {tuple(cur_uint8.shape)}"
        )
    if prev_uint8.dim() < 3 or prev_uint8.shape[-3] != 3:
        raise ValueError(f"difference_to_red_blue expects RGB frames [*B, 3, H, W], got {tuple(prev_uint8.shape)}")
    luma = torch.tensor([0.299, 0.587, 0.114]).view(3, 1, 1)
    gray = lambda img: (img.float() / 255.0 * luma).sum(dim=-3, keepdim=True)  # noqa: E731
    diff = gray(prev_uint8) - gray(cur_uint8)
    return _to_uint8(torch.cat([diff, torch.zeros_like(diff), -diff], dim=-3))


def side_by_side(images: Sequence[torch.Tensor], upscale: int = 1, gap: int = 2) -> torch.Tensor:
    """Puts uint8 ``[3, H, W]`` images left to right, ``gap`` white pixels apart, each enlarged ``upscale``×
    (nearest, so single pixels stay visible). Images of different heights are top-aligned on white."""
    if not images:
        raise ValueError("side_by_side needs at least one image")
    for i, img in enumerate(images):
        if img.dtype != torch.uint8 or img.dim() != 3 or img.shape[0] != 3:
            raise ValueError(f"side_by_side image {i} must be uint8 [3, H, W], got {img.dtype} {tuple(img.shape)}")
    if upscale < 1 or gap < 0:
        raise ValueError(f"side_by_side needs upscale >= 1 and gap >= 0, got upscale={upscale}, gap={gap}")
    big = [img.repeat_interleave(upscale, dim=1).repeat_interleave(upscale, dim=2) for img in images]
    height = max(img.shape[1] for img in big)
    width = sum(img.shape[2] for img in big) + gap * (len(big) - 1)
    out = torch.full((3, height, width), 255, dtype=torch.uint8)
    x = 0
    for img in big:
        out[:, : img.shape[1], x : x + img.shape[2]] = img
        x += img.shape[2] + gap
    return out


def save_png(path: str | os.PathLike, image: torch.Tensor) -> Path:
    """Writes a uint8 ``[3, H, W]`` image as a PNG and returns the path."""
    if image.dtype != torch.uint8 or image.dim() != 3 or image.shape[0] != 3:
        raise ValueError(f"save_png expects a uint8 [3, H, W] image, got {image.dtype} {tuple(image.shape)}")
    path = Path(path)
    Image.fromarray(np.ascontiguousarray(image.permute(1, 2, 0).cpu().numpy())).save(path, format="PNG")
    return path


def save_flow_panel(
    path: str | os.PathLike,
    prev_uint8: torch.Tensor,
    cur_uint8: torch.Tensor,
    flows: Sequence[torch.Tensor],
    upscale: int = 4,
    max_magnitude: float | None = None,
) -> Path:
    """Saves one PNG row: previous frame, current frame, the red/blue difference image, then for each flow
    (e.g. prediction and ground truth) its colour wheel and red/blue rendering. Frames are ``[3, H, W]`` uint8,
    flows ``[2, H, W]``; give ``max_magnitude`` to colour several flows on one scale."""
    images = [prev_uint8, cur_uint8, difference_to_red_blue(prev_uint8, cur_uint8)]
    for flow in flows:
        images += [flow_to_color(flow, max_magnitude), flow_to_red_blue(flow)]
    return save_png(path, side_by_side(images, upscale=upscale))
