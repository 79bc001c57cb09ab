"""Importable helpers for the transform tests: a hand-computable flow net and env-driving functions.

Expectations in these tests come from the authors' code, from hand-built tensors, or from an
independent implementation: the env's own ``pixels_prev`` history (``prev_pixels=True``) is a second, separate
implementation of "the frame frame_gap steps back, clamped to the episode's first frame".
"""

import torch
from torch import nn
from torchrl.envs.utils import step_mdp

from flowrl import keys


class DiffFlow(nn.Module):
    """A flow "net" whose output is known by hand: flow = cur[:2] - prev[:2] (first two channels, in [0, 1] units).

    Takes ``[N, 2C, H, W]`` = [prev, cur] like TinyFlowNet and returns ``(flow, flow)``. It counts its calls and
    the batch sizes it saw, to check that the transform runs one forward per step over all envs.
    """

    def __init__(self, frame_channels: int = 3):
        super().__init__()
        self.in_channels, self.out_channels = 2 * frame_channels, 2
        self.calls: list[int] = []

    def forward(self, pair: torch.Tensor):
        self.calls.append(pair.shape[0])
        c = self.in_channels // 2
        flow = pair[:, c:c + 2] - pair[:, :2]
        return flow, flow


def actions_for(env, steps: int, seed: int = 0) -> list[torch.Tensor]:
    """Reproducible uniform actions in the env's bounds."""
    g = torch.Generator().manual_seed(seed)
    shape = env.action_spec.shape
    return [torch.rand(shape, generator=g) * 2 - 1 for _ in range(steps)]


def play(env, actions, resets: dict[int, list[bool]] | None = None) -> list:
    """Steps ``env`` with ``actions``; after step ``s`` in ``resets`` resets the envs whose mask entry is True.

    Returns the observations the policy would see, in order: the first reset, then after every step the ``next``
    observation (``("step", td)``) and, where a partial reset follows, the reset one (``("reset", td)``).
    """
    resets = resets or {}
    td = env.reset()
    seen = [("reset", td.clone())]
    for s, action in enumerate(actions):
        td[keys.ACTION] = action
        td = env.step(td)
        seen.append(("step", td["next"].clone()))
        td = step_mdp(td)
        if s in resets:
            td[keys.RESET] = torch.tensor(resets[s]).reshape(*env.batch_size, 1)
            td = env.reset(td)
            seen.append(("reset", td.clone()))
    return seen
