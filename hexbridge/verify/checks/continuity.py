"""Continuity (docs/model.md sections 4, 5): each aircraft's traversals chain from its origin
to its destination; capacity (docs/model.md section 5): one aircraft per cell at a time."""

from __future__ import annotations

from ...model.geometry import opposite
from ..index import Aircraft, RunIndex, col


def _chain(ix: RunIndex, a: Aircraft) -> None:
    """The traversals of ``a``, by exit time, chain from its origin at its entry time
    to its destination edge (if it arrived) or to its open stay."""
    g, tol, fail, tv = ix.g, ix.tol, ix.fail, ix.tv
    rows = tv.rows_by_ac.get(a.id, [])
    if a.status == "waiting":
        if rows:
            raise fail("continuity", a.id, a.origin_cell, tv.t1[rows[0]],
                       "never entered but has traversals")
        return
    cell, entry, t_in = a.origin_cell, a.origin_edge, a.entry_s
    for k in rows:
        c, t0, t1 = int(tv.cell[k]), tv.t0[k], tv.t1[k]
        if c != cell or int(tv.ent[k]) != entry:
            raise fail("continuity", a.id, c, t0,
                       f"traversal enters through edge {int(tv.ent[k])}; the aircraft "
                       f"is in {g.coord(cell)} through edge {entry}")
        if abs(t0 - t_in) > tol:
            raise fail("continuity", a.id, c, t0,
                       f"enters at {t0:.6f} s, previous exit at {t_in:.6f} s")
        if not t1 > t0:
            raise fail("continuity", a.id, c, t1, "leaves before it entered")
        j = int(tv.exi[k])
        nb = int(g.neighbours[c, j])
        if nb < 0:
            if (c, j) != (a.dest_cell, a.dest_edge):
                raise fail("continuity", a.id, c, t1,
                           f"leaves the airspace through edge {j}, not its "
                           f"destination {g.coord(a.dest_cell)} edge {a.dest_edge}")
            if k != rows[-1]:
                raise fail("continuity", a.id, c, t1, "has traversals after leaving the airspace")
            cell = -1
        else:
            cell, entry = nb, opposite(j)
        t_in = float(t1)
    if a.status == "arrived":
        if cell != -1:
            raise fail("continuity", a.id, cell if cell >= 0 else None, a.exit_s,
                       "arrived but its last traversal does not leave through its "
                       "destination edge")
        if abs(t_in - a.exit_s) > tol:
            raise fail("continuity", a.id, a.dest_cell, a.exit_s,
                       f"exit_s {a.exit_s:.6f} != last traversal's {t_in:.6f}")
    elif cell == -1:
        raise fail("continuity", a.id, a.dest_cell, t_in,
                   f"left the airspace but has status {a.status}")


def check_continuity(ix: RunIndex) -> None:
    """docs/model.md sections 4, 5: each aircraft's traversals, ordered by exit time, start at its
    origin at its entry time, pass each exit edge into the neighbour through ``(e + 3) % 6``
    at the same instant, and an arrived aircraft leaves through its destination edge
    at its exit time; the aircraft table's ``cells`` counts the crossings."""
    ix.require("aircraft", "traversals")
    for a in ix.order:
        _chain(ix, a)
    cells = col(ix.t["aircraft"], "cells")
    for a in ix.order:
        if int(cells[a.row]) != len(a.crossings):
            raise ix.fail("continuity", a.id, a.origin_cell, a.entry_s,
                          f"cells = {int(cells[a.row])}, crossed {len(a.crossings)}")


def check_capacity(ix: RunIndex) -> None:
    """docs/model.md section 5: per cell, the occupancy intervals ``[enter, exit)`` of the
    traversals plus the open stays of the aircraft still in the airspace never overlap (touching
    ends allowed, ``tol_s``)."""
    ix.require("aircraft", "traversals")
    for c, iv in ix.occ.items():
        for (s0, e0, a0), (s1, _e1, a1) in zip(iv, iv[1:], strict=False):
            if s1 < e0 - ix.tol:
                raise ix.fail("capacity", a1, c, s1,
                              f"enters while {a0} occupies the cell [{s0:.3f}, {e0:.3f}) s")
