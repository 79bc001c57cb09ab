"""A flowrl-train run's checkpoint and its identity: what was trained, so resume and eval refuse another run's.

``checkpoint.pt`` holds the agent, the optimiser, the normaliser statistics, the frame count and the RNG state,
and since this format also the run's *identity* (``IDENTITY_KEYS``: the task and its kwargs, the input, the
perception network (its name and, since model configs build it, its ``model.network``), the rollout shape, the seed and the normalisers, resolved from the config that trained it),
the shapes of the agent's parameters and that config. ``resume=true`` refuses a config whose identity differs
(the curves would mix two experiments) and applies the settings that may change (``ppo.lr`` and
``ppo.adam_eps`` to the loaded optimiser; every other one is read from the config each update), logging each
change to ``changes.log`` in the run directory. ``flowrl-eval`` refuses a checkpoint whose identity differs from
its run's config. A checkpoint written before identities were stored takes its identity from the run's own
saved config (``.hydra/config.yaml``), or is accepted with a one-line warning when that is missing too.
"""

from __future__ import annotations

import datetime
import logging
import os
from collections.abc import Sequence
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from flowrl.errors import UserValueError, torch_load_reason

log = logging.getLogger(__name__)

RUN_CONFIG = Path(".hydra") / "config.yaml"
"""The run's config as its first launch composed it, where ``flowrl-eval`` and ``flowrl-plot`` read it."""
CHANGES_LOG = "changes.log"
"""One line per setting a resume changed, in the run directory."""

IDENTITY_KEYS = ("env", "input", "model.perception", "model.network", "ppo.num_envs", "ppo.steps_per_env",
                 "ppo.normalize_state", "ppo.scale_reward", "seed")
"""Config keys a resume may not change: they define the experiment, the agent's shapes or the curves' x-axis."""
AGENT_KEYS = ("env", "input", "model.perception", "model.network")
"""The identity keys that decide which agent a checkpoint holds (all ``flowrl-eval`` needs to match)."""
HEADLINE_KEYS = ("env.name", "input.name", "model.perception")
"""The identity keys a mismatch message names first (a new input also changes its transforms and image keys)."""
OPTIMIZER_SETTINGS = {"ppo.lr": "lr", "ppo.adam_eps": "eps"}
"""Config keys stored in the optimiser's param groups: a resume sets them after loading the optimiser state."""


def _flat(node, prefix: str) -> dict[str, object]:
    """``{"env.name": "chaser2d", "input.transforms.0._target_": ...}``: a resolved subtree as dotted leaves."""
    if isinstance(node, (dict, list)) and node:
        items = {}
        for key, value in (node.items() if isinstance(node, dict) else enumerate(node)):
            items |= _flat(value, f"{prefix}.{key}")
        return items
    return {prefix: node}


def flat_settings(cfg: DictConfig, keys: Sequence[str] | None = None) -> dict[str, object]:
    """The resolved values of ``keys`` (all of ``cfg`` if None) as dotted leaves."""
    keys = list(cfg.keys()) if keys is None else keys
    flat = {}
    for key in keys:
        node = OmegaConf.select(cfg, key, default=None)
        value = OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
        flat |= _flat(value, key)
    return flat


def identity(cfg: DictConfig, keys: Sequence[str] = IDENTITY_KEYS) -> dict[str, object]:
    """The run identity of ``cfg``: the resolved values of ``keys`` as dotted leaves."""
    return flat_settings(cfg, keys)


def agent_shapes(actor: torch.nn.Module, value_head: torch.nn.Module) -> dict[str, list[int]]:
    """The shape of every parameter and buffer of the agent, by state-dict name."""
    return {f"{part}.{name}": list(tensor.shape) for part, module in (("actor", actor), ("value_head", value_head))
            for name, tensor in module.state_dict().items()}


def save_checkpoint(path: Path, cfg: DictConfig, agent, optimizer, env, frames: int, updates: int) -> None:
    """Writes ``path`` atomically: a kill mid-write leaves the previous checkpoint intact."""
    state = {"actor": agent.actor.state_dict(), "value_head": agent.value_head.state_dict(),
             "optimizer": optimizer.state_dict(), "env_transforms": env.transform.state_dict(),
             "frames": frames, "updates": updates, "torch_rng": torch.get_rng_state(),
             "identity": identity(cfg), "agent_shapes": agent_shapes(agent.actor, agent.value_head),
             "config": flat_settings(cfg)}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict:
    """The state in ``path``; a truncated, empty or foreign file is refused in one line that names it."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise UserValueError(f"{path} is not a readable checkpoint (truncated or corrupted?): "
                             f"{torch_load_reason(e)}; delete it to start the run afresh, or restore a copy") from e


def saved_identity(state: dict, run_dir: Path, keys: Sequence[str] = IDENTITY_KEYS) -> dict[str, object] | None:
    """The checkpoint's identity; for an older checkpoint without one, its run's saved config's; else None."""
    if "identity" in state:
        return {k: v for k, v in state["identity"].items() if any(k == key or k.startswith(key + ".") for key in keys)}
    config_path = Path(run_dir) / RUN_CONFIG
    if config_path.is_file():
        return identity(OmegaConf.load(config_path), keys)
    log.warning("%s has no record of the run it belongs to (written by an older flowrl) and %s is missing: "
                "accepted unchecked", Path(run_dir) / "checkpoint.pt", config_path)
    return None


def check_identity(found: dict[str, object] | None, wanted: dict[str, object], mismatch: str, found_as: str,
                   wanted_as: str, fix: str) -> None:
    """Raises ``UserValueError`` (``mismatch``, then each differing key with both sides, then ``fix``) unless the
    identities ``found`` and ``wanted`` agree; ``found=None`` (nothing recorded) passes.

    Only the keys both sides have are compared: an option that flowrl added (or dropped) since the checkpoint was
    written is not a change of the run, and a different input or task always shows in its name.
    """
    if found is None:
        return
    differ = sorted((k for k in set(found) & set(wanted) if found[k] != wanted[k]),
                    key=lambda k: (k not in HEADLINE_KEYS, k))  # the names a user recognises first
    if differ:
        shown = "; ".join(f"{k}: {found[k]!r} ({found_as}) vs {wanted[k]!r} ({wanted_as})" for k in differ[:3])
        more = f" and {len(differ) - 3} more" if len(differ) > 3 else ""
        raise UserValueError(f"{mismatch} — {shown}{more}; {fix}")


def load_agent_state(module: torch.nn.Module, state_dict: dict, source: Path) -> None:
    """``module.load_state_dict`` with a size or key mismatch refused in one line naming ``source``."""
    try:
        module.load_state_dict(state_dict)
    except RuntimeError as e:
        detail = " ".join(str(e).split())  # torch lists every mismatching tensor on its own line
        raise UserValueError(f"{source} holds an agent of another architecture (another input, network or "
                             f"task?): {detail[:300]}") from e


def apply_resumed_settings(optimizer: torch.optim.Optimizer, cfg: DictConfig, previous: dict[str, object] | None,
                           run_dir: Path, frames: int) -> list[str]:
    """Sets the optimiser's ``OPTIMIZER_SETTINGS`` from ``cfg`` and logs every setting that differs from
    ``previous`` (the checkpoint's config) to the console and ``changes.log``; returns those lines."""
    for key, group_key in OPTIMIZER_SETTINGS.items():
        for group in optimizer.param_groups:
            group[group_key] = OmegaConf.select(cfg, key)
    if previous is None:
        return []
    now = flat_settings(cfg)
    ignored = ("resume",)  # resume=true is how every resume is launched
    changes = [f"{k}: {previous.get(k, '<unset>')!r} -> {now.get(k, '<unset>')!r}"
               for k in sorted(set(previous) | set(now))
               if k not in ignored and previous.get(k, "<unset>") != now.get(k, "<unset>")]
    if changes:
        stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        with (Path(run_dir) / CHANGES_LOG).open("a") as f:
            f.writelines(f"{stamp} resume at frame {frames}: {line}\n" for line in changes)
        for line in changes:
            log.info("resume at frame %d changes %s", frames, line)
    return changes


def write_run_config(run_dir: Path, cfg: DictConfig, hydra_config: DictConfig | None = None) -> None:
    """Records the run's first launch (its config and, from the command line, Hydra's) under ``.hydra/``.

    Hydra itself writes nothing (``hydra.output_subdir: null``), so a later launch, refused or resumed, cannot
    overwrite what the run is.
    """
    hydra_dir = Path(run_dir) / RUN_CONFIG.parent
    hydra_dir.mkdir(parents=True, exist_ok=True)
    files = {RUN_CONFIG.name: cfg}
    if hydra_config is not None:
        files |= {"hydra.yaml": OmegaConf.create({"hydra": hydra_config}),
                  "overrides.yaml": hydra_config.overrides.task}
    for name, node in files.items():
        tmp = hydra_dir / f"{name}.tmp"
        OmegaConf.save(node, tmp)
        os.replace(tmp, hydra_dir / name)
