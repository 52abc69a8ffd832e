"""The timeseries (docs/model.md section 10): its counts agree with the aircraft and holds
tables at every sample and at the last."""

from __future__ import annotations

import math

import numpy as np

from ..index import RunIndex, col


def check_timeseries(ix: RunIndex) -> None:
    """docs/model.md section 10: the timeseries counts (in the airspace, arrived, waiting, holding)
    agree with the aircraft and holds tables at every sample and at the last."""
    ix.require("aircraft", "traversals", "decisions", "holds")
    ts = ix.t["timeseries"]
    if not len(ts):
        if any(a.status != "waiting" for a in ix.order):
            raise ix.fail("conservation", None, None, None,
                          "aircraft entered but the timeseries is empty")
        return
    tol, dt = ix.tol, ix.dt
    t = col(ts, "t_s").astype(float)
    if (np.diff(t) <= 0).any():
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise ix.fail("conservation", None, None, t[k], "timeseries times not increasing")
    # a sample at T is the state at T, before the events of the step (T, T + dt]:
    # entries with entry_s <= T are in; exits stamped exactly T may be either side
    entries = np.sort([a.entry_s for a in ix.order if a.status != "waiting"])
    exits = np.sort([a.exit_s for a in ix.order if a.status == "arrived"])
    inside = col(ts, "in_airspace").astype(np.int64)
    n_in = np.searchsorted(entries, t + tol, "right")
    lo = n_in - np.searchsorted(exits, t + tol, "right")
    hi = n_in - np.searchsorted(exits, t - tol, "left")
    bad = np.flatnonzero((inside < lo) | (inside > hi))
    if bad.size:
        k = int(bad[0])
        raise ix.fail("conservation", None, None, t[k],
                      f"in_airspace {int(inside[k])}, the aircraft table gives "
                      f"{int(lo[k])}..{int(hi[k])}")
    if "arrived" in ts.columns:
        arr = col(ts, "arrived").astype(np.int64)
        lo = np.searchsorted(exits, t - tol, "left")
        hi = np.searchsorted(exits, t + tol, "right")
        bad = np.flatnonzero((arr < lo) | (arr > hi))
        if bad.size:
            k = int(bad[0])
            raise ix.fail("conservation", None, None, t[k],
                          f"arrived {int(arr[k])}, the aircraft table gives "
                          f"{int(lo[k])}..{int(hi[k])}")
    last = ts.iloc[-1]
    T = float(last["t_s"])
    n_arr = sum(a.status == "arrived" for a in ix.order)
    n_in = sum(a.status in ("in_airspace", "gridlock") for a in ix.order)
    # the sample at T describes the state before step T's events: the aircraft queued
    # by then were released up to the step before (one released later, up to T, is
    # "waiting" in the aircraft table but not queued yet)
    w_lo = sum(a.status == "waiting" and a.release_s <= T - dt - tol for a in ix.order)
    w_hi = sum(a.status == "waiting" and a.release_s <= T - dt + tol for a in ix.order)
    if "arrived" in ts.columns and int(last["arrived"]) != n_arr:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: arrived {int(last['arrived'])}, aircraft "
                      f"table {n_arr}")
    if int(last["in_airspace"]) != n_in:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: in_airspace {int(last['in_airspace'])}, "
                      f"aircraft table {n_in}")
    if not w_lo <= int(last["waiting"]) <= w_hi:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: waiting {int(last['waiting'])}, aircraft "
                      f"table {w_lo}..{w_hi} released and not entered")
    if "holding" in ts.columns and int(last["holding"]) != ix.currently_holding:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: holding {int(last['holding'])}, the aircraft "
                      f"and holds tables give {ix.currently_holding}")
    last_exit = max((x.exit_s for a in ix.order for x in a.crossings
                     if x.exit >= 0), default=-math.inf)
    if last_exit > T + dt + tol:
        raise ix.fail("conservation", None, None, last_exit,
                      f"a traversal after the last timeseries row ({T:.3f} s)")
