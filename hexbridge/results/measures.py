"""The per-run measures that claims are judged on (docs/claims.md).

One function per measure, each reading a run's own tables (``aircraft`` and
``timeseries``, as :mod:`hexbridge.sim.tables` writes them); nothing here knows of
SUMO or of a study. :func:`run_measures` gives all of them for one run as a flat dict,
which a study can keep in its table beside the run's row and a claims report reads.

- ``travel``: mean travel time (exit - entry, s) of the run's arrived aircraft; NaN
  when none arrived.
- ``congestion``: time-average of the aircraft in the airspace over the release
  period ``[0, period_end_s]`` (12,000 s for the publication's profile). The samples
  are a step function (each holds until the next one), and after the run's last
  sample its count stands: a gridlocked run keeps its stuck aircraft, a complete one
  has none.
- ``entropy``: the same time-average of the airspace entropy (cumulative map, bits);
  ``entropy_final`` is its last sample.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

RELEASE_PERIOD_END_S = 12_000.0  # the publication's profile releases at 0 .. 11,500 s
MEASURES = ("travel", "congestion", "entropy", "entropy_final")


def travel_mean(aircraft: pd.DataFrame) -> float:
    """Mean ``travel_s`` of the aircraft whose status is ``arrived`` (s); NaN if none."""
    if not len(aircraft):
        return math.nan
    tt = aircraft.loc[aircraft["status"] == "arrived", "travel_s"].to_numpy(float)
    tt = tt[np.isfinite(tt)]
    return float(tt.mean()) if len(tt) else math.nan


def time_average(timeseries: pd.DataFrame, column: str,
                 end_s: float = RELEASE_PERIOD_END_S) -> float:
    """Time-average of ``column`` over ``[0, end_s]``, the samples read as a step
    function (a sample's value holds until the next sample; the last one holds to
    ``end_s``). NaN for an empty series or a non-positive period."""
    if column not in timeseries or not len(timeseries) or not end_s > 0:
        return math.nan
    t = timeseries["t_s"].to_numpy(float)
    v = timeseries[column].to_numpy(float)
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = t < end_s
    if not keep.any():
        return float(v[0])
    t, v = t[keep], v[keep]
    if t[0] > 0:  # before the first sample nothing is recorded: the first value stands
        t = np.concatenate(([0.0], t))
        v = np.concatenate(([v[0]], v))
    widths = np.diff(np.concatenate((t, [end_s])))
    return float(np.dot(widths, v) / end_s)


def last_value(timeseries: pd.DataFrame, column: str) -> float:
    """The last sample of ``column`` (by time); NaN for an empty series."""
    if column not in timeseries or not len(timeseries):
        return math.nan
    ts = timeseries.sort_values("t_s", kind="stable")
    return float(ts[column].iloc[-1])


def run_measures(aircraft: pd.DataFrame, timeseries: pd.DataFrame,
                 period_end_s: float = RELEASE_PERIOD_END_S) -> dict[str, float]:
    """Every measure of :data:`MEASURES` for one run, from its two tables."""
    return {
        "travel": travel_mean(aircraft),
        "congestion": time_average(timeseries, "in_airspace", period_end_s),
        "entropy": time_average(timeseries, "entropy", period_end_s),
        "entropy_final": last_value(timeseries, "entropy"),
    }


def entropy_decreases(timeseries: pd.DataFrame, tol_bits: float = 1e-9,
                      column: str = "entropy") -> tuple[int, float]:
    """(samples at which the entropy ``column`` (default the cumulative map's) fell by
    more than ``tol_bits`` since the previous sample, the largest fall; 0.0 when it never
    fell)."""
    if column not in timeseries or len(timeseries) < 2:
        return 0, 0.0
    v = timeseries.sort_values("t_s", kind="stable")[column].to_numpy(float)
    drops = -np.diff(v)
    bad = drops > tol_bits
    return int(bad.sum()), float(drops[bad].max()) if bad.any() else 0.0


def measures_of(values: Mapping[str, float]) -> dict[str, float]:
    """The measures of a mapping (a study-table row, say), NaN where one is missing."""
    return {m: float(values.get(m, math.nan)) for m in MEASURES}
