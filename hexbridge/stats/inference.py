"""The statistics of the reports: means with Student-t intervals, Welch's test on
pooled samples, paired t and Wilcoxon tests on per-seed values, Holm's adjustment.
Plain functions of numbers (scipy); nothing here knows a study folder."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

CI_LEVEL = 0.95


@dataclass(frozen=True)
class Interval:
    """A mean with its two-sided t confidence interval (nan bounds when n < 2)."""

    mean: float
    lo: float
    hi: float
    n: int
    sd: float


def _finite(x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return a[np.isfinite(a)]


def t_interval(x: Any, level: float = CI_LEVEL) -> Interval:
    """Mean of the finite values of ``x`` and its Student-t interval at ``level``:
    ``mean +- t_{(1+level)/2, n-1} * sd / sqrt(n)`` (sd with ddof = 1)."""
    from scipy import stats

    a = _finite(x)
    n = len(a)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, math.nan)
    m = float(a.mean())
    if n < 2:
        return Interval(m, math.nan, math.nan, 1, math.nan)
    sd = float(a.std(ddof=1))
    h = float(stats.t.ppf(0.5 + level / 2.0, n - 1)) * sd / math.sqrt(n)
    return Interval(m, m - h, m + h, n, sd)


def welch_test(a: Any, b: Any) -> tuple[float, float]:
    """Welch's t-test of ``b`` against ``a`` (unequal variances): (t, two-sided p).
    nan when either sample has fewer than two values or both are constant."""
    from scipy import stats

    x, y = _finite(a), _finite(b)
    if len(x) < 2 or len(y) < 2:
        return math.nan, math.nan
    if x.std() == 0 and y.std() == 0:
        return math.nan, math.nan
    r = stats.ttest_ind(y, x, equal_var=False)
    return float(r.statistic), float(r.pvalue)


def paired_tests(a: Mapping[int, float], b: Mapping[int, float], *,
                 min_seeds: int = 1) -> dict[str, float]:
    """Paired tests of per-seed values ``b`` against ``a`` over their common seeds (finite
    in both): paired t-test and Wilcoxon signed-rank test. Keys: n, mean_a, mean_b, t, p,
    wilcoxon_p (nan where a test is undefined, and both nan with fewer than ``min_seeds``
    common seeds)."""
    from scipy import stats

    seeds = sorted(s for s in set(a) & set(b)
                   if np.isfinite(a[s]) and np.isfinite(b[s]))
    x = np.array([a[s] for s in seeds], dtype=float)
    y = np.array([b[s] for s in seeds], dtype=float)
    out = {"n": float(len(seeds)), "mean_a": float(x.mean()) if len(x) else math.nan,
           "mean_b": float(y.mean()) if len(y) else math.nan, "t": math.nan, "p": math.nan,
           "wilcoxon_p": math.nan}
    d = y - x
    if len(seeds) < min_seeds:
        return out
    if len(seeds) >= 2 and np.any(d != d[0]):
        r = stats.ttest_rel(y, x)
        out["t"], out["p"] = float(r.statistic), float(r.pvalue)
    if len(seeds) >= 1 and np.any(d != 0):
        try:
            out["wilcoxon_p"] = float(stats.wilcoxon(y, x).pvalue)
        except ValueError:
            pass
    return out


def holm(p: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (nan entries stay nan and are not counted)."""
    arr = np.asarray(p, dtype=float)
    idx = [k for k in np.argsort(arr, kind="stable") if np.isfinite(arr[k])]
    m = len(idx)
    out = np.full(len(arr), math.nan)
    run = 0.0
    for rank, k in enumerate(idx):
        run = max(run, min(1.0, (m - rank) * arr[k]))
        out[k] = run
    return out.tolist()
