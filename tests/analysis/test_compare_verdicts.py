"""flowrl-compare's verdict rules on constructed per-seed values: supported, contradicted, undecided, indicative."""

import numpy as np
import pytest
from scipy import stats

from flowrl.analysis.comparisons import claim_verdicts, compare_family
from flowrl.analysis.plan import parse_plan
from flowrl.analysis.values import RunValues

HIGH = [10.0, 11.0, 12.0, 10.5, 11.5]
LOW = [1.0, 2.0, 1.5, 2.5, 1.0]
SEEDS = [10, 11, 12, 13, 14]


def runs(**samples):
    """Completed runs with the given eval scores per input (seeds 10, 11, ...), the training score 100 above."""
    return [RunValues(f"{name}-s{seed}", name, seed, 1000, value, value + 100)
            for name, values in samples.items() for seed, value in zip(SEEDS, values)]


def plan_of(comparisons, indicative=(), **keys):
    entries = [dict(zip(("id", "claim", "a", "b", "margin"), c)) for c in comparisons]
    extra = [dict(zip(("id", "claim", "a", "b", "margin"), c)) for c in indicative]
    return parse_plan({"setting": {"total_frames": 1000}, "seeds": SEEDS, "comparisons": entries,
                       "indicative": extra, **keys})


def confirmatory(plan, values, metric="eval_score", decide=True):
    return compare_family(plan.comparisons, values, plan, metric, "confirmatory", decide)


@pytest.mark.parametrize("a, b, verdict", [
    (HIGH, LOW, "supported"),
    (LOW, HIGH, "contradicted"),
    ([5.0, 7.0, 6.0, 4.0, 8.0], [6.0, 5.5, 7.5, 4.5, 6.5], "undecided"),  # overlapping seeds
    (HIGH[:2], LOW, "indicative"),                                         # n = 2 < min_seeds
])
def test_verdict_rules_on_constructed_samples(a, b, verdict):
    plan = plan_of([("a vs b", 1, "x", "y")])
    (result,) = confirmatory(plan, runs(x=a, y=b))
    assert result.verdict == verdict
    assert result.p == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)
    assert result.enough_seeds == (verdict != "indicative")
    assert result.p_holm == (None if verdict == "indicative" else pytest.approx(result.p))  # a family of one
    assert (result.n_a, result.n_b, result.seeds_a) == (len(a), len(b), SEEDS[:len(a)])


def test_an_indicative_comparison_shows_its_uncorrected_p_and_why():
    (result,) = confirmatory(plan_of([("a vs b", 1, "x", "y")]), runs(x=HIGH[:2], y=LOW))
    assert result.p < 0.05 and result.verdict == "indicative"
    assert "fewer than min_seeds=3" in result.note and "n_a=2" in result.note


def test_the_margin_moves_the_verdict():
    """mean(a) = 8 and mean(b) = 10: a is 0.8 of b, above half of b, below all of b."""
    a, b = [8.0, 8.2, 7.9, 8.1, 7.8], [10.0, 10.1, 9.9, 10.2, 9.8]
    values = runs(x=a, y=b)
    verdicts = {m: confirmatory(plan_of([("x vs y", 1, "x", "y", m)]), values)[0] for m in (0.5, 0.8, 1.0)}
    assert {m: r.verdict for m, r in verdicts.items()} == {0.5: "supported", 0.8: "undecided", 1.0: "contradicted"}
    assert verdicts[0.8].diff == pytest.approx(np.mean(a) - 0.8 * np.mean(b))
    assert verdicts[0.8].ratio == pytest.approx(np.mean(a) / np.mean(b))
    assert verdicts[0.5].p == pytest.approx(stats.ttest_ind(a, [0.5 * x for x in b], equal_var=False).pvalue)


def test_holm_over_the_family_can_undo_an_uncorrected_p_below_alpha():
    """Uncorrected p 0.033 and 0.042 are both below 0.05; Holm over the two makes both 0.067."""
    base = [10.0, 11.0, 12.0]
    values = runs(x=[v + 2.6 for v in base], y=[v + 2.4 for v in base], image=base)
    plan = plan_of([("x > image", 1, "x", "image"), ("y > image", 2, "y", "image")])
    x, y = confirmatory(plan, values)
    assert 0.025 < x.p < y.p < 0.05
    assert x.p_holm == pytest.approx(2 * x.p) and y.p_holm == pytest.approx(max(2 * x.p, y.p))
    assert x.verdict == y.verdict == "undecided"
    (alone,) = confirmatory(plan_of([("x > image", 1, "x", "image")]), values)
    assert alone.verdict == "supported"  # the same test, in a family of one


def test_constant_samples_stay_undecided_and_count_in_the_family_as_p_one():
    values = runs(x=[5.0, 5.0, 5.0], y=[3.0, 3.0, 3.0], z=HIGH, w=LOW)
    plan = plan_of([("x > y", 1, "x", "y"), ("z > w", 2, "z", "w")])
    constant, clear = confirmatory(plan, values)
    assert constant.verdict == "undecided" and constant.t is None and constant.p is None
    assert constant.p_holm is None and "t undefined" in constant.note and constant.diff == 2.0
    assert clear.p_holm == pytest.approx(min(1.0, 2 * clear.p))  # the family still has two members


def test_a_comparison_short_of_seeds_still_counts_in_the_family_as_p_one():
    """The family keeps the size the plan gave it: two comparisons, one with two seeds a side, correct as [p, 1]."""
    values = runs(x=HIGH, y=LOW, z=HIGH[:2], w=LOW[:2])
    short, full = confirmatory(plan_of([("z > w", 1, "z", "w"), ("x > y", 2, "x", "y")]), values)
    assert short.verdict == "indicative" and short.p is not None and short.p_holm is None
    assert "counted in the Holm family as p = 1" in short.note
    assert full.p_holm == pytest.approx(min(1.0, 2 * full.p))
    (alone,) = confirmatory(plan_of([("x > y", 2, "x", "y")]), values)
    assert alone.p_holm == pytest.approx(full.p)


def test_a_condition_without_runs_is_indicative_and_named():
    (result,) = confirmatory(plan_of([("x > flow", 1, "x", "flow")]), runs(x=HIGH))
    assert (result.n_b, result.mean_b, result.p, result.diff) == (0, None, None, None)
    assert result.verdict == "indicative" and "no completed runs of flow" in result.note


def test_the_indicative_family_is_corrected_on_its_own_and_never_decides():
    plan = plan_of([("z > w", 1, "z", "w")], indicative=[("x > y", 2, "x", "y"), ("w > z", 2, "w", "z")])
    values = runs(x=HIGH, y=LOW, z=HIGH, w=LOW)
    results = compare_family(plan.indicative, values, plan, "eval_score", "indicative", True)
    assert [r.verdict for r in results] == ["indicative", "indicative"]
    assert results[0].p_holm == pytest.approx(min(1.0, 2 * results[0].p))  # Holm over its two members only
    assert confirmatory(plan, values)[0].p_holm == pytest.approx(confirmatory(plan, values)[0].p)


def test_the_secondary_metric_gets_the_tests_but_no_verdict():
    plan = plan_of([("x > y", 1, "x", "y")])
    (result,) = confirmatory(plan, runs(x=HIGH, y=LOW), metric="train_score_last", decide=False)
    assert result.verdict is None and result.mean_a == pytest.approx(np.mean(HIGH) + 100)


def test_claim_verdicts_combine_their_confirmatory_comparisons():
    overlap = ([5.0, 7.0, 6.0, 4.0, 8.0], [6.0, 5.5, 7.5, 4.5, 6.5])
    values = runs(high=HIGH, low=LOW, o1=overlap[0], o2=overlap[1], few=HIGH[:2])
    plan = plan_of([("h>l", "all", "high", "low"), ("h>l 2", "all", "high", "low", 0.5),
                    ("h>l 3", "mixed", "high", "low"), ("o", "mixed", "o1", "o2"),
                    ("h>l 4", "against", "high", "low"), ("l>h", "against", "low", "high"),
                    ("few>l", "unsure", "few", "low"), ("h>l 5", "unsure", "high", "low"),
                    ("few>l 2", "thin", "few", "low")],
                   indicative=[("h>l ind", "exploratory", "high", "low")],
                   claims={"all": "supported by both", "exploratory": "only indicative"})
    results = [*confirmatory(plan, values),
               *compare_family(plan.indicative, values, plan, "eval_score", "indicative", True)]
    verdicts = {c.claim: c.verdict for c in claim_verdicts(plan, results)}
    assert verdicts == {"all": "supported", "mixed": "undecided", "against": "contradicted",
                        "unsure": "undecided", "thin": "indicative", "exploratory": "indicative"}
    texts = {c.claim: c.text for c in claim_verdicts(plan, results)}
    assert texts["all"] == "supported by both" and texts["mixed"] == ""


def test_a_single_seed_on_a_side_is_indicative_without_a_test():
    (result,) = confirmatory(plan_of([("a vs b", 1, "x", "y")]), runs(x=HIGH[:1], y=LOW))
    assert result.verdict == "indicative" and (result.t, result.p, result.se_a, result.hedges_g) == (None,) * 4
    assert result.diff == pytest.approx(HIGH[0] - np.mean(LOW)) and "no test below 2 seeds a side" in result.note
