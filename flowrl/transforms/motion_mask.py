"""MotionMaskTransform: the paper's segmentation input, per-component ``|flow| > 0.1`` masks."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._motion_with_image import MotionWithImageTransform


class MotionMaskTransform(MotionWithImageTransform):
    """Thresholds each flow component: 1.0 where ``|flow_c| > threshold``, else 0.0.

    The authors' segmentation agent ("clip" flow key) thresholds the TinyFlowNet flow channel by channel at 0.1,
    giving 2 binary channels in 2D (x, y) or 4 with two views; not one magnitude mask. Put it after a
    :class:`FlowTransform` (or :class:`GroundTruthFlowTransform` with ``with_image=False``) writing ``flow``.

    Output (``out_key``): float32 ``[*B, F, H, W]`` of 0/1 at ``motion_mask``; with ``with_image=True`` the
    segmentation agent's input ``[mask, image / 255]`` at ``motion_mask_image``. Stateless; the spec is unbounded
    float32 (values lie in [0, 1]).

    Args:
        in_key: the flow key. out_key: defaults to ``motion_mask`` / ``motion_mask_image``.
        threshold: in the flow's units (TinyFlowNet: pixels at 84x84, the recommended reading of the code's 0.1).
        with_image: concatenate the current image (``image_key``, divided by 255 if uint8) after the mask.
        image_key: the image key.

    Example:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> from flowrl.modules import TinyFlowNet
        >>> from flowrl.transforms import FlowTransform
        >>> t = Compose(FlowTransform(TinyFlowNet(6)), MotionMaskTransform(with_image=True))
        >>> TransformedEnv(make_env("catcher2d", num_envs=2), t).reset()["motion_mask_image"].shape
        torch.Size([2, 5, 84, 84])
    """

    def __init__(self, in_key: NestedKey = keys.FLOW, out_key: NestedKey | None = None,
                 threshold: float = F.MOTION_MASK_THRESHOLD, with_image: bool = False,
                 image_key: NestedKey = keys.PIXELS):
        if not threshold >= 0:
            raise ValueError(f"threshold must be a non-negative flow magnitude, got {threshold!r}")
        if out_key is None:
            out_key = keys.MOTION_MASK_IMAGE if with_image else keys.MOTION_MASK
        in_keys = [in_key, image_key] if with_image else [in_key]
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.threshold, self.with_image = float(threshold), with_image

    def _transform_node(self, node: TensorDictBase) -> None:
        mask = F.motion_mask(node.get(self.in_keys[0]), self.threshold)
        node.set(self.out_keys[0], F.with_image(mask, node.get(self.in_keys[1])) if self.with_image else mask)
