"""flowrl-compare end to end on a fake sweep with known values, and its one-line errors.

The fake runs are what flowrl-train and flowrl-eval leave: ``.hydra/config.yaml``, the training score and loss CSVs
and ``eval.json``. Every expected number is computed here from the values written, with the textbook formulas.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf
from scipy import stats

from flowrl import compare
from flowrl.analysis.plan import parse_plan
from flowrl.analysis.values import IncompleteRun, read_sweep

ROOT = Path(__file__).resolve().parent.parent
TOTAL = 20480
SETTING = {"env.name": "chaser2d", "env.kwargs.target_velocity": 0.5, "env.frame_gap": 1, "total_frames": TOTAL}
SCORE_STEPS = np.arange(2048, TOTAL + 1, 2048)  # 10 rows; with last_fraction 0.2 the last two (> 16384) count
PLAN = {
    "setting": SETTING, "seeds": [10, 11, 12, 13, 14], "alpha": 0.05, "metric": "eval_score",
    "secondary": "train_score_last", "last_fraction": 0.2, "min_seeds": 3, "episodes": 4,
    "eval_seed": 2000003,
    "comparisons": [{"id": "flow_gt > image", "claim": 1, "a": "flow_gt", "b": "image"},
                    {"id": "diff ~ flow_gt", "claim": 3, "a": "diff", "b": "flow_gt", "margin": 0.8}],
    "indicative": [{"id": "flow_gt >= flow", "claim": 5, "a": "flow_gt", "b": "flow"}],
    "claims": {1: "the flow agent beats image", 3: "the difference agent is close to flow"},
}


def eval_scores(inp: str, seed: int) -> list[float]:
    """Four episode scores of a run: flow_gt high, image low, the others in between; each seed its own."""
    level = {"flow_gt": 30.0, "image": 10.0, "diff": 25.0, "stack": 12.0}[inp]
    return [level + seed % 10 * 1.5 + k for k in (0.0, 2.0, -1.0, 3.5)]


def train_scores(inp: str, seed: int) -> np.ndarray:
    return np.linspace(0, 20, SCORE_STEPS.size) + len(inp) + 0.25 * seed


def write_run(root: Path, inp: str, seed: int, frames: int = TOTAL, eval_frames: int | None = TOTAL,
              episodes: int = 4, eval_seed: int = 2000003, **config_changes) -> Path:
    run = root / f"{inp}-s{seed}"
    config = {"env": {"name": "chaser2d", "frame_gap": 1, "kwargs": {"target_velocity": 0.5}},
              "input": {"name": inp}, "model": {"perception": "nature"}, "seed": seed, "total_frames": TOTAL,
              "run_name": "${env.name}-${input.name}-s${seed}"}
    config = OmegaConf.merge(config, OmegaConf.from_dotlist([f"{k}={v}" for k, v in config_changes.items()]))
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(config, run / ".hydra" / "config.yaml")
    scalars = run / "logs" / "scalars"
    (scalars / "train").mkdir(parents=True)
    (scalars / "loss").mkdir()
    kept = SCORE_STEPS <= frames
    (scalars / "train" / "score.csv").write_text(
        "".join(f"{s},{v}\n" for s, v in zip(SCORE_STEPS[kept], train_scores(inp, seed)[kept])))
    (scalars / "loss" / "loss_objective.csv").write_text(
        "".join(f"{s},0.1\n" for s in range(1024, frames + 1, 1024)))
    if eval_frames is not None:
        score = eval_scores(inp, seed)[:episodes]
        summary = {"run_dir": str(run), "task": "chaser2d", "input": inp, "frames": eval_frames,
                   "episodes": episodes, "seed": eval_seed,
                   "policies": {"agent": {"score": score, "return": [10 * s for s in score]},
                                "uniform": {"score": [0.0] * episodes, "return": [0.0] * episodes}}}
        (run / "eval.json").write_text(json.dumps(summary))
    return run


@pytest.fixture
def sweep(tmp_path):
    """flow_gt and image: seeds 10-12 complete; diff: 10, 11 complete, 12 without eval.json, 13 cut short; stack: 10
    (in no comparison); flow: no runs."""
    root = tmp_path / "sweep"
    for inp, seed in [("flow_gt", 10), ("flow_gt", 11), ("flow_gt", 12), ("image", 10), ("image", 11),
                      ("image", 12), ("diff", 10), ("diff", 11), ("stack", 10)]:
        write_run(root, inp, seed)
    write_run(root, "diff", 12, eval_frames=None)
    write_run(root, "diff", 13, frames=10240, eval_frames=10240)
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump(PLAN))
    return root, plan


def eval_means(inp, seeds):
    return [float(np.mean(eval_scores(inp, s))) for s in seeds]


def test_compare_end_to_end_matches_the_hand_computed_values(sweep, tmp_path):
    root, plan = sweep
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "flowrl.compare", f"sweep_dir={root}", f"plan={plan}", f"out={out}"],
                          capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    result = json.loads((out / "compare.json").read_text(),
                        parse_constant=lambda name: pytest.fail(f"{name} in compare.json"))
    markdown = (out / "compare.md").read_text()
    assert markdown.strip() in done.stdout and f"wrote {out / 'compare.json'}" in done.stdout

    runs = {r["run_dir"]: r for r in result["runs"]}
    assert sorted(runs) == sorted(["flow_gt-s10", "flow_gt-s11", "flow_gt-s12", "image-s10", "image-s11",
                                   "image-s12", "diff-s10", "diff-s11", "stack-s10"])
    assert runs["image-s11"]["eval_score"] == pytest.approx(np.mean([11.5, 13.5, 10.5, 15.0]))
    assert runs["image-s11"]["train_score_last"] == pytest.approx(np.mean(train_scores("image", 11)[-2:]))
    assert runs["image-s11"]["frames"] == TOTAL
    incomplete = {r["run_dir"]: r for r in result["incomplete_runs"]}
    assert incomplete["diff-s12"]["eval_frames"] is None and "no eval.json" in incomplete["diff-s12"]["reason"]
    assert incomplete["diff-s13"]["frames_logged"] == 10240 and incomplete["diff-s13"]["eval_frames"] == 10240
    assert "logs reach 10,240 of 20,480 frames" in incomplete["diff-s13"]["reason"]

    a, b = eval_means("flow_gt", [10, 11, 12]), eval_means("image", [10, 11, 12])
    va, vb = np.var(a, ddof=1) / 3, np.var(b, ddof=1) / 3
    t = (np.mean(a) - np.mean(b)) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / 2 + vb ** 2 / 2)
    main, margin = result["primary"]["confirmatory"]
    assert main["id"] == "flow_gt > image" and main["values_a"] == pytest.approx(a) and main["seeds_b"] == [10, 11, 12]
    assert (main["t"], main["df"]) == pytest.approx((t, df))
    assert main["p"] == pytest.approx(2 * stats.t.sf(abs(t), df))
    assert main["p_holm"] == pytest.approx(min(1.0, 2 * main["p"]))  # the other one, short of seeds, counts as p = 1
    assert main["se_a"] == pytest.approx(math.sqrt(va)) and main["ratio"] == pytest.approx(np.mean(a) / np.mean(b))
    assert main["verdict"] == "supported"
    assert margin["n_a"] == 2 and margin["verdict"] == "indicative" and margin["p_holm"] is None
    d = eval_means("diff", [10, 11])
    assert margin["diff"] == pytest.approx(np.mean(d) - 0.8 * np.mean(a))
    assert margin["p"] == pytest.approx(stats.ttest_ind(d, [0.8 * x for x in a], equal_var=False).pvalue)
    (missing,) = result["primary"]["indicative"]
    assert missing["n_b"] == 0 and missing["verdict"] == "indicative" and "no completed runs of flow" in missing["note"]

    secondary = result["secondary"]["confirmatory"][0]
    late = [float(np.mean(train_scores("flow_gt", s)[-2:])) for s in (10, 11, 12)]
    assert secondary["values_a"] == pytest.approx(late) and secondary["verdict"] is None
    assert [(c["claim"], c["verdict"]) for c in result["claims"]] == \
        [("1", "supported"), ("3", "indicative"), ("5", "indicative")]
    conditions = {c["input"]: c for c in result["conditions"]}
    assert conditions["flow"]["status"] == "missing: no runs"
    assert conditions["diff"]["incomplete_seeds"] == [12, 13] and conditions["diff"]["missing_seeds"] == [14]
    assert conditions["stack"]["in_plan"] is False
    assert result["plan"]["comparisons"][1]["margin"] == 0.8

    assert "| 1 | the flow agent beats image | **supported** |" in markdown
    assert f"{main['t']:.3f}" in markdown and "stack (in no comparison)" in markdown
    assert "## Incomplete runs (left out)" in markdown and "`diff-s12`" in markdown
    # flow_gt, image and diff x 5 seeds planned; 3 + 3 + 2 complete (stack is in no confirmatory comparison)
    assert result["confirmatory_runs"] == {"inputs": ["flow_gt", "image", "diff"], "planned": 15, "completed": 8}
    assert "Confirmatory runs completed: 8 of 15 planned" in markdown and "**7 are missing or incomplete**" in markdown


def test_out_defaults_to_the_sweep_s_compare_folder(sweep, command):
    root, plan = sweep
    code, err = command(compare.main, f"sweep_dir={root}", f"plan={plan}")
    assert code == 0, err
    assert json.loads((root / "compare" / "compare.json").read_text())["claims"][0]["verdict"] == "supported"
    assert (root / "compare" / "compare.md").is_file()


def test_constant_values_are_reported_as_undefined_not_as_p_zero(tmp_path):
    """Identical eval scores on every seed (both sides): no t, no p, verdict undecided, valid JSON."""
    root = tmp_path / "sweep"
    for inp in ("flow_gt", "image"):
        for seed in (10, 11, 12):
            run = write_run(root, inp, seed)
            summary = json.loads((run / "eval.json").read_text())
            summary["policies"]["agent"]["score"] = [20.0 if inp == "flow_gt" else 5.0] * 4
            (run / "eval.json").write_text(json.dumps(summary))
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({**PLAN, "indicative": [], "claims": {},
                                    "comparisons": PLAN["comparisons"][:1]}))
    result = compare.compare_sweep(root, plan)
    (row,) = result["primary"]["confirmatory"]
    assert (row["t"], row["p"], row["p_holm"], row["verdict"]) == (None, None, None, "undecided")
    assert row["diff"] == 15.0 and "t undefined" in row["note"]
    _, paths = compare.write_outputs(result, tmp_path / "out")
    assert "undecided" in paths[1].read_text()


def test_the_score_curve_alone_may_miss_the_last_update(tmp_path):
    """A run whose last rollout ended no episode is complete when its loss curve (one row per update) reaches the
    end."""
    root = tmp_path / "sweep"
    run = write_run(root, "image", 10)
    score = run / "logs" / "scalars" / "train" / "score.csv"
    score.write_text("".join(score.read_text().splitlines(keepends=True)[:-1]))  # no row at 20480
    complete, incomplete = read_sweep(root, parse_plan(PLAN))
    assert [r.run_dir for r in complete] == ["image-s10"] and incomplete == []
    assert complete[0].train_score_last == pytest.approx(train_scores("image", 10)[-2])  # 18432 only


def test_an_eval_of_an_earlier_checkpoint_is_incomplete(tmp_path):
    root = tmp_path / "sweep"
    write_run(root, "image", 10, eval_frames=18432)
    complete, incomplete = read_sweep(root, parse_plan(PLAN))
    assert complete == [] and incomplete == [
        IncompleteRun("image-s10", "image", 10, TOTAL, 18432,
                      "eval.json is of the checkpoint at 18,432 frames, not 20,480")]


def bad_plan(tmp_path, **changes) -> Path:
    path = tmp_path / "bad_plan.yaml"
    path.write_text(yaml.safe_dump({**PLAN, **changes}))
    return path


@pytest.mark.parametrize("make, expected", [
    (lambda root, tmp: write_run(root, "image", 13, **{"env.kwargs.target_velocity": 0.25}),
     "run image-s13: env.kwargs.target_velocity=0.25, but the plan's setting requires "
     "env.kwargs.target_velocity=0.5; move the run out of sweep_dir or fix the plan's setting"),
    (lambda root, tmp: write_run(root, "image", 0),
     "run image-s0: seed=0 is not one of the plan's seeds [10, 11, 12, 13, 14] (pilot seeds must never enter the "
     "test); move the run out of sweep_dir"),
    (lambda root, tmp: write_run(root / "again", "image", 10),
     "runs again/image-s10 and image-s10 are both input=image seed=10"),
    (lambda root, tmp: write_run(root, "image", 13, episodes=3),
     "run image-s13: eval.json holds 3 agent episodes (episodes=3), the plan requires 4; rerun flowrl-eval"),
    (lambda root, tmp: write_run(root, "image", 13, eval_seed=7),
     "run image-s13: eval.json was made with seed=7, the plan requires eval_seed=2000003; rerun flowrl-eval "
     "run_dir=<the run> seed=2000003"),
    (lambda root, tmp: (write_run(root, "image", 13) / "logs/scalars/train/score.csv").open("a").write("20481,nan\n"),
     "run image-s13: train/score.csv has the non-finite score nan at step 20481; the run's log is broken"),
])
def test_a_run_the_plan_does_not_admit_is_one_line_naming_it(sweep, command, make, expected):
    root, plan = sweep
    make(root, None)
    code, err = command(compare.main, f"sweep_dir={root}", f"plan={plan}")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"flowrl-compare: error: {expected}"), err
    assert not (root / "compare").exists()


@pytest.mark.parametrize("changes, expected", [
    ({"seed": [10]}, "unknown key seed; a plan has the keys"),
    ({"comparisons": [{"id": "x", "claim": 1, "a": "flow_gt"}]}, "comparisons[0] (x): missing b"),
    ({"comparisons": [{"id": "x", "claim": 1, "a": "flow_gt", "b": "image", "margin": 0}]},
     "comparisons[0] (x): margin=0 is not valid: expected a number > 0"),
])
def test_a_bad_plan_is_one_line_naming_the_key(sweep, command, tmp_path, changes, expected):
    root, _ = sweep
    path = bad_plan(tmp_path, **changes)
    code, err = command(compare.main, f"sweep_dir={root}", f"plan={path}")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"flowrl-compare: error: plan {path}: {expected}"), err


def test_a_missing_sweep_dir_or_argument_is_one_line(sweep, command, tmp_path):
    _, plan = sweep
    code, err = command(compare.main, f"sweep_dir={tmp_path / 'none'}", f"plan={plan}")
    assert code == 2 and err.strip() == (f"flowrl-compare: error: sweep_dir {tmp_path / 'none'} is not a directory; "
                                         f"pass the flowrl-train multirun directory of the final runs")
    code, err = command(compare.main, f"plan={plan}")
    assert code == 2 and err.strip() == ("flowrl-compare: error: sweep_dir is required; pass sweep_dir=<a non-empty "
                                         "string>, e.g. sweep_dir=multirun/decisive")
    empty = tmp_path / "empty"
    empty.mkdir()
    code, err = command(compare.main, f"sweep_dir={empty}", f"plan={plan}")
    assert code == 2 and f"flowrl-compare: error: no runs under {empty}" in err and len(err.strip().splitlines()) == 1
