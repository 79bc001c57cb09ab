"""flowrl-compare's statistics, each against the textbook formula written out here in numpy (not the code's path)."""

import math

import numpy as np
import pytest
from scipy import stats

from flowrl.analysis.stats import hedges_g, holm, ratio, summarize, welch_test

A = [3.1, 4.7, 5.2, 6.0, 4.4]
B = [2.0, 2.5, 4.1]


def welch_by_hand(a, b):
    """t, Welch–Satterthwaite df and the standard error of mean(a) - mean(b), from the sample variances."""
    a, b = np.array(a), np.array(b)
    va = ((a - a.mean()) ** 2).sum() / (len(a) - 1) / len(a)  # the squared standard error of each mean
    vb = ((b - b.mean()) ** 2).sum() / (len(b) - 1) / len(b)
    se = math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    return (a.mean() - b.mean()) / se, df, se


def test_welch_t_df_and_p_match_the_textbook_formula():
    t, df, _ = welch_by_hand(A, B)
    test = welch_test(A, B)
    assert test.t == pytest.approx(t, rel=1e-12) and test.df == pytest.approx(df, rel=1e-12)
    assert test.p == pytest.approx(2 * stats.t.sf(abs(t), df), rel=1e-10)
    assert test.diff == pytest.approx(np.mean(A) - np.mean(B), rel=1e-12)
    # worked once on paper: means 4.68 and 2.8667, sample variances 1.147 and 1.2033, so t = 1.8133 / 0.79405
    assert (round(test.t, 4), round(test.df, 3)) == (2.2837, 4.247)


def test_the_ci_is_the_difference_plus_minus_the_t_quantile_times_its_standard_error():
    t, df, se = welch_by_hand(A, B)
    half = stats.t.ppf(0.975, df) * se
    test = welch_test(A, B)
    diff = np.mean(A) - np.mean(B)
    assert (test.ci_low, test.ci_high) == pytest.approx((diff - half, diff + half), rel=1e-12)
    assert test.se == pytest.approx(se, rel=1e-12)


def test_the_margin_scales_the_values_of_b():
    """a against m * b: the mean difference is mean(a) - m mean(b) and b's variance scales by m²."""
    m = 0.8
    t, df, se = welch_by_hand(A, [m * x for x in B])
    test = welch_test(A, B, margin=m)
    assert test.diff == pytest.approx(np.mean(A) - m * np.mean(B), rel=1e-12)
    assert (test.t, test.df, test.se) == pytest.approx((t, df, se), rel=1e-12)
    var_b = np.var(B, ddof=1)
    assert se == pytest.approx(math.sqrt(np.var(A, ddof=1) / 5 + m ** 2 * var_b / 3), rel=1e-12)
    half = stats.t.ppf(0.975, df) * se
    assert test.ci_low == pytest.approx(test.diff - half, rel=1e-12)


def test_hedges_g_is_the_corrected_standardised_difference():
    a, b = np.array(A), np.array(B)
    pooled = math.sqrt((((a - a.mean()) ** 2).sum() + ((b - b.mean()) ** 2).sum()) / (len(a) + len(b) - 2))
    correction = 1 - 3 / (4 * (len(a) + len(b)) - 9)  # 1 - 3/23
    assert hedges_g(A, B) == pytest.approx(correction * (a.mean() - b.mean()) / pooled, rel=1e-12)
    assert correction == pytest.approx(20 / 23)
    assert hedges_g(B, A) == pytest.approx(-hedges_g(A, B))


@pytest.mark.parametrize("p, adjusted", [
    ([0.01, 0.04, 0.03], [0.03, 0.06, 0.06]),  # 3 * 0.01; 2 * 0.03; max(0.06, 1 * 0.04)
    ([0.001, 0.5], [0.002, 0.5]),
    ([0.6, 0.7], [1.0, 1.0]),                  # capped at 1, and never below an earlier step
    ([0.02], [0.02]),
    ([], []),
])
def test_holm_on_hand_chosen_p_values(p, adjusted):
    assert holm(p) == pytest.approx(adjusted)


def test_summary_standard_error_is_the_sample_std_over_root_n():
    s = summarize(A)
    assert (s.n, s.mean) == (5, pytest.approx(4.68))
    assert s.se == pytest.approx(math.sqrt(sum((x - 4.68) ** 2 for x in A) / 4) / math.sqrt(5))
    assert summarize([2.0]) == type(s)(1, 2.0, None)
    assert summarize([]) == type(s)(0, None, None)


def test_constant_samples_leave_t_undefined_instead_of_p_zero():
    test = welch_test([5.0, 5.0, 5.0], [3.0, 3.0, 3.0])
    assert not test.defined and test.t is None and test.p is None and test.ci_low is None
    assert test.diff == 2.0
    assert hedges_g([5.0, 5.0, 5.0], [3.0, 3.0, 3.0]) is None
    one_constant = welch_test([5.0, 5.0, 5.0], [3.0, 4.0, 3.5])  # a spread on one side is enough
    assert one_constant.defined and one_constant.df == pytest.approx(2.0)


def test_a_single_value_on_a_side_has_no_test():
    assert welch_test([1.0], [2.0, 3.0]) is None and welch_test([1.0, 2.0], []) is None
    assert hedges_g([1.0], [2.0, 3.0]) is None


def test_ratio_of_means_is_undefined_for_a_zero_denominator():
    assert ratio(3.0, 2.0) == 1.5 and ratio(3.0, 0.0) is None and ratio(None, 2.0) is None
