"""One up-front check of a command's composed config: every known key's type and range, named with its fix.

``check_config(cfg, RULES)`` runs before a command does anything (for ``flowrl-train`` before Hydra creates the
run directory, through :class:`ValidateConfigCallback`), so a typo such as ``seed=abc``, ``total_frames=1000.5``
or ``ppo.minibatches=0`` is refused in one line that names the key and a value that works, instead of failing
later with a type or ZeroDivisionError that names nothing, or after ``logs/`` exists. Keys that a rule set does
not list (new options, task kwargs) are not checked here; the code that reads them checks them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue

from flowrl.envs import TASKS
from flowrl.errors import UserValueError, report_user_errors
from flowrl.run_logger import LOGGERS

POLICIES = ("agent", "agent_sampled", "uniform", "untrained")
"""The policies ``flowrl-eval`` can run: the trained agent (deterministic, then sampling), the uniform policy and an
untrained agent of the run's architecture."""

_MISSING = object()


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a config value must be: ``accepts(value)``, described as ``expects``; ``example`` is a valid value."""

    accepts: Callable[[object], bool]
    expects: str
    example: str


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)) and math.isfinite(value)


def positive_int(example: int) -> Rule:
    return Rule(lambda v: _is_int(v) and v > 0, "a positive integer", str(example))


def non_negative_int(example: int) -> Rule:
    return Rule(lambda v: _is_int(v) and v >= 0, "an integer >= 0", str(example))


def any_int(example: int) -> Rule:
    return Rule(_is_int, "an integer", str(example))


def positive_number(example: float) -> Rule:
    return Rule(lambda v: _is_number(v) and v > 0, "a positive number", str(example))


def non_negative_number(example: float) -> Rule:
    return Rule(lambda v: _is_number(v) and v >= 0, "a number >= 0", str(example))


def fraction(example: float) -> Rule:
    return Rule(lambda v: _is_number(v) and 0 <= v <= 1, "a number in [0, 1]", str(example))


def boolean(example: bool) -> Rule:
    return Rule(lambda v: isinstance(v, bool), "true or false", str(example).lower())


def one_of(*choices: str) -> Rule:
    return Rule(lambda v: v in choices, f"one of {list(choices)}", choices[0])


def optional(rule: Rule) -> Rule:
    return Rule(lambda v: v is None or rule.accepts(v), f"{rule.expects} or null", rule.example)


def text(example: str) -> Rule:
    return Rule(lambda v: isinstance(v, str) and v != "", "a non-empty string", example)


def subset_of(*choices: str) -> Rule:
    return Rule(lambda v: isinstance(v, (list, tuple, ListConfig)) and len(v) > 0 and set(v) <= set(choices),
                f"a non-empty list from {list(choices)}", f"[{choices[0]}]")


def check_config(cfg: DictConfig, rules: dict[str, Rule]) -> None:
    """Raises ``UserValueError`` naming the first key of ``rules`` whose value in ``cfg`` breaks its rule."""
    for key, rule in rules.items():
        try:
            value = OmegaConf.select(cfg, key, default=_MISSING, throw_on_missing=True)
        except MissingMandatoryValue:
            raise UserValueError(f"{key} is required; pass {key}=<{rule.expects}>, e.g. {key}={rule.example}") from None
        if value is _MISSING:
            continue  # a key a preset may leave out (e.g. no eval node in a hand-written config)
        if isinstance(value, (DictConfig, ListConfig)):
            value = OmegaConf.to_container(value, resolve=True)
        if not rule.accepts(value):
            raise UserValueError(f"{key}={value!r} is not valid: expected {rule.expects}; pass e.g. "
                                 f"{key}={rule.example}")


def network_config(example: str) -> Rule:
    """A Hydra node that builds a network factory: a ``_target_`` with ``_partial_: true`` (``flowrl.model_config``)."""
    return Rule(lambda v: isinstance(v, dict) and isinstance(v.get("_target_"), str) and v.get("_partial_") is True,
                "a node with a _target_ and _partial_: true", example)


def _train_rules() -> dict[str, Rule]:
    return {
        "env.name": one_of(*TASKS), "env.frame_gap": positive_int(1), "input.name": text("diff"),
        "model.perception": text("nature"),
        "model.network": network_config("{_target_: flowrl.modules.NatureCNN, _partial_: true}"),
        "model.precision": one_of("auto", "float32", "bf16"),
        "seed": any_int(0), "device": text("cpu"), "threads": positive_int(1),
        "gl_threads": optional(non_negative_int(0)),
        "total_frames": positive_int(4096), "checkpoint_every_frames": positive_int(100000), "resume": boolean(True),
        "run_name": text("chaser2d-diff-s0"),
        "eval.every_frames": positive_int(500000), "eval.episodes": non_negative_int(4), "eval.video": boolean(True),
        "ppo.num_envs": positive_int(8), "ppo.steps_per_env": positive_int(128), "ppo.minibatches": positive_int(4),
        "ppo.epochs": positive_int(2), "ppo.lr": positive_number(1e-4), "ppo.adam_eps": positive_number(1e-5),
        "ppo.max_grad_norm": positive_number(0.5), "ppo.gamma": fraction(0.99), "ppo.lmbda": fraction(0.95),
        "ppo.clip_epsilon": positive_number(0.2), "ppo.critic_coeff": non_negative_number(0.25),
        "ppo.clip_value": optional(positive_number(0.2)), "ppo.code_advantage_norm": boolean(True),
        "ppo.bootstrap_truncation": boolean(False), "ppo.values_from_rollout": boolean(True),
        "ppo.normalize_state": boolean(True), "ppo.scale_reward": boolean(True),
        "logger.backends": subset_of(*LOGGERS),
    }


def check_train_config(cfg: DictConfig) -> None:
    """``check_config`` with flowrl-train's rules."""
    check_config(cfg, _train_rules())


def check_eval_config(cfg: DictConfig) -> None:
    check_config(cfg, {"run_dir": text("outputs/train/chaser2d-diff-s0"),
                       "episodes": Rule(lambda v: _is_int(v) and v >= 2, "an integer >= 2 (for a standard error)",
                                        "32"),
                       "seed": any_int(2000003), "policies": subset_of(*POLICIES), "threads": positive_int(1),
                       "gl_threads": optional(non_negative_int(0)), "out": text("eval.json")})


def check_flow_data_config(cfg: DictConfig) -> None:
    check_config(cfg, {"task": one_of(*TASKS), "teacher": one_of("gt", "classical"), "pairs": positive_int(20000),
                       "frame_gap": optional(positive_int(1)), "seed": any_int(0), "batch": positive_int(8),
                       "out": text("data/flow/chaser2d_gt.h5"), "overwrite": boolean(False)})


def check_flow_train_config(cfg: DictConfig) -> None:
    check_config(cfg, {"task": one_of(*TASKS), "dataset": text("data/flow/chaser2d_gt.h5"),
                       "variant": one_of("code", "paper"), "batch_size": positive_int(8),
                       "max_flow": optional(positive_number(20)), "loss_weighting": one_of("code", "balanced"),
                       "precision": one_of("auto", "float32", "bf16"), "seed": any_int(0), "threads": positive_int(1),
                       "val_every": positive_int(5000), "checkpoint_every": positive_int(5000),
                       "loggers": subset_of("csv", "wandb"), "resume": boolean(True), "out_dir": text("outputs/flow"),
                       "schedule.steps": positive_int(600000), "schedule.lr": positive_number(1e-4),
                       "schedule.first_halving": non_negative_int(200000),
                       "schedule.halving_every": positive_int(100000)})


def check_flow_eval_config(cfg: DictConfig) -> None:
    check_config(cfg, {"checkpoint": text("outputs/flow/chaser2d/tinyflownet.pt"),
                       "dataset": text("data/flow/chaser2d_gt.h5"), "split": one_of("val", "train", "all"),
                       "panels": non_negative_int(4), "max_flow": optional(positive_number(20)),
                       "precision": one_of("auto", "float32", "bf16"), "out_dir": text("outputs/flow/chaser2d/eval")})


class ValidateConfigCallback(Callback):
    """Hydra callback: checks flowrl-train's composed config before Hydra creates the run directory.

    Hydra calls ``on_run_start`` before it makes ``hydra.run.dir``, so a refused config leaves no directory
    behind; a sweep's jobs are checked by the task function, each before it writes anything.
    """

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        report_user_errors("flowrl-train")(check_train_config)(config)
