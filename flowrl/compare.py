"""``flowrl-compare``: the pre-registered statistical comparison of input representations over a sweep's seeds.

Reads the plan (``flowrl.analysis.plan``: the setting every run must match, the seeds allowed, the confirmatory and
indicative comparisons and the claims they decide) and every run under ``sweep_dir``. A run counts when it is
complete (its logs reach ``total_frames`` and its ``eval.json`` from ``flowrl-eval`` is of the final checkpoint);
the others are listed, not used. Each comparison is Welch's two-sided t-test of input ``a``'s per-seed values
against ``margin`` times input ``b``'s, Holm-corrected over its family, with the means ± standard errors, the
difference with its 95% confidence interval, the ratio of means and Hedges' g. The verdicts (``supported``,
``contradicted``, ``undecided``, or ``indicative`` with fewer than ``min_seeds`` seeds) use the primary metric only
(``flowrl.analysis.comparisons``). Writes ``compare.md`` and ``compare.json`` (every number, and the per-seed values
it came from) to ``out`` (default ``<sweep_dir>/compare``) and prints the Markdown.

Example (the plan's format: ``flowrl/analysis/plan.py``)::

    # plan.yaml
    setting: {env.name: chaser2d, env.kwargs.target_velocity: 0.5, env.frame_gap: 1, total_frames: 2048000}
    seeds: [10, 11, 12, 13, 14]
    comparisons:
      - {id: "flow_gt > image", claim: 1, a: flow_gt, b: image}
    claims:
      1: "the flow agent beats the image agent"

    for run in multirun/decisive/*/; do flowrl-eval run_dir=$run; done
    flowrl-compare sweep_dir=multirun/decisive plan=plan.yaml      # writes multirun/decisive/compare/compare.{md,json}
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from omegaconf import DictConfig

from flowrl.analysis.comparisons import CONFIRMATORY, INDICATIVE, claim_verdicts, compare_family
from flowrl.analysis.plan import load_plan
from flowrl.analysis.report import build_result, format_markdown
from flowrl.analysis.values import read_sweep
from flowrl.config_check import check_config, optional, text
from flowrl.errors import report_user_errors


def compare_sweep(sweep_dir: str | os.PathLike, plan_file: str | os.PathLike) -> dict:
    """The plan's analysis of the runs under ``sweep_dir``, as the dict that ``compare.json`` holds.

    Raises:
        FlowrlUserError: a missing or invalid plan or sweep directory, or a run the plan does not admit.
    """
    sweep_dir, plan_file = Path(sweep_dir), Path(plan_file)
    plan = load_plan(plan_file)
    runs, incomplete = read_sweep(sweep_dir, plan)

    def families(metric: str, decide: bool) -> dict:
        return {CONFIRMATORY: compare_family(plan.comparisons, runs, plan, metric, CONFIRMATORY, decide),
                INDICATIVE: compare_family(plan.indicative, runs, plan, metric, INDICATIVE, decide)}

    primary = families(plan.metric, decide=True)
    secondary = None if plan.secondary is None else families(plan.secondary, decide=False)
    claims = claim_verdicts(plan, [*primary[CONFIRMATORY], *primary[INDICATIVE]])
    return build_result(sweep_dir, plan_file, plan, runs, incomplete, primary, secondary, claims)


def write_outputs(result: dict, out: Path) -> tuple[str, list[Path]]:
    """Writes ``compare.md`` and ``compare.json`` into ``out`` (each beside, then renamed); returns the Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    markdown = format_markdown(result)
    paths = []
    for name, content in (("compare.json", json.dumps(result, indent=2, allow_nan=False)), ("compare.md", markdown)):
        path = out / name
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(content + "\n")
        os.replace(tmp, path)
        paths.append(path)
    return markdown, paths


def main() -> None:
    import hydra

    from flowrl.config import refuse_unknown_choices, require_config_dir

    refuse_unknown_choices("flowrl-compare")

    @hydra.main(config_path=str(require_config_dir()), config_name="compare", version_base="1.3")
    @report_user_errors("flowrl-compare")
    def run(cfg: DictConfig) -> None:
        check_config(cfg, {"sweep_dir": text("multirun/decisive"), "plan": text("plan.yaml"),
                           "out": optional(text("compare"))})
        result = compare_sweep(cfg.sweep_dir, cfg.plan)
        markdown, paths = write_outputs(result, Path(cfg.out) if cfg.out is not None else
                                        Path(cfg.sweep_dir) / "compare")
        print(markdown)
        for path in paths:
            print(f"wrote {path}")

    run()


if __name__ == "__main__":
    main()
