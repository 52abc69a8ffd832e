"""The planner: every routing decision of a run (docs/model.md section 4).

:class:`Planner` alone decides an aircraft's route when it enters a cell or its hold
times out: the routing view of the pattern map (windowed, decayed or cumulative),
the cost array for the aircraft's k_t (the last one reused while neither the view
nor k_t changed), the draw among equal-cost first exits from the seed's own tie
stream, the scope of a hold timeout's exclusions (the next cell, or the whole plan)
and, with ``routing.router = "sumo"``, whether SUMO's own route stands. Each
decision is recorded.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..model import costs as costs_mod
from ..model.config import Scenario
from ..model.geometry import N_EDGES, HexGrid
from ..model.patternmap import PatternMap
from ..model.policies import (
    LoadedPolicy,
    call_following,
    following_costs,
    following_hold_costs,
)
from ..model.router import Plan, Router
from ..sumo.edges import EdgeIndex, hold_edge_id
from ..sumo.effort import EffortRouter
from .aircraft import Aircraft
from .recorder import Recorder

TIE_STREAM = 0x71E  # the tie draws' own random stream: [seed, TIE_STREAM]
TIE_BATCH = 4096  # tie draws taken from the stream at a time (the same sequence)


def _view_kind(view: str, window_s: float) -> str:
    """``windowed``, ``decayed`` or ``cumulative``: a window of W = inf keeps every
    traversal, so it is the cumulative view ("no discounting", as view = none)."""
    if view == "windowed" and math.isinf(window_s):
        return "cumulative"
    return view if view in ("windowed", "decayed") else "cumulative"


class Planner:
    """Routes of the fleet (see the module docstring)."""

    def __init__(self, sc: Scenario, grid: HexGrid, pmap: PatternMap, kernel: Any,
                 edges: EdgeIndex, recorder: Recorder, timings: dict[str, float],
                 to_hold_class: Callable[[Aircraft], None],
                 policy: LoadedPolicy | None = None):
        self.ro = sc.routing
        self.grid = grid
        self.pmap = pmap
        self.edges = edges
        self.rec = recorder
        self.timings = timings
        self.to_hold_class = to_hold_class
        self.router = Router(grid)
        self.U_cells, self.closed = costs_mod.cost_model(grid, sc.grid.u_scale, sc.grid.closed)
        self._closed_or_none = self.closed if self.closed.any() else None
        self.nb = grid.neighbours.tolist()
        self.route_by_model = True  # the last decision's route is the model's (not SUMO's)
        # equal-cost first exits drawn from a stream of their own, so a seed keeps its
        # origins, destinations and releases whatever the tie rule
        self._tie_random = sc.routing.tie_break == "random"
        self._tie_rng = np.random.default_rng([int(sc.seed), TIE_STREAM])
        self._tie_draws: list[float] = []
        self._tie_pos = 0
        # docs/model.md section 5: hold-timeout exclusions apply to the next cell only, or to
        # the whole planning graph
        self._next_cell_scope = sc.holding.exclude_scope == "next-cell"
        self._view_kind = _view_kind(sc.routing.view, sc.routing.window_s)
        self._cost_cache: tuple[tuple[int, float], np.ndarray] | None = None
        # a policy's own following term (docs/policies.md), else the publication's
        self.following = policy.following if policy is not None else None
        self.policy_name = policy.name if policy is not None else ""
        self._F: tuple[np.ndarray, np.ndarray] | None = None  # (a cost array, its term)
        self._decider = ""  # the aircraft being decided, for a policy's errors
        # direct aircraft (docs/model.md, Extensions): k_t = 0 and the map ignored, i.e. the costs
        # of an empty map (the same floats: the traffic term is 1 whatever the map)
        self._zero_view = np.zeros((grid.n_cells, N_EDGES, N_EDGES))
        self._direct_C = costs_mod.cell_costs(self.U_cells, self._zero_view, 0.0,
                                              sc.routing.min_arc_cost, self._closed_or_none)
        self._direct_C.flags.writeable = False
        self.effort: EffortRouter | None = None
        if sc.routing.router == "sumo":
            self.effort = EffortRouter(kernel, grid, edges, self.U_cells, self.closed,
                                       sc.routing.min_arc_cost, sc.speed_ms, sc.flight.step_s)

    # -- costs --------------------------------------------------------------------
    def routing_view(self, now: float) -> np.ndarray:
        ro = self.ro
        kind = self._view_kind
        if kind == "windowed":  # read-only, used before the map changes again
            return self.pmap.windowed(now, ro.window_s, copy=False)
        if kind == "decayed":
            return self.pmap.decayed(now, ro.tau_s)
        return self.pmap.cumulative(copy=False)

    def view_and_costs(self, now: float, kt: float) -> tuple[np.ndarray, np.ndarray]:
        """The routing view at ``now`` and the cost array for ``kt`` on it. The costs of
        the last decision are used again (read-only) when neither the view nor k_t has
        changed since: 42% of the paper run's decisions (the decayed view changes with
        every ``now`` and is always computed)."""
        kind = self._view_kind
        if kind == "decayed":
            view = self.pmap.decayed(now, self.ro.tau_s)
            return view, self.cost_array(now, kt, view)
        if kind == "windowed":  # read-only, used before the map changes again
            view, version = self.pmap.windowed_now(now, self.ro.window_s)
        else:
            view, version = self.pmap.cumulative(copy=False), len(self.pmap)
        key = (version, kt)
        cached = self._cost_cache
        if cached is not None and cached[0] == key:
            self.timings["costs_reused"] += 1
            return view, cached[1]
        C = self.cost_array(now, kt, view)
        C.flags.writeable = False
        self._cost_cache = (key, C)
        return view, C

    def cost_array(self, now: float, kt: float, view: np.ndarray | None = None) -> np.ndarray:
        """(n, 6, 6) arc costs for an ownship with ``kt`` at ``now`` (routing view given
        or taken from the map)."""
        if view is None:
            view = self.routing_view(now)
        if self.following is not None:
            F = call_following(self.policy_name, self.following, view, kt, self._decider, now)
            C = following_costs(self.U_cells, F, self.ro.min_arc_cost, self._closed_or_none)
            self._F = (C, F)
            return C
        # the controller builds valid float64 inputs itself: no input checks
        return costs_mod.cell_costs(self.U_cells, view, kt, self.ro.min_arc_cost,
                                    self._closed_or_none, check=False)

    def _hold_costs(self, a: Aircraft, view: np.ndarray, C: np.ndarray, held: int,
                    now: float) -> np.ndarray:
        """First-arc costs after a hold timeout (docs/model.md section 5), with the
        policy's following term where it has one (that of the cost array ``C``)."""
        if self.following is None or a.direct:
            return costs_mod.hold_first_arc_costs(
                self.U_cells[a.cell], view[a.cell], a.kt, a.entry, held,
                self.ro.min_arc_cost, check=False)
        F = self._F[1] if self._F is not None and self._F[0] is C else None
        if F is None:
            F = call_following(self.policy_name, self.following, view, a.kt, a.id, now)
        return following_hold_costs(self.U_cells[a.cell], F[a.cell], a.entry, held,
                                    self.ro.min_arc_cost)

    def tie_draw(self) -> float | None:
        """The next uniform draw of the tie stream (one per decision), or None for the
        lowest-edge rule."""
        if not self._tie_random:
            return None
        if self._tie_pos >= len(self._tie_draws):
            self._tie_draws = self._tie_rng.random(TIE_BATCH).tolist()
            self._tie_pos = 0
        u = self._tie_draws[self._tie_pos]
        self._tie_pos += 1
        return u

    # -- decisions ----------------------------------------------------------------
    def placeholder_edges(self, a: Aircraft, t: float) -> list[str]:
        """The edges of the model's plan from ``a``'s state with no decision recorded
        and no tie drawn (the route a vehicle is inserted with before SUMO reroutes it)."""
        self._decider = a.id
        plan0 = self.router.plan(self.cost_array(t, a.kt), a.cell, a.entry, a.dest,
                                 check=False)
        return self.edges.plan_edges(plan0.crossings)

    def decide(self, a: Aircraft, now: float, reason: str, current_edge: str | None,
               step_t: float, excluded: tuple[int, ...] = (), held: int = -1,
               old_rest: list[str] | None = None) -> tuple[Plan, list[str]] | None:
        """Plan from (a.cell, a.entry); returns the plan and the SUMO edges after the
        current one, or None when no plan exists. For a hold timeout the first arc starts
        at the held edge, and the ``excluded`` cells are excluded as the next cell only
        (``next-cell`` scope: their first arcs cost np.inf) or from the whole graph
        (``whole-plan``). ``step_t``: the start of the step SUMO's state is at."""
        t0 = _time.perf_counter()
        self._decider = a.id
        if a.direct:  # least-U: k_t = 0, the pattern map ignored
            view, C = self._zero_view, self._direct_C
        else:
            view, C = self.view_and_costs(now, a.kt)
        first = None
        graph_excluded = excluded
        if reason == "hold_timeout":
            first = self._hold_costs(a, view, C, held, now)
            if self._next_cell_scope and excluded:
                nb = self.nb[a.cell]
                for j in range(N_EDGES):
                    if nb[j] in excluded:
                        first[j] = math.inf
                graph_excluded = ()
        plan = self.router.plan(C, a.cell, a.entry, a.dest, excluded=graph_excluded,
                                first_arc_costs=first, tie_draw=self.tie_draw(), check=False)
        if plan is None:
            self.timings["routing_s"] += _time.perf_counter() - t0
            return None
        self.route_by_model = True
        if self.effort is not None:
            plan = self._sumo_choice(a, plan, C, first, graph_excluded, held, current_edge,
                                     old_rest or [], step_t)
        edges = self.edges.plan_edges(plan.crossings)
        if reason == "hold_timeout":  # the first crossing's pair is flown on a hold edge
            q, r = self.grid.coord(a.cell)
            first_c, first_i, first_j = plan.crossings[0]
            n_first = len(self.edges.pair_ids[first_c][first_i][first_j])
            edges = [hold_edge_id(q, r, held, first_j), *edges[n_first:]]
        if a.direct:  # flown as planned until a hold timeout
            a.plan_rest = list(plan.crossings[1:])
        self.timings["routing_s"] += _time.perf_counter() - t0
        self.timings["replans"] += 1
        self.rec.decision(a, now, reason, plan, held, excluded)
        return plan, edges

    def _sumo_choice(self, a: Aircraft, model: Plan, C: np.ndarray, first: np.ndarray | None,
                     excluded: tuple[int, ...], held: int, current_edge: str | None,
                     old_rest: list[str], step_t: float) -> Plan:
        """The ``sumo`` router mode: SUMO's own route stands when its first exit is one of
        the model's tied exits (docs/model.md section 4). After a hold timeout its cost is the
        model's: SUMO routes from the vehicle's current edge and never comes back to it,
        so a tail that the model's plan runs through the current cell and entry again is
        out of SUMO's reach (its first exit may still be tied). When SUMO's first exit is
        not tied (only such a hold-timeout plan has been seen to cause it) the model's
        plan is flown instead (set with setRoute) and counted in ``sumo_overruled``."""
        assert self.effort is not None
        plan = self.effort.route(a, C, first, excluded, held, current_edge, old_rest, step_t,
                                 self.to_hold_class)
        if plan.exit_edge not in model.tied:
            self.timings["sumo_overruled"] += 1
            return model
        self.route_by_model = False
        cost = model.cost if first is not None else plan.cost
        return Plan(plan.exit_edge, cost, plan.crossings, model.tied)
