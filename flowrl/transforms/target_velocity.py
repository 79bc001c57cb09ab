"""TargetVelocityTransform: the ground-truth-velocity agent's input, the object's velocity appended to the state."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite

from flowrl import keys
from flowrl.transforms._append_to_state import AppendToStateTransform
from flowrl.transforms._common import spec_of


class TargetVelocityTransform(AppendToStateTransform):
    """Appends the dynamic object's velocity (``object_velocity``, m/s) to ``state``, unnormalised.

    The paper's ground-truth-velocity agent (Fig. S4) has no released code; the authors' code suggests the
    target's velocity "appended like the vector-flow input", which is what this does: after the normalised state,
    so it comes after :class:`StateNormTransform` (checked within one ``Compose``). flowrl's 2D envs emit
    ``object_velocity`` float32 ``[*B, 2]`` (world x, y).

    Output: ``state`` ``[*B, D + V]`` (V = 2 in 2D). Stateless.

    Args:
        in_keys: the velocities to append, in order (default ``["object_velocity"]``); each as it would be alone.
        out_keys: the one state vector to extend in place (default ``["state"]``).

    Example:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from flowrl.envs import make_env
        >>> from flowrl.transforms import StateNormTransform
        >>> t = Compose(StateNormTransform(), TargetVelocityTransform())
        >>> TransformedEnv(make_env("catcher2d", num_envs=8), t).reset()["state"].shape
        torch.Size([8, 10])
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None = None,
                 out_keys: Sequence[NestedKey] | NestedKey | None = None, **unexpected):
        super().__init__(in_keys, out_keys, default_in_key=keys.OBJECT_VELOCITY, unexpected=unexpected)

    def _extra(self, node: TensorDictBase, key: NestedKey) -> torch.Tensor:
        return node.get(key)

    def _extra_size(self, observation_spec: Composite, key: NestedKey) -> int:
        return spec_of(observation_spec, key, type(self).__name__).shape[-1]
