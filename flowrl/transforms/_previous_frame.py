"""PreviousFrameTransform: the shared shell of every input built from (previous frame, current frame)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec
from torchrl.envs import Transform
from torchrl.envs.transforms.utils import _get_reset, _set_missing_tolerance

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._common import (base_env_attribute, check_image_spec, key_list, one_out_key_per_in_key,
                                       reject_singular_keys, reset_key_of, spec_of, suffixed)


class PreviousFrameTransform(Transform):
    """Pairs each image with the one ``frame_gap`` steps back and writes ``_motion(previous, current)``.

    Keys follow TorchRL: ``in_keys`` (one or several images, e.g. two camera views) and ``out_keys`` (one per image);
    each image has its own history and its own output, computed exactly as it would be alone.

    "Previous" is what the authors' envs return as ``last_image``: the frame ``frame_gap`` steps
    back, clamped to the first frame of the episode, so the first observation of an episode is paired with itself.

    State: unless ``prev_keys`` are given, the transform keeps the last ``frame_gap + 1`` frames of every env,
    ``[*B, frame_gap + 1, C, H, W]`` in the images' own dtype (uint8 stays uint8). A reset refills only the rows
    of TorchRL's ``"_reset"`` mask, so a partial reset leaves the other envs' history intact. The history is episode
    state, not training state: it is not in ``state_dict``, and ``clone()`` starts empty. With ``prev_keys`` (one per
    in_key, e.g. ``[pixels_prev]`` from ``make_env(..., prev_pixels=True)``) the env supplies the previous frames and
    the transform is stateless.

    Stored trajectories (``forward``, what replay buffers and ``nn.Sequential`` call): the tensordict must have a
    dim named ``"time"`` (rollouts and Collector batches have it) and ``("next", "done")``. The previous frame is
    looked up inside the trajectory and an episode restarts after every done, so the result equals the online one,
    except in the first ``frame_gap`` steps of a slice that starts mid-episode: frames before the slice are unknown
    and the slice's first frame stands in for them. Flat samples (no time order) are refused; store the motion key
    computed online instead, or use ``prev_keys`` (stateless, works on any sample).

    Subclasses implement ``_motion(prev, cur) -> Tensor`` and ``_motion_spec(image_spec) -> TensorSpec``.
    """

    def __init__(self, in_keys: Sequence[NestedKey] | NestedKey | None,
                 out_keys: Sequence[NestedKey] | NestedKey | None, frame_gap: int,
                 prev_keys: Sequence[NestedKey] | NestedKey | None, reset_key: NestedKey | None, *,
                 out_suffix: str, done_key: NestedKey = keys.DONE, unexpected: dict | None = None):
        """``in_keys`` default to ``[pixels]``, ``out_keys`` to each in_key with ``out_suffix`` (``pixels_diff``);
        ``unexpected`` are the subclass's leftover keyword arguments (refused, with a hint for ``in_key=``)."""
        who = type(self).__name__
        reject_singular_keys(who, unexpected or {})
        in_keys = key_list(keys.PIXELS if in_keys is None else in_keys)
        out_keys = suffixed(in_keys, out_suffix) if out_keys is None else out_keys
        if not isinstance(frame_gap, int) or isinstance(frame_gap, bool) or frame_gap < 1:
            raise ValueError(f"frame_gap must be a positive integer (steps back to the previous frame), "
                             f"got {frame_gap!r}")
        out_keys = one_out_key_per_in_key(who, in_keys, out_keys)
        prev_keys = None if prev_keys is None else one_out_key_per_in_key(who, in_keys, prev_keys, "prev_key")
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.frame_gap, self.prev_keys, self.done_key = frame_gap, prev_keys, done_key
        self._reset_key = reset_key
        self._history: dict[int, torch.Tensor] = {}  # in_key index -> [*B, frame_gap + 1, C, H, W]

    # ------------------------------------------------------------------ to implement
    def _motion(self, prev: torch.Tensor, cur: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def _motion_spec(self, image_spec: TensorSpec) -> TensorSpec:
        raise NotImplementedError

    # ------------------------------------------------------------------ history
    @property
    def reset_key(self) -> NestedKey:
        return reset_key_of(self, self._reset_key)

    def _restart(self, i: int, cur: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Refills in_key ``i``'s history of the rows in ``mask`` with ``cur``; returns the previous frames."""
        fresh = cur.unsqueeze(-4).expand(*cur.shape[:-3], self.frame_gap + 1, *cur.shape[-3:])
        hist = self._history.get(i)
        if hist is None or hist.shape != fresh.shape or hist.dtype != cur.dtype or bool(mask.all()):
            if hist is not None and hist.shape != fresh.shape and not bool(mask.all()):
                raise ValueError(f"{type(self).__name__}: a partial reset with images {tuple(cur.shape)} but a history "
                                 f"for {tuple(hist.shape)}; reset every env first (env.reset())")
            hist = fresh.clone()
        else:
            rows = mask.to(hist.device).reshape(*mask.shape, *(1,) * 4)
            hist = torch.where(rows, fresh.to(hist.device), hist)
        self._history[i] = hist
        return hist[..., 0, :, :, :]

    def _advance(self, i: int, cur: torch.Tensor) -> torch.Tensor:
        """Pushes ``cur`` into in_key ``i``'s history; returns the frame ``frame_gap`` steps back."""
        hist = self._history.get(i)
        if hist is None:  # stepped before any reset (transform appended mid-episode): start here
            return self._restart(i, cur, torch.ones(cur.shape[:-3], dtype=torch.bool))
        if hist.shape[:-4] != cur.shape[:-3] or hist.shape[-3:] != cur.shape[-3:]:
            raise ValueError(f"{type(self).__name__}: images {tuple(cur.shape)} do not match the history "
                             f"{tuple(hist.shape)}; reset the env after changing it")
        hist = torch.cat([hist[..., 1:, :, :, :], cur.unsqueeze(-4).to(hist.device, hist.dtype)], dim=-4)
        self._history[i] = hist
        return hist[..., 0, :, :, :]

    def clone(self):
        copy = super().clone()
        copy._history = {}
        return copy

    # ------------------------------------------------------------------ env hooks
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        for i, (in_key, out_key) in enumerate(zip(self.in_keys, self.out_keys)):
            cur = next_tensordict.get(in_key)
            prev = next_tensordict.get(self.prev_keys[i]) if self.prev_keys is not None else self._advance(i, cur)
            next_tensordict.set(out_key, self._motion(prev, cur))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        with _set_missing_tolerance(self, True):
            present = tensordict_reset.keys(True, True)
            for i, (in_key, out_key) in enumerate(zip(self.in_keys, self.out_keys)):
                if in_key not in present:
                    continue
                cur = tensordict_reset.get(in_key)
                if self.prev_keys is not None:
                    prev = tensordict_reset.get(self.prev_keys[i])
                else:
                    prev = self._restart(i, cur, _get_reset(self.reset_key, tensordict))
                tensordict_reset.set(out_key, self._motion(prev, cur))
        return tensordict_reset

    # ------------------------------------------------------------------ stored data
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.prev_keys is not None:  # stateless: every observation carries its previous frames
            for node in (tensordict, tensordict.get("next", None)):
                for in_key, out_key, prev_key in zip(self.in_keys, self.out_keys, self.prev_keys):
                    if node is not None and in_key in node.keys(True, True):
                        node.set(out_key, self._motion(node.get(prev_key), node.get(in_key)))
            return tensordict
        names = tensordict.names if tensordict.batch_dims else []
        if "time" not in names:
            raise ValueError(f"{type(self).__name__} on stored data needs trajectories with a dim named 'time' "
                             f"(rollouts and Collector batches have one), got batch {tuple(tensordict.batch_size)} "
                             f"named {names}; sample whole trajectories, store the motion key computed online, or "
                             f"use prev_keys=")
        time_dim = names.index("time")
        present = tensordict.keys(True, True)
        for key in (*self.in_keys, *(("next", k) for k in self.in_keys), ("next", self.done_key)):
            if key not in present:
                raise KeyError(f"{type(self).__name__} on stored trajectories needs {key!r} (root and next images and "
                               f"the next done flags, as rollouts store them)")
        done = tensordict.get(("next", self.done_key)).squeeze(-1)  # [*B, T] with time at time_dim
        done = done.movedim(time_dim, -1)
        is_first = torch.zeros_like(done)
        is_first[..., 1:] = done[..., :-1]
        idx_root, idx_next = F.previous_frame_indices(is_first, self.frame_gap)
        for in_key, out_key in zip(self.in_keys, self.out_keys):
            cur, nxt = tensordict.get(in_key), tensordict.get(("next", in_key))
            frames = cur.movedim(time_dim, -4)  # [*B', T, C, H, W]
            tensordict.set(out_key, self._motion(_gather(frames, idx_root, time_dim), cur))
            tensordict.set(("next", out_key), self._motion(_gather(frames, idx_next, time_dim), nxt))
        return tensordict

    # ------------------------------------------------------------------ specs
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        who = type(self).__name__
        env_gap = base_env_attribute(self, "frame_gap")
        if env_gap is not None and env_gap != self.frame_gap:
            raise ValueError(f"{who}(frame_gap={self.frame_gap}) on an env built with frame_gap={env_gap}; "
                             f"pass frame_gap={env_gap} so both mean the same previous frame")
        for i, (in_key, out_key) in enumerate(zip(self.in_keys, self.out_keys)):
            image = spec_of(observation_spec, in_key, who)
            check_image_spec(image, in_key, who)
            if self.prev_keys is not None:
                spec_of(observation_spec, self.prev_keys[i], who)
            observation_spec[out_key] = self._motion_spec(image)
        return observation_spec


def _gather(frames: torch.Tensor, idx: torch.Tensor, time_dim: int) -> torch.Tensor:
    """``frames[..., idx[t], :, :, :]`` for every step t (``frames`` has time at -4), time moved back to ``time_dim``."""
    index = idx.reshape(*idx.shape, 1, 1, 1).expand(frames.shape)
    return frames.gather(-4, index).movedim(-4, time_dim)
