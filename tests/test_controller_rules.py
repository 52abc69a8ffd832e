"""The controller's rules without SUMO: a test double of the vehicle kernel
(tests/kernel_double.py) stands in for libsumo. The coupling itself stays tested on
real SUMO (tests/test_cosim.py, tests/test_hold_rules.py, ...)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from kernel_double import KernelDouble

from hexbridge.errors import InvariantError
from hexbridge.model.config import load_scenario
from hexbridge.sim.controller import Controller

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.toml"


def controller(check: bool = True, **overrides) -> tuple[Controller, KernelDouble]:
    sc = load_scenario(DEMO, overrides)
    kernel = KernelDouble()
    ctl = Controller(sc, kernel, check_invariants=check)
    ctl.setup_sumo()
    return ctl, kernel


def test_entering_an_occupied_origin_cell_breaks_capacity():
    """The capacity check of an entry runs before the entrant is placed (it used to run
    after, when the cell's occupant was already the entrant, and could never fail)."""
    ctl, kernel = controller()
    a, b = ctl.aircraft[0], ctl.aircraft[1]
    ctl.occ.take(a.origin_cell, b.idx)
    with pytest.raises(InvariantError, match="capacity"):
        ctl._enter(a, 0, 1.0)
    assert kernel.commands("add_vehicle") == []


def test_an_entry_into_a_free_cell_inserts_the_vehicle():
    ctl, kernel = controller()
    a = ctl.aircraft[0]
    ctl._enter(a, 0, 1.0)
    assert ctl.occ.occupant[a.origin_cell] == a.idx and a.status == "airborne"
    (_, vid, edges), = kernel.commands("add_vehicle")
    assert vid == a.id and edges[0].startswith("in")


# -- the parts, each on its own ---------------------------------------------------------

from hexbridge.model.kt import KtCurve, centre_area  # noqa: E402
from hexbridge.model.patternmap import PatternMap  # noqa: E402
from hexbridge.model.traffic import FleetSampler, Release  # noqa: E402
from hexbridge.sim.entry import EntryQueue  # noqa: E402
from hexbridge.sim.fleet import new_aircraft  # noqa: E402
from hexbridge.sim.holding import GO, NEVER, REPLAN, WAIT, Holding  # noqa: E402
from hexbridge.sim.kt_schedule import KtSchedule  # noqa: E402
from hexbridge.sim.occupancy import Occupancy  # noqa: E402
from hexbridge.sim.recorder import Recorder  # noqa: E402


class Parts:
    """A scenario's fleet, occupancy, entry queue, holding and k_t schedule, no SUMO."""

    def __init__(self, **overrides):
        self.sc = load_scenario(DEMO, overrides)
        self.grid = self.sc.make_grid()
        self.aircraft = []
        self.airborne, self.holders = set(), set()
        self.occ = Occupancy(self.grid)
        self.rec = Recorder(self.grid, PatternMap(self.grid.n_cells), 500.0)
        self.positions = {}

    def entries(self):
        return EntryQueue(self.sc, self.aircraft, self.occ, self.airborne, self.holders)

    def holding(self, entries=None):
        return Holding(self.sc, self.occ, self.holders, entries or self.entries(), self.rec)

    def kt(self):
        return KtSchedule(self.sc, self.grid, self.aircraft, self.airborne,
                          lambda: dict(self.positions), self.rec, True, "event")

    def add(self, release_s, origin, dest=None):
        """An aircraft from boundary edge ``origin`` (to the opposite side by default)."""
        nb = self.grid.n_boundary
        return new_aircraft(self.aircraft, self.grid,
                            Release(release_s, origin, (origin + nb // 2) % nb
                                    if dest is None else dest), FleetSampler(self.sc))

    def place(self, a, cell, exit_edge):
        """``a`` airborne in ``cell``, flying to ``exit_edge``."""
        a.status, a.cell, a.exit, a.entry = "airborne", cell, exit_edge, 0
        self.airborne.add(a.idx)
        self.occ.take(cell, a.idx)


def admitted(entries, k):
    """Who enters at the end of step ``k`` (and at what time); they take their cells."""
    out = []

    def enter(a, k_, t):
        out.append((a.id, t))
        entries.occ.take(a.origin_cell, a.idx)
        entries.airborne.add(a.idx)

    entries.admit(k, enter)
    return out


def test_entry_waits_for_a_free_origin_cell_first_come_first_served():
    p = Parts()
    early, late = p.add(0.0, 0), p.add(5.0, 0)  # the same origin edge, so the same cell
    entries = p.entries()
    blocker = p.add(0.0, p.grid.n_boundary // 2)  # airborne already, not in the queue
    p.place(blocker, early.origin_cell, 0)
    assert admitted(entries, 10) == []  # occupied: both wait, in release order
    assert [p.aircraft[i].id for i in entries.queues[early.origin_cell]] == [early.id, late.id]
    p.occ.leave(early.origin_cell, 10.5, 10)
    entries.may_change = True
    assert admitted(entries, 11) == [(early.id, 12.0)]  # enters at the next step's start
    assert entries.n_waiting == 1 and late.status == "waiting"


def test_entry_gives_way_to_an_aircraft_holding_to_enter_the_cell():
    p = Parts()
    a = p.add(0.0, 0)
    cell = a.origin_cell
    nb = next(c for c in range(p.grid.n_cells) if cell in p.occ.nb[c])
    entries = p.entries()
    holder = p.add(0.0, p.grid.n_boundary // 2)
    p.place(holder, nb, p.occ.nb[nb].index(cell))
    p.holders.add(holder.idx)
    assert admitted(entries, 0) == []
    p.holders.clear()
    entries.may_change = True
    assert admitted(entries, 1) == [(a.id, 2.0)]


def test_entry_respects_the_self_limitation():
    p = Parts(**{"holding.max_in_airspace": 1})
    a, b = p.add(0.0, 0), p.add(0.0, 3)
    entries = p.entries()
    assert admitted(entries, 0) == [(a.id, 1.0)]  # heads in release order, then creation
    entries.may_change = True
    assert admitted(entries, 1) == [] and b.status == "waiting"  # one in the airspace


def test_a_blocked_aircraft_holds_until_the_timeout():
    p = Parts(**{"holding.t_hold_s": 150.0})
    a, other = p.add(0.0, 0), p.add(0.0, 3)
    cell = 0
    exit_edge = next(j for j in range(6) if p.occ.nb[cell][j] >= 0)
    ahead = p.occ.nb[cell][exit_edge]
    p.place(a, cell, exit_edge)
    p.place(other, ahead, 0)
    a.seg = ["c0_0_01"]
    h = p.holding()
    h.start(a, 40.5)
    assert a.phase == "hold" and a.holds == 1 and a.idx in p.holders
    assert a.wake_step == 191  # ceil(40.5 + 150)
    assert h.outcome(a, 100.0) == (WAIT, ())  # neighbour occupied, no timeout yet
    action, excluded = h.outcome(a, 191.0)  # timeout: every occupied neighbour excluded
    assert action == REPLAN and excluded == (ahead,)
    h.no_plan(a, excluded)
    assert a.wake_step == NEVER and h.outcome(a, 200.0) == (WAIT, ())  # same exclusions
    p.occ.leave(ahead, 201.0, 201)
    assert h.outcome(a, 202.0) == (GO, ())
    h.end(a, 202.0)
    assert a.hold_s == pytest.approx(161.5) and a.idx not in p.holders
    assert p.rec.hold_rows[-1]["end_s"] == 202.0


def test_a_holder_with_every_neighbour_occupied_keeps_holding():
    p = Parts()
    a = p.add(0.0, 0)
    cell = p.grid.index[(0, 0)]  # the centre: six neighbours
    assert a.dest_cell != cell
    p.place(a, cell, 0)
    for n in p.occ.nb_inside[cell]:
        p.place(p.add(0.0, 1), n, 0)
    h = p.holding()
    h.start(a, 0.0)
    assert h.outcome(a, 200.0) == (WAIT, ()) and a.wake_step == NEVER


def test_exclude_waited_excludes_only_the_cell_waited_for():
    p = Parts(**{"holding.policy": "exclude-waited"})
    a = p.add(0.0, 0)
    cell = p.grid.index[(0, 0)]
    p.place(a, cell, 2)
    for n in p.occ.nb_inside[cell]:
        p.place(p.add(0.0, 1), n, 0)
    h = p.holding()
    h.start(a, 0.0)
    assert h.outcome(a, 200.0) == (REPLAN, (p.occ.nb[cell][2],))


def test_fixed_kt_is_the_configured_value():
    p = Parts(**{"kt.mode": "fixed", "kt.value": 2.5})
    a = p.add(0.0, 0)
    kt = p.kt()
    kt.start(a, 12.0)
    assert a.kt == 2.5 and a.next_kt_s == 112.0
    assert math.isnan(p.rec.kt_rows[-1]["rho"]) and kt.virtual


def test_adaptive_kt_over_the_whole_airspace_needs_no_position():
    p = Parts()  # 19 cells, R_s = 50 mi: every disc covers the airspace
    kt = p.kt()
    assert kt.whole_airspace
    fleet = [p.add(0.0, b) for b in range(4)]
    for a in fleet:
        p.airborne.add(a.idx)
    p.positions = {a.idx: (0.0, 0.0) for a in fleet}  # the check compares with these
    kt.update(fleet, 50.0)
    rho = 4 / centre_area(p.grid, 50.0)
    want = KtCurve(p.sc.kt.k_max, p.sc.kt.slope, p.sc.kt.intercept)(rho)
    assert [a.kt for a in fleet] == [want] * 4
    assert p.rec.kt_rows[-1]["rho"] == rho


def test_kt_updates_come_every_update_interval():
    p = Parts(**{"kt.mode": "fixed", "kt.value": 1.0, "kt.update_s": 100.0})
    a = p.add(0.0, 0)
    p.airborne.add(a.idx)
    kt = p.kt()
    kt.start(a, 7.0)
    assert kt.next_step() == 107 and kt.pop_due(106) == [] and kt.pop_due(107) == [a.idx]
    kt.update_due([a], 107.0)
    assert a.next_kt_s == 207.0 and kt.next_step() == 207


def test_a_held_aircraft_replans_on_a_hold_edge_through_the_kernel():
    """The hold rule carried out by the controller: at the timeout the aircraft is
    replanned from its held edge, switched to the hold class and routed on a hold edge."""
    ctl, kernel = controller(**{"holding.t_hold_s": 30.0})
    a, b = ctl.aircraft[0], ctl.aircraft[1]
    ctl._enter(a, 0, 1.0)
    nb = ctl.occ.nb[a.cell][a.exit]
    ctl.occ.take(nb, b.idx)  # the cell ahead is taken
    ctl.airborne.add(b.idx)
    kernel.roads[a.id] = a.seg[-1]
    ctl._reach_exit(a, 20.0, 19, a.seg[-1])
    assert a.phase == "hold" and a.idx in ctl.holders and a.held_edge == a.exit
    kernel.stopped.add(a.id)
    ctl._try_release(a, 50)
    last = ctl.rec.decisions[-1]
    assert last["reason"] == "hold_timeout" and nb in last["excluded_cells"]
    assert a.phase == "holdmove" and kernel.vclass[a.id] == "custom1"
    (_, _, route), = kernel.commands("set_route")[-1:]
    assert route[1].startswith("h") and kernel.commands("release_stop")[-1][3] is True
