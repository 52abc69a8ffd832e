"""Where an aircraft was at any time of a run, rebuilt from its tables alone.

An aircraft flies each crossing of a cell at its constant speed along the path the SUMO
network gives that crossing: a straight pair edge from the entry-edge midpoint to the
exit-edge midpoint, a U-turn half an edge length into the cell and back, or, after a
hold timeout, a hold edge from the held edge's midpoint to the new exit's (slightly
bowed towards the centre). It stands still at a held edge's midpoint from the hold's
``start_s`` to its ``end_s``.

:func:`knots` turns an aircraft's ``traversals`` and ``holds`` rows into time-stamped
points (grid miles): between two knots the aircraft moves in a straight line at a
constant speed, so :func:`positions` is a linear interpolation. The segment being
flown at the run end (no ``traversals`` row yet) is not in the knots.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..model.geometry import HexGrid

EPS_S = 1e-6


def uturn_point(grid: HexGrid, c: int, e: int) -> np.ndarray:
    """The point a U-turn through edge ``e`` of cell ``c`` turns at (half an edge length
    inward from the edge's midpoint, as the SUMO network's U-turn)."""
    mid = grid.midpoints[c, e]
    inward = grid.centres[c] - mid
    return mid + 0.5 * grid.edge_miles * inward / np.linalg.norm(inward)


def _path(grid: HexGrid, c: int, a: int, b: int, after_hold: bool) -> list[np.ndarray]:
    """The points of the move from edge ``a`` to edge ``b`` of cell ``c`` (the first
    excluded): a pair edge, a U-turn (``a == b`` on the crossing's first move) or a
    hold edge (a move after a hold timeout, bowed as the network's)."""
    p0, p1 = grid.midpoints[c, a], grid.midpoints[c, b]
    if a == b:
        return [uturn_point(grid, c, a), p1]
    if after_hold:
        half = p0 + 0.5 * (p1 - p0)
        return [half + 0.05 * (grid.centres[c] - half), p1]
    return [p1]


def _add_move(kt: list[float], kp: list[np.ndarray], pts: list[np.ndarray],
              t_arr: float) -> None:
    """Knots of a move along ``pts`` from the last knot, arriving at ``t_arr``: times
    in proportion to the distance flown."""
    t_dep = kt[-1]
    legs = [float(np.linalg.norm(pts[0] - kp[-1]))]
    legs += [float(np.linalg.norm(pts[k] - pts[k - 1])) for k in range(1, len(pts))]
    total = sum(legs)
    done = 0.0
    for p, leg in zip(pts, legs, strict=True):
        done += leg
        kt.append(t_dep + (t_arr - t_dep) * (done / total if total > 0 else 1.0))
        kp.append(p)


def knots(grid: HexGrid, a: dict[str, Any], tv: pd.DataFrame, holds: pd.DataFrame
          ) -> tuple[np.ndarray, np.ndarray]:
    """(times s, points miles (n, 2)) of aircraft ``a`` (an ``aircraft`` row) from its
    ``traversals`` rows ``tv`` and ``holds`` rows (empty arrays if it never entered)."""
    if not math.isfinite(float(a["entry_s"])):
        return np.zeros(0), np.zeros((0, 2))
    c0 = grid.index[(int(a["origin_q"]), int(a["origin_r"]))]
    kt: list[float] = [float(a["entry_s"])]
    kp: list[np.ndarray] = [grid.midpoints[c0, int(a["origin_edge"])]]
    hl = sorted(holds.itertuples(index=False), key=lambda h: h.start_s)
    used = 0
    for x in tv.sort_values(["exit_s", "seq"]).itertuples(index=False):
        c = grid.index[(int(x.q), int(x.r))]
        cur, moved = int(x.entry_edge), False
        while (used < len(hl) and hl[used].start_s <= x.exit_s + EPS_S
               and grid.index[(int(hl[used].q), int(hl[used].r))] == c):
            h = hl[used]
            used += 1
            e = int(h.held_edge)
            if e != cur or not moved:
                _add_move(kt, kp, _path(grid, c, cur, e, moved), float(h.start_s))
            kt.append(float(h.end_s))
            kp.append(grid.midpoints[c, e])
            cur, moved = e, True
        j = int(x.exit_edge)
        if j != cur or not moved:
            _add_move(kt, kp, _path(grid, c, cur, j, moved), float(x.exit_s))
        else:
            kt.append(float(x.exit_s))
            kp.append(grid.midpoints[c, j])
    return np.asarray(kt), np.asarray(kp).reshape(-1, 2)


def sample_times(t_first: float, t_last: float, sample_s: float) -> np.ndarray:
    """The multiples of ``sample_s`` within [t_first, t_last], and both ends."""
    k0 = math.ceil(t_first / sample_s - 1e-9)
    k1 = math.floor(t_last / sample_s + 1e-9)
    inner = np.arange(k0, k1 + 1) * sample_s
    t = np.concatenate([[t_first], inner, [t_last]])
    return np.unique(np.round(t, 9))


def positions(kt: np.ndarray, kp: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (miles, (len(t), 2)) at times ``t`` by linear interpolation of the knots."""
    return np.column_stack([np.interp(t, kt, kp[:, 0]), np.interp(t, kt, kp[:, 1])])


def velocities(kt: np.ndarray, kp: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Velocity (miles/s, (len(t), 2)) at times ``t``: that of the knot interval the
    time lies in (the one it starts at an interval boundary; the last for the end)."""
    if len(kt) < 2:
        return np.zeros((len(t), 2))
    k = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
    # a zero-length interval (a hold of no time) lends the next one's velocity
    dt = kt[k + 1] - kt[k]
    while np.any((dt <= EPS_S) & (k < len(kt) - 2)):
        bump = (dt <= EPS_S) & (k < len(kt) - 2)
        k = np.where(bump, k + 1, k)
        dt = kt[k + 1] - kt[k]
    v = (kp[k + 1] - kp[k]) / np.where(dt > EPS_S, dt, np.inf)[:, None]
    return v
