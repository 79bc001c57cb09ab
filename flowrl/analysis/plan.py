"""The pre-registered analysis plan: what runs may enter the test, which comparisons decide which claim, at what level.

A plan is a YAML file written before the final runs exist, so that the analysis cannot be chosen after seeing the
results. Every key is checked here and any other key is refused (a misspelt ``indicativ:`` would otherwise drop a
family silently)::

    setting:              # flattened config keys every run must match exactly; total_frames is required
      env.name: chaser2d
      env.kwargs.target_velocity: 0.5
      total_frames: 2048000
    seeds: [10, 11, 12, 13, 14]   # the only seeds allowed (pilot seeds must never enter the test)
    alpha: 0.05                   # family-wise error rate of each Holm family
    metric: eval_score            # the primary metric, the only one verdicts use
    secondary: train_score_last   # reported with the same tests, never a verdict (null: none)
    last_fraction: 0.1            # train_score_last: mean of the training scores logged after this last fraction
    min_seeds: 3                  # fewer completed seeds on either side: "indicative", no verdict
    episodes: 32                  # every eval.json must hold this many episodes
    eval_seed: 2000003            # and be made with this flowrl-eval seed (null: any)
    comparisons:                  # the confirmatory family: one Holm correction over it
      - {id: "flow_gt > image", claim: 1, a: flow_gt, b: image}            # predicts mean(a) > margin * mean(b)
      - {id: "diff ~ flow_gt", claim: 3, a: diff, b: flow_gt, margin: 0.8} # margin defaults to 1
    indicative:                   # same format, its own Holm family, never a verdict
      - {id: "flow_gt >= flow", claim: 5, a: flow_gt, b: flow}
    claims:                       # the text of each claim, for the verdict table
      1: "the flow agent beats image, image stack and LSTM"

``a`` and ``b`` are ``input.name`` values of the runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from flowrl.errors import UserFileNotFoundError, UserValueError
from flowrl.plotting.runs import flatten

METRICS = {
    "eval_score": "final eval score (mean over the eval.json episodes of the deterministic agent)",
    "train_score_last": "training score over the last frames (mean of the logged train/score rows)",
}
"""The per-run values a plan can test (:mod:`flowrl.analysis.values` computes them)."""

PLAN_KEYS = ("setting", "seeds", "alpha", "metric", "secondary", "last_fraction", "min_seeds", "episodes",
             "eval_seed", "comparisons", "indicative", "claims")
COMPARISON_KEYS = ("id", "claim", "a", "b", "margin")


class PlanError(UserValueError):
    """A plan file that cannot be used; the message names the key and what it must be."""


@dataclass(frozen=True)
class Comparison:
    """One pre-registered test: the paper predicts ``mean(a) > margin * mean(b)`` (for claim ``claim``)."""

    id: str
    claim: str
    a: str
    b: str
    margin: float = 1.0


@dataclass(frozen=True)
class Plan:
    """A checked plan; see the module docstring for the meaning of each field."""

    setting: dict[str, Any]
    seeds: tuple[int, ...]
    comparisons: tuple[Comparison, ...]
    indicative: tuple[Comparison, ...] = ()
    claims: dict[str, str] = field(default_factory=dict)
    alpha: float = 0.05
    metric: str = "eval_score"
    secondary: str | None = "train_score_last"
    last_fraction: float = 0.1
    min_seeds: int = 3
    episodes: int = 32
    eval_seed: int | None = None

    @property
    def total_frames(self) -> int:
        return self.setting["total_frames"]

    def inputs(self, indicative: bool = True) -> list[str]:
        """Every input a comparison names (with ``indicative=False``, a confirmatory one), in the plan's order."""
        comparisons = (*self.comparisons, *self.indicative) if indicative else self.comparisons
        return list(dict.fromkeys(name for c in comparisons for name in (c.a, c.b)))

    def to_dict(self) -> dict[str, Any]:
        """The plan as plain data (for compare.json, so the result file says what it tested)."""
        return {"setting": self.setting, "seeds": list(self.seeds), "alpha": self.alpha, "metric": self.metric,
                "secondary": self.secondary, "last_fraction": self.last_fraction, "min_seeds": self.min_seeds,
                "episodes": self.episodes, "eval_seed": self.eval_seed,
                "comparisons": [vars(c) for c in self.comparisons],
                "indicative": [vars(c) for c in self.indicative], "claims": self.claims}


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)) and math.isfinite(value)


def _is_text(value: Any) -> bool:
    return isinstance(value, str) and value.strip() != ""


def _claim_id(value: Any) -> str | None:
    """A claim id as text (YAML reads ``claim: 1`` as an int and ``claims: {1: ...}`` with int keys)."""
    if _is_int(value) or _is_text(value):
        return str(value)
    return None


def _check(ok: bool, where: str, message: str) -> None:
    if not ok:
        raise PlanError(f"{where}: {message}")


def _comparison(entry: Any, where: str) -> Comparison:
    _check(isinstance(entry, dict), where, f"expected a mapping {{id: ..., claim: ..., a: ..., b: ...}}, got "
                                           f"{entry!r}")
    name = f"{where} ({entry['id']})" if _is_text(entry.get("id")) else where
    unknown = sorted(str(k) for k in entry if k not in COMPARISON_KEYS)
    _check(not unknown, name, f"unknown key {', '.join(unknown)}; a comparison has the keys {list(COMPARISON_KEYS)}")
    missing = [k for k in ("id", "claim", "a", "b") if k not in entry]
    _check(not missing, name, f"missing {', '.join(missing)}; e.g. {{id: \"flow_gt > image\", claim: 1, "
                              f"a: flow_gt, b: image}}")
    _check(_is_text(entry["id"]), name, f"id={entry['id']!r} is not valid: expected a non-empty string")
    claim = _claim_id(entry["claim"])
    _check(claim is not None, name, f"claim={entry['claim']!r} is not valid: expected a claim id such as 1")
    for side in ("a", "b"):
        _check(_is_text(entry[side]), name, f"{side}={entry[side]!r} is not valid: expected an input name "
                                            f"(input.name of the runs, e.g. flow_gt)")
    _check(entry["a"] != entry["b"], name, f"a and b are both {entry['a']!r}; compare two different inputs")
    margin = entry.get("margin", 1.0)
    _check(_is_number(margin) and margin > 0, name, f"margin={margin!r} is not valid: expected a number > 0 "
                                                    f"(1: mean(a) > mean(b); 0.8: mean(a) > 0.8 * mean(b))")
    return Comparison(entry["id"], claim, entry["a"], entry["b"], float(margin))


def _family(raw: dict, key: str, where: str, required: bool) -> tuple[Comparison, ...]:
    entries = raw.get(key, [])
    if entries is None and not required:
        entries = []
    _check(isinstance(entries, list) and (entries or not required), f"{where}: {key}",
           "expected a non-empty list of comparisons" if required else "expected a list of comparisons")
    return tuple(_comparison(entry, f"{where}: {key}[{i}]") for i, entry in enumerate(entries))


def parse_plan(raw: Any, where: str = "plan") -> Plan:
    """Checks the plan's data (as read from YAML) key by key; ``where`` names it in the errors.

    Raises:
        PlanError: an unknown or missing key, or a value out of its range, named with what it must be.
    """
    _check(isinstance(raw, dict), where, "expected a mapping with the keys setting, seeds and comparisons")
    unknown = sorted(str(k) for k in raw if k not in PLAN_KEYS)
    _check(not unknown, where, f"unknown key {', '.join(unknown)}; a plan has the keys {list(PLAN_KEYS)}")
    missing = [k for k in ("setting", "seeds", "comparisons") if k not in raw]
    _check(not missing, where, f"missing {', '.join(missing)}; every plan fixes the setting, the seeds and the "
                               f"confirmatory comparisons")

    setting = raw["setting"]
    _check(isinstance(setting, dict) and setting, f"{where}: setting",
           "expected a mapping of config keys to values, e.g. {env.name: chaser2d, total_frames: 2048000}")
    setting = flatten(setting)
    _check(_is_int(setting.get("total_frames")) and setting["total_frames"] > 0, f"{where}: setting",
           f"total_frames={setting.get('total_frames')!r} is not valid: the setting must fix total_frames, a "
           f"positive integer (a run is complete when it reaches it)")

    seeds = raw["seeds"]
    _check(isinstance(seeds, list) and seeds and all(_is_int(s) for s in seeds) and len(set(seeds)) == len(seeds),
           f"{where}: seeds", f"seeds={seeds!r} is not valid: expected a non-empty list of distinct integers, "
                              f"e.g. [10, 11, 12, 13, 14]")

    defaults = Plan(setting={}, seeds=(), comparisons=())
    alpha = raw.get("alpha", defaults.alpha)
    _check(_is_number(alpha) and 0 < alpha < 1, where, f"alpha={alpha!r} is not valid: expected a number in (0, 1)")
    metric = raw.get("metric", defaults.metric)
    _check(metric in METRICS, where, f"metric={metric!r} is not valid: expected one of {list(METRICS)}")
    secondary = raw.get("secondary", defaults.secondary)
    _check(secondary is None or secondary in METRICS, where,
           f"secondary={secondary!r} is not valid: expected one of {list(METRICS)} or null")
    _check(secondary != metric, where, f"secondary={secondary!r} is the primary metric too; pick the other one "
                                       f"or null")
    last_fraction = raw.get("last_fraction", defaults.last_fraction)
    _check(_is_number(last_fraction) and 0 < last_fraction <= 1, where,
           f"last_fraction={last_fraction!r} is not valid: expected a number in (0, 1], e.g. 0.1")
    min_seeds = raw.get("min_seeds", defaults.min_seeds)
    _check(_is_int(min_seeds) and min_seeds >= 2, where,
           f"min_seeds={min_seeds!r} is not valid: expected an integer >= 2 (a t-test needs two seeds a side)")
    episodes = raw.get("episodes", defaults.episodes)
    _check(_is_int(episodes) and episodes >= 2, where,
           f"episodes={episodes!r} is not valid: expected an integer >= 2 (flowrl-eval's episodes=)")
    eval_seed = raw.get("eval_seed", defaults.eval_seed)
    _check(eval_seed is None or _is_int(eval_seed), where,
           f"eval_seed={eval_seed!r} is not valid: expected flowrl-eval's seed= as an integer, or null for any")

    comparisons = _family(raw, "comparisons", where, required=True)
    indicative = _family(raw, "indicative", where, required=False)
    ids = [c.id for c in (*comparisons, *indicative)]
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    _check(not repeated, where, f"comparison id {', '.join(map(repr, repeated))} is used twice; give each "
                                f"comparison its own id")

    claims_raw = raw.get("claims") or {}
    _check(isinstance(claims_raw, dict), f"{where}: claims", "expected a mapping of claim id to its text")
    claims = {}
    for key, value in claims_raw.items():
        claim = _claim_id(key)
        _check(claim is not None and _is_text(value), f"{where}: claims",
               f"{key!r}: {value!r} is not valid: expected a claim id and its text, e.g. 1: \"flow beats image\"")
        claims[claim] = value
    tested = {c.claim for c in (*comparisons, *indicative)}
    untested = [c for c in claims if c not in tested]
    if untested:
        raise PlanError(f"{where}: claims: claim {', '.join(untested)} has no comparison; add one that names it "
                        f"(claim: {untested[0]}) or remove its text")

    return Plan(setting=setting, seeds=tuple(seeds), comparisons=comparisons, indicative=indicative, claims=claims,
                alpha=float(alpha), metric=metric, secondary=secondary, last_fraction=float(last_fraction),
                min_seeds=min_seeds, episodes=episodes, eval_seed=eval_seed)


def load_plan(path: str | Path) -> Plan:
    """Reads and checks the plan file at ``path``.

    Raises:
        UserFileNotFoundError: there is no such file.
        PlanError: it is not YAML, or :func:`parse_plan` refuses it.
    """
    path = Path(path)
    if not path.is_file():
        raise UserFileNotFoundError(f"plan file {path} does not exist; pass plan=<the pre-registered plan YAML>")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise PlanError(f"plan {path} is not valid YAML ({' '.join(str(err).split())}); fix the file") from None
    return parse_plan(raw, f"plan {path}")
