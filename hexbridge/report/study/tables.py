"""The tidy tables of a study report, one row per configuration or per comparison:
the summary (runs, aircraft, travel time with intervals, delays, entropy), the
significance tests within a study and across two, and mean time series over seeds.
These DataFrames are the CSVs; the figures and the page are drawn from them."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ReportError
from ...stats.inference import _finite, holm, paired_tests, t_interval, welch_test
from .data import StudyData, per_seed_means


def summary_table(data: StudyData) -> pd.DataFrame:
    """One row per configuration; see the module docstring for the aircraft included."""
    rows = []
    for cfg in data.configs:
        runs = data.runs[data.runs["config"] == cfg]
        ok = runs[runs["ok"]]
        ac = data.aircraft[data.aircraft["config"] == cfg]
        arrived = ac[ac["status"] == "arrived"]
        entered = ac[np.isfinite(ac["entry_s"].astype(float))]
        pooled = t_interval(arrived["travel_s"])
        seeds = t_interval(list(per_seed_means(data, cfg).values()))
        # the last entropy samples of the finished runs (study.parquet's, per run)
        final = [data.measures[(cfg, int(s))] for s in ok["seed"]
                 if (cfg, int(s)) in data.measures]
        rows.append({
            "config": cfg, "runs": len(runs), "runs_ok": len(ok),
            "complete": int((ok["status"] == "complete").sum()),
            "gridlock": int((ok["status"] == "gridlock").sum()),
            "stalled": int((ok["status"] == "stalled").sum()),
            "max_time": int((ok["status"] == "max_time").sum()),
            "failed": int((~runs["ok"]).sum()),
            "aircraft": len(ac), "arrived": len(arrived),
            "never_arrived": len(ac) - len(arrived),
            "never_entered": len(ac) - len(entered),
            "travel_mean_s": pooled.mean, "travel_ci_lo_s": pooled.lo,
            "travel_ci_hi_s": pooled.hi,
            "travel_seed_mean_s": seeds.mean, "travel_seed_ci_lo_s": seeds.lo,
            "travel_seed_ci_hi_s": seeds.hi, "n_seeds": seeds.n,
            "entry_delay_mean_s": _mean(entered["entry_delay_s"]),
            "entry_delay_all_mean_s": _mean(ac["entry_delay_s"]),
            "time_in_airspace_mean_s": _mean(entered["time_in_airspace_s"]),
            **{c: _mean([m[c] for m in final]) for c in
               ("entropy_final", "entropy_weighted_final", "entropy_windowed_final")},
            "end_mean_s": _mean(ok["end_s"]),
            "wall_mean_s": _mean(runs["wall_s"]),
        })
    return pd.DataFrame(rows)


def _mean(x: Any) -> float:
    a = _finite(x)
    return float(a.mean()) if len(a) else math.nan


MIN_SEEDS = 3  # the per-seed tests need this many seeds finished by both configurations


def _test_row(a_name: str, b_name: str, a_tt: Any, b_tt: Any, a_seed: Mapping[int, float],
              b_seed: Mapping[int, float]) -> dict[str, Any]:
    xa, xb = _finite(a_tt), _finite(b_tt)
    ma = float(xa.mean()) if len(xa) else math.nan
    mb = float(xb.mean()) if len(xb) else math.nan
    t, p = welch_test(xa, xb)
    pt = paired_tests(a_seed, b_seed, min_seeds=MIN_SEEDS)
    return {
        "a": a_name, "b": b_name, "n_a": len(xa), "n_b": len(xb),
        "mean_a_s": ma, "mean_b_s": mb, "diff_s": mb - ma,
        "rel_diff": (mb / ma - 1.0) if ma else math.nan,
        "welch_t": t, "welch_p": p,
        "n_paired": int(pt["n"]), "paired_mean_a_s": pt["mean_a"],
        "paired_mean_b_s": pt["mean_b"],
        "paired_rel_diff": (pt["mean_b"] / pt["mean_a"] - 1.0) if pt["mean_a"] else math.nan,
        "paired_t": pt["t"], "paired_p": pt["p"], "wilcoxon_p": pt["wilcoxon_p"],
        # the per-seed tests are not made, and the pooled test is all there is: it pools
        # the aircraft of one or two runs as if each were an independent sample
        "few_seeds": bool(pt["n"] < MIN_SEEDS),
    }


def _arrived_travel(data: StudyData, cfg: str) -> np.ndarray:
    ac = data.aircraft
    return ac.loc[(ac["config"] == cfg) & (ac["status"] == "arrived"), "travel_s"].to_numpy(float)


def _with_holm(df: pd.DataFrame) -> pd.DataFrame:
    if len(df):
        df.insert(df.columns.get_loc("welch_p") + 1, "welch_p_holm", holm(df["welch_p"]))
        df.insert(df.columns.get_loc("paired_p") + 1, "paired_p_holm", holm(df["paired_p"]))
    return df


TEST_COLUMNS = ["a", "b", "n_a", "n_b", "mean_a_s", "mean_b_s", "diff_s", "rel_diff", "welch_t",
                "welch_p", "welch_p_holm", "n_paired", "paired_mean_a_s", "paired_mean_b_s",
                "paired_rel_diff", "paired_t", "paired_p", "paired_p_holm", "wilcoxon_p",
                "few_seeds"]


def comparison_table(data: StudyData, reference: str | None = None) -> pd.DataFrame:
    """Travel time of arrived aircraft, configuration ``b`` against ``a``: every pair (in
    study order), or every configuration against ``reference``. Welch on the pooled
    aircraft; paired t and Wilcoxon on per-seed means over the common seeds (nan, and
    ``few_seeds`` true, with fewer than :data:`MIN_SEEDS`); Holm-adjusted p-values over
    the table."""
    cfgs = data.configs
    if reference is not None and reference not in cfgs:
        raise ReportError(f"--reference {reference!r}: not a configuration of {data.label} "
                          f"({', '.join(cfgs)})")
    if reference is not None:
        pairs = [(reference, c) for c in cfgs if c != reference]
    else:
        pairs = [(a, b) for k, a in enumerate(cfgs) for b in cfgs[k + 1:]]
    rows = [_test_row(a, b, _arrived_travel(data, a), _arrived_travel(data, b),
                      per_seed_means(data, a), per_seed_means(data, b)) for a, b in pairs]
    df = _with_holm(pd.DataFrame(rows, columns=[c for c in TEST_COLUMNS if "holm" not in c]))
    return df.reindex(columns=TEST_COLUMNS)


def cross_comparison_table(a: StudyData, b: StudyData) -> pd.DataFrame:
    """The configurations that two studies share, study ``b`` against study ``a`` (same
    seeds give the same origin/destination draws, so per-seed means pair up)."""
    rows = [_test_row(f"{a.label}:{c}", f"{b.label}:{c}", _arrived_travel(a, c),
                      _arrived_travel(b, c), per_seed_means(a, c), per_seed_means(b, c))
            for c in a.configs if c in b.configs]
    df = _with_holm(pd.DataFrame(rows, columns=[c for c in TEST_COLUMNS if "holm" not in c]))
    return df.reindex(columns=TEST_COLUMNS)


def mean_series(data: StudyData, config: str, column: str,
                after_end: str = "hold") -> pd.Series:
    """Mean over the finished runs of ``config`` of a timeseries column, on a regular grid
    of the runs' sample interval. At each grid time a run has its last sample at or before
    it; after the run's end its value is held (``hold``), or for traffic counts 0 if the
    run completed and held otherwise (``traffic``), or missing (``nan``); the mean is over
    the runs that have a value."""
    status = {}
    for c, s, st in zip(data.runs["config"], data.runs["seed"], data.runs["status"],
                        strict=True):
        status.setdefault((c, s), st)
    series = []  # (sample times, values, run status) of each run with the column
    for s in data.ok_runs(config)["seed"]:
        t = data.timeseries.get((config, int(s)))
        if t is None or column not in t or not len(t):
            continue
        series.append((t["t_s"].to_numpy(float), t[column].to_numpy(float),
                       status[(config, s)]))
    if not series:
        return pd.Series(dtype=float)
    steps = np.concatenate([np.diff(x) for x, _, _ in series])
    steps = steps[steps > 0]
    dt = float(np.median(steps)) if len(steps) else 1.0
    t_end = max(float(x.max()) for x, _, _ in series)
    grid = np.arange(0.0, t_end + dt * 0.5, dt)
    cols = []
    for x, v, st in series:
        y = _last_at_or_before(x, v, grid)
        after = grid > float(x.max())
        if after_end == "hold" or (after_end == "traffic" and st != "complete"):
            y[after] = float(v[-1])
        elif after_end == "traffic":
            y[after] = 0.0
        else:
            y[after] = math.nan
        cols.append(y)
    frame = pd.DataFrame(np.column_stack(cols), index=grid)
    return frame.mean(axis=1, skipna=True)


def _last_at_or_before(t: np.ndarray, v: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """At each grid time the value of the last sample at or before it (NaN before the
    first sample); the samples' times ``t`` increasing, as the study data has them."""
    if len(t) > 1 and not (np.diff(t) > 0).all():  # not increasing: pandas' reindex
        return pd.Series(v, index=t).reindex(grid, method="ffill").to_numpy(float)
    k = np.searchsorted(t, grid, side="right") - 1
    y = v[np.maximum(k, 0)].copy()
    y[k < 0] = math.nan
    return y
