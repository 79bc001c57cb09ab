"""GroundTruthFlowTransform: the env's exact flow as the flow agent's input, in FlowTransform's layout."""

from __future__ import annotations

from tensordict import TensorDictBase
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
        in_key: the ground-truth flow key. out_key: defaults to ``flow_image`` / ``flow``.
        with_image: concatenate the current image (divided by 255 if uint8) after the flow.
        image_key: the image key.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from flowrl.envs import make_env
        >>> env = TransformedEnv(make_env("chaser2d", num_envs=8, gt_flow=True), GroundTruthFlowTransform())
        >>> env.reset()["flow_image"].shape
        torch.Size([8, 5, 84, 84])
    """

    def __init__(self, in_key: NestedKey = keys.FLOW_GT, out_key: NestedKey | None = None, with_image: bool = True,
                 image_key: NestedKey = keys.PIXELS):
        if out_key is None:
            out_key = keys.FLOW_IMAGE if with_image else keys.FLOW
        super().__init__(in_keys=[in_key, image_key] if with_image else [in_key], out_keys=[out_key])
        self.with_image = with_image

    def _transform_node(self, node: TensorDictBase) -> None:
        flow = node.get(self.in_keys[0])
        node.set(self.out_keys[0], F.with_image(flow, node.get(self.in_keys[1])) if self.with_image else flow.float())
