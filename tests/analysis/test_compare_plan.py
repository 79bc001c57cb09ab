"""flowrl-compare's plan file: defaults, flattening, and a one-line error naming the key for every bad entry."""

import copy

import pytest

from flowrl.analysis.plan import Comparison, PlanError, load_plan, parse_plan
from flowrl.errors import UserFileNotFoundError

PLAN = {
    "setting": {"env.name": "chaser2d", "env": {"kwargs": {"target_velocity": 0.5}}, "total_frames": 2048000},
    "seeds": [10, 11, 12],
    "comparisons": [{"id": "flow_gt > image", "claim": 1, "a": "flow_gt", "b": "image"},
                    {"id": "diff ~ flow_gt", "claim": 3, "a": "diff", "b": "flow_gt", "margin": 0.8}],
    "indicative": [{"id": "flow_gt >= flow", "claim": 5, "a": "flow_gt", "b": "flow"}],
    "claims": {1: "the flow agent beats image"},
}


def with_changes(**changes):
    raw = copy.deepcopy(PLAN)
    for key, value in changes.items():
        if value is None:
            raw.pop(key)
        else:
            raw[key] = value
    return raw


def test_a_plan_parses_with_its_defaults():
    plan = parse_plan(PLAN)
    assert plan.setting == {"env.name": "chaser2d", "env.kwargs.target_velocity": 0.5, "total_frames": 2048000}
    assert plan.comparisons[1] == Comparison("diff ~ flow_gt", "3", "diff", "flow_gt", 0.8)
    assert plan.comparisons[0].margin == 1.0 and plan.indicative[0].claim == "5"
    assert (plan.alpha, plan.metric, plan.secondary, plan.last_fraction, plan.min_seeds, plan.episodes) == \
        (0.05, "eval_score", "train_score_last", 0.1, 3, 32)
    assert plan.eval_seed is None and parse_plan({**PLAN, "eval_seed": 2000003}).eval_seed == 2000003
    assert plan.claims == {"1": "the flow agent beats image"}
    assert plan.inputs() == ["flow_gt", "image", "diff", "flow"]


def comparison(**changes):
    entry = {"id": "x", "claim": 1, "a": "flow_gt", "b": "image", **changes}
    return [{k: v for k, v in entry.items() if v is not None}]


@pytest.mark.parametrize("raw, message", [
    (with_changes(alhpa=0.05), "unknown key alhpa; a plan has the keys"),
    (with_changes(seeds=None), "missing seeds"),
    (with_changes(comparisons=comparison(b=None)), "comparisons[0] (x): missing b"),
    (with_changes(comparisons=comparison(a=None, b=None)), "missing a, b"),
    (with_changes(comparisons=comparison(margin=0)),
     "comparisons[0] (x): margin=0 is not valid: expected a number > 0"),
    (with_changes(comparisons=comparison(margin=-0.5)), "margin=-0.5 is not valid"),
    (with_changes(comparisons=comparison(margin=True)), "margin=True is not valid"),
    (with_changes(comparisons=comparison(marign=0.8)), "comparisons[0] (x): unknown key marign"),
    (with_changes(comparisons=comparison(b="flow_gt")), "a and b are both 'flow_gt'"),
    (with_changes(comparisons=[]), "comparisons: expected a non-empty list"),
    (with_changes(indicative=comparison(id="flow_gt > image")), "comparison id 'flow_gt > image' is used twice"),
    (with_changes(seeds=[10, 10]), "seeds=[10, 10] is not valid: expected a non-empty list of distinct integers"),
    (with_changes(seeds=["10"]), "seeds=['10'] is not valid"),
    (with_changes(alpha=1.5), "alpha=1.5 is not valid: expected a number in (0, 1)"),
    (with_changes(metric="eval/score"), "metric='eval/score' is not valid: expected one of"),
    (with_changes(secondary="eval_score"), "secondary='eval_score' is the primary metric too"),
    (with_changes(min_seeds=1), "min_seeds=1 is not valid: expected an integer >= 2"),
    (with_changes(eval_seed="2000003"), "eval_seed='2000003' is not valid: expected flowrl-eval's seed= as an integer"),
    (with_changes(last_fraction=0), "last_fraction=0 is not valid"),
    (with_changes(setting={"env.name": "chaser2d"}), "the setting must fix total_frames"),
    (with_changes(claims={1: "x", 2: "a claim nothing tests"}), "claim 2 has no comparison"),
    ([1, 2], "expected a mapping"),
])
def test_a_bad_plan_is_one_line_naming_the_key(raw, message):
    with pytest.raises(PlanError) as error:
        parse_plan(raw, "plan p.yaml")
    text = str(error.value)
    assert message in text and text.startswith("plan p.yaml") and "\n" not in text, text


def test_load_plan_reports_a_missing_or_broken_file(tmp_path):
    with pytest.raises(UserFileNotFoundError, match="plan file .* does not exist; pass plan="):
        load_plan(tmp_path / "none.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("seeds: [10, 11\nsetting: {")
    with pytest.raises(PlanError, match="is not valid YAML") as error:
        load_plan(broken)
    assert "\n" not in str(error.value)
