"""Eval GIFs: every panel is captioned with what it shows (the agent's view, its motion input)."""

import imageio.v3 as iio
import numpy as np
import torch
from tensordict import TensorDict

from flowrl import keys
from flowrl.video import CAPTION_HEIGHT, MOTION_CAPTIONS, captioned, save_eval_video


def _episode(steps: int = 2) -> TensorDict:
    pixels = torch.full((steps, 3, 8, 8), 100, dtype=torch.uint8)
    diff = torch.zeros(steps, 6, 8, 8)
    diff[:, 3:] = 0.5                                         # |prev - cur| = 0.5 -> 127 in the picture
    return TensorDict({keys.PIXELS: pixels, keys.PIXELS_DIFF: diff}, batch_size=[steps])


def test_caption_strip_has_the_text_above_the_untouched_image():
    image = torch.full((3, 20, 60), 100, dtype=torch.uint8)
    out = captioned(image, "agent sees")
    assert out.shape == (3, CAPTION_HEIGHT + 20, 60)
    torch.testing.assert_close(out[:, CAPTION_HEIGHT:], image)
    strip = out[:, :CAPTION_HEIGHT]
    assert (strip == 255).float().mean() > 0.7 and (strip < 128).any()  # white with dark text on it
    assert not torch.equal(captioned(image, "its input: |prev - cur|")[:, :CAPTION_HEIGHT], strip)


def test_gif_panels_are_captioned_view_then_motion(tmp_path):
    path = save_eval_video(tmp_path / "e.gif", _episode(), upscale=4)
    frames = iio.imread(path, index=None)
    assert frames.shape[1:3] == (CAPTION_HEIGHT + 32, 32 + 2 + 32)     # two 32-px panels, 2 px apart
    frame = torch.from_numpy(np.ascontiguousarray(frames[0][..., :3])).permute(2, 0, 1)
    expected_view = captioned(torch.full((3, 32, 32), 100, dtype=torch.uint8), "agent sees")
    expected_motion = captioned(torch.full((3, 32, 32), 127, dtype=torch.uint8), MOTION_CAPTIONS[keys.PIXELS_DIFF])
    torch.testing.assert_close(frame[:, :, :32], expected_view, atol=2, rtol=0)   # GIF palette rounding
    torch.testing.assert_close(frame[:, :, 34:], expected_motion, atol=2, rtol=0)
