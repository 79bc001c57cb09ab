"""The plan's comparison families tested on the runs' values, and the pre-registered verdict rules.

Each comparison (a, b, margin m) is Welch's two-sided t-test of the seeds of ``a`` against ``m`` times the seeds of
``b`` (:mod:`flowrl.analysis.stats`). Every comparison of a family enters its Holm correction, so the family is as
large as the plan made it whatever the runs turn out to be: a comparison with fewer than ``min_seeds`` completed
seeds on a side, or whose t is undefined (both samples constant), counts as p = 1 there. The verdict of a
confirmatory comparison is

* ``supported``: ``p_holm < alpha`` and ``mean(a) > m * mean(b)``;
* ``contradicted``: ``p_holm < alpha`` and ``mean(a) < m * mean(b)``;
* ``undecided``: otherwise (t undefined included);
* ``indicative``: fewer than ``min_seeds`` seeds on a side (only its uncorrected p is shown, no corrected one).

The plan's indicative family is corrected on its own and always labelled ``indicative``; the secondary metric gets
the same tests and no verdict at all. A claim is ``contradicted`` if any of its confirmatory comparisons is,
``supported`` if all are supported, ``indicative`` if none has a verdict, else ``undecided``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from flowrl.analysis.plan import Comparison, Plan
from flowrl.analysis.stats import WelchTest, hedges_g, holm, ratio, summarize, welch_test
from flowrl.analysis.values import RunValues

CONFIRMATORY, INDICATIVE = "confirmatory", "indicative"
SUPPORTED, CONTRADICTED, UNDECIDED = "supported", "contradicted", "undecided"


@dataclass(frozen=True)
class ComparisonResult:
    """One comparison on one metric: its samples, each statistic (None where undefined) and its verdict.

    ``verdict`` is None for the secondary metric, which never decides anything.
    """

    id: str
    claim: str
    a: str
    b: str
    margin: float
    family: str
    metric: str
    seeds_a: list[int]
    values_a: list[float]
    seeds_b: list[int]
    values_b: list[float]
    n_a: int
    mean_a: float | None
    se_a: float | None
    n_b: int
    mean_b: float | None
    se_b: float | None
    diff: float | None
    """``mean(a) - margin * mean(b)``."""
    ci_low: float | None
    ci_high: float | None
    ratio: float | None
    """``mean(a) / mean(b)``."""
    hedges_g: float | None
    """Of ``a`` vs ``b`` (unscaled by the margin)."""
    t: float | None
    df: float | None
    p: float | None
    """Two-sided, uncorrected."""
    p_holm: float | None
    enough_seeds: bool
    """At least ``min_seeds`` completed seeds on both sides (else it counts as p = 1 in its family's correction)."""
    verdict: str | None
    note: str


def sample(runs: Iterable[RunValues], input_name: str, metric: str) -> tuple[list[int], list[float]]:
    """Seeds and values of ``metric`` of the completed runs of ``input_name``, by seed (runs without a value left
    out)."""
    pairs = sorted((r.seed, r.value(metric)) for r in runs if r.input == input_name and r.value(metric) is not None)
    return [s for s, _ in pairs], [v for _, v in pairs]


def _note(comparison: Comparison, n_a: int, n_b: int, min_seeds: int, test: WelchTest | None, family: str) -> str:
    """Why a comparison has no verdict or no statistic, in words (empty when it has both)."""
    empty = [name for name, n in ((comparison.a, n_a), (comparison.b, n_b)) if n == 0]
    notes = [f"no completed runs of {' and '.join(empty)}"] if empty else []
    if n_a < min_seeds or n_b < min_seeds:
        notes.append(f"fewer than min_seeds={min_seeds} seeds a side (n_a={n_a}, n_b={n_b}): no verdict, counted in "
                     f"the Holm family as p = 1, " + ("p uncorrected" if test is not None
                                                      else "no test below 2 seeds a side"))
    elif not test.defined:
        notes.append("t undefined: both samples are constant; counted in the Holm family as p = 1")
    if family == INDICATIVE:
        notes.append("indicative family: its own Holm correction, never a verdict")
    return "; ".join(notes)


def _verdict(enough_seeds: bool, p_holm: float | None, diff: float | None, alpha: float) -> str:
    if not enough_seeds:
        return INDICATIVE
    if p_holm is None or p_holm >= alpha:
        return UNDECIDED
    return SUPPORTED if diff > 0 else CONTRADICTED if diff < 0 else UNDECIDED


def compare_family(comparisons: Sequence[Comparison], runs: Sequence[RunValues], plan: Plan, metric: str,
                   family: str, decide: bool) -> list[ComparisonResult]:
    """Tests each comparison of one family on ``metric``, Holm-corrects the family, and applies the verdict rules.

    Args:
        family: ``confirmatory`` (verdicts) or ``indicative`` (always labelled indicative).
        decide: False for the secondary metric: no verdicts at all.
    """
    rows = []
    for comparison in comparisons:
        seeds_a, values_a = sample(runs, comparison.a, metric)
        seeds_b, values_b = sample(runs, comparison.b, metric)
        sa, sb = summarize(values_a), summarize(values_b)
        test = welch_test(values_a, values_b, comparison.margin)

        def of(name: str) -> float | None:  # a statistic of the test, None where there is no test (n < 2)
            return None if test is None else getattr(test, name)

        enough_seeds = sa.n >= plan.min_seeds and sb.n >= plan.min_seeds
        diff = test.diff if test is not None else (
            None if sa.mean is None or sb.mean is None else sa.mean - comparison.margin * sb.mean)
        rows.append(dict(
            id=comparison.id, claim=comparison.claim, a=comparison.a, b=comparison.b, margin=comparison.margin,
            family=family, metric=metric, seeds_a=seeds_a, values_a=values_a, seeds_b=seeds_b, values_b=values_b,
            n_a=sa.n, mean_a=sa.mean, se_a=sa.se, n_b=sb.n, mean_b=sb.mean, se_b=sb.se, diff=diff,
            ci_low=of("ci_low"), ci_high=of("ci_high"), ratio=ratio(sa.mean, sb.mean),
            hedges_g=hedges_g(values_a, values_b), t=of("t"), df=of("df"), p=of("p"),
            enough_seeds=enough_seeds,
            note=_note(comparison, sa.n, sb.n, plan.min_seeds, test, family)))
    # The whole family, a comparison short of seeds or without a defined t as p = 1: the correction the plan fixed
    adjusted = holm([row["p"] if row["enough_seeds"] and row["p"] is not None else 1.0 for row in rows])
    for row, p_holm in zip(rows, adjusted):
        row["p_holm"] = p_holm if row["enough_seeds"] and row["p"] is not None else None
    results = []
    for row in rows:
        row.setdefault("p_holm", None)
        if not decide:
            row["verdict"] = None
        elif family == INDICATIVE:
            row["verdict"] = INDICATIVE
        else:
            row["verdict"] = _verdict(row["enough_seeds"], row["p_holm"], row["diff"], plan.alpha)
        results.append(ComparisonResult(**row))
    return results


@dataclass(frozen=True)
class ClaimResult:
    """A claim's verdict over its confirmatory comparisons; ``comparisons`` are the ids of all that name it."""

    claim: str
    text: str
    verdict: str
    comparisons: list[str]


def claim_verdicts(plan: Plan, results: Sequence[ComparisonResult]) -> list[ClaimResult]:
    """Each claim of the plan (in the order comparisons first name it) with its verdict from the primary ``results``
    (both families)."""
    claims = dict.fromkeys(c.claim for c in (*plan.comparisons, *plan.indicative))
    out = []
    for claim in claims:
        own = [r for r in results if r.claim == claim]
        verdicts = [r.verdict for r in own if r.family == CONFIRMATORY]
        if not any(v != INDICATIVE for v in verdicts):
            verdict = INDICATIVE
        elif CONTRADICTED in verdicts:
            verdict = CONTRADICTED
        elif all(v == SUPPORTED for v in verdicts):
            verdict = SUPPORTED
        else:
            verdict = UNDECIDED
        out.append(ClaimResult(claim, plan.claims.get(claim, ""), verdict, [r.id for r in own]))
    return out
