"""The runs of a ``flowrl-train`` output directory: each run's condition, seed, flattened config and one CSV curve.

A run is a directory holding Hydra's ``.hydra/config.yaml`` (the composed job config, saved by every
``flowrl-train`` run and every job of a multirun sweep) and the CSV logs of ``flowrl.run_logger.RunLogger``:
``logs/scalars/<metric>.csv`` with rows ``step,value`` (step = env frames). Runs are grouped by what their config
says (task, input, perception model, ball speed), never by their directory names.
"""

from __future__ import annotations

import csv
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from flowrl.errors import UserValueError

CONFIG = Path(".hydra") / "config.yaml"
HYDRA_CONFIG = Path(".hydra") / "hydra.yaml"
SCALARS = Path("logs") / "scalars"

SPEED_KEY = "env.kwargs.target_velocity"
"""The config key of the 2D ball speed (m/s) that the target-speed experiment (paper Fig. 6) sweeps."""

log = logging.getLogger(__name__)


class SweepError(UserValueError):
    """A directory that cannot be plotted: missing, empty, mixed, or holding a broken run."""


@dataclass(frozen=True)
class Condition:
    """What a run's curve is grouped by: its task, input mode, perception trunk and (2D) ball speed."""

    task: str
    input: str
    model: str
    speed: float | None = None

    def sort_key(self) -> tuple:
        """Sorts by task, input, model, then speed with the task's default speed (None) first."""
        return self.task, self.input, self.model, self.speed is not None, self.speed or 0.0


@dataclass
class Run:
    """One training run: where it is, what it ran, and its ``metric`` curve (frames, values)."""

    path: Path
    condition: Condition
    seed: int
    experiment: str | None
    config: dict[str, Any]
    steps: np.ndarray
    values: np.ndarray
    derived: dict[str, str] = field(default_factory=dict)
    """Keys whose saved value is an interpolation of the condition's settings, e.g. ``ppo.value_loss:
    ${oc.select:input.figure_value_loss,per_sample}`` (the LSTM's value loss), with that expression."""


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": [1, 2]}}`` -> ``{"a.b.0": 1, "a.b.1": 2}``; an empty dict or list stays a leaf."""
    if isinstance(node, dict) and node:
        items = node.items()
    elif isinstance(node, list) and node:
        items = enumerate(node)
    else:
        return {prefix: node}
    out: dict[str, Any] = {}
    for key, value in items:
        out |= flatten(value, f"{prefix}.{key}" if prefix else str(key))
    return out


def read_config(run_dir: Path) -> dict[str, Any]:
    """The run's saved job config, interpolations resolved (``${env.frame_gap}``, ``run_name``), flattened."""
    return resolved_settings(OmegaConf.load(run_dir / CONFIG))


def resolved_settings(cfg) -> dict[str, Any]:
    """A saved job config (as loaded), interpolations resolved where they can be, flattened."""
    try:
        container = OmegaConf.to_container(cfg, resolve=True)
    except OmegaConfBaseException:  # an interpolation that needs the training app (e.g. ${hydra:...}): keep it
        container = OmegaConf.to_container(cfg, resolve=False)
    return flatten(container)


CONDITION_SCOPES = ("env", "input", "model")
"""Config subtrees that belong to the condition of a run."""
_CONDITION_REFERENCE = re.compile(r"\$\{[^}]*\b(?:" + "|".join(CONDITION_SCOPES) + r")\.")


def derived_settings(cfg) -> dict[str, str]:
    """The keys of a saved job config (as loaded) whose value interpolates an ``env.``, ``input.`` or ``model.``
    setting, each with its unresolved expression (see ``Run.derived``)."""
    raw = flatten(OmegaConf.to_container(cfg, resolve=False))
    return {key: value for key, value in raw.items() if isinstance(value, str) and _CONDITION_REFERENCE.search(value)}


def read_experiment(run_dir: Path) -> str | None:
    """The ``experiment=`` choice the run was launched with (from ``.hydra/hydra.yaml``), or None."""
    path = run_dir / HYDRA_CONFIG
    if not path.exists():
        return None
    choice = OmegaConf.select(OmegaConf.load(path), "hydra.runtime.choices.experiment", default=None)
    return None if choice is None else str(choice)


def read_curve(run_dir: Path, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """The ``step,value`` rows of ``metric`` as float arrays (empty if the run has not logged it yet)."""
    path = run_dir / SCALARS / f"{metric}.csv"
    if not path.exists():
        return np.empty(0), np.empty(0)
    with path.open(newline="") as f:
        rows = [row for row in csv.reader(f) if row]
    try:
        table = np.array([[float(step), float(value)] for step, value in rows], dtype=np.float64).reshape(-1, 2)
    except ValueError as err:
        raise SweepError(f"{path}: expected rows 'step,value' of numbers ({err}); delete or repair the file") from err
    steps, values = table[:, 0], table[:, 1]
    if np.any(np.diff(steps) <= 0):
        raise SweepError(f"{path}: steps are not increasing (a restarted run appended to its log?); relaunch the "
                         f"run with resume=true, which trims its CSVs to the checkpoint, or delete it")
    return steps, values


def condition_of(config: dict[str, Any], path: Path) -> Condition:
    """The run's condition from its flattened config; a config without task or input is not a flowrl-train run."""
    missing = [key for key in ("env.name", "input.name", "model.perception", "seed") if key not in config]
    if missing:
        raise SweepError(f"{path / CONFIG} has no {', '.join(missing)}: not a flowrl-train run config; "
                         f"point sweep_dir at flowrl-train outputs only")
    speed = config.get(SPEED_KEY)
    return Condition(str(config["env.name"]), str(config["input.name"]), str(config["model.perception"]),
                     None if speed is None else float(speed))


def find_run_dirs(sweep_dir: Path) -> list[Path]:
    """Every directory under ``sweep_dir`` (itself included) that holds a ``.hydra/config.yaml``, sorted."""
    return sorted(path.parent.parent for path in sweep_dir.glob(f"**/{CONFIG.as_posix()}"))


def load_runs(sweep_dir: str | Path, metric: str = "train/score") -> list[Run]:
    """Reads every run under ``sweep_dir`` that has logged ``metric``; runs that have not yet are skipped (logged).

    Raises:
        SweepError: ``sweep_dir`` is missing, holds no runs, or none of its runs has logged ``metric``.
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise SweepError(f"sweep_dir {sweep_dir} is not a directory; pass a flowrl-train run or multirun directory")
    run_dirs = find_run_dirs(sweep_dir)
    if not run_dirs:
        raise SweepError(f"no runs under {sweep_dir}: expected flowrl-train run directories holding {CONFIG} "
                         f"(a multirun sweep dir such as multirun/fig5_dynamic, or one run's dir)")
    runs, empty = [], []
    for run_dir in run_dirs:
        saved = OmegaConf.load(run_dir / CONFIG)
        config = resolved_settings(saved)
        steps, values = read_curve(run_dir, metric)
        if steps.size == 0:
            empty.append(run_dir)
            continue
        runs.append(Run(run_dir, condition_of(config, run_dir), int(config["seed"]), read_experiment(run_dir),
                        config, steps, values, derived_settings(saved)))
    if empty:
        names = [str(p.relative_to(sweep_dir)) for p in empty]
        more = f" and {len(names) - 5} more" if len(names) > 5 else ""
        log.warning("%d of %d runs have not logged %s yet and are left out: %s%s", len(empty), len(run_dirs), metric,
                    ", ".join(names[:5]), more)
    if not runs:
        raise SweepError(f"none of the {len(run_dirs)} runs under {sweep_dir} has logged {metric!r} "
                         f"({SCALARS}/{metric}.csv); wait for their first episodes or pick another metric=")
    return runs
