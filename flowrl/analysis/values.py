"""One value per completed run of a sweep for each metric a plan can test; incomplete runs listed, never dropped.

A run counts only when it is complete: its ``eval.json`` (written by ``flowrl-eval``) exists and was made from the
checkpoint at ``total_frames``, and its logs reach ``total_frames``. Its values are

* ``eval_score``: the mean of ``eval.json``'s ``policies.agent.score`` list (the deterministic agent's episode
  scores, the paper's metric);
* ``train_score_last``: the mean of the ``logs/scalars/train/score.csv`` rows with
  ``step > (1 - last_fraction) * total_frames`` (each row is the mean score of the training episodes that ended in
  one rollout).

Every run under the sweep directory must match the plan's setting and use one of its seeds, complete or not: a run
that does not belongs to another experiment (or is a pilot run) and is refused, so that it cannot enter the test.
How far a run got is read from the loss curve too, which is logged after every update, because the score curve
misses the updates in which no training episode ended.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flowrl.analysis.plan import Plan
from flowrl.errors import UserFileNotFoundError, UserValueError
from flowrl.plotting.runs import CONFIG, SweepError, find_run_dirs, read_config, read_curve

EVAL_FILE = "eval.json"
SCORE_CURVE = "train/score"
PROGRESS_CURVE = "loss/loss_objective"
"""A curve logged after every PPO update (``flowrl.train``), so its last step is the run's frame count."""


class RunValueError(UserValueError):
    """A run that may not enter the analysis (another setting, a pilot seed, a broken eval.json or log)."""


@dataclass(frozen=True)
class RunValues:
    """A completed run and its value of each metric (``train_score_last`` is None if no rows fall late enough)."""

    run_dir: str
    input: str
    seed: int
    frames: int
    eval_score: float
    train_score_last: float | None

    def value(self, metric: str) -> float | None:
        return getattr(self, metric)


@dataclass(frozen=True)
class IncompleteRun:
    """A run left out, with how far it got: frames logged, and eval.json's frame (None: no eval.json)."""

    run_dir: str
    input: str
    seed: int
    frames_logged: int
    eval_frames: int | None
    reason: str


def same_value(required: Any, found: Any) -> bool:
    """Equal as config values: 0.5 == 0.5 and 2048000 == 2048000.0, but neither true == 1 nor "1" == 1."""
    if isinstance(required, bool) or isinstance(found, bool):
        return isinstance(required, bool) and isinstance(found, bool) and required == found
    if isinstance(required, (int, float)) and isinstance(found, (int, float)):
        return required == found
    return type(required) is type(found) and required == found


def check_run(config: dict[str, Any], plan: Plan, name: str) -> tuple[str, int]:
    """The run's input and seed, after checking that it matches the plan's setting and seeds.

    Raises:
        RunValueError: naming the run and the key that differs, or its seed.
    """
    missing = [key for key in ("input.name", "seed") if key not in config]
    if missing:
        raise RunValueError(f"run {name}: its {CONFIG} has no {', '.join(missing)}, so it is not a flowrl-train "
                            f"run; keep only flowrl-train runs under sweep_dir")
    for key, required in plan.setting.items():
        if key not in config:
            raise RunValueError(f"run {name}: its config has no {key}, which the plan's setting fixes to "
                                f"{required!r}; move the run out of sweep_dir or fix the plan's setting")
        if not same_value(required, config[key]):
            raise RunValueError(f"run {name}: {key}={config[key]!r}, but the plan's setting requires {key}="
                                f"{required!r}; move the run out of sweep_dir or fix the plan's setting")
    seed = config["seed"]
    if isinstance(seed, bool) or seed not in plan.seeds:
        raise RunValueError(f"run {name}: seed={seed!r} is not one of the plan's seeds {list(plan.seeds)} (pilot "
                            f"seeds must never enter the test); move the run out of sweep_dir")
    return str(config["input.name"]), int(seed)


def read_eval(path: Path, config: dict[str, Any], plan: Plan, name: str) -> dict:
    """``eval.json``, checked to be of this run and of the plan's episode count and evaluation seed."""
    try:
        summary = json.loads(path.read_text())
        scores = summary["policies"]["agent"]["score"]
        frames, episodes = summary["frames"], summary["episodes"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise RunValueError(f"run {name}: {path.name} is not a flowrl-eval summary ({type(err).__name__}: {err}); "
                            f"rerun flowrl-eval run_dir=<the run> episodes={plan.episodes}") from None
    if not (isinstance(frames, int) and isinstance(episodes, int) and isinstance(scores, list)):
        raise RunValueError(f"run {name}: {path.name} has frames={frames!r}, episodes={episodes!r}: expected "
                            f"integers and a list of agent scores; rerun flowrl-eval on this run")
    for key, config_key in (("task", "env.name"), ("input", "input.name")):
        if key in summary and summary[key] != config.get(config_key):
            raise RunValueError(f"run {name}: {path.name} is of {key} {summary[key]!r}, but the run's {config_key} "
                                f"is {config.get(config_key)!r}; rerun flowrl-eval on this run")
    if episodes != plan.episodes or len(scores) != episodes:
        raise RunValueError(f"run {name}: {path.name} holds {len(scores)} agent episodes (episodes={episodes!r}), "
                            f"the plan requires {plan.episodes}; rerun flowrl-eval run_dir=<the run> "
                            f"episodes={plan.episodes}")
    if plan.eval_seed is not None and summary.get("seed") != plan.eval_seed:
        raise RunValueError(f"run {name}: {path.name} was made with seed={summary.get('seed')!r}, the plan requires "
                            f"eval_seed={plan.eval_seed}; rerun flowrl-eval run_dir=<the run> seed={plan.eval_seed}")
    if not all(isinstance(s, (int, float)) and np.isfinite(s) for s in scores):
        raise RunValueError(f"run {name}: {path.name} has a non-finite agent score; rerun flowrl-eval on this run")
    return summary


def read_curves(run_dir: Path, name: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The score and progress curves of the run, with a broken CSV or a non-finite score reported as this run's
    error (a NaN would otherwise pass silently into the secondary metric's mean)."""
    try:
        curves = {metric: read_curve(run_dir, metric) for metric in (SCORE_CURVE, PROGRESS_CURVE)}
    except SweepError as err:
        raise RunValueError(f"run {name}: {err}") from None
    steps, values = curves[SCORE_CURVE]
    bad = ~np.isfinite(values)
    if bad.any():
        raise RunValueError(f"run {name}: {SCORE_CURVE}.csv has the non-finite score {values[bad][0]} at step "
                            f"{steps[bad][0]:.0f}; the run's log is broken: rerun the run or move it out of sweep_dir")
    return curves


def train_score_last(steps: np.ndarray, values: np.ndarray, plan: Plan) -> float | None:
    """Mean of the training scores logged at ``step > (1 - last_fraction) * total_frames`` (None if none were)."""
    late = steps > (1 - plan.last_fraction) * plan.total_frames
    return float(values[late].mean()) if late.any() else None


def read_run(run_dir: Path, sweep_dir: Path, plan: Plan) -> RunValues | IncompleteRun:
    """The values of one run, or why it is incomplete."""
    name = str(run_dir.relative_to(sweep_dir)) if run_dir != sweep_dir else run_dir.name
    config = read_config(run_dir)
    input_name, seed = check_run(config, plan, name)
    curves = read_curves(run_dir, name)
    frames_logged = int(max((steps[-1] for steps, _ in curves.values() if steps.size), default=0))
    eval_path = run_dir / EVAL_FILE
    summary = read_eval(eval_path, config, plan, name) if eval_path.is_file() else None
    eval_frames = None if summary is None else summary["frames"]
    total = plan.total_frames
    reasons = []
    if frames_logged < total:
        reasons.append(f"logs reach {frames_logged:,} of {total:,} frames")
    if summary is None:
        reasons.append(f"no {EVAL_FILE}")
    elif eval_frames != total:
        reasons.append(f"{EVAL_FILE} is of the checkpoint at {eval_frames:,} frames, not {total:,}")
    if reasons:
        return IncompleteRun(name, input_name, seed, frames_logged, eval_frames, "; ".join(reasons))
    steps, values = curves[SCORE_CURVE]
    return RunValues(name, input_name, seed, int(eval_frames), float(np.mean(summary["policies"]["agent"]["score"])),
                     train_score_last(steps, values, plan))


def read_sweep(sweep_dir: str | Path, plan: Plan) -> tuple[list[RunValues], list[IncompleteRun]]:
    """Every run under ``sweep_dir``: the completed ones with their values, and the incomplete ones.

    Raises:
        UserFileNotFoundError: ``sweep_dir`` is not a directory.
        RunValueError: ``sweep_dir`` holds no runs, a run breaks the plan's setting or seeds, two runs share an
            input and a seed, or a run's eval.json or log is broken.
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise UserFileNotFoundError(f"sweep_dir {sweep_dir} is not a directory; pass the flowrl-train multirun "
                                    f"directory of the final runs")
    run_dirs = find_run_dirs(sweep_dir)
    if not run_dirs:
        raise RunValueError(f"no runs under {sweep_dir}: expected flowrl-train run directories holding {CONFIG}; "
                            f"pass the flowrl-train multirun directory of the final runs")
    complete, incomplete, seen = [], [], {}
    for run_dir in run_dirs:
        run = read_run(run_dir, sweep_dir, plan)
        key = (run.input, run.seed)
        if key in seen:
            raise RunValueError(f"runs {seen[key]} and {run.run_dir} are both input={run.input} seed={run.seed}; "
                                f"a seed may count once: move one of them out of sweep_dir")
        seen[key] = run.run_dir
        (complete if isinstance(run, RunValues) else incomplete).append(run)
    return complete, incomplete
