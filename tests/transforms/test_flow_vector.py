"""FlowVectorTransform: the top-6 signed mean appended after the normalised state, and the chain-order check."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv, check_env_specs

from _transform_tools import DiffFlow, actions_for, play
from flowrl import keys
from flowrl.transforms import FlowTransform, FlowVectorTransform, StateNormTransform


def top6_reference(flow):
    """Per env and channel: sort (-|v|, flat index) pairs in Python, average the first six signed values."""
    out = torch.zeros(flow.shape[:-2])
    for i in range(flow.shape[0]):
        for c in range(flow.shape[1]):
            values = flow[i, c].flatten().tolist()
            ranked = sorted(range(len(values)), key=lambda j: (-abs(values[j]), j))[:6]
            out[i, c] = sum(values[j] for j in ranked) / 6
    return out


def hand_td(batch=()):
    x = torch.tensor([[5.0, -4.0, 0.5], [-6.0, 1.0, 2.0], [0.1, 3.0, -0.2]])          # top 6 |.|: -6 5 -4 3 2 1
    y = torch.zeros(3, 3)
    y[2, 2] = -7.0                                                                     # one -7 and five zeros
    flow = torch.stack([x, y]).expand(*batch, 2, 3, 3)
    state = torch.tensor([1.0, 2.0]).expand(*batch, 2)
    return TensorDict({keys.FLOW: flow, keys.STATE: state}, batch_size=batch)


@pytest.mark.parametrize("batch", [(), (3,), (2, 1)])
def test_transform_no_env_by_hand(batch):
    out = FlowVectorTransform()._call(hand_td(batch))[keys.STATE]
    torch.testing.assert_close(out, torch.tensor([1.0, 2.0, 1 / 6, -7 / 6]).expand(*batch, 4))
    out = FlowVectorTransform(k=1)._call(hand_td(batch))[keys.STATE]
    torch.testing.assert_close(out, torch.tensor([1.0, 2.0, -6.0, -7.0]).expand(*batch, 4))


def test_comes_after_state_normalisation(envs):
    """In the right order the flow summary is appended raw after the normalised state."""
    chain = Compose(FlowTransform(DiffFlow(), precision="float32"), StateNormTransform(), FlowVectorTransform())
    env = TransformedEnv(envs(num_envs=2), chain)
    assert env.observation_spec[keys.STATE].shape == (2, 10)
    twin = TransformedEnv(envs(num_envs=2),
                          Compose(FlowTransform(DiffFlow(), precision="float32"), StateNormTransform()))
    actions = actions_for(env, 3)
    for (_, td), (_, ref) in zip(play(env, actions, resets={1: [True, False]}),
                                 play(twin, actions, resets={1: [True, False]})):
        torch.testing.assert_close(td[keys.STATE][:, :8], ref[keys.STATE])
        torch.testing.assert_close(td[keys.STATE][:, 8:], top6_reference(td[keys.FLOW]))
    check_env_specs(env)  # after the comparison: it rolls out (and updates the statistics)


def test_state_norm_after_it_is_refused(envs):
    chain = Compose(FlowTransform(DiffFlow()), FlowVectorTransform(), StateNormTransform())
    with pytest.raises(ValueError, match="must come after StateNormTransform"):
        TransformedEnv(envs(), chain).reset()


def test_forward_on_stored_data_appends_at_root_and_next():
    td = hand_td((2,))
    td["next"] = hand_td((2,))
    out = FlowVectorTransform()(td)
    assert out[keys.STATE].shape == (2, 4) and out["next", keys.STATE].shape == (2, 4)
    torch.testing.assert_close(out["next", keys.STATE][:, 2:], torch.tensor([[1 / 6, -7 / 6]] * 2))


def test_bad_arguments_raise_actionable_errors(envs):
    for k in (0, 2.0, True):
        with pytest.raises(ValueError, match="k must be a positive integer"):
            FlowVectorTransform(k=k)
    with pytest.raises(KeyError, match="reads 'flow', which the env does not emit"):
        TransformedEnv(envs(), FlowVectorTransform()).reset()


def test_several_flow_keys_are_appended_in_order_as_alone():
    """Two flows: [state, summary(a), summary(b)], what two one-key transforms in that order give."""
    td = hand_td((3,))
    td["a"], td["b"] = td[keys.FLOW], -2 * td[keys.FLOW]
    out = FlowVectorTransform(in_keys=["a", "b"])._call(td.clone())[keys.STATE]
    expected = torch.tensor([1.0, 2.0, 1 / 6, -7 / 6, -2 / 6, 14 / 6]).expand(3, 6)
    torch.testing.assert_close(out, expected)
    one_by_one = Compose(FlowVectorTransform(in_keys=["a"]), FlowVectorTransform(in_keys=["b"]))._call(td.clone())
    torch.testing.assert_close(out, one_by_one[keys.STATE])
    other = FlowVectorTransform(in_keys=["a"], out_keys=["vec"])
    td["vec"] = torch.zeros(3, 1)
    torch.testing.assert_close(other._call(td.clone())["vec"], torch.tensor([0.0, 1 / 6, -7 / 6]).expand(3, 3))


def test_more_than_one_state_key_is_refused_in_one_line():
    with pytest.raises(ValueError, match="takes exactly one of out_keys, got out_keys=\\['state', 'goal'\\]: the one"):
        FlowVectorTransform(out_keys=["state", "goal"])
