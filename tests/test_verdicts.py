"""The statistics of a verdict (hexbridge/stats/verdicts.py) on constructed log ratios:
the decision rule, the levels, the seeds needed, failed runs, and equality with scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from hexbridge.stats import verdicts as V


def _logs(mean: float, sd: float, n: int, seed: int = 0) -> np.ndarray:
    """n values with exactly this mean and sd (ddof = 1)."""
    z = np.random.default_rng(seed).standard_normal(n)
    z = (z - z.mean()) / z.std(ddof=1)
    return mean + sd * z


def _verdict(logs, expected, figure=None, tolerance=None, alpha=0.05):
    iv = V.log_interval(logs, alpha)
    return V.decide(iv.lo, iv.hi, expected, figure, tolerance)[0], iv


def test_the_interval_and_pvalues_equal_scipys():
    x = _logs(-0.1, 0.3, 15, seed=3)
    alpha = V.claim_level(3, 4)
    iv = V.log_interval(x, alpha)
    lo, hi = stats.t.interval(1 - alpha, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert iv.lo_log == pytest.approx(lo, rel=1e-12) and iv.hi_log == pytest.approx(hi, rel=1e-12)
    assert iv.lo == pytest.approx(math.exp(lo) - 1) and iv.effect == pytest.approx(
        math.exp(x.mean()) - 1)
    # the interval excludes 0 exactly when scipy's one-sample t p is below alpha
    p = stats.ttest_1samp(x, 0.0).pvalue
    assert (iv.hi_log < 0 or iv.lo_log > 0) == (p < alpha)
    a, b = np.random.default_rng(1).normal(600, 80, (2, 200))
    got = V.pooled_test([b[:100], b[100:]], [a[:100], a[100:]])
    ref = stats.ttest_ind(b, a, equal_var=False)
    assert got["welch_p"] == pytest.approx(ref.pvalue, rel=1e-12)
    assert got["welch_t"] == pytest.approx(ref.statistic, rel=1e-12)


def test_the_decision_rule_on_constructed_log_ratios():
    # holds: clearly below 0
    assert _verdict(_logs(-0.2, 0.1, 30), "<0")[0] == V.HOLDS
    # fails, reversed: clearly above 0
    assert _verdict(_logs(0.2, 0.1, 30), "<0")[0] == V.FAILS
    assert V.decide(0.01, 0.3, "<0") == (V.FAILS, "reversed")
    # fails, no effect of the reported size: contains 0, excludes -18%
    v, iv = _verdict(_logs(0.0, 0.1, 40), "<0", figure=-0.18)
    assert v == V.FAILS and iv.lo < 0 < iv.hi and iv.lo > -0.18
    # the same interval without a figure and wider than +-2%: undecided
    assert _verdict(_logs(0.0, 0.1, 40), "<0")[0] == V.UNDECIDED
    # no figure, inside +-2%: fails (no effect worth the name)
    assert _verdict(_logs(0.0, 0.01, 40), "<0")[0] == V.FAILS
    # undecided: wide and around 0, the figure inside it
    assert _verdict(_logs(-0.05, 0.3, 10), "<0", figure=-0.18)[0] == V.UNDECIDED
    # the mirror: > 0
    assert _verdict(_logs(0.2, 0.1, 30), ">0")[0] == V.HOLDS
    assert _verdict(_logs(-0.2, 0.1, 30), ">0")[0] == V.FAILS
    assert V.decide(-0.3, 0.05, ">0", figure=0.2) == (V.FAILS, "no effect of the reported size")


def test_at_most_zero_holds_below_and_fails_above_only():
    assert V.decide(-0.3, -0.01, "<=0")[0] == V.HOLDS
    assert V.decide(0.01, 0.3, "<=0")[0] == V.FAILS
    assert V.decide(-0.01, 0.01, "<=0")[0] == V.UNDECIDED  # inside +-2%, still open
    assert V.decide(-0.01, 0.01, "<0")[0] == V.FAILS
    assert V.decide(-0.3, -0.01, ">=0")[0] == V.FAILS


def test_within_five_percent():
    assert V.decide(-0.04, 0.049, "within", tolerance=0.05)[0] == V.HOLDS
    assert V.decide(0.051, 0.2, "within", tolerance=0.05)[0] == V.FAILS
    assert V.decide(-0.3, -0.06, "within", tolerance=0.05)[0] == V.FAILS
    assert V.decide(-0.04, 0.06, "within", tolerance=0.05)[0] == V.UNDECIDED
    assert V.decide(-0.1, 0.1, "within", tolerance=0.05)[0] == V.UNDECIDED


def test_the_bonferroni_levels():
    assert V.claim_level(1, 1) == pytest.approx(0.05)
    assert V.claim_level(3, 1) == pytest.approx(0.05 / 3)
    assert V.claim_level(7, 4) == pytest.approx(0.05 / 28)
    x = _logs(-0.1, 0.2, 15)
    wide, narrow = V.log_interval(x, V.claim_level(7, 4)), V.log_interval(x, 0.05)
    assert wide.lo_log < narrow.lo_log and wide.hi_log > narrow.hi_log
    with pytest.raises(ValueError):
        V.claim_level(0, 1)


def test_a_claim_holds_if_all_hold_and_fails_if_any_fails():
    assert V.combine([V.HOLDS, V.HOLDS]) == V.HOLDS
    assert V.combine([V.HOLDS, V.UNDECIDED]) == V.UNDECIDED
    assert V.combine([V.UNDECIDED, V.FAILS, V.HOLDS]) == V.FAILS
    assert V.magnitude(-0.25, -0.15, -0.18) == "as reported"
    assert V.magnitude(-0.10, -0.02, -0.18) == "smaller"
    assert V.magnitude(-0.40, -0.25, -0.18) == "larger"
    assert V.magnitude(0.25, 0.4, 0.18) == "larger"
    assert V.claim_magnitude(["smaller", "smaller"]) == "smaller"
    assert V.claim_magnitude(["smaller", "as reported"]).startswith("mixed")


def test_the_seeds_needed_formula():
    """The fewest n at which the projected interval (observed mean and sd, same level)
    is decided, and n - 1 is not."""
    alpha = V.claim_level(1, 4)
    x = _logs(-0.1, 0.3, 15)
    iv = V.log_interval(x, alpha)
    comp = V.Comparison("<0")
    assert V.decide(iv.lo, iv.hi, "<0")[0] == V.UNDECIDED
    n = V.seeds_needed([iv], [comp], alpha)

    def hi_at(k):
        return iv.mean_log + stats.t.ppf(1 - alpha / 2, k - 1) * iv.sd_log / math.sqrt(k)
    assert n is not None and n > 15
    assert hi_at(n) < 0 <= hi_at(n - 1)
    # a mean of exactly 0 never excludes 0; for "<= 0" nothing else decides it: capped
    z = V.log_interval(_logs(0.0, 0.3, 15), alpha)
    assert V.seeds_needed([z], [V.Comparison("<=0")], alpha, cap=500) is None
    # ... whereas for "< 0" the interval shrinks into +-2% (no effect worth the name)
    n0 = V.seeds_needed([z], [V.Comparison("<0")], alpha)
    h = stats.t.ppf(1 - alpha / 2, n0 - 1) * 0.3 / math.sqrt(n0)
    assert math.expm1(h) <= 0.02 and -0.02 <= math.expm1(-h)
    # a claim of two comparisons is decided when both hold: the slower one sets n
    iv2 = V.log_interval(_logs(-0.05, 0.3, 15), alpha)
    both = V.seeds_needed([iv, iv2], [comp, comp], alpha)
    assert both >= V.seeds_needed([iv2], [comp], alpha) > n


def test_a_failed_run_drops_its_seed_and_is_counted():
    a = {1: 100.0, 2: 110.0, 3: 120.0, 4: 90.0}
    b = {1: 90.0, 2: 100.0, 4: 80.0}  # seed 3 of b failed: no value
    logs, dropped = V.log_ratios(b, a, failed={3})
    assert set(logs) == {1, 2, 4} and dropped == 1
    assert logs[1] == pytest.approx(math.log(0.9))
    logs, dropped = V.log_ratios(b, a, failed={3, 4})
    assert set(logs) == {1, 2} and dropped == 2
    # the mirror: b vs a is exactly a vs b negated
    back, _ = V.log_ratios(a, b, failed={3})
    assert all(back[s] == pytest.approx(-v) for s, v in V.log_ratios(b, a, {3})[0].items())


def test_icc_and_design_effect_against_the_anova_f():
    rng = np.random.default_rng(5)
    groups = [rng.normal(mu, 30, n) for mu, n in zip(rng.normal(600, 40, 6),
                                                     (40, 55, 60, 35, 70, 50), strict=True)]
    f = stats.f_oneway(*groups).statistic
    sizes = np.array([len(g) for g in groups], float)
    n0 = (sizes.sum() - (sizes ** 2).sum() / sizes.sum()) / (len(groups) - 1)
    assert V.icc1(groups) == pytest.approx((f - 1) / (f + n0 - 1), rel=1e-10)
    assert V.design_effect(0.1, 51.0) == pytest.approx(6.0)
    res = V.pooled_test(groups[:3], groups[3:])
    assert res["n_effective"] == pytest.approx(sum(sizes) / res["design_effect"])
    # a run-level measure: one value per run, no clustering
    one = V.pooled_test([[1.0], [2.0], [3.0]], [[2.0], [3.0], [4.5]])
    assert one["design_effect"] == 1.0 and one["n_effective"] == 6


def test_entropy_never_decreases():
    assert V.never_decreases([0, 0, 0], [0.0, 0.0, 0.0])["verdict"] == V.HOLDS
    r = V.never_decreases([0, 3, 1], [0.0, 0.2, 0.05])
    assert r["verdict"] == V.FAILS and r["runs_decreasing"] == 2
    assert r["decreasing_samples"] == 4 and r["largest_drop_bits"] == pytest.approx(0.2)
