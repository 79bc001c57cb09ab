"""make_actor_critic: the authors' PPO agent as TorchRL actor and critic sharing one trunk.

The only place that reads env specs and tensordict keys for the agent. Every variant of the paper is a keyword
of the factory: the perception CNN (``perception``, the network's class or factory), the LSTM agent (``lstm``),
TinyFlowNet trained from scratch inside the agent (``flow_from_scratch``) and the input mode (``image_keys``: what
is concatenated on channels).

Recurrent PPO data path (``lstm=True``):

1. Add ``recurrent_env_transforms(agent)`` to the env (``InitTracker`` marks episode starts in ``is_init``;
   the primer declares the LSTM state ``recurrent_state_h/c`` and zeroes it at resets).
2. Collect as usual: the LSTM runs one step at a time (sequential mode), reads the state from the root of the
   tensordict and writes the new one to ``next``. The batch is ``[num_envs, 128]``, time last.
3. Run GAE and the loss under ``with torchrl.modules.set_recurrent_mode(True):``. In recurrent mode the LSTM
   takes the stored state at the first step of each row (the state at the start of the rollout) and runs
   through the whole row, restarting at ``is_init``; backpropagation goes through all 128 steps.
4. Minibatches are whole rows: shuffle the env index every epoch and take 2 rows at a time
   (``for idx in torch.randperm(8).split(2): loss(data[idx])``), not a flat replay buffer.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Composite, TensorSpec
from torchrl.envs import InitTracker, Transform
from torchrl.envs.utils import ExplorationType
from torchrl.modules import IndependentNormal, LSTMModule, ProbabilisticActor, ValueOperator

from flowrl import keys
from flowrl.modules.nature_cnn import NatureCNN
from flowrl.modules.orthogonal_init import orthogonal_init_
from flowrl.modules.tinyflownet import TinyFlowNet
from flowrl.modules.trunk import MIDDLE_UNITS, ActorCriticTrunk
from flowrl.spec_lookup import spec_of

POLICY_GAIN = 0.01
"""Orthogonal gain of the policy-mean head."""
VALUE_GAIN = 1.0
"""Orthogonal gain of the value head and of the LSTM matrices."""
LSTM_UNITS = 64
"""Hidden size of the recurrent agent's LSTM (the MImVecPolicy default)."""


class ActorCritic(NamedTuple):
    """What ``make_actor_critic`` returns. All modules share the trunk's parameters."""

    actor: ProbabilisticActor
    """Trunk + mean head + state-independent std: writes ``action`` (raw Gaussian sample), ``action_log_prob``."""
    critic: TensorDictSequential
    """Trunk + value head: writes ``state_value``. For GAE, evaluation and anything that has only observations."""
    value_head: ValueOperator
    """Value head alone, reading ``trunk_output``. Pass it as the loss's critic: the loss runs the actor first,
    which writes ``trunk_output``, so the shared trunk is computed once per minibatch instead of twice."""
    lstm: LSTMModule | None
    """The recurrent agent's LSTM (``None`` for the feed-forward agent)."""


def make_actor_critic(
    observation_spec: Composite,
    action_spec: TensorSpec,
    *,
    image_keys: Sequence[NestedKey] = (keys.PIXELS,),
    image_scales: Sequence[float] | None = None,
    state_keys: Sequence[NestedKey] = (keys.STATE,),
    perception: Callable[..., nn.Module] = NatureCNN,
    lstm: bool = False,
    flow_from_scratch: bool = False,
    flow_pair_keys: tuple[NestedKey, NestedKey] = (keys.PIXELS_PREV, keys.PIXELS),
    flow_variant: str = "code",
    precision: str = "float32",
    generator: torch.Generator | None = None,
) -> ActorCritic:
    """Builds the authors' agent for an env with these specs (Amiranashvili et al. 2018, Table S1).

    Perception CNN on the channel concatenation of ``image_keys`` -> concat with FC 64 + tanh of the state ->
    FC 64 + tanh (or a 64-unit LSTM) -> policy mean (gain 0.01) and value (gain 1.0). The policy is an unsquashed
    diagonal Gaussian with a state-independent log-std initialised to 0 (std 1); its sample goes to the env raw,
    with no clipping or projection on the agent side (``safe=False``), and the stored
    log-prob is that of the raw sample, summed over action dims. Deterministic exploration uses the mean.

    Args:
        observation_spec: the env's observation spec (batched or not); gives shapes and dtypes.
        action_spec: the env's action spec; its last dim is the action size.
        image_keys: image-like inputs concatenated on channels in this order. Examples: ``[pixels]`` (image),
            ``[pixels_stack]`` or ``[pixels, pixels_prev]`` (stack [cur, prev]), ``[pixels_diff]`` (difference),
            ``[flow_image]`` or ``[flow, pixels]`` (pretrained flow in front of the image),
            ``[motion_mask_image]`` (segmentation).
        image_scales: one factor per image key; by default 1/255 for uint8 inputs and 1 for
            float inputs (already scaled by their transform).
        state_keys: vectors concatenated into the state branch (e.g. [normalised state, flow summary]).
        perception: the perception CNN's class or factory, called as ``perception(in_channels, height=H,
            width=W, generator=generator)``; the module it returns declares its feature size in ``out_features``.
            ``NatureCNN`` (Table S1, the default), ``functools.partial(ResidualCNN, variant="code")`` (the deep
            residual net as the code builds it, 32/64 channels) or ``variant="paper"`` (64/128, Table S2);
            ``flowrl-train`` builds it from the model config (``flowrl.model_config``).
        lstm: replace the middle FC by a 64-unit LSTM; add ``recurrent_env_transforms(agent)`` to the env.
        flow_from_scratch: put a fresh TinyFlowNet (TF-default Glorot init) in the trunk, trained by the PPO
            loss: it sees [prev, cur] / 255 from ``flow_pair_keys`` and its full-resolution flow is concatenated
            in front of the images.
        flow_pair_keys: (previous frame, current frame) keys fed to the TinyFlowNet (uint8 pixels are divided
            by 255, float frames are taken as they are).
        flow_variant: TinyFlowNet variant (``"code"`` or ``"paper"``).
        precision: the perception CNN's arithmetic, ``"float32"`` or ``"bf16"`` (see ``ActorCriticTrunk``).
        generator: optional generator for every initial weight (same generator state, same parameters).

    Example:
        >>> from flowrl.envs import make_env
        >>> env = make_env("chaser2d", num_envs=2)
        >>> agent = make_actor_critic(env.observation_spec, env.action_spec)
        >>> td = agent.actor(env.reset())
        >>> td["action"].shape, td["action_log_prob"].shape
        (torch.Size([2, 2]), torch.Size([2]))
    """
    if not callable(perception):  # e.g. a model name ("residual"), which only the model configs know
        raise ValueError(f"perception {perception!r} is not a network: pass its class or factory (e.g. NatureCNN, "
                         f"functools.partial(ResidualCNN, variant='paper')); flowrl-train builds it from "
                         f"model.network")
    image_keys, state_keys = list(image_keys), list(state_keys)
    if not image_keys or not state_keys:
        raise ValueError("make_actor_critic needs at least one image key and one state key")
    image_specs = [spec_of(observation_spec, k, "make_actor_critic") for k in image_keys]
    if image_scales is None:
        image_scales = [_default_scale(k, s) for k, s in zip(image_keys, image_specs)]
    elif len(image_scales) != len(image_keys):
        raise ValueError(f"got {len(image_scales)} image_scales for {len(image_keys)} image_keys; pass one per key")
    for k, s in zip(image_keys, image_specs):
        if len(s.shape) < 3:
            raise ValueError(f"image key {k!r} has shape {tuple(s.shape)}; expected [*B, C, H, W] (channels first)")
    height, width = image_specs[0].shape[-2:]
    if any(s.shape[-2:] != (height, width) for s in image_specs):
        raise ValueError(f"image keys {image_keys} differ in size {[tuple(s.shape[-2:]) for s in image_specs]}; "
                         "they are concatenated on channels and must share H and W")
    in_channels = sum(s.shape[-3] for s in image_specs)
    state_dim = sum(spec_of(observation_spec, k, "make_actor_critic").shape[-1] for k in state_keys)
    action_dim = action_spec.shape[-1]

    flow_net, pair_scales, pair_keys = None, (1 / 255, 1 / 255), []
    if flow_from_scratch:
        pair_keys = list(flow_pair_keys)
        pair_specs = [spec_of(observation_spec, k, "make_actor_critic") for k in pair_keys]
        if len(pair_keys) != 2 or pair_specs[0].shape[-3:] != pair_specs[1].shape[-3:]:
            raise ValueError(f"flow_pair_keys must be two keys of one image shape (previous, current), got {pair_keys}")
        if pair_specs[0].shape[-2:] != (height, width):
            raise ValueError(f"flow pair {pair_keys} is {tuple(pair_specs[0].shape[-2:])} but the images are "
                             f"{(height, width)}; feed the flow net frames of the image size")
        pair_scales = [_default_scale(k, s) for k, s in zip(pair_keys, pair_specs)]
        flow_net = TinyFlowNet(2 * pair_specs[0].shape[-3], variant=flow_variant, generator=generator)
        in_channels += flow_net.out_channels

    cnn = perception(in_channels, height=height, width=width, generator=generator)
    trunk_net = ActorCriticTrunk(cnn, cnn.out_features, image_scales, state_dim, flow_net=flow_net,
                                 pair_scales=pair_scales, middle=not lstm, precision=precision,
                                 generator=generator)
    trunk_in_keys = pair_keys + image_keys + state_keys
    lstm_module = None
    if lstm:
        lstm_module = LSTMModule(
            input_size=trunk_net.output_dim, hidden_size=LSTM_UNITS,
            in_keys=[keys.LSTM_INPUT, keys.RECURRENT_STATE_H, keys.RECURRENT_STATE_C],
            out_keys=[keys.TRUNK_OUTPUT, ("next", keys.RECURRENT_STATE_H), ("next", keys.RECURRENT_STATE_C)],
        )
        orthogonal_init_(lstm_module.lstm, VALUE_GAIN, generator)
        trunk = TensorDictSequential(TensorDictModule(trunk_net, trunk_in_keys, [keys.LSTM_INPUT]), lstm_module)
    else:
        trunk = TensorDictSequential(TensorDictModule(trunk_net, trunk_in_keys, [keys.TRUNK_OUTPUT]))

    mean_head = orthogonal_init_(nn.Linear(MIDDLE_UNITS, action_dim), POLICY_GAIN, generator)
    # log-std parameter of shape [action_dim] (the code's [1, action_dim], broadcast), initialised to 0;
    # std = exp(log-std) exactly, the clamp at 0 is inactive.
    log_std = AddStateIndependentNormalScale(action_dim, scale_mapping="exp", scale_lb=0.0, init_value=0.0)
    actor = ProbabilisticActor(
        TensorDictSequential(
            trunk,
            TensorDictModule(mean_head, [keys.TRUNK_OUTPUT], [keys.LOC]),
            TensorDictModule(log_std, [keys.LOC], [keys.LOC, keys.SCALE]),
        ),
        in_keys=[keys.LOC, keys.SCALE],
        out_keys=[keys.ACTION],
        distribution_class=IndependentNormal,
        distribution_kwargs={"tanh_loc": False},
        return_log_prob=True,
        log_prob_key=keys.ACTION_LOG_PROB,
        default_interaction_type=ExplorationType.RANDOM,
        safe=False,
    )
    value_head = ValueOperator(orthogonal_init_(nn.Linear(MIDDLE_UNITS, 1), VALUE_GAIN, generator),
                               in_keys=[keys.TRUNK_OUTPUT], out_keys=[keys.STATE_VALUE])
    critic = TensorDictSequential(trunk, value_head)
    return ActorCritic(actor=actor, critic=critic, value_head=value_head, lstm=lstm_module)


def recurrent_env_transforms(agent: ActorCritic) -> list[Transform]:
    """Transforms the env needs for ``agent``: ``[InitTracker, LSTM-state primer]`` if recurrent, else ``[]``.

    Example:
        >>> env = TransformedEnv(base_env, Compose(*other_transforms, *recurrent_env_transforms(agent)))
    """
    if agent.lstm is None:
        return []
    return [InitTracker(init_key=keys.IS_INIT), agent.lstm.make_tensordict_primer()]


def _default_scale(key: NestedKey, spec: TensorSpec) -> float:
    if spec.dtype == torch.uint8:
        return 1 / 255
    if spec.dtype.is_floating_point:
        return 1.0
    raise ValueError(f"image key {key!r} has dtype {spec.dtype}; expected uint8 pixels or a float tensor, "
                     "or pass image_scales explicitly")
