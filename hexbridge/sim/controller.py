"""The co-simulation: SUMO flies the aircraft, the hexbridge controller decides.

docs/model.md sections 4 to 10. One :class:`Controller` per run; all run state lives on it
and its parts (no module globals), so a process can run one simulation after another.

Timing conventions (SUMO 1.28, checked by the tests):

* after ``simulation.step`` to time ``T`` SUMO gives each vehicle's lane
  position at ``T``; at constant speed ``v`` it reaches the end of its
  current segment (a cell pair, or a hold move) at ``T + remaining / v``. The
  controller acts at the start of the step during which that happens, so the
  route of the next cell is set before SUMO moves the vehicle across;
* every segment carries a stop at its end, set when the segment is entered, so
  a vehicle can always be held there; the controller cancels it (or resumes the
  stopped vehicle) when the next cell may be entered;
* a held aircraft's move to a new exit (docs/model.md section 5) runs on a hold edge
  that only the hold vehicle class may use; the controller switches the vehicle
  to that class for the move and leaves it there (SUMO re-checks the whole
  route, driven part included, against the class on every route change). Hold
  edges carry a prohibitive global effort, so effort routing never picks one;
* a vehicle added at ``T`` is placed at the end of its entry stub (the origin
  midpoint) at ``T + step``: that is its entry time;
* SUMO is advanced straight to the next step at which an aircraft needs SUMO's
  state (a segment end within the step, a hold timeout, a neighbour's change, an
  entry). Samples, and k_t updates when they need no position (fixed k_t, or a
  range disc that covers the whole airspace), are done by the controller alone in
  the steps in between, in the order stepping every second would do them
  (``stepping="every"`` does; tests/test_speedups.py compares the two).

Crossing times recorded are these continuous times, derived from SUMO's state.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InvariantError, RunError
from ..model.config import Scenario
from ..model.geometry import HexGrid, opposite
from ..model.patternmap import PatternMap
from ..model.policies import LoadedPolicy, load_policy
from ..model.traffic import FleetSampler, OdSampler, Release, initial_releases
from ..sumo.edges import (
    EdgeIndex,
    entry_stub_id,
)
from ..sumo.netgen import STUB_M
from .aircraft import EPS_T, Aircraft
from .clock import EventClock
from .entry import EntryQueue
from .fleet import RunResult, new_aircraft
from .holding import GO, WAIT, Holding
from .kt_schedule import KtSchedule
from .loop import RunLoop
from .occupancy import Occupancy
from .planner import Planner
from .recorder import Recorder
from .vehicles import Vehicles


class Controller:
    """The hexbridge controller coupled to one SUMO simulation through the vehicle kernel
    (a :class:`hexbridge.sumo.adapter.SumoAdapter`, or a test double of it).

    It alone decides the order of things in a step (k_t updates first, then every due
    aircraft in creation order, then entries) and carries the parts' decisions out:
    an aircraft that reaches its exit leaves the airspace, crosses into the neighbour
    (and is replanned) or holds; a holder crosses, flies a replanned route or waits.
    The parts decide the rest: :class:`Planner` (routes), :class:`Holding` (holds),
    :class:`EntryQueue` (entries), :class:`KtSchedule` (k_t), :class:`Occupancy`
    (free cells), :class:`EventClock` (time and the end of the run), :class:`Vehicles`
    (SUMO's view of the fleet) and :class:`Recorder` (the tables' rows).
    """

    def __init__(self, sc: Scenario, sumo: Any, grid: HexGrid | None = None,
                 check_invariants: bool = False, stepping: str = "event",
                 progress: Callable[[float, int, int], None] | None = None,
                 policy: LoadedPolicy | None = None):
        self.sc = sc
        self.sumo = sumo
        self.grid = grid or sc.make_grid()
        self.check = check_invariants
        if stepping not in ("event", "every"):
            raise ValueError(f"stepping must be 'event' or 'every', got {stepping!r}")
        self.stepping = stepping
        self.progress = progress
        g = self.grid
        self.dt = sc.flight.step_s
        self.pmap = PatternMap(g.n_cells)
        self.timings = {"sumo_s": 0.0, "controller_s": 0.0, "routing_s": 0.0, "replans": 0,
                        "routes_unchanged": 0, "sumo_steps": 0, "costs_reused": 0,
                        "sumo_overruled": 0}
        self.rec = Recorder(g, self.pmap, sc.routing.window_s, record_plans=any(
            c.behaviour == "direct" for c in sc.fleet_classes()))
        self.edges = EdgeIndex(g)  # SUMO edge ids by (cell, i, j) and back, for speed
        self.aircraft: list[Aircraft] = []
        self.airborne: set[int] = set()
        self.holders: set[int] = set()
        self.veh = Vehicles(sumo, self.aircraft, self.airborne, check_invariants, self.dt)
        # the traffic-following law (docs/policies.md): k_t and the cost's following term
        self.policy = policy if policy is not None else load_policy(sc.kt)
        self.planner = Planner(sc, g, self.pmap, sumo, self.edges, self.rec, self.timings,
                               self.veh.to_hold_class, self.policy)
        self.closed = self.planner.closed
        self.sampler = OdSampler(g, sc.seed, {int(c) for c in np.flatnonzero(self.closed)})
        self.fleet = FleetSampler(sc)
        for rel in initial_releases(sc, g, self.sampler):
            new_aircraft(self.aircraft, g, rel, self.fleet)
        self.occ = Occupancy(g)
        self.entries = EntryQueue(sc, self.aircraft, self.occ, self.airborne, self.holders,
                                  g, self.veh.positions)
        self.n_arrived = 0
        self.kt = KtSchedule(sc, g, self.aircraft, self.airborne, self.veh.positions, self.rec,
                             check_invariants, stepping, self.policy)
        self.holding = Holding(sc, self.occ, self.holders, self.entries, self.rec)
        self.clock = EventClock(sc, self.aircraft, self.airborne, self.holders, self.occ,
                                self.entries, self.kt, stepping, self.sample)

    # -- set-up helpers -----------------------------------------------------------
    def setup_sumo(self) -> None:
        """Vehicle type, global efforts (sumo router) and closed cells."""
        self.veh.setup(self.sc.fleet_classes(), self.sc.fleet_on,
                       self.edges.cell_edges(np.flatnonzero(self.closed)), self.planner.effort)

    # -- movement -----------------------------------------------------------------
    def _leave_cell(self, a: Aircraft, exit_edge: int, t: float, k: int) -> None:
        """``a`` leaves its cell through ``exit_edge`` at ``t``: a traversal of the map."""
        self.pmap.record(a.cell, a.entry, exit_edge, t)
        self.rec.traversal(a, exit_edge, t)
        self.occ.leave(a.cell, t, k)
        self.entries.may_change = True

    def _cross(self, a: Aircraft, t: float, k: int, road: str, stopped: bool) -> None:
        """``a`` leaves its cell through ``a.exit`` at ``t`` into the neighbour."""
        g = self.grid
        j = a.exit
        seg_end = a.seg[-1]
        nb = self.occ.nb[a.cell][j]
        self._leave_cell(a, j, t, k)
        if self.check and self.occ.occupant[nb] >= 0:
            raise InvariantError(f"capacity: {a.id} enters cell {g.coord(nb)} at t={t:.2f} "
                                 f"occupied by {self.aircraft[self.occ.occupant[nb]].id}")
        self.occ.take(nb, a.idx)
        self.entries.may_change = True
        a.cross_into(nb, opposite(j), t)
        if a.direct:
            self._cross_direct(a, t, k, seg_end, stopped)
            return
        old_rest = a.seg[a.seg.index(road) + 1:]
        res = self.planner.decide(a, t, "enter", road, self.veh.step_T, old_rest=old_rest)
        if res is None:  # pragma: no cover - the graph is connected without exclusions
            raise RunError(f"{a.id}: no route from cell {g.coord(nb)} to its destination")
        plan, edges = res
        a.exit = plan.exit_edge
        a.phase = "fly"
        if self.planner.route_by_model and not self.veh.set_route(a, road, old_rest, edges):
            self.timings["routes_unchanged"] += 1
        self.sumo.release_stop(a.id, seg_end, stopped)
        self.veh.start_segment(a, edges, self.edges.n_edges(plan.crossings[0]))
        self.clock.schedule(a, k, self.veh.length(a.seg) + (a.v * (t - k * self.dt)))

    def _cross_direct(self, a: Aircraft, t: float, k: int, seg_end: str, stopped: bool) -> None:
        """A direct aircraft entered its next cell at ``t``: it flies on as planned (no
        decision; its SUMO route already holds the plan)."""
        if not a.plan_rest:  # pragma: no cover - a plan ends at the destination
            raise RunError(f"{a.id}: a direct aircraft in {self.grid.coord(a.cell)} has no "
                           f"plan left")
        crossing = a.plan_rest.pop(0)
        if crossing[:2] != (a.cell, a.entry):  # pragma: no cover - plans are paths
            raise InvariantError(f"{a.id}: direct plan continues with {crossing}, the "
                                 f"aircraft entered cell {a.cell} through edge {a.entry}")
        a.exit = crossing[2]
        a.phase = "fly"
        self.sumo.release_stop(a.id, seg_end, stopped)
        self.veh.start_segment(a, a.route_after, self.edges.n_edges(crossing))
        self.clock.schedule(a, k, self.veh.length(a.seg) + (a.v * (t - k * self.dt)))

    def _exit_airspace(self, a: Aircraft, t: float, k: int, stopped: bool) -> None:
        self._leave_cell(a, a.exit, t, k)
        self.sumo.release_stop(a.id, a.seg[-1], stopped)
        a.arrive(t)
        self.occ.last_progress_s = t
        self.airborne.discard(a.idx)
        self.holders.discard(a.idx)
        self.entries.may_change = True
        self.n_arrived += 1
        if self.sc.traffic.kind == "constant" and t < self.sc.traffic.duration_s:
            rel = Release(t, *self.sampler.draw())
            b = new_aircraft(self.aircraft, self.grid, rel, self.fleet)
            self.entries.enqueue(b)

    def _reach_exit(self, a: Aircraft, t: float, k: int, road: str) -> None:
        """``a`` reaches the midpoint of its exit edge at ``t`` (during step ``k``)."""
        a.path_m += self.veh.length(a.seg)
        if a.cell == a.dest_cell and a.exit == a.dest_edge:
            self._exit_airspace(a, t, k, stopped=False)
            return
        nb = self.occ.nb[a.cell][a.exit]
        if self.occ.is_free(nb, t):
            self._cross(a, t, k, road, stopped=False)
            return
        self.holding.start(a, t)

    def _try_release(self, a: Aircraft, k: int) -> None:
        """Holder ``a`` at step ``k``: cross, fly a replanned route, or go on holding, as
        the hold rules say (:class:`Holding`)."""
        T = k * self.dt
        action, excluded = self.holding.outcome(a, T)
        if action == WAIT:
            return
        road, stopped = self.veh.holder_state(a, T)
        if action == GO:
            self.holding.end(a, T)
            self._cross(a, T, k, road, stopped)
            return
        # hold timeout: replan from the same state with exclusions (docs/model.md section 5)
        res = self.planner.decide(a, T, "hold_timeout", road, self.veh.step_T,
                                  excluded=excluded, held=a.exit)
        if res is None:
            self.holding.no_plan(a, excluded)
            return
        plan, edges = res
        self.holding.end(a, T)
        s = self.sumo
        if self.planner.route_by_model:
            self.veh.to_hold_class(a)
            s.set_route(a.id, [road, *edges])
        s.release_stop(a.id, a.seg[-1], stopped)
        a.exit = plan.exit_edge
        a.phase = "holdmove"
        self.veh.start_segment(a, edges, 1)
        self.clock.schedule(a, k, self.veh.length(a.seg))

    def _enter(self, a: Aircraft, k: int, t_enter: float) -> None:
        g = self.grid
        if self.check and self.occ.occupant[a.origin_cell] >= 0:
            raise InvariantError(f"capacity: {a.id} enters its origin cell "
                                 f"{g.coord(a.origin_cell)} at t={t_enter:.2f} while occupied "
                                 f"by {self.aircraft[self.occ.occupant[a.origin_cell]].id}")
        self.occ.enter_airspace(a.origin_cell, a.idx, t_enter, k)
        self.entries.may_change = True
        self.clock.touched.add(a.idx)
        a.enter(t_enter)
        self.airborne.add(a.idx)
        mid = g.midpoints[a.origin_cell, a.origin_edge]
        self.veh.entrants[a.idx] = (float(mid[0]), float(mid[1]))
        self.kt.start(a, t_enter)
        q, r = g.coord(a.origin_cell)
        stub = entry_stub_id(q, r, a.origin_edge)
        if self.planner.effort is not None:
            # SUMO routes from the vehicle's first edge: insert on a placeholder, reroute
            self.sumo.add_vehicle(a.id, [stub, *self.planner.placeholder_edges(a, t_enter)],
                                  STUB_M, **self.veh.vtype(a))
        res = self.planner.decide(a, t_enter, "enter", stub, self.veh.step_T)
        if res is None:
            raise RunError(f"{a.id}: no route from its origin {g.coord(a.origin_cell)} edge "
                           f"{a.origin_edge} to its destination")
        plan, edges = res
        if self.planner.effort is None:
            self.sumo.add_vehicle(a.id, [stub, *edges], STUB_M, **self.veh.vtype(a))
        elif self.planner.route_by_model:  # SUMO's choice overruled (Planner._sumo_choice)
            self.sumo.set_route(a.id, [stub, *edges])
        a.exit = plan.exit_edge
        a.phase = "fly"
        self.veh.start_segment(a, edges, self.edges.n_edges(plan.crossings[0]))
        # at k+1 it stands at the origin midpoint
        self.clock.schedule(a, k + 1, self.veh.length(a.seg))

    def sample(self, T: float) -> None:
        # the mean k_t of the ownships in the airspace (direct aircraft have none)
        ac = self.aircraft
        self.rec.sample(T, [ac[i].kt for i in self.airborne if not ac[i].direct],
                        len(self.airborne),
                        self.entries.n_waiting, len(self.holders), self.n_arrived)

    # -- main loop ----------------------------------------------------------------
    def run(self) -> RunResult:
        """Run to the end: complete, gridlock, stalled, max_time or interrupted (SIGINT)."""
        return RunLoop(self).run()

    def check_conservation(self, T: float) -> None:
        """Every aircraft is exactly one of: not yet released, waiting, airborne, arrived;
        and the airborne ones occupy one cell each (with check_invariants, every step)."""
        entries, airborne, n_arrived = self.entries, self.airborne, self.n_arrived
        n_aircraft = len(self.aircraft)
        unreleased = entries.unreleased()
        total = unreleased + entries.n_waiting + len(airborne) + n_arrived
        if total != n_aircraft:
            raise InvariantError(
                f"conservation: at t={T:.2f} {unreleased} unreleased + {entries.n_waiting} "
                f"waiting + {len(airborne)} airborne + {n_arrived} arrived != "
                f"{n_aircraft} aircraft")
        occupied = self.occ.n_occupied()
        if len(airborne) != occupied:
            raise InvariantError(f"capacity: at t={T:.2f} {len(airborne)} aircraft in the "
                                 f"airspace but {occupied} cells occupied")

    def step(self, k: int) -> None:
        """The controller's work of step ``k`` (SUMO's state is the one at its start)."""
        T = k * self.dt
        every = self.stepping == "every"
        self.occ.new_step(k)
        due = self.clock.due(k)
        # k_t updates first: every aircraft sees the same positions at T
        due_kt = [self.aircraft[i] for i in due if self.aircraft[i].next_kt_s <= T + EPS_T]
        if due_kt:
            self.kt.update_due(due_kt, T)
        # then movement, in creation order; a holder that a change during this step may
        # free (Occupancy.holders_to_wake) is looked at in this step too if its turn has
        # not passed yet
        queue = list(due)
        heapq.heapify(queue)
        queued = set(due)
        while queue:
            idx = heapq.heappop(queue)
            a = self.aircraft[idx]
            if idx not in self.airborne:
                continue
            before = len(self.occ.changed_now)
            self._move(a, k, T, every)
            if not every and self.holders and len(self.occ.changed_now) != before:
                for h in self.occ.holders_to_wake(self.occ.changed_now, self.aircraft):
                    if h > idx and h not in queued:
                        queued.add(h)
                        self.clock.touched.add(h)
                        heapq.heappush(queue, h)
        self.entries.admit(k, self._enter)

    def _move(self, a: Aircraft, k: int, T: float, every: bool) -> None:
        if a.phase == "hold":
            # a holder's outcome depends only on its neighbours' occupancy and its
            # timeout, so it is looked at when those change (every step if asked)
            nbs = self.occ.nbsets[a.cell]
            if (every or k >= a.wake_step or not nbs.isdisjoint(self.occ.changed_prev)
                    or not nbs.isdisjoint(self.occ.changed_now)):
                self._try_release(a, k)
            return
        if a.due_step > k:
            return
        road = self.veh.road(a, T)
        rem = self.veh.remaining(a, road)
        if rem > a.v * self.dt + 1e-6:
            self.clock.schedule(a, k, rem)
            return
        self._reach_exit(a, T + rem / a.v, k, road)

    def result(self, status: str, end_s: float, wall_s: float, message: str) -> RunResult:
        return self.rec.result(status, end_s, wall_s, message, self.aircraft, self.holders,
                               dict(self.timings))
