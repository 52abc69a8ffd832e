"""Occupancy of the cells: one aircraft per cell (docs/model.md section 5).

:class:`Occupancy` alone decides whether a cell may be entered at a time: it is free
when nobody is in it and its last occupant left no later than that time. It also
keeps which cells changed in this step and the one before (the holders waiting for
them look again), when an aircraft last changed cell (the gridlock rule) and when one
last entered or left the airspace (the stall rule).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..model.geometry import HexGrid
from .aircraft import EPS_T, NEVER, Aircraft


class Occupancy:
    """Who is in which cell, and since when each cell is free (see the module docstring)."""

    def __init__(self, grid: HexGrid):
        n = grid.n_cells
        # plain lists: read a few times per event, where a numpy scalar costs more
        self.occupant: list[int] = [-1] * n  # aircraft index in the cell, -1 when free
        self.left_at: list[float] = [-math.inf] * n  # when its last occupant left it
        self.last_change_s = 0.0  # an aircraft last changed cell (entered, crossed, left)
        self.last_progress_s = 0.0  # an aircraft last entered or left the airspace
        self.changed_step = -1  # step at which occupancy last changed
        self.changed_now: set[int] = set()  # cells whose occupancy changed this step
        self.changed_prev: set[int] = set()  # ... and in the step before
        self.nb = grid.neighbours.tolist()  # neighbour of (cell, edge) as ints, -1 outside
        self.nb_inside = [[x for x in row if x >= 0] for row in self.nb]
        self.nbsets = [frozenset(int(x) for x in grid.neighbours[c] if x >= 0)
                       for c in range(n)]

    def is_free(self, cell: int, t: float) -> bool:
        return self.occupant[cell] < 0 and self.left_at[cell] <= t + EPS_T

    def new_step(self, k: int) -> None:
        """Step ``k`` begins: this step's changes become the previous step's."""
        self.changed_prev = self.changed_now if self.changed_step == k - 1 else set()
        self.changed_now = set()

    def leave(self, cell: int, t: float, k: int) -> None:
        """The occupant of ``cell`` leaves it at ``t`` (during step ``k``)."""
        self.changed_now.add(cell)
        self.occupant[cell] = -1
        self.left_at[cell] = t
        self.last_change_s = t
        self.changed_step = k

    def take(self, cell: int, idx: int) -> None:
        """Aircraft ``idx`` is in ``cell`` from now on."""
        self.occupant[cell] = idx
        self.changed_now.add(cell)

    def enter_airspace(self, cell: int, idx: int, t: float, k: int) -> None:
        """Aircraft ``idx`` enters the airspace in ``cell`` at ``t`` (during step ``k``)."""
        self.take(cell, idx)
        self.last_change_s = t
        self.last_progress_s = t
        self.changed_step = k

    def holders_to_wake(self, cells: set[int], aircraft: Sequence[Aircraft]) -> set[int]:
        """The holders whose outcome a change of ``cells`` may change: those waiting for
        one of them, and those next to one that wait for any neighbour to change (wake
        step NEVER). Until its timeout a holder's outcome depends only on the cell it
        waits for (:meth:`hexbridge.sim.holding.Holding.outcome`)."""
        out: set[int] = set()
        occ = self.occupant
        nbsets = self.nbsets
        nb = self.nb
        for c in cells:
            for n in nbsets[c]:
                o = occ[n]
                if o >= 0:
                    h = aircraft[o]
                    if h.phase == "hold" and (nb[n][h.exit] == c or h.wake_step == NEVER):
                        out.add(o)
        return out

    def n_occupied(self) -> int:
        return sum(1 for o in self.occupant if o >= 0)
