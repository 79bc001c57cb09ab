"""The result of ``flowrl-compare`` as plain data (``compare.json``) and as Markdown (``compare.md``).

The Markdown is rendered from the same dict that is written as JSON, so every number it shows is in the JSON at full
precision, next to the per-seed values it was computed from.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from importlib.metadata import version
from pathlib import Path
from typing import Any, Sequence

from flowrl.analysis.comparisons import ClaimResult, ComparisonResult
from flowrl.analysis.plan import METRICS, Plan
from flowrl.analysis.stats import CI_LEVEL
from flowrl.analysis.values import IncompleteRun, RunValues

EMPTY = "—"


def conditions(plan: Plan, runs: Sequence[RunValues], incomplete: Sequence[IncompleteRun]) -> list[dict]:
    """Per input that a comparison names, then per other input in the sweep: its completed, incomplete and missing
    seeds."""
    names = [*plan.inputs(), *sorted({r.input for r in (*runs, *incomplete)} - set(plan.inputs()))]
    out = []
    for name in names:
        done = sorted(r.seed for r in runs if r.input == name)
        unfinished = sorted(r.seed for r in incomplete if r.input == name)
        missing = [s for s in plan.seeds if s not in done and s not in unfinished]
        if not done:
            status = "missing: no runs" if not unfinished else "missing: no completed runs"
        else:
            status = "complete" if len(done) == len(plan.seeds) else f"{len(done)} of {len(plan.seeds)} seeds"
        out.append({"input": name, "in_plan": name in plan.inputs(), "completed_seeds": done,
                    "incomplete_seeds": unfinished, "missing_seeds": missing, "status": status})
    return out


def confirmatory_runs(plan: Plan, runs: Sequence[RunValues]) -> dict:
    """How many of the planned confirmatory runs (every seed of every input a confirmatory comparison names) are
    complete: the plan's stopping point is all of them, so the report says up front how far the sweep got."""
    names = plan.inputs(indicative=False)
    done = {(r.input, r.seed) for r in runs if r.input in names and r.seed in plan.seeds}
    return {"inputs": names, "planned": len(names) * len(plan.seeds), "completed": len(done)}


def _finite(value: Any) -> Any:
    """NaN or infinity would make compare.json invalid JSON (and mislead): they must not reach it."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"a non-finite number {value} reached the result; every undefined statistic must be None")
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def build_result(sweep_dir: Path, plan_file: Path, plan: Plan, runs: Sequence[RunValues],
                 incomplete: Sequence[IncompleteRun], primary: dict[str, list[ComparisonResult]],
                 secondary: dict[str, list[ComparisonResult]] | None, claims: Sequence[ClaimResult]) -> dict:
    """Everything ``flowrl-compare`` found, as JSON-ready data (numbers as numbers, undefined ones as None)."""

    def metric_block(metric: str, families: dict[str, list[ComparisonResult]]) -> dict:
        return {"metric": metric, "description": METRICS[metric],
                **{family: [asdict(r) for r in results] for family, results in families.items()}}

    return _finite({
        "sweep_dir": str(sweep_dir), "plan_file": str(plan_file), "plan": plan.to_dict(),
        "software": {name: version(name) for name in ("numpy", "scipy", "statsmodels")},
        "runs": [asdict(r) for r in runs], "incomplete_runs": [asdict(r) for r in incomplete],
        "conditions": conditions(plan, runs, incomplete), "confirmatory_runs": confirmatory_runs(plan, runs),
        "claims": [asdict(c) for c in claims],
        "primary": metric_block(plan.metric, primary),
        "secondary": None if secondary is None else metric_block(plan.secondary, secondary),
    })


def _num(value: float | None, spec: str = ".4g") -> str:
    return EMPTY if value is None else format(value, spec)


def _mean_se(mean: float | None, se: float | None) -> str:
    if mean is None:
        return EMPTY
    return _num(mean) if se is None else f"{_num(mean)} ± {_num(se, '.2g')}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(row) + " |" for row in rows)]


def _comparison_table(results: Sequence[dict], with_verdict: bool) -> list[str]:
    header = ["comparison", "claim", "n a / b", "a: mean ± se", "b: mean ± se", "margin m",
              f"mean(a) − m·mean(b) [{CI_LEVEL:.0%} CI]", "mean(a) / mean(b)", "Hedges' g (a vs b)", "t", "df", "p",
              "p (Holm)"] + (["verdict"] if with_verdict else [])
    rows = []
    for r in results:
        ci = "" if r["ci_low"] is None else f" [{_num(r['ci_low'])}, {_num(r['ci_high'])}]"
        row = [r["id"], r["claim"], f"{r['n_a']} / {r['n_b']}", f"{r['a']}: {_mean_se(r['mean_a'], r['se_a'])}",
               f"{r['b']}: {_mean_se(r['mean_b'], r['se_b'])}", f"{r['margin']:g}", f"{_num(r['diff'])}{ci}",
               _num(r["ratio"], ".3f"), _num(r["hedges_g"], ".3f"), _num(r["t"], ".3f"), _num(r["df"], ".2f"),
               _num(r["p"], ".3g"), _num(r["p_holm"], ".3g")]
        rows.append(row + ([f"**{r['verdict']}**"] if with_verdict else []))
    lines = _table(header, rows)
    notes = [f"- `{r['id']}`: {r['note']}" for r in results if r["note"]]
    return lines + ([""] + notes if notes else [])


def _metric_sections(block: dict, title: str, with_verdict: bool, alpha: float) -> list[str]:
    lines = []
    for family, what in (("confirmatory", "confirmatory family"), ("indicative", "indicative family")):
        results = block[family]
        if not results:
            continue
        short = len(results) - sum(r["enough_seeds"] for r in results)
        lines += [f"## {title}, {what}", "",
                  f"`{block['metric']}`: {block['description']}. Welch's two-sided t-test of a against m·b; "
                  f"Holm's correction over the {len(results)} comparison(s) of this family (alpha = {alpha:g})"
                  + (f", {short} of them short of seeds and counted as p = 1" if short else "") + ".", "",
                  *_comparison_table(results, with_verdict), ""]
    return lines


def format_markdown(result: dict) -> str:
    """``compare.md``: the runs, the conditions, the claims' verdicts, and the comparison tables."""
    plan = result["plan"]
    setting = ", ".join(f"`{k}={v}`" for k, v in plan["setting"].items())
    lines = [f"# flowrl-compare: {result['sweep_dir']}", "",
             f"Plan `{result['plan_file']}`: setting {setting}; seeds {plan['seeds']}; alpha {plan['alpha']:g}; "
             f"at least {plan['min_seeds']} completed seeds a side for a verdict; {plan['episodes']} eval "
             f"episodes per run. Verdicts use the primary metric `{plan['metric']}` only. "
             f"({', '.join(f'{k} {v}' for k, v in result['software'].items())})", ""]
    count = result["confirmatory_runs"]
    shortfall = count["planned"] - count["completed"]
    lines += [f"Confirmatory runs completed: {count['completed']} of {count['planned']} planned "
              f"({', '.join(count['inputs'])} x {len(plan['seeds'])} seeds)."
              + (f" **{shortfall} are missing or incomplete**: the verdicts use only the completed runs, and the "
                 f"Conditions table lists the rest." if shortfall else ""), ""]

    lines += ["## Claims", "", *_table(["claim", "text", "verdict", "comparisons"],
                                       [[c["claim"], c["text"] or EMPTY, f"**{c['verdict']}**",
                                         ", ".join(f"`{i}`" for i in c["comparisons"])] for c in result["claims"]]),
              ""]
    lines += _metric_sections(result["primary"], "Primary metric", True, plan["alpha"])
    if result["secondary"] is not None:
        lines += _metric_sections(result["secondary"], "Secondary metric (not used for verdicts)", False,
                                  plan["alpha"])

    lines += ["## Conditions", "", *_table(
        ["input", "status", "completed seeds", "incomplete seeds", "missing seeds"],
        [[c["input"] + ("" if c["in_plan"] else " (in no comparison)"), c["status"],
          ", ".join(map(str, c["completed_seeds"])) or EMPTY, ", ".join(map(str, c["incomplete_seeds"])) or EMPTY,
          ", ".join(map(str, c["missing_seeds"])) or EMPTY] for c in result["conditions"]]), ""]
    last = f"train score, last {plan['last_fraction']:.0%}"
    lines += ["## Completed runs", "", *_table(
        ["run", "input", "seed", "frames", f"eval score (mean of {plan['episodes']} episodes)", last],
        [[f"`{r['run_dir']}`", r["input"], str(r["seed"]), f"{r['frames']:,}", _num(r["eval_score"]),
          _num(r["train_score_last"])] for r in result["runs"]]), ""]
    if result["incomplete_runs"]:
        lines += ["## Incomplete runs (left out)", "", *_table(
            ["run", "input", "seed", "frames logged", "eval.json", "why"],
            [[f"`{r['run_dir']}`", r["input"], str(r["seed"]), f"{r['frames_logged']:,}",
              "missing" if r["eval_frames"] is None else f"frame {r['eval_frames']:,}", r["reason"]]
             for r in result["incomplete_runs"]]), ""]
    return "\n".join(lines)
