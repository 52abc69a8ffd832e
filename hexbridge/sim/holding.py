"""The hold rules (docs/model.md section 5).

:class:`Holding` alone decides when an aircraft holds, when a holder may go on, when
its hold times out and which cells the replan after a timeout excludes: an
aircraft that reaches its exit while the neighbour across it is occupied holds at
the exit's midpoint; it crosses as soon as the neighbour is free; after
``holding.t_hold_s`` it replans from the held edge, excluding every occupied
neighbour (``exclude-occupied``; it keeps holding while none is free, unless it is in
its destination cell) or the one it waited for (``exclude-waited``). A replan that
found no plan is tried again only with other exclusions.
"""

from __future__ import annotations

import math

from ..model.config import Scenario
from .aircraft import EPS_T, NEVER, Aircraft
from .entry import EntryQueue
from .occupancy import Occupancy
from .recorder import Recorder

WAIT, GO, REPLAN = "wait", "go", "replan"


class Holding:
    """Holds and their outcomes (see the module docstring)."""

    def __init__(self, sc: Scenario, occ: Occupancy, holders: set[int], entries: EntryQueue,
                 recorder: Recorder):
        self.t_hold = sc.holding.t_hold_s
        self.exclude_occupied = sc.holding.policy == "exclude-occupied"
        self.dt = sc.flight.step_s
        self.occ = occ
        self.holders = holders
        self.rec = recorder
        self.entries = entries  # who may enter depends on the holders

    def start(self, a: Aircraft, t: float) -> None:
        """``a`` holds at the midpoint of its exit edge from ``t``."""
        a.phase = "hold"
        a.failed_exclusion = None
        a.hold_start = t
        a.held_edge = a.exit
        a.holds += 1
        self.holders.add(a.idx)
        self.entries.may_change = True
        a.wake_step = math.ceil((t + self.t_hold) / self.dt - 1e-9)

    def outcome(self, a: Aircraft, T: float) -> tuple[str, tuple[int, ...]]:
        """What holder ``a`` does at ``T`` (a step's start): (WAIT, ()), (GO, ()) into the
        cell it waits for, or (REPLAN, excluded cells) after a timeout."""
        if T < a.hold_start - EPS_T:
            return WAIT, ()
        occ = self.occ
        nb = occ.nb[a.cell][a.exit]
        if occ.is_free(nb, T):
            return GO, ()
        if T + EPS_T < a.hold_start + self.t_hold:
            return WAIT, ()
        if self.exclude_occupied:
            # "currently occupied" at T: a neighbour vacated later in this step counts
            inside = occ.nb_inside[a.cell]
            excluded = tuple(n for n in inside if not occ.is_free(n, T))
            if len(excluded) == len(inside) and a.cell != a.dest_cell:
                a.wake_step = NEVER  # keep holding; look again when occupancy changes
                return WAIT, ()
        else:
            excluded = (nb,)
        if a.failed_exclusion == excluded:
            return WAIT, ()  # same exclusions as the last failed replan: still no plan
        return REPLAN, excluded

    def no_plan(self, a: Aircraft, excluded: tuple[int, ...]) -> None:
        """The replan with ``excluded`` found no plan: whether one exists depends only on
        the exclusions (costs are finite and floored), so wait for them to change."""
        a.failed_exclusion = excluded
        a.wake_step = NEVER

    def end(self, a: Aircraft, T: float) -> None:
        """``a``'s hold ends at ``T`` (it crosses, or flies its replanned route)."""
        a.failed_exclusion = None
        a.hold_s += T - a.hold_start
        self.rec.hold(a, T)
        self.holders.discard(a.idx)
        self.entries.may_change = True
        a.hold_start = math.nan
        a.still_pos = None
