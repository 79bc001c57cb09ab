"""The ``model`` config group (``conf/model/*.yaml``): which perception network an agent is built with.

A model config names its network (``perception``: run names, plots and the run's identity use the name) and
builds it with Hydra (``network``: a ``_target_`` with ``_partial_: true``, which ``make_actor_critic`` calls as
``network(in_channels, height=, width=, generator=)``), as the ``input`` group builds its transforms. A new
network is a module plus a model file. A run saved before model configs had ``network`` chose its network by name
alone; that name is the shipped ``conf/model/<perception>.yaml``, whose ``network`` it gets.
"""

from __future__ import annotations

from collections.abc import Callable

from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import nn

from flowrl.config import CONFIG_DIR
from flowrl.errors import UserValueError

MODEL_DIR = CONFIG_DIR / "model"
"""The shipped model configs, one ``<perception>.yaml`` per network."""


def perception_network(model: DictConfig) -> Callable[..., nn.Module]:
    """The factory of ``model``'s perception network: ``model.network`` instantiated, or for a config saved before
    model configs had one, the ``network`` of the shipped model file that ``model.perception`` names."""
    network = model.get("network")
    if network is None:
        network = shipped_network(model.perception)
    try:
        return instantiate(network)
    except InstantiationException as e:
        reason = " ".join(str(e.__cause__ or e).split())  # Hydra's reason spans lines (the import error and a hint)
        raise UserValueError(f"model.network cannot be built: {reason}; give model.network a _target_ that imports "
                             f"(e.g. flowrl.modules.NatureCNN) with _partial_: true") from e


def shipped_network(name: str) -> DictConfig:
    """The ``network`` node of the shipped ``conf/model/<name>.yaml``."""
    path = MODEL_DIR / f"{name}.yaml"
    if not path.is_file():
        shipped = sorted(p.stem for p in MODEL_DIR.glob("*.yaml"))
        raise UserValueError(f"model.perception={name!r} names none of the shipped model configs {shipped} and "
                             f"the config has no model.network to build it from; pass model=<one of them>, or "
                             f"add model.network (a _target_ with _partial_: true)")
    return OmegaConf.load(path).network
