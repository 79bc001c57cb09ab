"""Seed statistics of a condition: the mean ± std curve on a shared frame grid, final scores, scores relative to flow.

The paper's curves (Figs. 3, 5, 7, S4) are the mean over seeds with the standard deviation shaded; Fig. 6 plots
each input's final score relative to the flow agent's. Seeds log at different frames (``train/score`` is written
whenever episodes end), so each run's curve is linearly interpolated onto one grid spanning the frames that all
seeds of the condition cover. Standard deviations are sample standard deviations (``ddof=1``) and NaN for a
single seed.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from flowrl.errors import UserValueError
from flowrl.plotting.runs import Condition, Run, SweepError


@dataclass(frozen=True)
class SeedCurve:
    """The mean and standard deviation over seeds of one condition's curve, on ``frames``."""

    condition: Condition
    frames: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class FinalScore:
    """A condition's final score: per seed, the mean of its curve over the last ``window`` of ``frames``."""

    condition: Condition
    frames: float
    per_seed: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.per_seed)

    @property
    def mean(self) -> float:
        return float(np.mean(self.per_seed))

    @property
    def std(self) -> float:
        return float(np.std(self.per_seed, ddof=1)) if self.n > 1 else float("nan")


def group_runs(runs: Sequence[Run]) -> dict[Condition, list[Run]]:
    """Runs by condition, each group sorted by seed; two runs of one condition with the same seed are an error."""
    groups: dict[Condition, list[Run]] = defaultdict(list)
    for run in runs:
        twin = next((other for other in groups[run.condition] if other.seed == run.seed), None)
        if twin is not None:
            raise SweepError(f"{twin.path} and {run.path} are both seed {run.seed} of {run.condition.task}/"
                             f"{run.condition.input}/{run.condition.model}: the directory holds a sweep twice; "
                             f"delete one copy or plot the sweeps separately")
        groups[run.condition].append(run)
    return {condition: sorted(groups[condition], key=lambda r: r.seed)
            for condition in sorted(groups, key=Condition.sort_key)}


def trailing_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Each value replaced by the mean of itself and the ``window - 1`` values before it (fewer at the start)."""
    if window < 1:
        raise UserValueError(f"smoothing window must be >= 1 logged points, got {window}")
    sums = np.cumsum(np.concatenate([[0.0], values]))
    idx = np.arange(1, values.size + 1)
    start = np.maximum(idx - window, 0)
    return (sums[idx] - sums[start]) / (idx - start)


def common_span(group: Sequence[Run]) -> tuple[float, float]:
    """The frames every seed of ``group`` has logged: from the latest first step to the earliest last step."""
    return max(float(r.steps[0]) for r in group), min(float(r.steps[-1]) for r in group)


def seed_curve(group: Sequence[Run], points: int = 200, smooth: int = 1) -> SeedCurve:
    """Mean ± std over the seeds of one condition, each seed smoothed then interpolated onto a shared grid."""
    if points < 2:
        raise UserValueError(f"points must be >= 2 grid points, got {points}")
    start, end = common_span(group)
    frames = np.linspace(start, end, points) if end > start else np.array([end])
    curves = np.stack([np.interp(frames, run.steps, trailing_mean(run.values, smooth)) for run in group])
    std = curves.std(axis=0, ddof=1) if len(group) > 1 else np.full(frames.shape, np.nan)
    return SeedCurve(group[0].condition, frames, curves.mean(axis=0), std, tuple(r.seed for r in group))


def window_mean(steps: np.ndarray, values: np.ndarray, lo: float, hi: float) -> float:
    """Time average over frames [lo, hi] of the piecewise-linear curve through (steps, values); its value at hi if
    lo == hi."""
    if hi <= lo:
        return float(np.interp(hi, steps, values))
    inside = steps[(steps > lo) & (steps < hi)]
    xs = np.concatenate([[lo], inside, [hi]])
    ys = np.interp(xs, steps, values)
    return float(np.sum((ys[1:] + ys[:-1]) * np.diff(xs)) / 2 / (hi - lo))


def final_score(group: Sequence[Run], window: float = 0.1) -> FinalScore:
    """Each seed's mean score over the last ``window`` fraction of the frames all seeds reached (0: the last value).

    Averaging over a window (the last 10% by default) rather than taking the last logged point keeps one lucky
    batch of episodes from deciding the table.
    """
    if not 0.0 <= window <= 1.0:
        raise UserValueError(f"final_window must be a fraction of the run in [0, 1], got {window}")
    start, end = common_span(group)
    lo = max(start, end * (1.0 - window))
    return FinalScore(group[0].condition, end, tuple(window_mean(r.steps, r.values, lo, end) for r in group))


@dataclass(frozen=True)
class RelativeScore:
    """A condition's final score over the reference condition's mean final score at the same task and speed."""

    condition: Condition
    reference: Condition
    mean: float
    std: float


def relative_scores(finals: Mapping[Condition, FinalScore], reference_input: str) -> list[RelativeScore]:
    """Fig. 6's y-axis: every condition's mean final score divided by that of ``reference_input`` (same task, model
    and speed), with its std scaled alike. Conditions without a reference, or whose reference scores 0, are
    left out."""
    out = []
    for condition, final in finals.items():
        reference = Condition(condition.task, reference_input, condition.model, condition.speed)
        if condition == reference or reference not in finals or finals[reference].mean == 0:
            continue
        scale = finals[reference].mean
        out.append(RelativeScore(condition, reference, final.mean / scale, final.std / abs(scale)))
    return out
