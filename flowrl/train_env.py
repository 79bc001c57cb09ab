"""make_train_env: a task plus an input mode as the TorchRL env an agent trains on (the builder ``flowrl-train`` uses),
and the freezing of its normalisers for evaluation."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from hydra.utils import instantiate
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv

from flowrl.envs import make_env
from flowrl.transforms import EpisodeSumTransform, ReturnScalingTransform, StateNormTransform

NORMALIZERS = (StateNormTransform, ReturnScalingTransform)
"""The transforms of the chain that learn running statistics from the steps they see."""


def make_train_env(task: str, num_envs: int, seed: int, *, frame_gap: int | None = None,
                   env_kwargs: dict | None = None, input_transforms: Sequence[dict | Transform] = (),
                   normalize_state: bool = True, scale_reward: bool = True, gamma: float = 0.99,
                   device: str | torch.device = "cpu",
                   make_base_env: Callable[..., EnvBase] = make_env) -> TransformedEnv:
    """Builds ``num_envs`` instances of ``task`` followed by the authors' wrapper chain.

    Chain, in order: ``EpisodeSumTransform`` (episode sums of the raw reward and of the paper's score, for logging),
    ``StateNormTransform`` (the robot vector's running mean/std), the input mode's transforms (``input_transforms``:
    Hydra configs with ``_target_`` or Transform objects; after the state normalisation so that vector inputs are
    appended unnormalised, as the code does), and ``ReturnScalingTransform`` (reward / std of the running return).

    ``make_base_env`` builds the instances, called as ``flowrl.envs.make_env`` (the default) is: another process
    layout (e.g. a ``ParallelEnv`` of batched envs) or a task variant goes there, under the same chain.

    An input that needs a key the task does not emit fails here with the transform's one-line error.
    """
    base = make_base_env(task, num_envs=num_envs, seed=seed, device=device, frame_gap=frame_gap, **(env_kwargs or {}))
    transforms: list[Transform] = [EpisodeSumTransform()]
    if normalize_state:
        transforms.append(StateNormTransform())
    transforms += [t if isinstance(t, Transform) else instantiate(t) for t in input_transforms]
    if scale_reward:
        transforms.append(ReturnScalingTransform(gamma=gamma))
    env = TransformedEnv(base, Compose(*transforms))
    env.observation_spec  # build the specs now, so an impossible task x input pair fails at construction
    return env


def transform_of(env: TransformedEnv, cls: type[Transform]) -> Transform | None:
    """The first transform of type ``cls`` in ``env``'s chain, or None."""
    return next((t for t in env.transform if isinstance(t, cls)), None)


def freeze_normalizers(env: TransformedEnv, like: TransformedEnv | None = None) -> None:
    """Stops ``env``'s ``NORMALIZERS`` from updating (evaluation must not learn from its own episodes); with
    ``like``, each first takes the current statistics of the same transform in ``like`` (the training env).

    A normaliser that ``like`` lacks is left as it is: the two envs are built from one config, so both have it.
    """
    for cls in NORMALIZERS:
        target = transform_of(env, cls)
        if target is None:
            continue
        if like is not None:
            source = transform_of(like, cls)
            if source is None:
                continue
            target.load_stats_from(source)
        target.freeze()
