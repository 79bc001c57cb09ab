"""The authors' PPO objective and advantage estimator as configured TorchRL ``ClipPPOLoss`` and ``GAE``.

What the code optimises per minibatch (Schulman et al. 2017 with the baselines ppo2 extras)::

    A    = (A - mean(A)) / (std(A) + 1e-8)                      population std, over the minibatch
    pg   = mean(max(-A·ρ, -A·clip(ρ, 1 - 0.2, 1 + 0.2)))         ρ = π(a|s) / π_old(a|s)
    vf   = ½·mean(max((V - R)², (V_old + clip(V - V_old, ±0.2) - R)²))
    loss = pg + 0.5·vf                                         no entropy term

TorchRL's ``"l2"`` critic loss is the plain squared error ``(V - R)²`` (``F.mse_loss``, no ½), so the code's
effective weight 0.5·½ = 0.25 is ``critic_coeff=0.25``; ``clip_value=0.2`` is the code's value clipping.
TorchRL's own ``normalize_advantage=True`` divides by the *sample* std (Bessel-corrected) clamped at 1e-6, not by
the population std + 1e-8: at the code's minibatch of 256 its advantages are sqrt(255/256) = 0.998 times the
code's, and the policy term scales with them. ``CodeClipPPOLoss`` normalises exactly as the code does.

``value_loss="all_pairs"`` is the value loss the authors' recurrent (LSTM) agent was trained with. Its value output
kept shape [N, 1] against returns and old values of shape [N], so the code's clipped loss broadcast into N x N
entries, (i, j) comparing V_i with R_j::

    vf = ½·mean over all (i, j) of max((V_i - R_j)², (V_old,j + clip(V_i - V_old,j, ±0.2) - R_j)²)

Without clipping its gradient pulls every V_i towards the minibatch's mean return, so the critic can hardly depend
on the state; the paper's LSTM curves were trained with it (docs/fidelity.md PPO6). Its feed-forward agents (value
of shape [N]) and the policy loss were unaffected. ``"per_sample"`` (the default) is the loss written above.
"""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from flowrl import keys

CLIP_EPSILON = 0.2
"""Ratio clip and value clip (constant)."""
CRITIC_COEFF = 0.25
"""vf_coef 0.5 times the code's ½ on the squared error (TorchRL's l2 has no ½)."""
GAMMA, LMBDA = 0.99, 0.95
ADVANTAGE_EPS = 1e-8
"""Added to the population std of the minibatch advantages (baselines ppo2)."""
VALUE_LOSSES = ("per_sample", "all_pairs")
"""``per_sample``: V_i against R_i (correct, the default); ``all_pairs``: the authors' LSTM loss (module docstring)."""


class CodeClipPPOLoss(ClipPPOLoss):
    """``ClipPPOLoss`` whose per-minibatch advantage normalisation is the code's: (A - mean) / (population std + 1e-8).

    Everything else is TorchRL's ``ClipPPOLoss``. Build it with ``make_ppo_loss``; the batch must already carry
    the advantage (run ``make_gae``'s estimator on the rollout first), as the code computes advantages once per
    rollout.
    """

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        advantage = tensordict.get(self.tensor_keys.advantage, None)
        if advantage is None:
            raise KeyError(
                f"the batch has no {self.tensor_keys.advantage!r}; run the GAE estimator (make_gae) on the rollout "
                "before the loss"
            )
        tensordict = tensordict.clone(False)
        std = advantage.std(correction=0)
        tensordict.set(self.tensor_keys.advantage, (advantage - advantage.mean()) / (std + ADVANTAGE_EPS))
        return super().forward(tensordict)


class AllPairsValueLoss:
    """Mixin for a ``ClipPPOLoss``: the value loss over all N x N (value, return) pairs of the minibatch.

    It only reshapes the critic loss's inputs (TorchRL's ``_critic_loss_inputs`` hook): the values become a column
    and the returns and old values a row, so TorchRL's own squared error and value clipping broadcast into the
    code's N x N entries and its mean reduction averages them. Explained variance is not logged (it has no
    meaning for this loss).
    """

    def _critic_loss_inputs(self, target_return, state_value, old_state_value):
        n = state_value.numel()  # [*B, 1] with B the minibatch (flat, or [sequences, T] for the LSTM)
        column = state_value.reshape(n, 1).expand(n, n)  # entry (i, j): V_i
        target_row = target_return.reshape(1, n).expand(n, n)  # entry (i, j): R_j
        old_row = None if old_state_value is None else old_state_value.reshape(1, n).expand(n, n)  # V_old,j
        return target_row, column, old_row


class AllPairsCodeClipPPOLoss(AllPairsValueLoss, CodeClipPPOLoss):
    """``CodeClipPPOLoss`` with the authors' all-pairs LSTM value loss."""


class AllPairsClipPPOLoss(AllPairsValueLoss, ClipPPOLoss):
    """``ClipPPOLoss`` (TorchRL's advantage normalisation) with the authors' all-pairs LSTM value loss."""


_LOSS_CLASSES = {("per_sample", True): CodeClipPPOLoss, ("per_sample", False): ClipPPOLoss,
                 ("all_pairs", True): AllPairsCodeClipPPOLoss, ("all_pairs", False): AllPairsClipPPOLoss}


def make_ppo_loss(
    actor: TensorDictModuleBase,
    critic: TensorDictModuleBase,
    *,
    clip_epsilon: float = CLIP_EPSILON,
    critic_coeff: float = CRITIC_COEFF,
    clip_value: float | None = CLIP_EPSILON,
    code_advantage_norm: bool = True,
    value_loss: str = "per_sample",
) -> ClipPPOLoss:
    """The code's PPO loss: clip 0.2, no entropy, L2 critic with weight 0.25, value clip 0.2.

    Sum ``loss_objective`` and ``loss_critic`` of its output for the total (there is no ``loss_entropy``).

    Args:
        actor: the ProbabilisticActor (``make_actor_critic(...).actor``).
        critic: the value module; pass ``make_actor_critic(...).value_head`` so the shared trunk runs once per
            minibatch (the actor pass writes the trunk output the head reads), or the full ``critic``.
        clip_epsilon: ratio clip.
        critic_coeff: weight on the squared value error (TorchRL's l2 has no ½).
        clip_value: value clip around the rollout's value, ``None`` to switch it off.
        code_advantage_norm: normalise the minibatch advantage with the population std + 1e-8 (the code);
            ``False`` uses TorchRL's ``normalize_advantage`` (sample std, see the module docstring).
        value_loss: ``"per_sample"`` (V_i against R_i) or ``"all_pairs"``, the authors' LSTM value loss that
            compares every V_i with every R_j of the minibatch (module docstring).

    Example:
        >>> loss = make_ppo_loss(agent.actor, agent.value_head)
        >>> out = loss(minibatch)                      # minibatch already has "advantage" and "value_target"
        >>> (out["loss_objective"] + out["loss_critic"]).backward()
    """
    if clip_epsilon <= 0 or critic_coeff < 0 or (clip_value is not None and clip_value <= 0):
        raise ValueError(f"make_ppo_loss needs clip_epsilon > 0, critic_coeff >= 0 and clip_value > 0 or None; got "
                         f"{clip_epsilon}, {critic_coeff}, {clip_value}")
    if value_loss not in VALUE_LOSSES:
        raise ValueError(f"ppo.value_loss must be one of {', '.join(VALUE_LOSSES)}; got {value_loss!r}")
    loss = _LOSS_CLASSES[value_loss, bool(code_advantage_norm)](
        actor,
        critic,
        clip_epsilon=clip_epsilon,
        entropy_bonus=False,
        entropy_coeff=0.0,
        critic_coeff=critic_coeff,
        loss_critic_type="l2",
        normalize_advantage=not code_advantage_norm,
        clip_value=clip_value,
        log_explained_variance=value_loss == "per_sample",
    )
    loss.set_keys(action=keys.ACTION, sample_log_prob=keys.ACTION_LOG_PROB, value=keys.STATE_VALUE,
                  advantage=keys.ADVANTAGE, value_target=keys.VALUE_TARGET)
    return loss


def make_gae(
    critic: TensorDictModuleBase | None,
    *,
    gamma: float = GAMMA,
    lmbda: float = LMBDA,
    bootstrap_truncation: bool = False,
) -> GAE:
    """GAE(γ 0.99, λ 0.95) over a ``[*B, T]`` rollout (time last), writing ``advantage`` and ``value_target``.

    ``bootstrap_truncation=False`` is the code's behaviour: a time-limit end counts as terminal, so the return is
    cut there with no bootstrap from the value of the last observation (GAE reads ``done`` as ``terminated``).
    ``True`` is the correct treatment of truncation: the return at a time-out is bootstrapped from
    V(final observation), and only true terminations stop it. Either way the advantage trace stops at every
    episode end. Advantages are not averaged here (the loss normalises them per minibatch).

    Args:
        critic: the full critic (trunk + value head), ``make_actor_critic(...).critic``; ``None`` for an estimator
            that reads ``state_value`` and ``("next", "state_value")`` from the data (``flowrl.rollout_gae``).
        gamma, lmbda: discount and GAE λ.
        bootstrap_truncation: bootstrap at time-outs (see above).
    """
    # deactivate_vmap: the LSTM's reset handling branches on data, which vmap cannot trace; a loop over
    # (root, next) costs the same two critic calls.
    gae = GAE(gamma=gamma, lmbda=lmbda, value_network=critic, average_gae=False, deactivate_vmap=True)
    gae.set_keys(advantage=keys.ADVANTAGE, value_target=keys.VALUE_TARGET, value=keys.STATE_VALUE,
                 done=keys.DONE, terminated=keys.DONE if not bootstrap_truncation else keys.TERMINATED)
    return gae
