"""Effort routing: the ``routing.router = "sumo"`` mode, in which SUMO's own router
(``rerouteEffort``) chooses the route from the model's costs written as per-vehicle
efforts, and the route is read back as a model plan.

:class:`EffortRouter` alone decides how model costs become SUMO efforts (only where
they changed, over a positive global baseline; inf and excluded cells a prohibitive
effort; hold edges prohibitive except for a hold-timeout plan's first arc) and how
SUMO's route maps back onto cell crossings. Whether SUMO's choice stands is the
planner's decision (:mod:`hexbridge.sim.planner`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import RunError
from ..model import costs as costs_mod
from ..model.geometry import MILE_M, N_EDGES, HexGrid, opposite
from ..model.router import Plan
from .edges import (
    ENTRY_STUB,
    EXIT_STUB,
    HOLD,
    EdgeIndex,
    edge_kind,
    entry_stub_id,
    exit_stub_id,
    hold_edge_exit,
    hold_edge_id,
)

BIG_EFFORT = 1.0e9  # effort of edges a route must not use (closed, excluded, hold edges)
TINY_EFFORT = 1.0e-9  # positive baseline of edges outside the cost model (stubs, U-turn links)


def effort_array(C: np.ndarray) -> np.ndarray:
    """Costs as SUMO efforts: inf -> BIG; a U-turn's cost sits on its first half."""
    E = np.where(np.isfinite(C), C, BIG_EFFORT)
    d = np.arange(N_EDGES)
    E[:, d, d] = np.maximum(E[:, d, d] - 2 * TINY_EFFORT, TINY_EFFORT)
    return E


class EffortRouter:
    """Per-vehicle efforts and SUMO's routes read back (see the module docstring)."""

    def __init__(self, kernel: Any, grid: HexGrid, edges: EdgeIndex, U_cells: np.ndarray,
                 closed: np.ndarray, min_arc_cost: float, speed_ms: float, step_s: float):
        self.kernel = kernel
        self.grid = grid
        self.edges = edges
        self.v = speed_ms
        self.dt = step_s
        self.nb = grid.neighbours.tolist()
        self.shortest_crossing_m = float(grid.U[0, 1]) * MILE_M  # neighbouring midpoints
        self.baseline = effort_array(costs_mod.cell_costs(
            U_cells, np.zeros((grid.n_cells, 6, 6)), 0.0, min_arc_cost, closed))

    def set_global_efforts(self) -> None:
        """The baseline every vehicle starts from: the costs with an empty map; hold
        edges prohibitive; stubs and the U-turns' later parts a tiny positive effort."""
        s, g, base = self.kernel, self.grid, self.baseline
        for c in range(g.n_cells):
            q, r = g.coord(c)
            for i in range(N_EDGES):
                for j in range(N_EDGES):
                    ids = self.edges.pair_ids[c][i][j]
                    if not ids:
                        continue
                    s.set_global_effort(ids[0], float(base[c, i, j]))
                    for e in ids[1:]:
                        s.set_global_effort(e, TINY_EFFORT)
                if g.neighbours[c, i] >= 0:
                    for k in range(N_EDGES):
                        if k != i:
                            s.set_global_effort(hold_edge_id(q, r, i, k), BIG_EFFORT)
                else:
                    s.set_global_effort(entry_stub_id(q, r, i), TINY_EFFORT)
                    s.set_global_effort(exit_stub_id(q, r, i), TINY_EFFORT)

    def route(self, a: Any, C: np.ndarray, first: np.ndarray | None,
              excluded: tuple[int, ...], held: int, current_edge: str | None,
              old_rest: list[str], step_t: float, to_hold_class: Callable[[Any], None]) -> Plan:
        """Let SUMO choose the route of aircraft ``a`` by per-vehicle efforts and read it
        back as a model path. Efforts are written only where they differ from what is set.
        ``first``: the first-arc costs of a hold-timeout plan from edge ``held``."""
        s = self.kernel
        E = effort_array(C)
        for x in excluded:
            E[x] = BIG_EFFORT
        if a.efforts is None:
            a.efforts = self.baseline.copy()
        pair_ids = self.edges.pair_ids
        for c, i, j in np.argwhere(E != a.efforts):
            ids = pair_ids[c][i][j]
            if ids:
                s.set_effort(a.id, ids[0], float(E[c, i, j]))
        a.efforts = E
        restore: list[tuple[str, float, float | None, float | None]] = []
        if first is not None:
            restore = self._hold_efforts(a, first, held, current_edge, step_t)
            to_hold_class(a)
        route = s.reroute_effort(a.id)
        # the route repeats edges when a path revisits a cell: read on from the
        # vehicle's own position in it, not from the first match
        here = s.route_index(a.id) if current_edge is not None else -1
        for eid, effort, begin, end in restore:
            s.set_effort(a.id, eid, effort, begin, end)
        plan = self._route_to_plan(a, route, here, C, first, old_rest)
        if plan is None:  # SUMO found nothing better than forbidden edges: keep the model's
            raise RunError(f"{a.id}: SUMO route {route} does not follow the model's graph")
        return plan

    def _hold_efforts(self, a: Any, first: np.ndarray, held: int, current_edge: str | None,
                      now: float) -> list[tuple[str, float, float | None, float | None]]:
        """Efforts of a hold-timeout plan, and the ones to set back after the reroute."""
        s = self.kernel
        q, r = self.grid.coord(a.cell)
        restore: list[tuple[str, float, float | None, float | None]] = []
        for k in range(N_EDGES):
            if k == held:
                continue
            hid = hold_edge_id(q, r, held, k)
            restore.append((hid, BIG_EFFORT, None, None))
            s.set_effort(a.id, hid, float(first[k]) if np.isfinite(first[k]) else BIG_EFFORT)
        # the first arc of a hold-timeout plan is a hold edge (k = held costs inf): the
        # edges from the held midpoint straight into the cell waited for are blocked,
        # but only at the times at which SUMO's router would enter them straight from
        # the current edge (it counts the current edge's whole travel time), so that
        # a plan may still come back and cross the held edge later (it takes at least
        # three more crossings to do so)
        nb, back = self.nb[a.cell][held], opposite(held)
        t1 = now + (s.lane_length(current_edge) + self.shortest_crossing_m) / a.v
        for j in range(N_EDGES):
            ids = self.edges.pair_ids[nb][back][j]
            if ids:
                restore.append((ids[0], float(a.efforts[nb, back, j]), now - self.dt, t1))
                s.set_effort(a.id, ids[0], BIG_EFFORT, now - self.dt, t1)
        return restore

    def _route_to_plan(self, a: Any, route: tuple[str, ...], here: int,
                       C: np.ndarray, first: np.ndarray | None,
                       old_rest: list[str]) -> Plan | None:
        k = max(here, 0) + 1
        while k < len(route) and route[k] in old_rest:
            k += 1
        crossings: list[tuple[int, int, int]] = []
        cost = 0.0
        rest = route[k:]
        pos = 0
        if first is not None:
            hid = rest[0]
            if edge_kind(hid) != HOLD:
                return None
            kk = hold_edge_exit(hid)
            crossings.append((a.cell, a.entry, kk))
            cost += float(first[kk])
            pos = 1
        while pos < len(rest):
            e = rest[pos]
            kind = edge_kind(e)
            if kind == EXIT_STUB:
                break
            if kind == ENTRY_STUB:
                pos += 1
                continue
            c, i, j = self.edges.edge_pair[e]
            crossings.append((c, i, j))
            cost += float(C[c, i, j])
            pos += len(self.edges.pair_ids[c][i][j])
        if not crossings or not math.isfinite(cost) or cost >= BIG_EFFORT:
            return None
        return Plan(exit_edge=crossings[0][2], cost=cost, crossings=tuple(crossings))
