"""The authors' PPO agent built by make_actor_critic: sizes, init, inputs, distribution, variants."""

import math
from functools import partial

import pytest
import torch
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Unbounded
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import set_recurrent_mode

from flowrl import keys
from flowrl.envs import make_env
from flowrl.modules.actor_critic import make_actor_critic, recurrent_env_transforms
from flowrl.modules.residual_cnn import ResidualCNN
from flowrl.modules.tinyflownet import TinyFlowNet
from flowrl.modules.trunk import ActorCriticTrunk
from flowrl.ppo_loss import make_gae, make_ppo_loss

FLOAT_INPUTS = {keys.FLOW: 2, keys.FLOW_IMAGE: 5, keys.PIXELS_STACK: 6, keys.PIXELS_DIFF: 6}
"""Channels of the float inputs the motion transforms write, already scaled (flowrl/keys.py)."""


def _gen(seed=0):
    return torch.Generator().manual_seed(seed)


@pytest.fixture(scope="module")
def env():
    env = make_env("chaser2d", num_envs=2, seed=0, prev_pixels=True)
    yield env
    env.close()


@pytest.fixture(scope="module")
def obs_spec(env):
    """The env's observation spec plus the float motion inputs (as the transforms would declare them)."""
    spec = env.observation_spec.clone()
    for key, channels in FLOAT_INPUTS.items():
        spec[key] = Unbounded(shape=(2, channels, 84, 84))
    return spec


def _batch(env, seed=0):
    """``env.fake_tensordict()`` with random inputs (zeros would give zero gradients)."""
    g = _gen(seed)
    td = env.fake_tensordict()
    for key in (keys.PIXELS, keys.PIXELS_PREV):
        td[key] = torch.randint(0, 256, td[key].shape, generator=g, dtype=torch.uint8)
    td[keys.STATE] = torch.randn(td[keys.STATE].shape, generator=g)
    for key, channels in FLOAT_INPUTS.items():
        td[key] = torch.rand(2, channels, 84, 84, generator=g) * 2 - 1
    return td


# ---- parameter counts, by hand (TinyFlowNet 520,376 from its layer list) ----
def _conv(cin, cout, k):
    return cin * cout * k * k + cout


def _fc(n_in, n_out):
    return n_in * n_out + n_out


def _nature(cin):
    return _conv(cin, 32, 8) + _conv(32, 64, 4) + _conv(64, 64, 3), 3136


def _residual(cin, c0=32, c=64):
    return _conv(cin, c0, 3) + _conv(c0, c, 3) + 6 * _conv(c, c, 3) + _fc(c * 9 * 9, 110), 110


def _agent_count(perception, features, state_dim=8, action_dim=2, lstm=False):
    middle = 4 * 64 * (features + 64) + 4 * 64 * 64 + 2 * 4 * 64 if lstm else _fc(features + 64, 64)
    return perception + _fc(state_dim, 64) + middle + _fc(64, action_dim) + _fc(64, 1) + action_dim


VARIANTS = {
    # name: (factory kwargs, expected count by hand, the same count written out)
    "image": ({}, _agent_count(*_nature(3)), 281_573),
    "stack": ({"image_keys": [keys.PIXELS_STACK]}, _agent_count(*_nature(6)), 287_717),
    "stack_of_raw_pixels": ({"image_keys": [keys.PIXELS, keys.PIXELS_PREV]}, _agent_count(*_nature(6)), 287_717),
    "difference": ({"image_keys": [keys.PIXELS_DIFF]}, _agent_count(*_nature(6)), 287_717),
    "flow": ({"image_keys": [keys.FLOW_IMAGE]}, _agent_count(*_nature(5)), 285_669),
    "flow_then_raw_pixels": ({"image_keys": [keys.FLOW, keys.PIXELS]}, _agent_count(*_nature(5)), 285_669),
    "flow_from_scratch": ({"flow_from_scratch": True}, 520_376 + _agent_count(*_nature(5)), 806_045),
    "residual": ({"perception": partial(ResidualCNN, variant="code")}, _agent_count(*_residual(3)), 823_283),
    "residual_paper": ({"perception": partial(ResidualCNN, variant="paper")}, _agent_count(*_residual(3, 64, 128)),
                       2_113_715),
    "lstm": ({"lstm": True}, _agent_count(*_nature(3), lstm=True), 912_805),
}


def _params(agent):
    unique = {id(p): p for m in (agent.actor, agent.critic) for p in m.parameters()}
    return list(unique.values())


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_parameter_count(obs_spec, env, name):
    kwargs, by_hand, written = VARIANTS[name]
    agent = make_actor_critic(obs_spec, env.action_spec, generator=_gen(), **kwargs)
    assert by_hand == written
    assert sum(p.numel() for p in _params(agent)) == by_hand
    # actor and critic share the trunk: only the value head is the critic's own
    critic_only = {id(p) for p in agent.critic.parameters()} - {id(p) for p in agent.actor.parameters()}
    assert critic_only == {id(p) for p in agent.value_head.parameters()}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_every_variant_runs_forward_and_backward_through_the_loss(obs_spec, env, name):
    kwargs = VARIANTS[name][0]
    agent = make_actor_critic(obs_spec, env.action_spec, generator=_gen(), **kwargs)
    td = _batch(env)
    if kwargs.get("lstm"):
        td[keys.IS_INIT] = torch.tensor([[True], [False]])
        td[keys.RECURRENT_STATE_H] = torch.randn(2, 1, 64, generator=_gen(1))
        td[keys.RECURRENT_STATE_C] = torch.randn(2, 1, 64, generator=_gen(2))
    torch.manual_seed(0)
    with torch.no_grad():
        agent.actor(td)
        agent.critic(td)
    assert td[keys.ACTION].shape == (2, 2) and td[keys.ACTION_LOG_PROB].shape == (2,)
    assert td[keys.STATE_VALUE].shape == (2, 1) and td[keys.TRUNK_OUTPUT].shape == (2, 64)
    td[keys.ADVANTAGE] = torch.tensor([[1.0], [-0.5]])
    td[keys.VALUE_TARGET] = td[keys.STATE_VALUE] + torch.tensor([[0.3], [-0.1]])
    out = make_ppo_loss(agent.actor, agent.value_head)(td)
    (out["loss_objective"] + out["loss_critic"]).backward()
    for p in _params(agent):
        assert p.grad is not None and torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0


def test_init_gains_zero_biases_and_log_std(obs_spec, env):
    agent = make_actor_critic(obs_spec, env.action_spec, generator=_gen())
    named = dict(agent.actor.named_modules()) | dict(agent.critic.named_modules())
    linears = {name: m for name, m in named.items() if isinstance(m, nn.Linear)}
    by_fan = {(m.in_features, m.out_features): m for m in linears.values()}
    expected_gains = {(8, 64): math.sqrt(2), (3200, 64): math.sqrt(2), (64, 2): 0.01, (64, 1): 1.0}
    assert set(by_fan) == set(expected_gains)
    for fan, gain in expected_gains.items():
        sv = torch.linalg.svdvals(by_fan[fan].weight.detach())
        torch.testing.assert_close(sv, torch.full_like(sv, gain), atol=1e-6, rtol=1e-5)
        assert torch.count_nonzero(by_fan[fan].bias) == 0
    log_std = [p for n, p in agent.actor.named_parameters() if n.endswith("state_independent_scale")]
    assert len(log_std) == 1 and torch.equal(log_std[0].detach(), torch.zeros(2))
    td = agent.actor(_batch(env))
    torch.testing.assert_close(td[keys.SCALE], torch.ones(2, 2))  # std = exp(0)


def test_lstm_init_gain_one_and_zero_biases(obs_spec, env):
    agent = make_actor_critic(obs_spec, env.action_spec, lstm=True, generator=_gen())
    lstm = agent.lstm.lstm
    assert (lstm.input_size, lstm.hidden_size) == (3200, 64)
    for name, p in lstm.named_parameters():
        if name.startswith("weight_"):
            sv = torch.linalg.svdvals(p.detach())
            torch.testing.assert_close(sv, torch.ones_like(sv), atol=1e-5, rtol=0)
        else:
            assert torch.count_nonzero(p) == 0
    assert not any(isinstance(m, nn.Linear) and m.in_features == 3200 for m in agent.actor.modules())


def test_same_generator_same_parameters_and_first_forward(obs_spec, env):
    a, b, c = (make_actor_critic(obs_spec, env.action_spec, generator=_gen(s)) for s in (7, 7, 8))
    for pa, pb, pc in zip(_params(a), _params(b), _params(c)):
        assert torch.equal(pa, pb)
    assert any(not torch.equal(pa, pc) for pa, pc in zip(_params(a), _params(c)))
    td = _batch(env)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out_a, out_b = a.actor(td.clone()), b.actor(td.clone())
    assert torch.equal(out_a[keys.ACTION], out_b[keys.ACTION])
    assert torch.equal(a.critic(td.clone())[keys.STATE_VALUE], b.critic(td.clone())[keys.STATE_VALUE])
    # without a generator the global torch seed decides
    torch.manual_seed(3)
    d = make_actor_critic(obs_spec, env.action_spec, perception=ResidualCNN)
    torch.manual_seed(3)
    e = make_actor_critic(obs_spec, env.action_spec, perception=ResidualCNN)
    assert all(torch.equal(pd, pe) for pd, pe in zip(_params(d), _params(e)))


def test_log_prob_is_the_summed_unsquashed_gaussian_and_deterministic_is_the_mean(obs_spec, env):
    agent = make_actor_critic(obs_spec, env.action_spec, generator=_gen())
    td = _batch(env)
    torch.manual_seed(0)
    out = agent.actor(td.clone())
    a, mu, sigma = out[keys.ACTION], out[keys.LOC], out[keys.SCALE]
    # the code's neglogp = ½Σ((a-μ)/σ)² + ½·log(2π)·d + Σ log σ
    neglogp = 0.5 * (((a - mu) / sigma) ** 2).sum(-1) + 0.5 * math.log(2 * math.pi) * 2 + sigma.log().sum(-1)
    torch.testing.assert_close(out[keys.ACTION_LOG_PROB], -neglogp)
    assert not torch.equal(a, mu)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        det = agent.actor(td.clone())
    assert torch.equal(det[keys.ACTION], det[keys.LOC])


def test_collected_actions_are_raw_samples_outside_the_action_bounds(env):
    """No clipping or projection on the agent side: a mean of 5 stays far outside [-1, 1]."""
    agent = make_actor_critic(env.observation_spec, env.action_spec, generator=_gen())
    mean_head = [m for m in agent.actor.modules() if isinstance(m, nn.Linear) and m.out_features == 2][0]
    with torch.no_grad():
        mean_head.bias.fill_(5.0)
    torch.manual_seed(0)
    collector = Collector(env, agent.actor, frames_per_batch=4, total_frames=4)
    data = next(iter(collector))
    collector.shutdown()
    action = data[keys.ACTION]
    assert action.shape == (2, 2, 2) and action.min() > 2.0  # P(sample < 2 | mean 5, std 1) = 1e-3 per draw
    assert env.action_spec.space.high.max() == 1.0
    expected = torch.distributions.Normal(data[keys.LOC], data[keys.SCALE]).log_prob(action).sum(-1)
    torch.testing.assert_close(data[keys.ACTION_LOG_PROB], expected)


def test_image_scaling_per_key(obs_spec, env):
    """uint8 pixels are divided by 255 inside the net; float inputs come pre-scaled."""
    spec = obs_spec.clone()
    spec["pixels_float"] = Unbounded(shape=(2, 3, 84, 84))
    td = _batch(env)
    td["pixels_float"] = td[keys.PIXELS].float() / 255
    td["pixels_as_float"] = td[keys.PIXELS].float()
    spec["pixels_as_float"] = Unbounded(shape=(2, 3, 84, 84))
    by_uint8 = make_actor_critic(spec, env.action_spec, generator=_gen())
    by_float = make_actor_critic(spec, env.action_spec, image_keys=["pixels_float"], generator=_gen())
    explicit = make_actor_critic(spec, env.action_spec, image_keys=["pixels_as_float"], image_scales=[1 / 255],
                                 generator=_gen())
    unscaled = make_actor_critic(spec, env.action_spec, image_keys=["pixels_as_float"], generator=_gen())
    reference = by_uint8.critic(td.clone())[keys.STATE_VALUE]
    torch.testing.assert_close(by_float.critic(td.clone())[keys.STATE_VALUE], reference)
    torch.testing.assert_close(explicit.critic(td.clone())[keys.STATE_VALUE], reference)
    assert not torch.allclose(unscaled.critic(td.clone())[keys.STATE_VALUE], reference)


class _Flatten(nn.Module):
    def forward(self, x):
        return x.flatten(1)


class _FakeFlow(nn.Module):
    """Returns the pair's channel 0 - channel 3 (prev R - cur R) and its negative as the 'flow'."""

    def forward(self, pair):
        d = pair[..., 0:1, :, :] - pair[..., 3:4, :, :]
        return torch.cat([d, -d], dim=-3), torch.zeros_like(pair)


def test_trunk_concatenates_flow_images_and_states_in_order():
    """ActorCriticTrunk(flow_net): [flow(prev·s, cur·s), images·s_i] -> CNN; [state_j] -> FC; concat."""
    g = _gen(0)
    prev, cur = (torch.randint(0, 256, (2, 3, 4, 4), generator=g, dtype=torch.uint8) for _ in range(2))
    diff = torch.rand(2, 3, 4, 4, generator=g)
    state, extra = torch.randn(2, 5, generator=g), torch.randn(2, 2, generator=g)
    trunk = ActorCriticTrunk(_Flatten(), (2 + 3 + 3) * 16, image_scales=[1 / 255, 1.0], state_dim=7,
                             flow_net=_FakeFlow(), middle=False, generator=_gen(1))
    out = trunk(prev, cur, cur, diff, state, extra)
    flow = (prev[:, :1].float() - cur[:, :1].float()) / 255
    image = torch.cat([flow, -flow, cur.float() / 255, diff], dim=1).flatten(1)
    expected = torch.cat([image, torch.tanh(trunk.state_fc(torch.cat([state, extra], -1)))], -1)
    torch.testing.assert_close(out, expected)
    assert trunk.output_dim == 8 * 16 + 64
    # leading batch dims [2, 3] are flattened for the CNN and restored
    out_bt = trunk(*(x.unsqueeze(1).expand(-1, 3, *x.shape[1:]) for x in (prev, cur, cur, diff, state, extra)))
    torch.testing.assert_close(out_bt, expected.unsqueeze(1).expand(-1, 3, -1))
    with pytest.raises(ValueError, match="expects 2 flow-pair, 2 image and at least one state input"):
        trunk(prev, cur, cur, diff)


def test_flow_from_scratch_trains_a_glorot_tinyflownet_in_the_trunk(obs_spec, env):
    agent = make_actor_critic(obs_spec, env.action_spec, flow_from_scratch=True, generator=_gen())
    nets = [m for m in agent.actor.modules() if isinstance(m, TinyFlowNet)]
    assert len(nets) == 1 and nets[0].in_channels == 6 and nets[0].variant == "code"
    net = nets[0]
    # TF-default Glorot init, untouched by the agent's orthogonal init: the factory builds the TinyFlowNet first,
    # so it holds exactly the weights of one built alone from the same generator.
    reference = TinyFlowNet(6, generator=_gen())
    for p, q in zip(net.parameters(), reference.parameters(), strict=True):
        assert torch.equal(p, q)
    bound = math.sqrt(6 / (6 * 9 + 64 * 9))
    assert net.conv_1.weight.abs().max() <= bound and net.conv_1.weight.abs().max() > 0.9 * bound
    td = _batch(env)
    # the CNN input is [flow(prev, cur), cur/255]: changing the previous frame changes the policy
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = agent.actor(td.clone())[keys.LOC]
        moved = td.clone()
        moved[keys.PIXELS_PREV] = torch.roll(td[keys.PIXELS_PREV], 7, dims=-1)
        b = agent.actor(moved)[keys.LOC]
    assert not torch.allclose(a, b)


def test_recurrent_data_path(env):
    """Sequential collection, then recurrent mode over [2, T]: same policy, same values; GAE and loss run."""
    agent = make_actor_critic(env.observation_spec, env.action_spec, lstm=True, generator=_gen())
    transforms = recurrent_env_transforms(agent)
    assert [type(t).__name__ for t in transforms] == ["InitTracker", "TensorDictPrimer"]
    renv = TransformedEnv(make_env("chaser2d", num_envs=2, seed=0), Compose(*transforms))
    torch.manual_seed(0)
    with torch.no_grad():
        data = renv.rollout(5, agent.actor, break_when_any_done=False)
    renv.close()
    assert data.shape == (2, 5) and data[keys.IS_INIT][:, 0].all() and not data[keys.IS_INIT][:, 1:].any()
    # the state carried between steps is the LSTM's: root state at t+1 = next state at t
    torch.testing.assert_close(data[keys.RECURRENT_STATE_H][:, 1:], data["next", keys.RECURRENT_STATE_H][:, :-1])
    assert data[keys.RECURRENT_STATE_H][:, 1:].abs().sum() > 0
    with torch.no_grad(), set_recurrent_mode(True):
        replay = agent.actor(data.clone().exclude(keys.LOC, keys.SCALE, keys.TRUNK_OUTPUT))
        data = make_gae(agent.critic)(data)
    torch.testing.assert_close(replay[keys.LOC], data[keys.LOC])
    with torch.no_grad():  # sequential critic on each step, from the stored state
        sequential = torch.stack([agent.critic(data[:, t].clone())[keys.STATE_VALUE] for t in range(5)], 1)
    torch.testing.assert_close(sequential, data[keys.STATE_VALUE])
    with set_recurrent_mode(True):
        out = make_ppo_loss(agent.actor, agent.value_head)(data)  # two full sequences, one minibatch
    (out["loss_objective"] + out["loss_critic"]).backward()
    assert agent.lstm.lstm.weight_hh_l0.grad.abs().sum() > 0
    assert recurrent_env_transforms(make_actor_critic(env.observation_spec, env.action_spec)) == []


def test_value_head_in_the_loss_equals_the_full_critic(obs_spec, env):
    """Reusing the actor pass's trunk output gives the same loss and gradients as running the trunk again.

    The batch already holds a stale, gradient-free ``trunk_output`` from the rollout: if ClipPPOLoss ever stopped
    writing the actor pass's intermediate entries, the value head would read that one and the trunk gradients
    of the value loss would be lost, which this test would catch.
    """
    agent = make_actor_critic(obs_spec, env.action_spec, generator=_gen())
    td = _batch(env)
    torch.manual_seed(0)
    with torch.no_grad():
        agent.critic(agent.actor(td))
    td[keys.ADVANTAGE] = torch.tensor([[1.0], [-2.0]])
    td[keys.VALUE_TARGET] = td[keys.STATE_VALUE] + torch.tensor([[0.5], [-0.1]])
    td[keys.ACTION_LOG_PROB] = td[keys.ACTION_LOG_PROB] + torch.tensor([0.3, -0.1])
    results = []
    for critic in (agent.value_head, agent.critic):
        for p in _params(agent):
            p.grad = None
        out = make_ppo_loss(agent.actor, critic)(td.clone())
        (out["loss_objective"] + out["loss_critic"]).backward()
        results.append((out["loss_objective"].detach(), out["loss_critic"].detach(),
                        [p.grad.clone() for p in _params(agent)]))
    (pg_a, vf_a, grads_a), (pg_b, vf_b, grads_b) = results
    torch.testing.assert_close(pg_a, pg_b)
    torch.testing.assert_close(vf_a, vf_b)
    for ga, gb in zip(grads_a, grads_b):
        torch.testing.assert_close(ga, gb)


def test_bad_configurations_raise(obs_spec, env):
    spec, action = obs_spec, env.action_spec
    with pytest.raises(ValueError, match="perception 'impala' is not a network: pass its class or factory"):
        make_actor_critic(spec, action, perception="impala")
    with pytest.raises(ValueError, match="'pixels_gray' is not in the env's observation spec"):
        make_actor_critic(spec, action, image_keys=["pixels_gray"])
    with pytest.raises(ValueError, match="got 1 image_scales for 2 image_keys"):
        make_actor_critic(spec, action, image_keys=[keys.PIXELS, keys.FLOW], image_scales=[1.0])
    with pytest.raises(ValueError, match="expected \\[\\*B, C, H, W\\]"):
        make_actor_critic(spec, action, image_keys=[keys.STATE])
    small = spec.clone()
    small["small"] = Unbounded(shape=(2, 3, 64, 64))
    with pytest.raises(ValueError, match="must share H and W"):
        make_actor_critic(small, action, image_keys=[keys.PIXELS, "small"])
    with pytest.raises(ValueError, match="flow_pair_keys must be two keys of one image shape"):
        make_actor_critic(spec, action, flow_from_scratch=True, flow_pair_keys=(keys.FLOW, keys.PIXELS))
    with pytest.raises(ValueError, match="at least one image key and one state key"):
        make_actor_critic(spec, action, state_keys=[])
    ints = spec.clone()
    ints["labels"] = Unbounded(shape=(2, 1, 84, 84), dtype=torch.int64)
    with pytest.raises(ValueError, match="dtype torch.int64; expected uint8 pixels or a float tensor"):
        make_actor_critic(ints, action, image_keys=["labels"])


def test_actor_output_keys_match_what_the_loss_reads(obs_spec, env):
    agent = make_actor_critic(obs_spec, env.action_spec)
    loss = make_ppo_loss(agent.actor, agent.value_head)
    assert loss.tensor_keys.sample_log_prob == keys.ACTION_LOG_PROB
    assert loss.tensor_keys.value == keys.STATE_VALUE and loss.tensor_keys.action == keys.ACTION
    assert set(agent.actor.out_keys) >= {keys.ACTION, keys.ACTION_LOG_PROB, keys.LOC, keys.SCALE}


def test_bf16_perception_matches_float32_and_keeps_float32_parameters(obs_spec, env):
    exact = make_actor_critic(obs_spec, env.action_spec, generator=_gen(4))
    fast = make_actor_critic(obs_spec, env.action_spec, precision="bf16", generator=_gen(4))
    batch = _batch(env)
    ref = exact.critic(batch.clone())[keys.TRUNK_OUTPUT]
    out = fast.critic(batch.clone())[keys.TRUNK_OUTPUT]
    assert out.dtype == torch.float32 and all(p.dtype == torch.float32 for p in fast.actor.parameters())
    rel = ((out - ref).abs().max() / ref.abs().max()).item()
    assert 0 < rel < 0.03  # bf16 has 8 mantissa bits: different, but by a few per mille of the features
    fast.critic(batch.clone())[keys.STATE_VALUE].sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in fast.critic.parameters())
    assert set(exact.actor.state_dict()) == set(fast.actor.state_dict())  # checkpoints do not depend on it


def test_trunk_scaling_leaves_float_inputs_untouched():
    from flowrl.modules.nature_cnn import NatureCNN

    trunk = ActorCriticTrunk(NatureCNN(3), 3136, image_scales=[0.5], state_dim=2, generator=_gen(5))
    image = torch.rand(2, 3, 84, 84)
    before = image.clone()
    expected = trunk.perception(before * 0.5)
    trunk(image, torch.zeros(2, 2))
    torch.testing.assert_close(image, before)
    torch.testing.assert_close(trunk.perception(image * 0.5), expected)


def test_unknown_precision_and_auto():
    from flowrl.modules.nature_cnn import NatureCNN
    from flowrl.modules.trunk import resolve_precision

    with pytest.raises(ValueError, match="float32"):
        ActorCriticTrunk(NatureCNN(3), 3136, image_scales=[1.0], state_dim=2, precision="fp16")
    native = torch.ops.mkldnn._is_mkldnn_bf16_supported()
    assert resolve_precision("auto") == ("bf16" if native else "float32")
    assert resolve_precision("auto", "cuda") == "float32" and resolve_precision("bf16") == "bf16"
