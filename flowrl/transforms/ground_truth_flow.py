"""GroundTruthFlowTransform: the env's exact flow as the flow agent's input, in FlowTransform's layout."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.utils import NestedKey

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._motion_with_image import MotionWithImageTransform


class GroundTruthFlowTransform(MotionWithImageTransform):
    """Turns the env's ``flow_gt`` into the ground-truth-flow agent's input ``[flow_gt, image / 255]``.

    The paper's ground-truth-flow agent (Fig. S4) has no released code; flowrl gives it the
    flow agent's exact layout, so the two differ only in where the flow comes from: with the defaults the output
    is float32 ``[*B, F + C, H, W]`` at ``flow_image``, the key and channel order of
    ``FlowTransform(with_image=True)``. With ``with_image=False`` it writes the flow alone at ``flow``, for
    :class:`MotionMaskTransform` or :class:`FlowVectorTransform` on ground truth. Stateless: the env computes
    ``flow_gt`` (``make_env(..., gt_flow=True)``, exact backward flow in pixels, zero at an episode's first frame).

    Args:
        in_keys: the ground-truth flow keys (default ``["flow_gt"]``); each is handled as it would be alone.
        out_keys: one per in_key; default ``["flow_image"]`` / ``["flow"]`` for the default in_keys, else
            ``<in_key>_image`` with ``with_image`` (without it, out_keys must be given).
        with_image: concatenate the current image (divided by 255 if uint8) after the flow.
        image_keys: the image of each in_key: one key shared by all (default ``["pixels"]``) or one per in_key.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8, gt_flow=True), GroundTruthFlowTransform())
        >>> env.reset()["flow_image"].shape
        torch.Size([8, 5, 84, 84])
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, with_image: bool = True,
                 image_keys: Sequence[NestedKey] | NestedKey | None = None, **unexpected):
        super().__init__(in_keys, out_keys, with_image, image_keys, default_in_key=keys.FLOW_GT,
                         default_out_key=keys.FLOW_IMAGE if with_image else keys.FLOW,
                         out_suffix="_image" if with_image else None, unexpected=unexpected)

    def _output(self, flow: torch.Tensor, image: torch.Tensor | None) -> torch.Tensor:
        return flow.float() if image is None else F.with_image(flow, image)
