"""make_ppo_loss and make_gae against the code's formulas, computed by hand with plain torch."""

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives.utils import distance_loss

from flowrl import keys
from flowrl.ppo_loss import CodeClipPPOLoss, make_gae, make_ppo_loss

OBS = "obs"
N = 6
RATIO = torch.tensor([0.5, 0.9, 1.0, 1.1, 1.5, 1.25])
"""π/π_old per sample: below, inside and above the [0.8, 1.2] clip range."""
ADVANTAGE = torch.tensor([1.0, -2.0, 0.5, 3.0, -1.0, 2.0])
VALUE_SHIFT = torch.tensor([0.5, 0.1, -0.3, 0.0, 0.25, -0.05])
"""V - V_old per sample: some beyond the ±0.2 value clip."""
RETURN_SHIFT = torch.tensor([1.0, -0.5, 0.2, 0.3, -1.0, 0.4])
"""R - V_old."""


def _tiny_agent():
    g = torch.Generator().manual_seed(0)
    mean, value = nn.Linear(3, 2), nn.Linear(3, 1)
    for layer in (mean, value):
        nn.init.normal_(layer.weight, generator=g)
        nn.init.normal_(layer.bias, generator=g)
    log_std = AddStateIndependentNormalScale(2, scale_mapping="exp", scale_lb=0.0)
    with torch.no_grad():
        log_std.state_independent_scale.copy_(torch.tensor([0.1, -0.2]))
    actor = ProbabilisticActor(
        TensorDictSequential(TensorDictModule(mean, [OBS], [keys.LOC]),
                             TensorDictModule(log_std, [keys.LOC], [keys.LOC, keys.SCALE])),
        in_keys=[keys.LOC, keys.SCALE], distribution_class=IndependentNormal, return_log_prob=True,
        log_prob_key=keys.ACTION_LOG_PROB)
    critic = ValueOperator(value, in_keys=[OBS])
    return actor, critic, mean, value, log_std


def _log_prob(action, mu, log_sigma):
    """-neglogp as the code computes it."""
    return -(0.5 * (((action - mu) / log_sigma.exp()) ** 2).sum(-1) + 0.5 * math.log(2 * math.pi) * 2
             + log_sigma.sum(-1))


def _batch_and_expected(std_correction):
    """A hand-built minibatch and the code's loss terms for it, from the tiny agent's own parameters."""
    actor, critic, mean, value, log_std = _tiny_agent()
    g = torch.Generator().manual_seed(1)
    obs, action = torch.randn(N, 3, generator=g), torch.randn(N, 2, generator=g)
    log_prob = _log_prob(action, mean(obs), log_std.state_independent_scale)
    v = value(obs).squeeze(-1)
    v_old = (v - VALUE_SHIFT).detach()
    batch = TensorDict({
        OBS: obs, keys.ACTION: action,
        keys.ACTION_LOG_PROB: (log_prob - RATIO.log()).detach(),
        keys.ADVANTAGE: ADVANTAGE.unsqueeze(-1), keys.STATE_VALUE: v_old.unsqueeze(-1),
        keys.VALUE_TARGET: (v_old + RETURN_SHIFT).unsqueeze(-1),
    }, batch_size=[N])

    # the code's loss, written out
    a = (ADVANTAGE - ADVANTAGE.mean()) / (ADVANTAGE.std(correction=std_correction) + 1e-8)
    rho = (log_prob - batch[keys.ACTION_LOG_PROB]).exp()
    pg = torch.max(-a * rho, -a * rho.clamp(0.8, 1.2)).mean()
    r = batch[keys.VALUE_TARGET].squeeze(-1)
    v_clip = v_old + (v - v_old).clamp(-0.2, 0.2)
    vf = 0.5 * torch.max((v - r) ** 2, (v_clip - r) ** 2).mean()
    # the batch exercises both clips: some samples take the clipped branch
    assert (-a * rho.clamp(0.8, 1.2) > -a * rho).any() and ((v_clip - r) ** 2 > (v - r) ** 2).any()
    return actor, critic, batch, pg, vf


def _grads(params, scalar):
    return torch.autograd.grad(scalar, params)


def test_torchrl_l2_has_no_half():
    """Why critic_coeff is 0.25 and not 0.5: TorchRL's "l2" is the plain squared error."""
    torch.testing.assert_close(distance_loss(torch.tensor([3.0]), torch.tensor([1.0]), "l2"), torch.tensor([4.0]))


def test_loss_matches_the_code_on_a_hand_built_batch():
    actor, critic, batch, pg, vf = _batch_and_expected(std_correction=0)
    loss = make_ppo_loss(actor, critic)
    assert isinstance(loss, CodeClipPPOLoss)
    out = loss(batch)
    assert "loss_entropy" not in out.keys()
    torch.testing.assert_close(out["loss_objective"], pg)
    torch.testing.assert_close(out["loss_critic"], 0.5 * vf)  # total = pg + 0.5·vf
    # the gradients too: those of the hand formula on the same parameters
    params = list(actor.parameters()) + list(critic.parameters())
    for got, want in zip(_grads(params, out["loss_objective"] + out["loss_critic"]), _grads(params, pg + 0.5 * vf)):
        torch.testing.assert_close(got, want)
    # the input batch is left as it was (normalisation happens on a copy)
    torch.testing.assert_close(batch[keys.ADVANTAGE].squeeze(-1), ADVANTAGE)


def test_torchrl_advantage_normalisation_uses_the_sample_std():
    """code_advantage_norm=False: TorchRL's normalize_advantage, (A - mean) / sample std; the policy term
    differs from the code's by std_sample / std_population (sqrt(N / (N - 1)), 1.095 at N = 6, 1.002 at 256)."""
    actor, critic, batch, pg_sample_std, vf = _batch_and_expected(std_correction=1)
    out = make_ppo_loss(actor, critic, code_advantage_norm=False)(batch)
    torch.testing.assert_close(out["loss_objective"], pg_sample_std)
    torch.testing.assert_close(out["loss_critic"], 0.5 * vf)
    code = make_ppo_loss(actor, critic)(batch)["loss_objective"]
    ratio = ADVANTAGE.std(correction=1) / ADVANTAGE.std(correction=0)
    torch.testing.assert_close(code, out["loss_objective"] * ratio)  # pg is positively homogeneous in A
    assert math.isclose(ratio.item(), math.sqrt(N / (N - 1)), rel_tol=1e-6)


def test_loss_without_value_clipping():
    actor, critic, batch, _, _ = _batch_and_expected(std_correction=0)
    out = make_ppo_loss(actor, critic, clip_value=None)(batch)
    v = critic(batch.clone())[keys.STATE_VALUE]
    torch.testing.assert_close(out["loss_critic"], 0.25 * ((v - batch[keys.VALUE_TARGET]) ** 2).mean())


def test_loss_needs_the_advantage_and_sane_settings():
    actor, critic, batch, _, _ = _batch_and_expected(std_correction=0)
    with pytest.raises(KeyError, match="run the GAE estimator"):
        make_ppo_loss(actor, critic)(batch.exclude(keys.ADVANTAGE))
    with pytest.raises(ValueError, match="clip_epsilon > 0"):
        make_ppo_loss(actor, critic, clip_epsilon=0.0)
    with pytest.raises(ValueError, match="clip_value > 0 or None"):
        make_ppo_loss(actor, critic, clip_value=-0.2)


class _Identity(nn.Module):
    """V(obs) = obs, so the values in the hand computation are the observations themselves."""

    def forward(self, x):
        return x


def _sequence():
    """Two envs, T = 4, r = 1. Env 0 is truncated after step 1 (its final obs is 3), env 1 terminates after
    step 2 (final obs 40, never used); both then reset (obs 10 and 4)."""
    obs = torch.tensor([[1.0, 2.0, 10.0, 20.0], [1.0, 2.0, 3.0, 4.0]])
    nxt = torch.tensor([[2.0, 3.0, 20.0, 30.0], [2.0, 3.0, 40.0, 5.0]])
    truncated = torch.tensor([[False, True, False, False], [False, False, False, False]])
    terminated = torch.tensor([[False, False, False, False], [False, False, True, False]])
    return TensorDict({
        "obs": obs.unsqueeze(-1),
        "next": {"obs": nxt.unsqueeze(-1), keys.REWARD: torch.ones(2, 4, 1),
                 keys.DONE: (truncated | terminated).unsqueeze(-1), keys.TERMINATED: terminated.unsqueeze(-1),
                 keys.TRUNCATED: truncated.unsqueeze(-1)},
    }, batch_size=[2, 4], names=[None, "time"])


# γ = λ = 0.5 by hand: δ_t = r + γ·V(next)·(1 - terminal) - V(obs), A_t = δ_t + γλ·(1 - done_t)·A_{t+1}.
# Env 0, code (time-out terminal): δ = [1+1-1, 1+0-2, 1+10-10, 1+15-20] = [1, -1, 1, -4]
#   A = [1 - 0.25, -1, 1 - 1, -4];  with bootstrap δ_1 = 1 + 1.5 - 2 = 0.5, A_0 = 1 + 0.125.
# Env 1, either way: δ = [1, 0.5, 1 + 0 - 3, 1 + 2.5 - 4] = [1, 0.5, -2, -0.5], A = [1, 0, -2, -0.5].
CODE_ADVANTAGE = [[0.75, -1.0, 0.0, -4.0], [1.0, 0.0, -2.0, -0.5]]
BOOTSTRAP_ADVANTAGE = [[1.125, 0.5, 0.0, -4.0], [1.0, 0.0, -2.0, -0.5]]


@pytest.mark.parametrize("bootstrap,expected", [(False, CODE_ADVANTAGE), (True, BOOTSTRAP_ADVANTAGE)],
                         ids=["code_timeout_terminal", "bootstrap_truncation"])
def test_gae_time_limit_handling(bootstrap, expected):
    critic = ValueOperator(_Identity(), in_keys=["obs"], out_keys=[keys.STATE_VALUE])
    data = make_gae(critic, gamma=0.5, lmbda=0.5, bootstrap_truncation=bootstrap)(_sequence())
    expected = torch.tensor(expected).unsqueeze(-1)
    torch.testing.assert_close(data[keys.ADVANTAGE], expected)
    torch.testing.assert_close(data[keys.VALUE_TARGET], expected + data["obs"])
    torch.testing.assert_close(data[keys.STATE_VALUE], data["obs"])


def test_gae_defaults_are_the_papers():
    gae = make_gae(ValueOperator(_Identity(), in_keys=["obs"]))
    assert math.isclose(gae.gamma.item(), 0.99, rel_tol=1e-6) and math.isclose(gae.lmbda.item(), 0.95, rel_tol=1e-6)
    assert gae.average_gae is False


# The authors' LSTM value loss on a hand-built minibatch: N = 6 values, old values and returns.
PAIR_VALUES = [0.9, 1.4, -0.3, 0.55, 2.0, 1.05]
PAIR_OLD_VALUES = [1.0, 1.0, 0.0, 0.5, 1.5, 1.2]
PAIR_RETURNS = [1.5, 0.2, -1.0, 0.7, 2.5, 0.1]
VALUE_IN = "value_in"


def _all_pairs_reference(values, old_values, returns, clip=0.2):
    """The code's broadcast loss, ½·mean over (i, j) of max((V_i - R_j)², (V_old,j + clip(V_i - V_old,j) - R_j)²),
    written as the double loop it stands for."""
    v, v_old, r = (np.asarray(x, dtype=np.float64) for x in (values, old_values, returns))
    n = len(v)
    entries = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            clipped = v_old[j] + np.clip(v[i] - v_old[j], -clip, clip)
            entries[i, j] = max((v[i] - r[j]) ** 2, (clipped - r[j]) ** 2)
    return 0.5 * entries.mean()


def _value_batch(values, old_values, returns, shape=(N,)):
    """The hand-built batch with a critic that outputs ``values`` (V(value_in) = value_in, which takes the gradient)."""
    actor, _, batch, _, _ = _batch_and_expected(std_correction=0)
    critic = ValueOperator(_Identity(), in_keys=[VALUE_IN], out_keys=[keys.STATE_VALUE])
    column = lambda x: torch.tensor(x).reshape(*shape, 1)  # noqa: E731
    batch = batch.reshape(*shape)
    batch.update({VALUE_IN: column(values).requires_grad_(), keys.STATE_VALUE: column(old_values),
                  keys.VALUE_TARGET: column(returns)})
    return actor, critic, batch


def test_all_pairs_value_loss_is_the_codes_broadcast_loss():
    actor, critic, batch = _value_batch(PAIR_VALUES, PAIR_OLD_VALUES, PAIR_RETURNS)
    out = make_ppo_loss(actor, critic, value_loss="all_pairs")(batch)
    expected = 0.5 * _all_pairs_reference(PAIR_VALUES, PAIR_OLD_VALUES, PAIR_RETURNS)  # vf_coef 0.5 · vf
    assert math.isclose(out["loss_critic"].item(), expected, rel_tol=1e-6)
    # the per-sample loss of the same batch is another number (the hand formula of the module docstring)
    per_sample = make_ppo_loss(actor, critic)(batch)
    v, v_old, r = (torch.tensor(x) for x in (PAIR_VALUES, PAIR_OLD_VALUES, PAIR_RETURNS))
    v_clip = v_old + (v - v_old).clamp(-0.2, 0.2)
    torch.testing.assert_close(per_sample["loss_critic"], 0.25 * torch.max((v - r) ** 2, (v_clip - r) ** 2).mean())
    assert abs(per_sample["loss_critic"].item() - expected) > 0.1
    # the policy term is the same for both
    torch.testing.assert_close(out["loss_objective"], per_sample["loss_objective"])


def test_all_pairs_value_loss_flattens_lstm_minibatches():
    """A recurrent minibatch is [sequences, T]: every value meets every return of all its sequences."""
    actor, critic, batch = _value_batch(PAIR_VALUES, PAIR_OLD_VALUES, PAIR_RETURNS, shape=(2, 3))
    out = make_ppo_loss(actor, critic, value_loss="all_pairs", code_advantage_norm=False)(batch)
    expected = 0.5 * _all_pairs_reference(PAIR_VALUES, PAIR_OLD_VALUES, PAIR_RETURNS)
    assert math.isclose(out["loss_critic"].item(), expected, rel_tol=1e-6)


def test_all_pairs_gradient_pulls_each_value_to_the_mean_return():
    """Values within 0.2 of every old value: no clipping, so loss = 0.25·mean_ij (V_i - R_j)² and
    dloss/dV_i = 0.5/N · (V_i - mean(R)): each V_i moves towards the minibatch's mean return, not towards R_i."""
    values = [0.95, 1.1, 1.0, 1.02, 0.9, 1.08]
    old_values = [1.0, 1.0, 1.05, 0.98, 1.0, 1.03]
    returns = [3.0, -2.0, 1.2, 0.4, 0.8, -0.1]  # mean 0.55: below every value, yet R_0 and R_2 lie above theirs
    actor, critic, batch = _value_batch(values, old_values, returns)
    out = make_ppo_loss(actor, critic, value_loss="all_pairs")(batch)
    (grad,) = torch.autograd.grad(out["loss_critic"], batch[VALUE_IN])
    v, r = torch.tensor(values), torch.tensor(returns)
    torch.testing.assert_close(grad.squeeze(-1), 0.5 / N * (v - r.mean()))
    assert (grad.squeeze(-1) > 0).all()  # a descent step lowers every value towards 0.55
    (per_sample_grad,) = torch.autograd.grad(make_ppo_loss(actor, critic)(batch)["loss_critic"], batch[VALUE_IN])
    assert per_sample_grad.squeeze(-1)[0] < 0 and per_sample_grad.squeeze(-1)[2] < 0  # per sample: towards R_i


def test_unknown_value_loss_is_a_clear_error():
    actor, critic, _, _, _ = _batch_and_expected(std_correction=0)
    with pytest.raises(ValueError, match="ppo.value_loss must be one of per_sample, all_pairs"):
        make_ppo_loss(actor, critic, value_loss="broadcast")
