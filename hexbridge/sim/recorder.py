"""The run's tables as rows, in the order things happen.

:class:`Recorder` alone decides what a row of the traversals, decisions, holds, k_t
history and timeseries tables holds, and how the aircraft table is made from the
fleet at the end; it decides nothing about the run itself.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..model.entropy import EntropyTracker
from ..model.geometry import MILE_M, HexGrid
from ..model.patternmap import PatternMap
from ..model.router import Plan
from .aircraft import EPS_T, Aircraft
from .fleet import RunResult


class Recorder:
    """Rows of the run's tables (see the module docstring)."""

    def __init__(self, grid: HexGrid, pmap: PatternMap, window_s: float,
                 record_plans: bool = False):
        self.grid = grid
        self._qr = [(int(q), int(r)) for q, r in grid.cells.tolist()]  # (q, r) by cell
        # with direct aircraft in the fleet, decisions record the exits of the whole plan
        # (a direct aircraft flies it without deciding again; docs/model.md, Extensions)
        self.record_plans = record_plans
        self.pmap = pmap
        self.window_s = window_s
        self.traversals: list[dict[str, Any]] = []
        self.decisions: list[dict[str, Any]] = []
        self.timeseries: list[dict[str, Any]] = []
        self.kt_rows: list[dict[str, Any]] = []
        self.hold_rows: list[dict[str, Any]] = []
        self._entropy_cum = EntropyTracker(grid.n_cells)
        self._entropy_win = EntropyTracker(grid.n_cells)
        self._sampled_records = 0  # the map's records at the last sample
        self._entropies = (0.0, 0.0)  # cumulative and weighted entropy then (empty map: 0)
        self._window_version: int | None = None  # the windowed map's version then
        self._entropy_windowed = 0.0

    def traversal(self, a: Aircraft, exit_edge: int, t: float) -> None:
        q, r = self._qr[a.cell]
        self.traversals.append({
            "seq": len(self.traversals), "aircraft_id": a.id, "q": q, "r": r, "cell": a.cell,
            "entry_edge": a.entry, "exit_edge": exit_edge, "enter_s": a.cell_enter_s,
            "exit_s": t,
        })

    def decision(self, a: Aircraft, now: float, reason: str, plan: Plan, held: int,
                 excluded: tuple[int, ...]) -> None:
        q, r = self._qr[a.cell]
        tied = plan.tied
        self.decisions.append({
            "aircraft_id": a.id, "t_s": now, "q": q, "r": r, "cell": a.cell,
            "entry_edge": a.entry, "exit_edge": plan.exit_edge, "k_t": a.kt,
            "path_cost": plan.cost, "reason": reason,
            "held_edge": held if reason == "hold_timeout" else None,
            "map_records": len(self.pmap), "excluded_cells": list(excluded),
            "path_cells": len(plan.crossings), "n_tied": len(tied), "tied_exits": list(tied),
        })
        if self.record_plans:
            self.decisions[-1]["plan_exits"] = [j for _c, _i, j in plan.crossings]

    def hold(self, a: Aircraft, end_s: float) -> None:
        q, r = self._qr[a.cell]
        self.hold_rows.append({"aircraft_id": a.id, "q": q, "r": r, "cell": a.cell,
                               "held_edge": a.held_edge, "start_s": a.hold_start,
                               "end_s": end_s, "edge_id": a.seg[-1]})

    def kt(self, a: Aircraft, t: float, rho: float) -> None:
        self.kt_rows.append({"aircraft_id": a.id, "t_s": t, "k_t": a.kt, "rho": rho})

    def sample(self, T: float, kts: list[float], in_airspace: int, waiting: int,
               holding: int, arrived: int) -> None:
        """One timeseries row at ``T``: the counts, the mean k_t of the aircraft in the
        airspace and the entropies of the cumulative and windowed maps."""
        # entropies recomputed only for the cells whose counts changed since the last
        # sample (same floats as the full computation)
        pmap = self.pmap
        n_rec = len(pmap)
        if n_rec != self._sampled_records:  # the cumulative map changes only with a record
            self._entropies = self._entropy_cum.update(
                pmap.cumulative(copy=False), check=False,
                cells=pmap.cells_recorded_since(self._sampled_records))
            self._sampled_records = n_rec
        # the windowed map changes with a record or an expiry: its version says which
        if math.isfinite(self.window_s):
            win, version = pmap.windowed_now(T, self.window_s)
        else:
            win, version = pmap.cumulative(copy=False), n_rec
        if version != self._window_version:
            self._entropy_windowed = self._entropy_win.update(win, check=False)[0]
            self._window_version = version
        self.timeseries.append({
            "t_s": T, "in_airspace": in_airspace, "waiting": waiting,
            "holding": holding, "arrived": arrived,
            # np.mean's floats (its sum, then one division) without its overhead
            "mean_kt": float(np.add.reduce(np.array(kts, dtype=np.float64))) / len(kts)
            if kts else math.nan,
            "entropy": self._entropies[0],
            "entropy_weighted": self._entropies[1],
            "entropy_windowed": self._entropy_windowed,
        })

    def result(self, status: str, end_s: float, wall_s: float, message: str,
               aircraft: Sequence[Aircraft], holders: Iterable[int],
               timings: dict[str, float]) -> RunResult:
        """The run's result: its end, its tables' rows and the timings."""
        rows = self.aircraft_rows(aircraft, holders, status, end_s)
        return RunResult(status, end_s, rows, self.traversals, self.decisions, self.timeseries,
                         self.kt_rows, wall_s, timings, self.hold_rows, message,
                         self.open_holds(aircraft, holders))

    def open_holds(self, aircraft: Sequence[Aircraft],
                   holders: Iterable[int]) -> list[dict[str, Any]]:
        """The holds going on at the end, as rows of the holds table with ``end_s`` NaN
        (the table itself has ended holds only)."""
        rows = []
        for k in sorted(holders):
            a = aircraft[k]
            q, r = self._qr[a.cell]
            rows.append({"aircraft_id": a.id, "q": q, "r": r, "cell": a.cell,
                         "held_edge": a.held_edge, "start_s": a.hold_start,
                         "end_s": math.nan, "edge_id": a.seg[-1]})
        return rows

    def aircraft_rows(self, aircraft: Sequence[Aircraft], holders: Iterable[int], status: str,
                      end_s: float) -> list[dict[str, Any]]:
        """The aircraft table at the end of a run that ended with ``status`` at ``end_s``."""
        g = self.grid
        holding = set(holders)
        rows = []
        for a in aircraft:
            oq, or_ = g.coord(a.origin_cell)
            dq, dr = g.coord(a.dest_cell)
            if a.status == "arrived":
                st = "arrived"
            elif a.status == "airborne":
                st = "gridlock" if status == "gridlock" else "in_airspace"
            else:
                st = "waiting"
            # an open hold begun during the last step (hold_start > end_s) adds nothing
            hold_s = a.hold_s + (max(0.0, end_s - a.hold_start) if a.idx in holding else 0.0)
            rows.append({
                "aircraft_id": a.id, "origin_q": oq, "origin_r": or_, "origin_edge": a.origin_edge,
                "dest_q": dq, "dest_r": dr, "dest_edge": a.dest_edge, "release_s": a.release_s,
                "entry_s": a.entry_s, "exit_s": a.exit_s,
                "travel_s": a.exit_s - a.entry_s if a.status == "arrived" else math.nan,
                "entry_delay_s": (a.entry_s - a.release_s) if not math.isnan(a.entry_s)
                else (max(0.0, end_s - a.release_s) if a.release_s <= end_s else math.nan),
                "path_miles": a.path_m / MILE_M, "cells": a.cells, "holds": a.holds,
                "hold_s": hold_s, "status": st, "released": a.release_s <= end_s + EPS_T,
                # NaN (null) for an aircraft never admitted: it was never in the airspace
                # and never had a k_t of its own (these were 0.0 before)
                "time_in_airspace_s": ((a.exit_s if a.status == "arrived" else end_s) - a.entry_s)
                if not math.isnan(a.entry_s) else math.nan,
                "origin_boundary": a.origin, "dest_boundary": a.dest,
                "final_kt": a.kt if not math.isnan(a.entry_s) else math.nan,
                "class": a.cls_name, "speed_mph": a.speed_mph,
                "behaviour": "direct" if a.direct else "ownship",
            })
        return rows
