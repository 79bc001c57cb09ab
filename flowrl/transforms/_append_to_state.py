"""AppendToStateTransform: the shell of the inputs that extend the robot state vector with unnormalised values."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec, Unbounded

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._common import key_list, reject_singular_keys, single_key, spec_of, transforms_after
from flowrl.transforms._per_observation import PerObservationTransform
from flowrl.transforms.state_norm import StateNormTransform


class AppendToStateTransform(PerObservationTransform):
    """Writes ``state <- [state, _extra(node, in_key) for each in_key]``: values appended *after* the (normalised) state.

    The authors append the vector-flow summary unnormalised after the VecNormalize-normalised vector
    (docs/fidelity.md IN4), so this transform must come after :class:`StateNormTransform` in the chain;
    a StateNormTransform on the same key later in the same ``Compose`` is refused when the specs are built.

    Keys follow TorchRL: the constructor's ``in_keys`` are what is appended (one or several, in order; several give
    exactly what one transform per key in that order gives), ``out_keys`` the one state vector that is extended in
    place. The transform's ``in_keys`` attribute lists everything it reads: the appended keys, then the state.
    Subclasses implement ``_extra(node, key) -> [*B, K]`` and ``_extra_size(observation_spec, key) -> K``.
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None,
                 out_keys: Sequence[NestedKey] | NestedKey | None, *, default_in_key: NestedKey, unexpected: dict):
        who = type(self).__name__
        reject_singular_keys(who, unexpected, example=f"in_keys=[{default_in_key!r}], out_keys=['state']",
                             renamed={"state_key": "out_keys"})
        extra_keys = key_list(default_in_key if in_keys is None else in_keys)
        if not extra_keys:
            raise ValueError(f"{who} needs at least one in_key to append to the state, got in_keys=[]")
        state_key = single_key(who, keys.STATE if out_keys is None else out_keys, "out_keys",
                               "the one state vector the values are appended to")
        super().__init__(in_keys=[*extra_keys, state_key], out_keys=[state_key])
        self.extra_keys = extra_keys

    def _extra(self, node: TensorDictBase, key: NestedKey) -> torch.Tensor:
        raise NotImplementedError

    def _extra_size(self, observation_spec: Composite, key: NestedKey) -> int:
        raise NotImplementedError

    def _transform_node(self, node: TensorDictBase) -> None:
        state = node.get(self.out_keys[0])
        for key in self.extra_keys:
            state = F.append_to_state(state, self._extra(node, key))
        node.set(self.out_keys[0], state)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        who, state_key = type(self).__name__, self.out_keys[0]
        for later in transforms_after(self):
            if isinstance(later, StateNormTransform) and state_key in later.in_keys:
                raise ValueError(f"{who} appends unnormalised values to {state_key!r} and must come after "
                                 f"StateNormTransform in the chain; move StateNormTransform first")
        state: TensorSpec = spec_of(observation_spec, state_key, who)
        extra = sum(self._extra_size(observation_spec, key) for key in self.extra_keys)
        observation_spec[state_key] = Unbounded(shape=(*state.shape[:-1], state.shape[-1] + extra),
                                                dtype=state.dtype, device=state.device)
        return observation_spec
