"""TargetVelocityTransform: the object's velocity appended after the (normalised) state."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv, check_env_specs

from _transform_tools import actions_for, play
from flowrl import keys
from flowrl.transforms import StateNormTransform, TargetVelocityTransform


@pytest.mark.parametrize("batch", [(), (2,)])
def test_transform_no_env_by_hand(batch):
    td = TensorDict({keys.STATE: torch.tensor([0.5, -1.0]).expand(*batch, 2),
                     keys.OBJECT_VELOCITY: torch.tensor([0.6, -0.8]).expand(*batch, 2)}, batch_size=batch)
    out = TargetVelocityTransform()._call(td)[keys.STATE]
    torch.testing.assert_close(out, torch.tensor([0.5, -1.0, 0.6, -0.8]).expand(*batch, 4))


def test_transform_env_after_state_norm(envs):
    env = TransformedEnv(envs("catcher2d", num_envs=2), Compose(StateNormTransform(), TargetVelocityTransform()))
    check_env_specs(env)
    assert env.observation_spec[keys.STATE].shape == (2, 10)
    moving = 0.0
    for _, td in play(env, actions_for(env, 3), resets={0: [True, False]}):
        torch.testing.assert_close(td[keys.STATE][:, 8:], td[keys.OBJECT_VELOCITY], rtol=0, atol=0)
        assert td[keys.STATE][:, :8].abs().max() <= 10                  # the normalised part is clipped
        moving += float(td[keys.OBJECT_VELOCITY].norm(dim=-1).min())
    assert moving > 0
    with pytest.raises(ValueError, match="must come after StateNormTransform"):
        TransformedEnv(envs(), Compose(TargetVelocityTransform(), StateNormTransform())).reset()


def test_several_velocity_keys_are_appended_in_order():
    td = TensorDict({keys.STATE: torch.tensor([[0.5, -1.0]]), "v1": torch.tensor([[0.6, -0.8]]),
                     "v2": torch.tensor([[3.0]])}, batch_size=(1,))
    out = TargetVelocityTransform(in_keys=["v1", "v2"])._call(td)[keys.STATE]
    torch.testing.assert_close(out, torch.tensor([[0.5, -1.0, 0.6, -0.8, 3.0]]))
    with pytest.raises(ValueError, match="takes exactly one of out_keys"):
        TargetVelocityTransform(out_keys=[keys.STATE, "goal"])
