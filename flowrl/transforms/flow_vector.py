"""FlowVectorTransform: the paper's vector-flow input, a flow summary appended to the robot state."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._append_to_state import AppendToStateTransform
from flowrl.transforms._common import spec_of


class FlowVectorTransform(AppendToStateTransform):
    """Appends, per flow channel, the signed mean of its ``k`` = 6 largest-``|value|`` pixels to ``state``.

    The authors' ``add_predicted_flow_to_vec`` (paper §4 "Analysis of motion representations"):
    2 numbers for one view (x, y), 4 for two; appended **unnormalised after the normalised state**, so this
    transform comes after :class:`StateNormTransform` (checked within one ``Compose``). The image trunk then sees
    only the current image. Put it after a :class:`FlowTransform` writing ``flow`` (or a
    :class:`GroundTruthFlowTransform` with ``with_image=False``). Ties in magnitude go to the lower pixel index.

    Output: ``state`` float32 ``[*B, D + F]`` (``[*B, D + F1 + F2]`` for two flow keys, appended in order). Stateless.

    Args:
        in_keys: the flow keys ``[*B, F, H, W]`` (default ``["flow"]``), e.g. two views' flows, each summarised as it
            would be alone and appended in order.
        out_keys: the one state vector to extend in place (default ``["state"]``).
        k: how many largest-magnitude pixels to average (6 in the paper).

    Example:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> from flowrl.modules import TinyFlowNet
        >>> from flowrl.transforms import FlowTransform, StateNormTransform
        >>> t = Compose(FlowTransform(TinyFlowNet(6)), StateNormTransform(), FlowVectorTransform())
        >>> TransformedEnv(make_env("chaser2d", num_envs=8), t).reset()["state"].shape
        torch.Size([8, 10])
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, k: int = F.FLOW_VECTOR_TOP_K, **unexpected):
        if not isinstance(k, int) or isinstance(k, bool) or k < 1:
            raise ValueError(f"k must be a positive integer (pixels averaged per flow channel), got {k!r}")
        super().__init__(in_keys, out_keys, default_in_key=keys.FLOW, unexpected=unexpected)
        self.k = k

    def _extra(self, node: TensorDictBase, key: NestedKey) -> torch.Tensor:
        return F.flow_vector(node.get(key), self.k)

    def _extra_size(self, observation_spec: Composite, key: NestedKey) -> int:
        flow = spec_of(observation_spec, key, type(self).__name__)
        if len(flow.shape) < 3 or self.k > flow.shape[-1] * flow.shape[-2]:
            raise ValueError(f"FlowVectorTransform needs a flow map [*B, F, H, W] with at least k={self.k} pixels at "
                             f"{key!r}, got shape {tuple(flow.shape)}")
        return flow.shape[-3]
