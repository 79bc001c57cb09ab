"""The statistics of one comparison of two independent samples (seeds of input ``a`` and of input ``b``).

* Welch's two-sided t-test of ``a`` against ``margin * b`` (Welch 1947; unequal variances, degrees of freedom by
  the Welch–Satterthwaite equation, Satterthwaite 1946), through ``scipy.stats.ttest_ind(equal_var=False)``, with
  the confidence interval of ``mean(a) - margin * mean(b)`` on the same degrees of freedom;
* Hedges' g of ``a`` against ``b``: the mean difference over the pooled standard deviation, times the small-sample
  correction ``J = 1 - 3 / (4 (n_a + n_b) - 9)`` (Hedges 1981);
* Holm's step-down correction of a family's p-values (Holm 1979), through statsmodels' ``multipletests``.

Undefined quantities are ``None``, never NaN or a made-up number: a test needs two values a side, and t is undefined
when both samples are constant.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats
from statsmodels.stats.multitest import multipletests

CI_LEVEL = 0.95
"""Coverage of the reported confidence interval of the difference."""


@dataclass(frozen=True)
class Summary:
    """Size, mean and standard error of the mean (sample std / √n; None below two values) of one sample."""

    n: int
    mean: float | None
    se: float | None


def summarize(values: Sequence[float]) -> Summary:
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return Summary(0, None, None)
    se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size >= 2 else None
    return Summary(int(x.size), float(x.mean()), se)


@dataclass(frozen=True)
class WelchTest:
    """Welch's test of ``a`` against ``margin * b``; ``t``, ``df``, ``p`` and the CI are None when both are constant."""

    diff: float
    """``mean(a) - margin * mean(b)``."""
    se: float
    """Standard error of ``diff``: ``sqrt(var(a) / n_a + margin² var(b) / n_b)`` (sample variances)."""
    t: float | None
    df: float | None
    """Welch–Satterthwaite degrees of freedom."""
    p: float | None
    """Two-sided p-value."""
    ci_low: float | None
    ci_high: float | None

    @property
    def defined(self) -> bool:
        return self.p is not None


def welch_test(a: Sequence[float], b: Sequence[float], margin: float = 1.0) -> WelchTest | None:
    """Welch's two-sided t-test of sample ``a`` against sample ``margin * b``; None with fewer than 2 values a side.

    The margin scales the values of ``b`` (not only its mean), so the test asks whether ``mean(a)`` differs from
    ``margin * mean(b)`` with ``b``'s spread scaled alike.
    """
    a = np.asarray(a, dtype=np.float64)
    b = margin * np.asarray(b, dtype=np.float64)
    if a.size < 2 or b.size < 2:
        return None
    diff = float(a.mean() - b.mean())
    if np.ptp(a) == 0 and np.ptp(b) == 0:  # t = diff / 0: no evidence of anything (scipy would say p = 0 or NaN)
        return WelchTest(diff, 0.0, None, None, None, None, None)
    se = math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    with warnings.catch_warnings():  # scipy warns of "catastrophic cancellation" for one constant sample, whose
        warnings.simplefilter("ignore", RuntimeWarning)  # variance is exactly 0 and whose test is well defined
        result = stats.ttest_ind(a, b, equal_var=False)
    df = float(result.df)
    half = float(stats.t.ppf(0.5 + CI_LEVEL / 2, df)) * se
    return WelchTest(diff, se, float(result.statistic), df, float(result.pvalue), diff - half, diff + half)


def hedges_g(a: Sequence[float], b: Sequence[float]) -> float | None:
    """Hedges' g of ``a`` vs ``b`` (pooled sd, corrected by J); None below 2 values a side or with no spread."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.size < 2 or b.size < 2:
        return None
    if np.ptp(a) == 0 and np.ptp(b) == 0:  # no spread to measure the difference in
        return None
    pooled = math.sqrt(((a.size - 1) * a.var(ddof=1) + (b.size - 1) * b.var(ddof=1)) / (a.size + b.size - 2))
    correction = 1 - 3 / (4 * (a.size + b.size) - 9)
    return float(correction * (a.mean() - b.mean()) / pooled)


def ratio(a_mean: float | None, b_mean: float | None) -> float | None:
    """``mean(a) / mean(b)``; None when either is missing or ``mean(b)`` is 0."""
    if a_mean is None or b_mean is None or b_mean == 0:
        return None
    return a_mean / b_mean


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-adjusted p-values of one family (same order); ``[0.01, 0.04, 0.03]`` -> ``[0.03, 0.06, 0.06]``."""
    if len(p_values) == 0:
        return []
    return [float(p) for p in multipletests(list(p_values), method="holm")[1]]
