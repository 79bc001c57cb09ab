"""PreviousFrameTransform: the shared shell of every input built from (previous frame, current frame)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec
from torchrl.envs import Transform
from torchrl.envs.transforms.utils import _get_reset, _set_missing_tolerance

from flowrl import keys
from flowrl.transforms import functional as F
from flowrl.transforms._common import base_env_attribute, check_image_spec, reset_key_of, spec_of


class PreviousFrameTransform(Transform):
    """Pairs each image with the one ``frame_gap`` steps back and writes ``_motion(previous, current)``.

    "Previous" is what the authors' envs return as ``last_image``: the frame ``frame_gap`` steps
    back, clamped to the first frame of the episode, so the first observation of an episode is paired with itself.

    State: unless ``prev_key`` is given, the transform keeps the last ``frame_gap + 1`` frames of every env,
    ``[*B, frame_gap + 1, C, H, W]`` in the images' own dtype (uint8 stays uint8). A reset refills only the rows
    of TorchRL's ``"_reset"`` mask, so a partial reset leaves the other envs' history intact. The history is episode
    state, not training state: it is not in ``state_dict``, and ``clone()`` starts empty. With ``prev_key`` (e.g.
    ``pixels_prev`` from ``make_env(..., prev_pixels=True)``) the env supplies the previous frame and the transform
    is stateless.

    Stored trajectories (``forward``, what replay buffers and ``nn.Sequential`` call): the tensordict must have a
    dim named ``"time"`` (rollouts and Collector batches have it) and ``("next", "done")``. The previous frame is
    looked up inside the trajectory and an episode restarts after every done, so the result equals the online one,
    except in the first ``frame_gap`` steps of a slice that starts mid-episode: frames before the slice are unknown
    and the slice's first frame stands in for them. Flat samples (no time order) are refused; store the motion key
    computed online instead, or use ``prev_key`` (stateless, works on any sample).

    Subclasses implement ``_motion(prev, cur) -> Tensor`` and ``_motion_spec(image_spec) -> TensorSpec``.
    """

    def __init__(self, in_key: NestedKey, out_key: NestedKey, frame_gap: int, prev_key: NestedKey | None,
                 reset_key: NestedKey | None, done_key: NestedKey = keys.DONE):
        if not isinstance(frame_gap, int) or isinstance(frame_gap, bool) or frame_gap < 1:
            raise ValueError(f"frame_gap must be a positive integer (steps back to the previous frame), "
                             f"got {frame_gap!r}")
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.frame_gap, self.prev_key, self.done_key = frame_gap, prev_key, done_key
        self._reset_key = reset_key
        self._history: torch.Tensor | None = None

    # ------------------------------------------------------------------ to implement
    def _motion(self, prev: torch.Tensor, cur: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def _motion_spec(self, image_spec: TensorSpec) -> TensorSpec:
        raise NotImplementedError

    # ------------------------------------------------------------------ history
    @property
    def reset_key(self) -> NestedKey:
        return reset_key_of(self, self._reset_key)

    def _restart(self, cur: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Refills the history of the rows in ``mask`` with ``cur``; returns the previous frames."""
        fresh = cur.unsqueeze(-4).expand(*cur.shape[:-3], self.frame_gap + 1, *cur.shape[-3:])
        hist = self._history
        if hist is None or hist.shape != fresh.shape or hist.dtype != cur.dtype or bool(mask.all()):
            if hist is not None and hist.shape != fresh.shape and not bool(mask.all()):
                raise ValueError(f"{type(self).__name__}: a partial reset with images {tuple(cur.shape)} but a history "
                                 f"for {tuple(hist.shape)}; reset every env first (env.reset())")
            hist = fresh.clone()
        else:
            rows = mask.to(hist.device).reshape(*mask.shape, *(1,) * 4)
            hist = torch.where(rows, fresh.to(hist.device), hist)
        self._history = hist
        return hist[..., 0, :, :, :]

    def _advance(self, cur: torch.Tensor) -> torch.Tensor:
        """Pushes ``cur`` into the history; returns the frame ``frame_gap`` steps back."""
        hist = self._history
        if hist is None:  # stepped before any reset (transform appended mid-episode): start here
            return self._restart(cur, torch.ones(cur.shape[:-3], dtype=torch.bool))
        if hist.shape[:-4] != cur.shape[:-3] or hist.shape[-3:] != cur.shape[-3:]:
            raise ValueError(f"{type(self).__name__}: images {tuple(cur.shape)} do not match the history "
                             f"{tuple(hist.shape)}; reset the env after changing it")
        hist = torch.cat([hist[..., 1:, :, :, :], cur.unsqueeze(-4).to(hist.device, hist.dtype)], dim=-4)
        self._history = hist
        return hist[..., 0, :, :, :]

    def clone(self):
        copy = super().clone()
        copy._history = None
        return copy

    # ------------------------------------------------------------------ env hooks
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        cur = next_tensordict.get(self.in_keys[0])
        prev = next_tensordict.get(self.prev_key) if self.prev_key is not None else self._advance(cur)
        next_tensordict.set(self.out_keys[0], self._motion(prev, cur))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        with _set_missing_tolerance(self, True):
            if self.in_keys[0] not in tensordict_reset.keys(True, True):
                return tensordict_reset
            cur = tensordict_reset.get(self.in_keys[0])
            if self.prev_key is not None:
                prev = tensordict_reset.get(self.prev_key)
            else:
                prev = self._restart(cur, _get_reset(self.reset_key, tensordict))
            tensordict_reset.set(self.out_keys[0], self._motion(prev, cur))
        return tensordict_reset

    # ------------------------------------------------------------------ stored data
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        in_key, out_key = self.in_keys[0], self.out_keys[0]
        if self.prev_key is not None:  # stateless: every observation carries its previous frame
            for node in (tensordict, tensordict.get("next", None)):
                if node is not None and in_key in node.keys(True, True):
                    node.set(out_key, self._motion(node.get(self.prev_key), node.get(in_key)))
            return tensordict
        names = tensordict.names if tensordict.batch_dims else []
        if "time" not in names:
            raise ValueError(f"{type(self).__name__} on stored data needs trajectories with a dim named 'time' "
                             f"(rollouts and Collector batches have one), got batch {tuple(tensordict.batch_size)} "
                             f"named {names}; sample whole trajectories, store the motion key computed online, or "
                             f"use prev_key=")
        time_dim = names.index("time")
        present = tensordict.keys(True, True)
        for key in (in_key, ("next", in_key), ("next", self.done_key)):
            if key not in present:
                raise KeyError(f"{type(self).__name__} on stored trajectories needs {key!r} (root and next images and "
                               f"the next done flags, as rollouts store them)")
        cur, nxt = tensordict.get(in_key), tensordict.get(("next", in_key))
        done = tensordict.get(("next", self.done_key)).squeeze(-1)  # [*B, T] with time at time_dim
        done = done.movedim(time_dim, -1)
        is_first = torch.zeros_like(done)
        is_first[..., 1:] = done[..., :-1]
        idx_root, idx_next = F.previous_frame_indices(is_first, self.frame_gap)
        frames = cur.movedim(time_dim, -4)  # [*B', T, C, H, W]

        def gather(idx: torch.Tensor) -> torch.Tensor:
            index = idx.reshape(*idx.shape, 1, 1, 1).expand(frames.shape)
            return frames.gather(-4, index).movedim(-4, time_dim)

        tensordict.set(out_key, self._motion(gather(idx_root), cur))
        tensordict.set(("next", out_key), self._motion(gather(idx_next), nxt))
        return tensordict

    # ------------------------------------------------------------------ specs
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        who = type(self).__name__
        image = spec_of(observation_spec, self.in_keys[0], who)
        check_image_spec(image, self.in_keys[0], who)
        if self.prev_key is not None:
            spec_of(observation_spec, self.prev_key, who)
        env_gap = base_env_attribute(self, "frame_gap")
        if env_gap is not None and env_gap != self.frame_gap:
            raise ValueError(f"{who}(frame_gap={self.frame_gap}) on an env built with frame_gap={env_gap}; "
                             f"pass frame_gap={env_gap} so both mean the same previous frame")
        observation_spec[self.out_keys[0]] = self._motion_spec(image)
        return observation_spec
