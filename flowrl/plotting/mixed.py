"""Refuses to average runs whose training setups differ in something the plot does not show.

Curves are grouped by condition (task, input, perception, speed) and averaged over seeds. That is only sound if
every other setting is shared: a directory mixing, say, 4096-frame debug runs with 20M-frame runs, or two PPO
learning rates, is a "mixed directory" and is refused with the key that differs. The rule, over flattened config
keys:

* keys under ``env.``, ``input.`` and ``model.`` come with the condition (a task's frame gap, an input's
  transforms, the Fig. 6 frame gap at speed 0.25), so they may differ between conditions, never within one;
* so do keys that every run derives from those by the same interpolation (the figure sweeps' ``ppo.value_loss:
  ${oc.select:input.figure_value_loss,per_sample}``: the LSTM's value loss is part of the LSTM condition);
* every other key must be the same in all runs, except ``seed``, the bookkeeping in ``EXECUTION_KEYS``, and what
  the caller passes in ``ignore``.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Iterable, Sequence

from flowrl.plotting.runs import CONDITION_SCOPES, Condition, Run, SweepError

EXECUTION_KEYS = ("seed", "run_name", "device", "threads", "resume", "checkpoint_every_frames", "eval.video",
                  "logger")
"""Keys (and subtrees) that change where and how a run executes or logs, not what it learns."""

_ABSENT = "<absent>"


def _matches(key: str, prefixes: Iterable[str]) -> bool:
    """Whether ``key`` is one of ``prefixes`` or lies in the subtree of one."""
    return any(key == p or key.startswith(p + ".") for p in prefixes)


def _first_difference(runs: Sequence[Run], keys: Iterable[str]) -> tuple[str, dict[str, Run]] | None:
    """The first key (sorted) on which ``runs`` disagree, with one run per distinct value; None if they agree."""
    for key in sorted(keys):
        seen: dict[str, Run] = {}
        for run in runs:
            seen.setdefault(repr(run.config.get(key, _ABSENT)), run)
        if len(seen) > 1:
            return key, seen
    return None


def _derived_alike(runs: Sequence[Run], key: str) -> bool:
    """Whether every run derives ``key`` from its condition's settings by the same expression."""
    expressions = {run.derived.get(key) for run in runs}
    return len(expressions) == 1 and None not in expressions


def _describe(key: str, seen: dict[str, Run]) -> str:
    shown = [f"{value} in {run.path}" for value, run in list(seen.items())[:3]]
    more = f" and {len(seen) - 3} more values" if len(seen) > 3 else ""
    return f"runs disagree on {key} ({'; '.join(shown)}{more})"


def check_same_setup(runs: Sequence[Run], ignore: Sequence[str] = ()) -> None:
    """Raises ``SweepError`` naming the first differing key if ``runs`` do not share one training setup."""
    skip = (*EXECUTION_KEYS, *ignore)
    keys = {key for run in runs for key in run.config if not _matches(key, skip)}
    shared = [key for key in keys if not _matches(key, CONDITION_SCOPES) and not _derived_alike(runs, key)]
    difference = _first_difference(runs, shared)
    if difference is not None:
        raise SweepError(f"mixed directory: {_describe(*difference)}; plot one sweep at a time, or pass "
                         f"ignore=[{difference[0]}] if that setting does not matter for the comparison")
    by_condition: dict[Condition, list[Run]] = defaultdict(list)
    for run in runs:
        by_condition[run.condition].append(run)
    for condition, group in sorted(by_condition.items(), key=lambda item: item[0].sort_key()):
        difference = _first_difference(group, keys)
        if difference is not None:
            raise SweepError(f"mixed directory: seeds of {condition.task}/{condition.input}/{condition.model} "
                             f"{_describe(*difference)}; plot one sweep at a time, or pass "
                             f"ignore=[{difference[0]}] if that setting does not matter for the comparison")
