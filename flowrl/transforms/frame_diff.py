"""FrameDiffTransform: the paper's image-difference input ``[cur, prev - cur] / 255``."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey
from torchrl.data import TensorSpec

from flowrl.transforms import functional as F
from flowrl.transforms._previous_frame import PreviousFrameTransform
from flowrl.transforms._specs import image_pair_spec


class FrameDiffTransform(PreviousFrameTransform):
    """Writes ``[cur / 255, (prev - cur) / 255]``, the authors' ``--diff_frames`` input (paper §4).

    Output (one per in_key, default ``<in_key>_diff``, i.e. ``pixels_diff``): float32 ``[*B, 2C, H, W]``, current image first (in [0, 1]), then
    previous minus current per channel (in [-1, 1]); ready for the perception trunk, which divides nothing further.
    Its spec is an unbounded float32 one (see ``_specs.py`` for why).
    ``prev`` is the frame ``frame_gap`` steps back, clamped to the episode's first frame, so the first observation
    of an episode has zero motion. uint8 images are divided by 255; floating ones are taken as already in [0, 1]
    (place it after ``ToTensorImage`` on envs with HWC or float pixels). History, partial resets and replay buffers
    behave as described in :class:`~flowrl.transforms._previous_frame.PreviousFrameTransform`.

    Args:
        in_keys: the image keys (``[*B, C, H, W]``, channels-first; default ``["pixels"]``), e.g. two camera views;
            each keeps its own history.
        out_keys: where the difference inputs go, one per in_key (default: ``<in_key>_diff``).
        frame_gap: steps back to the previous frame (the authors' ``pre_state_dt - 1``; 1 in the paper's 2D tasks).
            On a flowrl env it must equal the env's ``frame_gap``.
        prev_keys: read the previous frames from these keys (e.g. ``["pixels_prev"]``), one per in_key, instead of
            keeping a history.
        reset_key: the partial-reset key; inferred from the env when ``None``.

    Examples:
        >>> from torchrl.envs import Compose, DMControlEnv, GymEnv, ToTensorImage, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8, seed=0), FrameDiffTransform())
        >>> env.reset()["pixels_diff"].shape
        torch.Size([8, 6, 84, 84])
        >>> dmc = TransformedEnv(DMControlEnv("cartpole", "swingup", from_pixels=True, pixels_only=False),
        ...                      Compose(ToTensorImage(in_keys=["pixels"]), FrameDiffTransform(in_keys=["pixels"])))
        >>> dmc.rollout(3)["next", "pixels_diff"].shape
        torch.Size([3, 6, 240, 320])
        >>> gym = TransformedEnv(GymEnv("InvertedPendulum-v5", from_pixels=True, pixels_only=False, width=84, height=84),
        ...                      Compose(ToTensorImage(in_keys=["pixels"]), FrameDiffTransform(in_keys=["pixels"])))
        >>> gym.rollout(3)["next", "pixels_diff"].shape
        torch.Size([3, 6, 84, 84])
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, frame_gap: int = 1,
                 prev_keys: Sequence[NestedKey] | NestedKey | None = None, reset_key: NestedKey | None = None,
                 **unexpected):
        super().__init__(in_keys, out_keys, frame_gap, prev_keys, reset_key, out_suffix="_diff",
                         unexpected=unexpected)

    def _motion(self, prev: torch.Tensor, cur: torch.Tensor) -> torch.Tensor:
        return F.frame_difference(prev, cur)

    def _motion_spec(self, image_spec: TensorSpec) -> TensorSpec:
        return image_pair_spec(image_spec)
