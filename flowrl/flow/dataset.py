"""Teacher flow datasets: HDF5 files of rendered episodes and their per-frame teacher flow.

Layout (one file per task): ``frames`` uint8 ``[E, T + 1, C, H, W]`` (each episode from its reset frame), ``flow``
float32 ``[E, T + 1, 2k, H, W]`` (the teacher's backward flow of frame t to frame t - frame_gap; zero where
t < frame_gap) and, for image-only teachers, ``flow_gt`` (the exact flow, to measure the teacher). A pair is
(episode e, frame t >= frame_gap). Attributes hold the metadata of :class:`DatasetMeta`.

Files are written to ``<name>.partial`` batch by batch and renamed when complete, so an interrupted run resumes
from its last complete batch and a finished file is never half-written.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import h5py
import numpy as np
import torch

from flowrl.errors import UserFileNotFoundError, UserValueError, one_line

FORMAT_VERSION = 1
REGENERATE = "regenerate it with `flowrl-flow-data task=<task> out=<path>`"


@dataclasses.dataclass(frozen=True)
class DatasetMeta:
    """What a dataset file was made from; a file is only reused or resumed when all of it matches."""

    task: str
    teacher: str
    frame_gap: int
    seed: int
    episodes: int
    steps: int
    env_kwargs: str = "{}"
    """JSON of the extra ``make_env`` kwargs (sorted keys)."""
    version: int = FORMAT_VERSION

    def to_attrs(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_attrs(cls, path: Path, attrs) -> DatasetMeta:
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in attrs]
        if missing:
            raise UserValueError(f"flow dataset {path} lacks metadata {missing}; it was not written by flowrl: "
                                 f"{REGENERATE}")
        values = {f.name: attrs[f.name] for f in dataclasses.fields(cls)}
        meta = cls(**{k: (v.item() if isinstance(v, np.generic) else v) for k, v in values.items()})
        if meta.version != FORMAT_VERSION:
            raise UserValueError(f"flow dataset {path} has format version {meta.version}, this flowrl reads "
                             f"{FORMAT_VERSION}: {REGENERATE}")
        return meta


def env_kwargs_json(env_kwargs: dict) -> str:
    return json.dumps(env_kwargs, sort_keys=True)


def partial_path(path: Path) -> Path:
    return path.with_name(path.name + ".partial")


def _open(path: Path, mode: str = "r") -> h5py.File:
    try:
        return h5py.File(path, mode)
    except FileNotFoundError:
        raise UserFileNotFoundError(f"flow dataset {path} does not exist: create it with "
                                f"`flowrl-flow-data task=<task> out={path}`") from None
    except OSError as error:
        raise UserValueError(f"flow dataset {path} is corrupted or not HDF5 ({error}); delete it and "
                         f"{REGENERATE}") from None


class DatasetWriter:
    """Appends complete batches of episodes to ``<path>.partial``, resuming a matching partial file."""

    def __init__(self, path: Path, meta: DatasetMeta, frame_shape: tuple[int, ...], flow_shape: tuple[int, ...],
                 with_gt: bool):
        self.path, self.meta = Path(path), meta
        self.tmp = partial_path(self.path)
        if self.tmp.exists():
            self.file = _open(self.tmp, "r+")
            found = DatasetMeta.from_attrs(self.tmp, self.file.attrs)
            if found != meta:
                self.file.close()
                raise UserValueError(f"cannot resume {self.tmp}: it was started with {found}, not {meta}; delete it "
                                 f"or rerun with the same settings")
        else:
            self.tmp.parent.mkdir(parents=True, exist_ok=True)
            self.file = h5py.File(self.tmp, "w")
            self.file.attrs.update(meta.to_attrs())
            self.file.attrs["complete_episodes"] = 0
            shape = (meta.episodes, meta.steps + 1)
            # One chunk per frame; lzf is fast and the mostly static scenes and zero flow compress well.
            self.file.create_dataset("frames", (*shape, *frame_shape), np.uint8, chunks=(1, 1, *frame_shape),
                                     compression="lzf")
            names = ["flow", "flow_gt"] if with_gt else ["flow"]
            for name in names:
                self.file.create_dataset(name, (*shape, *flow_shape), np.float32, chunks=(1, 1, *flow_shape),
                                         compression="lzf")

    @property
    def complete_episodes(self) -> int:
        return int(self.file.attrs["complete_episodes"])

    def write(self, start: int, frames: np.ndarray, flow: np.ndarray, flow_gt: np.ndarray | None = None) -> None:
        """Stores episodes ``start .. start + len(frames)`` and marks them complete (after the data is flushed)."""
        stop = start + len(frames)
        self.file["frames"][start:stop] = frames
        self.file["flow"][start:stop] = flow
        if flow_gt is not None:
            self.file["flow_gt"][start:stop] = flow_gt
        self.file.flush()
        self.file.attrs["complete_episodes"] = stop
        self.file.flush()

    def set_attr(self, name: str, value) -> None:
        self.file.attrs[name] = value

    def finish(self) -> Path:
        """Closes the file and atomically moves it to its final name."""
        if self.complete_episodes != self.meta.episodes:
            raise RuntimeError(f"{self.tmp} holds {self.complete_episodes} of {self.meta.episodes} episodes")
        self.file.close()
        os.replace(self.tmp, self.path)
        return self.path

    def close(self) -> None:
        self.file.close()


@dataclasses.dataclass
class FlowPairs:
    """Image pairs and teacher flow held in memory, as the authors trained on them.

    ``pairs[i]`` is uint8 ``[2C, H, W]`` = [previous, current]; ``flow[i]`` float32 ``[2k, H, W]``.
    """

    pairs: torch.Tensor
    flow: torch.Tensor
    meta: DatasetMeta
    dropped: int = 0
    """Pairs left out by ``load_pairs(max_flow=...)``."""

    def __len__(self) -> int:
        return len(self.pairs)


def read_meta(path: Path) -> DatasetMeta:
    with _open(Path(path)) as f:
        return DatasetMeta.from_attrs(Path(path), f.attrs)


def load_pairs(path: Path, expected_task: str | None = None, split: str = "all", val_fraction: float = 0.05,
               target: str = "flow", max_flow: float | None = None) -> FlowPairs:
    """Loads a dataset's pairs into memory.

    Args:
        path: a file written by ``flowrl-flow-data``.
        expected_task: raise unless the file was made for this task.
        split: ``"val"`` = the first ``val_fraction`` of the episodes (the authors held out the first 5% of pairs,
            unshuffled), ``"train"`` = the rest, ``"all"``.
        target: ``"flow"`` (the teacher's) or ``"flow_gt"`` (exact flow, stored for image-only teachers).
        max_flow: drop the pairs whose target is longer than this many pixels anywhere: pairs across a teleport.
            When Catcher2d respawns its ball, the exact backward flow of the ball's new pixels points ~80 px back
            to where it vanished (1.6% of the pairs); no image shows that motion, so no flow estimator, the
            authors' FlowNet teacher included, can be trained or judged on it. Every real motion of the tasks
            moves a pixel by a few pixels per step (Chaser2d: < 4 px).
    """
    path = Path(path)
    if split not in ("all", "train", "val"):
        raise ValueError(f"unknown split {split!r}; expected 'all', 'train' or 'val'")
    if path.name.endswith(".partial"):
        raise UserValueError(f"{path} is an unfinished flow dataset (flowrl-flow-data writes <name>.partial until "
                             f"every episode is in); finish it by rerunning the same flowrl-flow-data command, then "
                             f"load {path.with_suffix('')}")
    with _open(path) as f:
        meta = DatasetMeta.from_attrs(path, f.attrs)
        complete = int(f.attrs.get("complete_episodes", meta.episodes))
        if complete != meta.episodes:  # a partial file renamed by hand: its missing episodes would read as zeros
            raise UserValueError(f"flow dataset {path} holds {complete} of its {meta.episodes} episodes (an "
                                 f"unfinished file); {REGENERATE}")
        if expected_task is not None and meta.task != expected_task:
            raise UserValueError(f"flow dataset {path} was made for task {meta.task!r}, not {expected_task!r}")
        if target not in f:
            raise UserValueError(f"flow dataset {path} has no {target!r}; it holds {sorted(f.keys())}")
        n_val = max(1, round(meta.episodes * val_fraction)) if meta.episodes > 1 else 0
        episodes = {"all": slice(0, meta.episodes), "val": slice(0, n_val), "train": slice(n_val, meta.episodes)}[split]
        try:
            frames = f["frames"][episodes]
            flow = f[target][episodes, meta.frame_gap:]
        except OSError as error:  # a file that opens but whose data cannot be read (truncated, damaged chunks)
            raise UserValueError(f"flow dataset {path} is damaged ({one_line(error)}); delete it and "
                                 f"{REGENERATE}") from None
    g = meta.frame_gap
    prev, cur = frames[:, :-g], frames[:, g:]
    pairs = np.concatenate([prev, cur], axis=2).reshape(-1, 2 * frames.shape[2], *frames.shape[3:])
    flow = flow.reshape(-1, *flow.shape[2:])
    pairs, flow = torch.from_numpy(pairs), torch.from_numpy(flow)
    if max_flow is None:
        return FlowPairs(pairs, flow, meta)
    if max_flow <= 0:
        raise ValueError(f"max_flow must be a positive number of pixels (or None), got {max_flow}")
    views = flow.unflatten(1, (-1, 2))  # [N, V, 2, H, W]
    keep = torch.linalg.vector_norm(views, dim=2).flatten(1).amax(1) <= max_flow
    return FlowPairs(pairs[keep], flow[keep], meta, dropped=int((~keep).sum()))
