"""MotionMaskTransform: the paper's segmentation input, per-component ``|flow| > 0.1`` masks."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._motion_with_image import MotionWithImageTransform


class MotionMaskTransform(MotionWithImageTransform):
    """Thresholds each flow component: 1.0 where ``|flow_c| > threshold``, else 0.0.

    The authors' segmentation agent ("clip" flow key) thresholds the TinyFlowNet flow channel by channel at 0.1,
    giving 2 binary channels in 2D (x, y) or 4 with two views; not one magnitude mask. Put it after a
    :class:`FlowTransform` (or :class:`GroundTruthFlowTransform` with ``with_image=False``) writing ``flow``.

    Output (one per in_key): float32 ``[*B, F, H, W]`` of 0/1 at ``motion_mask``; with ``with_image=True`` the
    segmentation agent's input ``[mask, image / 255]`` at ``motion_mask_image``. Those are the defaults for
    ``in_keys=["flow"]``; other in_keys default to ``<in_key>_mask`` / ``<in_key>_mask_image``. Stateless; the spec
    is unbounded float32 (values lie in [0, 1]).

    Args:
        in_keys: the flow keys (default ``["flow"]``), e.g. two views' flows; each is thresholded as it would be alone.
        out_keys: one per in_key (defaults above).
        threshold: in the flow's units (TinyFlowNet: pixels at 84x84, the recommended reading of the code's 0.1).
        with_image: concatenate the current image (divided by 255 if uint8) after the mask.
        image_keys: the image of each in_key: one key shared by all (default ``["pixels"]``) or one per in_key.

    Example:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> from flowrl.modules import TinyFlowNet
        >>> from flowrl.transforms import FlowTransform
        >>> t = Compose(FlowTransform(TinyFlowNet(6)), MotionMaskTransform(with_image=True))
        >>> TransformedEnv(make_env("catcher2d", num_envs=2), t).reset()["motion_mask_image"].shape
        torch.Size([2, 5, 84, 84])
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, threshold: float = F.MOTION_MASK_THRESHOLD,
                 with_image: bool = False, image_keys: Sequence[NestedKey] | NestedKey | None = None, **unexpected):
        if not threshold >= 0:
            raise ValueError(f"threshold must be a non-negative flow magnitude, got {threshold!r}")
        super().__init__(in_keys, out_keys, with_image, image_keys, default_in_key=keys.FLOW,
                         default_out_key=keys.MOTION_MASK_IMAGE if with_image else keys.MOTION_MASK,
                         out_suffix="_mask_image" if with_image else "_mask", unexpected=unexpected)
        self.threshold = float(threshold)

    def _output(self, flow: torch.Tensor, image: torch.Tensor | None) -> torch.Tensor:
        mask = F.motion_mask(flow, self.threshold)
        return mask if image is None else F.with_image(mask, image)
