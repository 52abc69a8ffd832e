"""The entry queue: aircraft released but not yet in the airspace (docs/model.md section 5).

:class:`EntryQueue` alone decides who enters when: an aircraft waits outside until
its origin cell is free and no airborne aircraft is holding to enter that cell;
each origin cell has its own queue, first come first served (release time, then
creation); the heads of the queues go in release order, which matters for the
self-limitation rule (``holding.max_in_airspace``: admit only while fewer are in
the airspace).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np

from ..model.config import Scenario
from ..model.geometry import HexGrid
from ..model.kt import _clipped_areas, range_covers_airspace
from .aircraft import EPS_T, Aircraft
from .occupancy import Occupancy

# as in kt_schedule: lanes lie within this of the cells
POS_MARGIN_MI = 0.01

Positions = Callable[[], dict[int, tuple[float, float]]]


class EntryQueue:
    """Releases, waiting queues and admissions (see the module docstring)."""

    def __init__(self, sc: Scenario, aircraft: Sequence[Aircraft], occ: Occupancy,
                 airborne: set[int], holders: set[int], grid: HexGrid | None = None,
                 positions: Positions | None = None):
        self.dt = sc.flight.step_s
        self.limit = sc.holding.max_in_airspace
        # density-limited entry (docs/model.md, Extensions): aircraft in the airspace within R_s of
        # the origin midpoint over the clipped-disc area there (docs/model.md section 8)
        self.max_density = sc.holding.max_density_at_origin
        self.density_wait = False  # a waiter was held back by the density in this step
        if self.max_density:
            assert grid is not None and positions is not None
            self.range_mi = sc.kt.range_miles
            self.positions = positions
            mids = grid.midpoints[grid.boundary[:, 0], grid.boundary[:, 1]]
            self.mid = {(int(c), int(e)): (float(x), float(y)) for (c, e), (x, y)
                        in zip(grid.boundary.tolist(), mids.tolist(), strict=True)}
            areas = _clipped_areas(grid, np.asarray(mids, dtype=np.float64), self.range_mi)
            self.area = {(int(c), int(e)): float(A)
                         for (c, e), A in zip(grid.boundary.tolist(), areas, strict=True)}
            # a range disc that covers the airspace counts every aircraft in it
            self.whole = range_covers_airspace(grid, self.range_mi, POS_MARGIN_MI)
        self.aircraft = aircraft
        self.occ = occ
        self.airborne = airborne
        self.holders = holders
        # entry queues per origin cell, first come first served (release time, creation)
        self.queues: dict[int, deque[int]] = {}
        self.n_waiting = 0
        self.pending = sorted(range(len(aircraft)), key=lambda k: (aircraft[k].release_s, k))
        self.pending_pos = 0
        self.may_change = True  # occupancy, queues or holders changed since the last look

    def unreleased(self) -> int:
        return len(self.pending) - self.pending_pos

    def next_release_step(self, k: int) -> int | None:
        """The first step after ``k`` in which a not yet released aircraft is released."""
        if self.pending_pos >= len(self.pending):
            return None
        rel = self.aircraft[self.pending[self.pending_pos]].release_s
        return max(k + 1, math.ceil(rel / self.dt - 1e-9))

    def enqueue(self, a: Aircraft) -> None:
        """``a`` is released: it waits in the queue of its origin cell."""
        a.status = "waiting"
        q = self.queues.setdefault(a.origin_cell, deque())
        # keep (release time, creation) order: aircraft spawned in one step (constant
        # traffic) are created in processing order, not in order of their release times
        key = (a.release_s, a.idx)
        k = len(q)
        while k and (self.aircraft[q[k - 1]].release_s, q[k - 1]) > key:
            k -= 1
        q.insert(k, a.idx)
        self.n_waiting += 1
        self.may_change = True

    def origin_density(self, a: Aircraft) -> float:
        """Aircraft per sq mi in the airspace within R_s of ``a``'s origin midpoint (the
        entrant itself not counted: it is not in the airspace yet)."""
        key = (a.origin_cell, a.origin_edge)
        if self.whole:
            n = len(self.airborne)
        else:
            x, y = self.mid[key]
            r2 = self.range_mi
            n = sum(1 for px, py in self.positions().values()
                    if math.hypot(px - x, py - y) <= r2)
        return n / self.area[key]

    def _blocked_cells(self) -> set[int]:
        """Cells that an airborne aircraft is holding to enter (they go first)."""
        ac, nb = self.aircraft, self.occ.nb
        return {nb[ac[h].cell][ac[h].exit] for h in self.holders}

    def admit(self, k: int, enter: Callable[[Aircraft, int, float], None]) -> None:
        """At the end of step ``k``: release the aircraft due, then ``enter(a, k, t)``
        every queue head that may enter at ``t`` (the next step's start)."""
        T = k * self.dt
        while self.pending_pos < len(self.pending):
            a = self.aircraft[self.pending[self.pending_pos]]
            if a.release_s > T + EPS_T:
                break
            self.enqueue(a)
            self.pending_pos += 1
        if not self.n_waiting or not (self.may_change or self.density_wait):
            # who may enter depends only on occupancy, the queues and the holders (a
            # cell vacated during a step is free at its end): nothing changed, nobody can
            return
        limit = self.limit
        if limit and len(self.airborne) >= limit:
            # self-limitation: nobody enters while the airspace is full (every head would
            # be passed over below); the next change looks again
            self.density_wait = False
            self.may_change = False
            return
        # only the head of each cell's queue can enter (one aircraft per cell); heads
        # go in release order, which matters for the self-limitation rule
        heads = sorted((self.aircraft[q[0]].release_s, q[0]) for q in self.queues.values())
        blocked: set[int] | None = None
        self.density_wait = False
        t_enter = T + self.dt
        for _rel, idx in heads:
            if limit and len(self.airborne) >= limit:
                break  # full: the other heads wait too
            a = self.aircraft[idx]
            c = a.origin_cell
            if not self.occ.is_free(c, t_enter):
                continue
            if blocked is None:  # only needed once a head finds its cell free
                blocked = self._blocked_cells()
            if c in blocked:
                continue
            if self.max_density and self.origin_density(a) >= self.max_density:
                # positions change every step: look again at the next one (with a disc
                # that covers the airspace only an entry or an exit changes the count)
                self.density_wait = not self.whole
                continue
            q = self.queues[c]
            q.popleft()
            if not q:
                del self.queues[c]
            self.n_waiting -= 1
            enter(a, k, t_enter)
        self.may_change = False  # every head was looked at with what is now
