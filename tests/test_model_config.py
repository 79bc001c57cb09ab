"""The model config group: each file builds its perception network with _target_, and run configs saved before
model files had ``network`` (the network chosen by name) still build the same agent."""

import pytest
import torch
from omegaconf import OmegaConf

from flowrl.config_check import check_train_config
from flowrl.errors import UserValueError
from flowrl.model_config import MODEL_DIR, perception_network
from flowrl.modules import NatureCNN, ResidualCNN

MODELS = {"nature": (NatureCNN, None), "residual": (ResidualCNN, "code"), "residual_paper": (ResidualCNN, "paper")}
"""Each shipped model file: the network class it builds and its ResidualCNN variant."""


def test_every_shipped_model_file_is_listed():
    assert {p.stem for p in MODEL_DIR.glob("*.yaml")} == set(MODELS)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_each_model_file_builds_its_network_under_its_name(name, compose_train):
    cfg = compose_train(f"model={name}")
    check_train_config(cfg)
    assert cfg.model.perception == name  # run names, plots and the run's identity read the name
    cls, variant = MODELS[name]
    net = perception_network(cfg.model)(6, height=84, width=84, generator=torch.Generator().manual_seed(0))
    assert type(net) is cls and getattr(net, "variant", None) == variant


@pytest.mark.parametrize("name", sorted(MODELS))
def test_an_old_format_model_config_builds_the_same_network(name, compose_train):
    old = OmegaConf.create({"perception": name, "precision": "auto"})  # a run's .hydra/config.yaml before network
    new = compose_train(f"model={name}").model
    a, b = (perception_network(m)(3, height=84, width=84, generator=torch.Generator().manual_seed(1))
            for m in (old, new))
    assert a.state_dict().keys() == b.state_dict().keys()
    assert all(torch.equal(a.state_dict()[k], b.state_dict()[k]) for k in a.state_dict())


def test_an_unknown_network_is_a_one_line_error():
    with pytest.raises(UserValueError, match="model.perception='impala' names none of the shipped model configs"):
        perception_network(OmegaConf.create({"perception": "impala"}))
    with pytest.raises(UserValueError, match="model.network cannot be built: Error loading 'nope.Net'"):
        perception_network(OmegaConf.create({"perception": "x", "network": {"_target_": "nope.Net",
                                                                            "_partial_": True}}))


def test_a_network_node_that_would_not_give_a_factory_is_refused_up_front(compose_train):
    with pytest.raises(UserValueError, match="model.network=.* expected a node with a _target_ and _partial_: true"):
        check_train_config(compose_train("model.network._partial_=false"))
