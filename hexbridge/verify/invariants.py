"""Model invariants checked from a run's tables alone (engine-free: no SUMO).

:func:`check_tables` re-derives, from the Parquet tables of a run folder and the
scenario, that the run obeyed the model of docs/model.md; the first broken invariant
raises :class:`hexbridge.errors.InvariantError` with one line naming the
invariant, the aircraft, the cell ``(q, r)`` and the time. The tables are indexed
once (:func:`~hexbridge.verify.index.index_run`, a
:class:`~hexbridge.verify.index.RunIndex`); each invariant below is one function of
:mod:`hexbridge.verify.checks` reading that index only, run in the order of
:data:`CHECKS` (entries after holding, the timeseries after flight). Checked:

* conservation (docs/model.md section 10): every aircraft of the release schedule is in
  ``aircraft.parquet`` once, with a valid status and consistent times; the last
  timeseries row agrees with the statuses;
* continuity (docs/model.md sections 4, 5): each aircraft's traversals, ordered by exit time,
  start at its origin at its entry time, pass each exit edge into the neighbour
  through ``(e + 3) % 6`` at the same instant, and an arrived aircraft leaves
  through its destination edge at its exit time;
* capacity (docs/model.md section 5): per cell, the occupancy intervals ``[enter, exit)`` of the
  traversals plus the open intervals of the aircraft still in the airspace never
  overlap (touching ends allowed, ``tol_s``);
* decisions acted on: every crossing starts with an ``enter`` decision at its
  entry time; hold timeouts continue the chain of exits; the last one is the
  recorded exit edge; ``map_records`` counts the traversals recorded before the
  decision, the aircraft's own previous traversal included;
* holding (docs/model.md section 5): hold rows lie within a crossing and end by a hold timeout
  (after ``t_hold_s``) or by crossing through the held edge; a held aircraft
  enters at once (within a step) when the cell ahead empties; the excluded cells
  of a hold timeout are the occupied neighbours (``exclude-occupied``) or the one
  waited for (``exclude-waited``), excluded as the next cell (``next-cell``) or
  from the whole plan (``whole-plan``), as the run's ``holding.exclude_scope``
  says; entrants never take a cell an airborne
  aircraft is holding for, queue first come first served, respect
  ``max_in_airspace``;
* flight (docs/model.md section 7): a crossing lasts at least its flown distance (edge-midpoint
  distances, ``4 s`` for a U-turn, hold-timeout moves included) over the speed
  plus its holds; an arrived aircraft's ``path_miles`` is that distance summed;
* pattern map (docs/model.md sections 2, 9): the traversals fed to a :class:`PatternMap` give the
  cumulative counts and the last timeseries row's three entropies;
* k_t (docs/model.md section 8): the k_t history follows the update period and the curve (or the
  fixed value); each decision used the aircraft's current k_t;
* decisions optimal (docs/model.md sections 3, 4, 5): every decision's ``path_cost`` is the
  optimum of the model's routing query rebuilt from the first ``map_records``
  traversals, and its exit edge starts an optimal path; the recorded tied exits
  are the query's tied first exits, the exit taken is one of them and, under
  ``routing.tie_break = "lowest-edge"`` with the hexbridge router, the lowest.
"""

from __future__ import annotations

import pandas as pd

from ..model.config import Scenario
from ..model.geometry import HexGrid
from .checks import (
    check_capacity,
    check_conservation,
    check_continuity,
    check_decisions,
    check_entries,
    check_flight,
    check_holding,
    check_kt,
    check_optimal,
    check_pattern_map,
    check_timeseries,
)
from .index import RunIndex, index_run

# the checks, in the order check_tables runs them (the first broken one raises)
CHECKS = (check_conservation, check_continuity, check_capacity, check_decisions,
          check_holding, check_entries, check_flight, check_timeseries, check_pattern_map,
          check_kt, check_optimal)

__all__ = ["CHECKS", "RunIndex", "check_tables", "index_run", *(c.__name__ for c in CHECKS)]


def check_tables(tables: dict[str, pd.DataFrame], sc: Scenario, grid: HexGrid,
                 tol_s: float) -> None:
    """Check the model invariants (module docstring) on a run's tables.

    ``tables`` as :func:`load_tables` returns them, ``sc`` the run's scenario,
    ``grid`` its grid, ``tol_s`` the time tolerance in seconds (1e-6 suits the
    controller's own times). Raises :class:`InvariantError` (one line: invariant,
    aircraft, cell (q, r), time, what broke) at the first broken invariant.
    """
    ix = index_run(tables, sc, grid, tol_s)
    for check in CHECKS:
        check(ix)
