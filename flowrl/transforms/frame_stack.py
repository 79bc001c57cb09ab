"""FrameStackTransform: the paper's image-stack input ``[cur, prev] / 255``."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey
from torchrl.data import TensorSpec

from flowrl.transforms import functional as F
from flowrl.transforms._previous_frame import PreviousFrameTransform
from flowrl.transforms._specs import image_pair_spec


class FrameStackTransform(PreviousFrameTransform):
    """Writes ``[cur, prev] / 255``, the authors' ``--stack_frames`` input (paper §4).

    Output (one per in_key, default ``<in_key>_stack``, i.e. ``pixels_stack``): float32 ``[*B, 2C, H, W]`` in [0, 1], **current image first**
    (the authors' env stacks [cur, last_image]; TorchRL's ``CatFrames`` puts the oldest frame first instead).
    ``prev`` is the frame ``frame_gap`` steps back (not the last ``frame_gap`` frames), clamped to the episode's
    first frame. Two frames only, as in the paper. The spec is unbounded float32. uint8 images are divided by 255, floating ones are taken as
    already in [0, 1]. Keys, history, partial resets and replay buffers as for
    :class:`~flowrl.transforms.FrameDiffTransform`.

    For ``frame_gap=1`` this equals ``CatFrames(N=2, dim=-3)`` with its two halves swapped (tested); for a larger
    gap CatFrames would need ``N = frame_gap + 1`` frames and a selection, which this transform does directly.

    Examples:
        >>> from torchrl.envs import Compose, DMControlEnv, GymEnv, ToTensorImage, TransformedEnv, UnaryTransform
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("catcher2d", num_envs=2, frame_gap=2), FrameStackTransform(frame_gap=2))
        >>> env.rollout(3)["next", "pixels_stack"].shape
        torch.Size([2, 3, 6, 84, 84])

        Two views at once, each with its own history (a mirrored copy stands in for a second camera):

        >>> mirror = UnaryTransform(in_keys=["pixels"], out_keys=["mirrored"], fn=lambda x: x.flip(-1))
        >>> dmc = TransformedEnv(DMControlEnv("cartpole", "swingup", from_pixels=True, pixels_only=False),
        ...                      Compose(ToTensorImage(in_keys=["pixels"]), mirror,
        ...                              FrameStackTransform(in_keys=["pixels", "mirrored"])))
        >>> sorted(k for k in dmc.observation_spec.keys() if k.endswith("_stack"))
        ['mirrored_stack', 'pixels_stack']
        >>> gym = TransformedEnv(GymEnv("InvertedPendulum-v5", from_pixels=True, pixels_only=False, width=84, height=84),
        ...                      Compose(ToTensorImage(in_keys=["pixels"]), FrameStackTransform(in_keys=["pixels"])))
        >>> gym.rollout(3)["next", "pixels_stack"].shape
        torch.Size([3, 6, 84, 84])
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, frame_gap: int = 1,
                 prev_keys: Sequence[NestedKey] | NestedKey | None = None, reset_key: NestedKey | None = None,
                 **unexpected):
        super().__init__(in_keys, out_keys, frame_gap, prev_keys, reset_key, out_suffix="_stack",
                         unexpected=unexpected)

    def _motion(self, prev: torch.Tensor, cur: torch.Tensor) -> torch.Tensor:
        return F.frame_stack(prev, cur)

    def _motion_spec(self, image_spec: TensorSpec) -> TensorSpec:
        return image_pair_spec(image_spec)
