"""Eval videos: the agent's view beside its motion input, the flow drawn red/blue as in paper Fig. S3, each panel
captioned with what it shows."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import torch
from PIL import Image, ImageDraw
from tensordict import TensorDictBase

from flowrl import keys
from flowrl.flow.visualize import flow_to_red_blue, side_by_side


MOTION_CAPTIONS = {keys.FLOW: "its input: flow (TinyFlowNet)", keys.FLOW_GT: "its input: exact flow",
                   keys.FLOW_IMAGE: "its input: flow (TinyFlowNet)", keys.PIXELS_DIFF: "its input: |prev - cur|"}
"""Caption of the motion panel, by the key it is drawn from."""
CAPTION_HEIGHT = 14
"""Pixels of the white strip above each panel that holds its caption."""


def motion_key(step: TensorDictBase) -> str | None:
    """The key ``motion_picture`` draws from (the first of flow, exact flow, flow + image, difference), or None."""
    return next((k for k in (keys.FLOW, keys.FLOW_GT, keys.FLOW_IMAGE, keys.PIXELS_DIFF) if k in step.keys()), None)


def motion_picture(step: TensorDictBase) -> torch.Tensor | None:
    """uint8 ``[3, H, W]`` of the first view's motion input in ``step`` (flow red/blue, or the frame difference)."""
    key = motion_key(step)
    if key is None:
        return None
    if key == keys.PIXELS_DIFF:  # [cur, prev - cur]: show |prev - cur| of the first view
        channels = step[key].shape[0] // 2
        return (step[key][channels:channels + 3].abs() * 255).clamp(0, 255).to(torch.uint8)
    return flow_to_red_blue(step[key][:2].float())


def captioned(image: torch.Tensor, caption: str) -> torch.Tensor:
    """uint8 ``[3, CAPTION_HEIGHT + H, W]``: ``caption`` in black on a white strip above ``image``."""
    strip = Image.new("RGB", (image.shape[2], CAPTION_HEIGHT), "white")
    ImageDraw.Draw(strip).text((2, 1), caption, fill="black")
    top = torch.from_numpy(np.array(strip)).permute(2, 0, 1)
    return torch.cat([top, image], dim=1)


def save_eval_video(path: str | Path, episode: TensorDictBase, upscale: int = 3, fps: int = 25) -> Path:
    """Writes a GIF of one episode ``[T]``: each frame's camera views ("agent sees"), then its motion input ("its
    input: ..."), side by side, each panel enlarged ``upscale``x and captioned above."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = []
    for t in range(episode.shape[0]):
        step = episode[t]
        pixels = step[keys.PIXELS]
        n_views = pixels.shape[0] // 3
        panels = [(pixels[3 * k:3 * k + 3], "agent sees" if n_views == 1 else f"agent sees, view {k + 1}")
                  for k in range(n_views)]
        motion = motion_picture(step)
        if motion is not None:
            panels.append((motion, MOTION_CAPTIONS[motion_key(step)]))
        big = [captioned(img.repeat_interleave(upscale, 1).repeat_interleave(upscale, 2), text) for img, text in panels]
        frames.append(side_by_side(big).permute(1, 2, 0).numpy())
    iio.imwrite(path, frames, duration=1000 / fps, loop=0)
    return path
