"""Each finished run's measures in its row of ``study.parquet``, so that reports and
verdicts read one table instead of every run's own tables.

The values are computed from the run's ``aircraft.parquet`` and ``timeseries.parquet``
(the tables the reports read), by the worker when the run finishes, and for a run kept
from an earlier invocation when the earlier table does not have them for the same
release period. Columns (docs/tables.md, "Study folder"):

- ``travel``, ``congestion``, ``entropy``, ``entropy_final``: :func:`.measures.run_measures`
  over ``[0, period_end_s]``;
- ``entropy_drops``, ``entropy_max_drop``: :func:`.measures.entropy_decreases`;
  ``entropy_weighted_drops``: the same count for the count-weighted entropy (which
  never decreases by construction: a check of the recorder);
- ``period_end_s``: the release period's end the time-averages used (12,000 s, or a
  claims file's ``period_end_s``);
- what the study report tabulates per run, computed as it computes it:
  ``travel_seed_mean_s`` (the run's value in ``per_seed_means``: pandas' mean of
  the arrived aircraft's ``travel_s``), ``entered`` (aircraft with an entry time),
  ``entropy_weighted_final`` and ``entropy_windowed_final`` (the last samples, as the
  summary's ``*_final`` columns take them).

A run that did not finish has missing values (NaN, or ``<NA>`` for the counts).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .measures import RELEASE_PERIOD_END_S, entropy_decreases, last_value, run_measures

FLOAT_MEASURES = ("travel", "congestion", "entropy", "entropy_final", "entropy_max_drop",
                  "travel_seed_mean_s", "entropy_weighted_final", "entropy_windowed_final",
                  "period_end_s")
COUNT_MEASURES = ("entropy_drops", "entered", "entropy_weighted_drops")
MEASURE_COLUMNS = ("travel", "congestion", "entropy", "entropy_final", "entropy_drops",
                   "entropy_max_drop", "period_end_s", "travel_seed_mean_s", "entered",
                   "entropy_weighted_final", "entropy_windowed_final", "entropy_weighted_drops")
MEASURE_DTYPES = {**{c: "float64" for c in FLOAT_MEASURES}, **{c: "Int64" for c in COUNT_MEASURES}}

_AIRCRAFT_COLUMNS = ["status", "travel_s", "entry_s"]
_TIMESERIES_COLUMNS = ["t_s", "in_airspace", "entropy", "entropy_weighted", "entropy_windowed"]


def no_measures() -> dict[str, Any]:
    """The measure columns of a row without measures (a run that did not finish)."""
    return {c: (pd.NA if c in COUNT_MEASURES else math.nan) for c in MEASURE_COLUMNS}


def has_measures(row: dict[str, Any], period_end_s: float) -> bool:
    """Whether ``row`` carries measures made over this release period."""
    p = row.get("period_end_s")
    try:
        return p is not None and float(p) == float(period_end_s) and all(
            c in row for c in MEASURE_COLUMNS)
    except (TypeError, ValueError):
        return False


def table_measures(aircraft: pd.DataFrame, timeseries: pd.DataFrame,
                   period_end_s: float = RELEASE_PERIOD_END_S) -> dict[str, Any]:
    """The measure columns of one run from its two tables."""
    out: dict[str, Any] = dict(run_measures(aircraft, timeseries, period_end_s))
    drops, largest = entropy_decreases(timeseries)
    w_drops, _w = entropy_decreases(timeseries, column="entropy_weighted")
    arrived = aircraft[aircraft["status"] == "arrived"]
    # as the report's per_seed_means takes it: the mean of the run's arrived rows' column
    seed_mean = float(arrived["travel_s"].mean()) if len(arrived) else math.nan
    out.update({
        "entropy_drops": int(drops), "entropy_max_drop": float(largest),
        "entropy_weighted_drops": int(w_drops),
        "period_end_s": float(period_end_s), "travel_seed_mean_s": seed_mean,
        "entered": int(np.isfinite(aircraft["entry_s"].astype(float)).sum()),
        "entropy_weighted_final": last_value(timeseries, "entropy_weighted"),
        "entropy_windowed_final": last_value(timeseries, "entropy_windowed"),
    })
    return out


def run_dir_measures(run_dir: str | Path,
                     period_end_s: float = RELEASE_PERIOD_END_S) -> dict[str, Any]:
    """The measure columns of the finished run in ``run_dir`` (read from its tables);
    missing values if its tables cannot be read."""
    d = Path(run_dir)
    try:
        ac = pd.read_parquet(d / "aircraft.parquet", columns=_AIRCRAFT_COLUMNS)
        ts = pd.read_parquet(d / "timeseries.parquet")
    except (OSError, ValueError, KeyError):
        return no_measures()
    ts = ts[[c for c in _TIMESERIES_COLUMNS if c in ts]]
    return table_measures(ac, ts, period_end_s)
