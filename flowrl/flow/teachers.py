"""Image-only flow teachers: classical optical flow on high-resolution renders, brought down to the agent's size.

The authors' teacher was FlowNet 2.0 on 512x512 renders, downsampled to 84x84 (paper supplement). Its weights cannot
be had here, so the image-only teacher is OpenCV's DIS flow (Kroeger et al., ECCV 2016) in the same pipeline; the
exact teacher is the simulator's ground truth (the env's ``flow_gt``, ``flowrl.render``).
"""

from __future__ import annotations

import cv2
import numpy as np


def backward_flow_dis(prev_rgb: np.ndarray, cur_rgb: np.ndarray, preset: int = cv2.DISOPTICAL_FLOW_PRESET_MEDIUM
                      ) -> np.ndarray:
    """Returns DIS backward flow ``[H, W, 2]`` (dx, dy in pixels): where each current pixel was in ``prev_rgb``."""
    dis = cv2.DISOpticalFlow_create(preset)
    cur, prev = (cv2.cvtColor(np.ascontiguousarray(x), cv2.COLOR_RGB2GRAY) for x in (cur_rgb, prev_rgb))
    return dis.calc(cur, prev, None)


def downsample_flow(flow: np.ndarray, size: int) -> np.ndarray:
    """Area-averages ``[H, W, 2]`` flow to ``size x size`` and rescales the vectors to the new pixel units."""
    small = cv2.resize(flow, (size, size), interpolation=cv2.INTER_AREA)
    return small * (size / flow.shape[1])


def classical_teacher(prev_high: np.ndarray, cur_high: np.ndarray, size: int) -> np.ndarray:
    """Teacher flow for one pair of multi-camera high-res frames.

    Args:
        prev_high, cur_high: uint8 ``[3k, H, W]`` (k cameras' RGB, channels-first, as the env emits them).
        size: side of the agent's images.

    Returns:
        float32 ``[2k, size, size]``: per camera (dx, dy) in pixels of the ``size`` image.
    """
    views = []
    for k in range(prev_high.shape[0] // 3):
        prev, cur = (x[3 * k:3 * k + 3].transpose(1, 2, 0) for x in (prev_high, cur_high))
        views.append(downsample_flow(backward_flow_dis(prev, cur), size).transpose(2, 0, 1))
    return np.concatenate(views).astype(np.float32)
