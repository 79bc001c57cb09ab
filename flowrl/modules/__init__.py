"""Neural-network modules: plain ``nn.Module``s built from explicit sizes, with no RL plumbing."""

from flowrl.modules.actor_critic import ActorCritic, make_actor_critic, recurrent_env_transforms
from flowrl.modules.nature_cnn import NatureCNN
from flowrl.modules.orthogonal_init import orthogonal_init_
from flowrl.modules.residual_cnn import ResidualCNN
from flowrl.modules.tinyflownet import (
    TinyFlowNet,
    TinyFlowNetCheckpoint,
    flow_net_input,
    load_tinyflownet,
    save_tinyflownet,
)

from flowrl.modules.trunk import ActorCriticTrunk

__all__ = ["ActorCritic", "ActorCriticTrunk", "NatureCNN", "ResidualCNN", "TinyFlowNet",
           "TinyFlowNetCheckpoint", "flow_net_input", "load_tinyflownet", "make_actor_critic", "orthogonal_init_",
           "recurrent_env_transforms", "save_tinyflownet"]
