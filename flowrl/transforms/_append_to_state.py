"""AppendToStateTransform: the shell of the inputs that extend the robot state vector with unnormalised values."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec, Unbounded

from flowrl.transforms import functional as F
from flowrl.transforms._common import spec_of, transforms_after
from flowrl.transforms._per_observation import PerObservationTransform
from flowrl.transforms.state_norm import StateNormTransform


class AppendToStateTransform(PerObservationTransform):
    """Writes ``state <- [state, _extra(node)]``: values appended *after* the (normalised) robot state.

    The authors append the vector-flow summary unnormalised after the VecNormalize-normalised vector
    (docs/fidelity.md IN4), so this transform must come after :class:`StateNormTransform` in the chain;
    a StateNormTransform on the same key later in the same ``Compose`` is refused when the specs are built.
    Subclasses implement ``_extra(node) -> [*B, K]`` and ``_extra_size(observation_spec) -> K``.
    """

    def __init__(self, in_key: NestedKey, state_key: NestedKey):
        super().__init__(in_keys=[in_key, state_key], out_keys=[state_key])

    def _extra(self, node: TensorDictBase) -> torch.Tensor:
        raise NotImplementedError

    def _extra_size(self, observation_spec: Composite) -> int:
        raise NotImplementedError

    def _transform_node(self, node: TensorDictBase) -> None:
        node.set(self.out_keys[0], F.append_to_state(node.get(self.in_keys[1]), self._extra(node)))

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        who, state_key = type(self).__name__, self.in_keys[1]
        for later in transforms_after(self):
            if isinstance(later, StateNormTransform) and state_key in later.in_keys:
                raise ValueError(f"{who} appends unnormalised values to {state_key!r} and must come after "
                                 f"StateNormTransform in the chain; move StateNormTransform first")
        state: TensorSpec = spec_of(observation_spec, state_key, who)
        extra = self._extra_size(observation_spec)
        observation_spec[state_key] = Unbounded(shape=(*state.shape[:-1], state.shape[-1] + extra),
                                                dtype=state.dtype, device=state.device)
        return observation_spec
