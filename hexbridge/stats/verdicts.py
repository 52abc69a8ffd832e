"""The statistics of a claim's verdict (docs/claims.md): pure functions, no files.

The unit is the seed. A comparison of configuration ``b`` against ``a`` on one measure
uses the per-seed log ratios ``l_s = ln(m_b(s) / m_a(s))`` over the seeds where both runs
finished; its effect is ``exp(mean l) - 1`` (the geometric mean ratio minus 1, a
fraction: -0.18 is 18% lower), with the two-sided Student-t interval of ``mean l``
carried through ``exp``. A claim of ``k`` comparisons, judged at one of ``L`` planned
looks, tests each of them at ``alpha = 0.05 / k / L`` (Bonferroni), so the claim keeps a
familywise level of 95% over its comparisons and the looks.

Decision rule of one comparison (:func:`decide`), effects and intervals as fractions:

* ``<0``: holds if the interval lies below 0; fails if it lies above 0 (reversed), or,
  with the publication's figure, if it contains 0 and excludes the figure (no effect of
  the reported size), or, without one, if it lies inside [-2%, +2%] (no effect worth the
  name); otherwise undecided. ``>0`` is the mirror.
* ``<=0``: holds only if the interval lies below 0, fails only if it lies above 0.
  ``>=0`` is the mirror.
* ``within`` (tolerance X): holds if the interval lies inside [-X, +X], fails if it lies
  entirely outside it.

A claim holds if all its comparisons hold, fails if any fails, and is otherwise
undecided. Beside the per-seed verdict, :func:`pooled_test` gives the publication's own
test (Welch on the aircraft of all runs pooled), with the intraclass correlation of the
values within a run (:func:`icc1`) and the design effect that pooling ignores.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

FAMILY_ALPHA = 0.05
NO_EFFECT = 0.02  # an effect inside +-2% is "no effect worth the name"
SEEDS_CAP = 10_000  # seeds needed beyond this are reported as "more than SEEDS_CAP"
ENTROPY_TOL_BITS = 1e-9
HOLDS, FAILS, UNDECIDED = "holds", "fails", "undecided"
SIGNS = ("<0", ">0", "<=0", ">=0", "within")


def claim_level(n_comparisons: int, n_looks: int = 1, family: float = FAMILY_ALPHA) -> float:
    """The two-sided alpha of each comparison of a claim: ``family / n_comparisons /
    n_looks`` (Bonferroni over the claim's comparisons and the planned looks)."""
    if n_comparisons < 1 or n_looks < 1:
        raise ValueError(f"a claim needs >= 1 comparison and >= 1 look, got "
                         f"{n_comparisons}, {n_looks}")
    return family / n_comparisons / n_looks


def log_ratios(b: Mapping[int, float], a: Mapping[int, float],
               failed: set[int] | frozenset[int] = frozenset()) -> tuple[dict[int, float], int]:
    """Per-seed ``ln(b[s] / a[s])`` over the seeds both mappings have (seed -> measure of a
    finished run), leaving out the seeds in ``failed`` (a run of either configuration
    failed) and seeds whose values are not finite and positive. Returns (seed -> log
    ratio, number of seeds left out)."""
    seeds = sorted(set(a) | set(b) | set(failed))
    out: dict[int, float] = {}
    for s in seeds:
        va, vb = a.get(s, math.nan), b.get(s, math.nan)
        if s in failed or not (math.isfinite(va) and math.isfinite(vb) and va > 0 and vb > 0):
            continue
        out[s] = math.log(vb / va)
    return out, len(seeds) - len(out)


@dataclass(frozen=True)
class LogInterval:
    """Mean of log ratios and its t interval at two-sided ``alpha``, as log values and as
    effects (``exp(.) - 1``, fractions). nan bounds for fewer than 2 values."""

    n: int
    mean_log: float
    sd_log: float
    lo_log: float
    hi_log: float
    alpha: float

    @property
    def effect(self) -> float:
        return math.expm1(self.mean_log) if math.isfinite(self.mean_log) else math.nan

    @property
    def lo(self) -> float:
        return math.expm1(self.lo_log) if math.isfinite(self.lo_log) else math.nan

    @property
    def hi(self) -> float:
        return math.expm1(self.hi_log) if math.isfinite(self.hi_log) else math.nan


def _t_half(sd: float, n: int, alpha: float) -> float:
    from scipy import stats

    return float(stats.t.ppf(1.0 - alpha / 2.0, n - 1)) * sd / math.sqrt(n)


def log_interval(logs: Sequence[float], alpha: float) -> LogInterval:
    """The Student-t interval ``mean +- t_{1 - alpha/2, n-1} sd / sqrt(n)`` (sd with
    ddof = 1) of the finite values of ``logs``."""
    x = np.asarray(list(logs), dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return LogInterval(0, math.nan, math.nan, math.nan, math.nan, alpha)
    m = float(x.mean())
    if n < 2:
        return LogInterval(1, m, math.nan, math.nan, math.nan, alpha)
    sd = float(x.std(ddof=1))
    h = _t_half(sd, n, alpha)
    return LogInterval(n, m, sd, m - h, m + h, alpha)


def _mirror(expected: str) -> bool:
    return expected in (">0", ">=0")


def decide(lo: float, hi: float, expected: str, figure: float | None = None,
           tolerance: float | None = None) -> tuple[str, str]:
    """(verdict, why) of one comparison from its effect interval ``[lo, hi]`` (fractions)
    under the rule of the module docstring; ``figure``: the publication's effect, if it
    gives one; ``tolerance``: X of ``within``. ``why`` names the condition met."""
    if expected not in SIGNS:
        raise ValueError(f"expected: one of {', '.join(SIGNS)}, got {expected!r}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return UNDECIDED, "no interval"
    if expected == "within":
        if tolerance is None or not tolerance > 0:
            raise ValueError("within: needs a tolerance > 0")
        if -tolerance <= lo and hi <= tolerance:
            return HOLDS, f"inside +-{100 * tolerance:g}%"
        if hi < -tolerance or lo > tolerance:
            return FAILS, f"outside +-{100 * tolerance:g}%"
        return UNDECIDED, ""
    if _mirror(expected):  # judge b vs a > 0 as the mirror, -effect < 0
        lo, hi = -hi, -lo
        figure = -figure if figure is not None else None
    if hi < 0:
        return HOLDS, "below 0" if not _mirror(expected) else "above 0"
    if lo > 0:
        return FAILS, "reversed"
    if expected in ("<=0", ">=0"):
        return UNDECIDED, ""
    if figure is not None:
        if not lo <= figure <= hi:
            return FAILS, "no effect of the reported size"
    elif -NO_EFFECT <= lo and hi <= NO_EFFECT:
        return FAILS, f"no effect worth the name (inside +-{100 * NO_EFFECT:g}%)"
    return UNDECIDED, ""


def magnitude(lo: float, hi: float, figure: float | None) -> str:
    """Where a holding effect interval lies against the publication's figure: ``as
    reported`` (it contains the figure), ``smaller`` (nearer 0) or ``larger`` (beyond
    it); "" without a figure."""
    if figure is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    if lo <= figure <= hi:
        return "as reported"
    nearer = lo > figure if figure < 0 else hi < figure
    return "smaller" if nearer else "larger"


def combine(verdicts: Sequence[str]) -> str:
    """A claim's verdict from its comparisons': holds if all hold, fails if any fails."""
    if any(v == FAILS for v in verdicts):
        return FAILS
    if verdicts and all(v == HOLDS for v in verdicts):
        return HOLDS
    return UNDECIDED


def claim_magnitude(classes: Sequence[str]) -> str:
    """One magnitude class for a claim: the class its comparisons share, else ``mixed``
    followed by theirs."""
    got = [c for c in classes if c]
    if not got:
        return ""
    return got[0] if len(set(got)) == 1 else "mixed (" + ", ".join(got) + ")"


@dataclass(frozen=True)
class Comparison:
    """What a comparison is judged by: its expected direction, the claim's figure and
    the tolerance of ``within`` (fractions)."""

    expected: str
    figure: float | None = None
    tolerance: float | None = None


def seeds_needed(intervals: Sequence[LogInterval], comps: Sequence[Comparison],
                 alpha: float, cap: int = SEEDS_CAP) -> int | None:
    """The fewest seeds ``n`` (more than any comparison has now) at which, with every
    comparison's observed mean and sd of the log ratios kept and the interval at the same
    ``alpha``, the claim would be decided (all comparisons hold, or one fails). None when
    no ``n`` up to ``cap`` decides it (or a comparison has no sd to project from)."""
    from scipy import stats

    means = np.array([iv.mean_log for iv in intervals], float)
    sds = np.array([iv.sd_log for iv in intervals], float)
    if not len(means) or not (np.isfinite(means).all() and np.isfinite(sds).all()):
        return None
    start = max(iv.n for iv in intervals) + 1
    if start > cap:
        return None
    ns = np.arange(start, cap + 1)
    q = stats.t.ppf(1.0 - alpha / 2.0, ns - 1) / np.sqrt(ns)
    lo = np.expm1(means[:, None] - sds[:, None] * q[None, :])
    hi = np.expm1(means[:, None] + sds[:, None] * q[None, :])
    # every n is tried in order: "contains 0 and excludes the figure" is not monotone in n
    for j, n in enumerate(ns):
        vs = [decide(lo[k, j], hi[k, j], c.expected, c.figure, c.tolerance)[0]
              for k, c in enumerate(comps)]
        if combine(vs) != UNDECIDED:
            return int(n)
    return None


# -- the publication's pooled test ----------------------------------------------------

def icc1(groups: Sequence[Sequence[float]]) -> float:
    """ICC(1) of one-way ANOVA with the groups as clusters (unequal sizes):
    ``(MSB - MSW) / (MSB + (n0 - 1) MSW)``, ``n0 = (N - sum n_i^2 / N) / (k - 1)``.
    Groups with no finite value are dropped; nan with fewer than 2 groups or no
    within-group variation. Can be negative (less alike within a group than between)."""
    gs = [np.asarray(g, float) for g in groups]
    gs = [g[np.isfinite(g)] for g in gs]
    gs = [g for g in gs if len(g)]
    k = len(gs)
    sizes = np.array([len(g) for g in gs], float)
    big_n = float(sizes.sum())
    if k < 2 or big_n <= k:
        return math.nan
    grand = float(np.concatenate(gs).mean())
    ssb = float(sum(len(g) * (g.mean() - grand) ** 2 for g in gs))
    ssw = float(sum(((g - g.mean()) ** 2).sum() for g in gs))
    msb, msw = ssb / (k - 1), ssw / (big_n - k)
    n0 = (big_n - float((sizes ** 2).sum()) / big_n) / (k - 1)
    den = msb + (n0 - 1.0) * msw
    return (msb - msw) / den if den > 0 else math.nan


def design_effect(icc: float, m: float) -> float:
    """``1 + (m - 1) max(ICC, 0)``: how much the variance of a mean of clustered values
    exceeds that of ``m``-per-cluster independent ones (m: values per cluster). A
    negative ICC (values of one cluster less alike than values of different ones, within
    the sampling error of ICC(1) around 0) is floored at 0: clustering is not taken to
    make the pooled values worth more than independent ones, so the design effect is
    at least 1 and the effective sample at most the values counted."""
    return 1.0 + (m - 1.0) * max(float(icc), 0.0)


def pooled_test(b_groups: Sequence[Sequence[float]], a_groups: Sequence[Sequence[float]]
                ) -> dict[str, Any]:
    """The publication's test of ``b`` against ``a``: Welch's t-test of every value of
    every run pooled (for a per-aircraft measure; for a per-run measure each group is one
    value), with the ICC within a run, the design effect at the mean group size (the ICC
    floored at 0: :func:`design_effect`) and the effective sample size ``N / design
    effect``. Keys: n_b, n_a (values), welch_t,
    welch_p, icc (mean of the ICC of b's and of a's runs), icc_b, icc_a, m (mean values
    per run), design_effect, n_effective."""
    from .inference import welch_test

    gb = [np.asarray(g, float) for g in b_groups]
    ga = [np.asarray(g, float) for g in a_groups]
    xb = np.concatenate(gb) if gb else np.array([], float)
    xa = np.concatenate(ga) if ga else np.array([], float)
    xb, xa = xb[np.isfinite(xb)], xa[np.isfinite(xa)]
    t, p = welch_test(xa, xb)
    sizes = [int(np.isfinite(g).sum()) for g in gb + ga]
    m = float(np.mean(sizes)) if sizes else math.nan
    if sizes and max(sizes) <= 1:  # one value per run: nothing is clustered
        ib = ia = icc = 0.0
    else:
        ib, ia = icc1(gb), icc1(ga)
        icc = float(np.nanmean([ib, ia])) if np.isfinite([ib, ia]).any() else math.nan
    deff = design_effect(icc, m) if math.isfinite(icc) else math.nan
    n = len(xb) + len(xa)
    return {"n_b": len(xb), "n_a": len(xa), "welch_t": t, "welch_p": p, "icc": icc,
            "icc_b": ib, "icc_a": ia, "m": m, "design_effect": deff,
            "n_effective": n / deff if math.isfinite(deff) and deff > 0 else math.nan}


# -- entropy never decreases ----------------------------------------------------------

def never_decreases(drops: Sequence[int], largest: Sequence[float]) -> dict[str, Any]:
    """The verdict of "the entropy series never decreases" over runs, from each run's
    count of samples at which the cumulative entropy fell by more than
    :data:`ENTROPY_TOL_BITS` and its largest fall (bits). Keys: verdict, runs,
    runs_decreasing, decreasing_samples, largest_drop_bits."""
    d = np.asarray(drops, float)
    big = np.asarray(largest, float)
    ok = np.isfinite(d)
    d, big = d[ok], big[ok]
    n_bad = int((d > 0).sum())
    return {"verdict": (FAILS if n_bad else HOLDS) if len(d) else UNDECIDED,
            "runs": int(len(d)), "runs_decreasing": n_bad,
            "decreasing_samples": int(d.sum()),
            "largest_drop_bits": float(np.nanmax(big)) if len(big) and n_bad else 0.0}


def weighted_check(drops: Sequence[float]) -> dict[str, Any]:
    """The count-weighted entropy's decreases over runs, shown beside "never decreases"
    as a check of the recorder (it cannot decrease: each traversal adds to it), not as a
    second verdict. Keys: weighted_runs_decreasing, weighted_decreasing_samples (over the
    runs with a count; nan when none has one)."""
    d = np.asarray(pd_float(drops), float)
    d = d[np.isfinite(d)]
    if not len(d):
        return {"weighted_runs_decreasing": math.nan, "weighted_decreasing_samples": math.nan}
    return {"weighted_runs_decreasing": int((d > 0).sum()),
            "weighted_decreasing_samples": int(d.sum())}


def pd_float(x: Any) -> list[float]:
    """Values as floats, a missing one (None, pandas' NA) as nan."""
    out = []
    for v in x:
        try:
            out.append(float(v))
        except (TypeError, ValueError):
            out.append(math.nan)
    return out
