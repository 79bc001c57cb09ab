"""The evaluation metric: each instance's first episode, as flowrl-train's periodic eval and flowrl-eval count it.

Both play a batch of instances from a reset with one policy. An instance that ends early is reset and plays on, so
the batch stays whole, and only its first episode counts: its score (the paper's metric, the episode sum of the
task's ``scoring_reward``) and its raw shaped return, read from ``EpisodeSumTransform``'s sums at the step it ended.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from tensordict import TensorDictBase

from flowrl import keys
from flowrl.transforms.episode_sum import EPISODE_RETURN, EPISODE_SCORE


class FirstEpisodes(NamedTuple):
    """Per instance of a batch, its first episode."""

    score: torch.Tensor
    """float32 ``[N]``: the episode's score."""
    episode_return: torch.Tensor
    """float32 ``[N]``: the episode's raw shaped return."""
    end: torch.Tensor
    """int64 ``[N]``: the time index of the step that ended it."""


def first_episodes(rollout: TensorDictBase) -> FirstEpisodes:
    """The first episode of every instance of a ``[N, T]`` rollout (time last) from envs with ``EpisodeSumTransform``.

    Raises ``RuntimeError`` if an instance ended no episode within the ``T`` steps: the time limit ends every
    episode within ``MAX_STEPS``, so a rollout that long without an end is a bug.
    """
    done = rollout["next", keys.DONE].squeeze(-1)
    ended = done.any(-1)
    if not ended.all():
        raise RuntimeError(f"{int((~ended).sum())} episodes did not end within {done.shape[-1]} steps")
    end = done.float().argmax(-1)  # the first maximum: each instance's first episode end
    rows = torch.arange(done.shape[0])
    return FirstEpisodes(score=rollout["next", EPISODE_SCORE].squeeze(-1)[rows, end],
                         episode_return=rollout["next", EPISODE_RETURN].squeeze(-1)[rows, end], end=end)
