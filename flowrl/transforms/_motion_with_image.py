"""MotionWithImageTransform: the shell of the stateless inputs that output a motion map, optionally before the image."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite

from flowrl import keys
from flowrl.transforms._common import (check_image_spec, key_list, one_out_key_per_in_key, reject_singular_keys,
                                       shared_or_one_per_in_key, spec_of, suffixed)
from flowrl.transforms._per_observation import PerObservationTransform
from flowrl.transforms._specs import motion_with_image_spec


class MotionWithImageTransform(PerObservationTransform):
    """Writes ``[motion]`` or ``[motion, image / 255]`` (``with_image``) for each motion key.

    Keys follow TorchRL: the constructor's ``in_keys`` are the motion maps (one or several, e.g. two views' flows),
    ``out_keys`` one per motion key; ``image_keys`` (one shared by all, or one per motion key) are the images put
    after the motion with ``with_image``. Each motion key is handled exactly as it would be alone. The transform's
    ``in_keys`` attribute lists everything it reads: the motion keys, then (with ``with_image``) the image keys.

    Subclasses pass their defaults and implement ``_output(motion, image_or_None)``.
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None,
                 out_keys: Sequence[NestedKey] | NestedKey | None, with_image: bool,
                 image_keys: Sequence[NestedKey] | NestedKey | None, *, default_in_key: NestedKey,
                 default_out_key: NestedKey, out_suffix: str | None, unexpected: dict):
        """With the default ``in_keys`` (``[default_in_key]``) the output goes to ``default_out_key``; other in_keys
        default to ``<in_key><out_suffix>`` (``out_suffix=None``: out_keys must then be given)."""
        who = type(self).__name__
        reject_singular_keys(who, unexpected, example=f"in_keys=[{default_in_key!r}]",
                             renamed={"image_key": "image_keys"})
        motion_keys = key_list(default_in_key if in_keys is None else in_keys)
        if out_keys is None:
            if motion_keys == [default_in_key]:
                out_keys = [default_out_key]
            elif out_suffix is not None:
                out_keys = suffixed(motion_keys, out_suffix)
            else:
                raise ValueError(f"{who} has no default out_keys for in_keys={motion_keys} (only for "
                                 f"[{default_in_key!r}]); pass out_keys=[...], one per in_key")
        out_keys = one_out_key_per_in_key(who, motion_keys, out_keys)
        image_keys = shared_or_one_per_in_key(who, motion_keys, keys.PIXELS if image_keys is None else image_keys,
                                              "image_key")
        reads = motion_keys + ([k for i, k in enumerate(image_keys) if k not in image_keys[:i]] if with_image else [])
        super().__init__(in_keys=reads, out_keys=out_keys)
        self.motion_keys, self.image_keys, self.with_image = motion_keys, image_keys, with_image

    def _output(self, motion: torch.Tensor, image: torch.Tensor | None) -> torch.Tensor:
        raise NotImplementedError

    def _transform_node(self, node: TensorDictBase) -> None:
        for motion_key, image_key, out_key in zip(self.motion_keys, self.image_keys, self.out_keys):
            node.set(out_key, self._output(node.get(motion_key), node.get(image_key) if self.with_image else None))

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        who = type(self).__name__
        for motion_key, image_key, out_key in zip(self.motion_keys, self.image_keys, self.out_keys):
            motion = spec_of(observation_spec, motion_key, who)
            image = None
            if self.with_image:
                image = spec_of(observation_spec, image_key, who)
                check_image_spec(image, image_key, who)
            observation_spec[out_key] = motion_with_image_spec(motion.shape[-3], image, like=motion)
        return observation_spec
