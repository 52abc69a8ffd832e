"""Entries (docs/model.md section 5): first come first served per origin, holders first, the
entry limits (``max_in_airspace``, ``max_density_at_origin``)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from ..index import Aircraft, RunIndex


def check_entries(ix: RunIndex) -> None:
    """docs/model.md section 5: entrants queue first come first served per origin, never take a cell
    an airborne aircraft is holding for, respect ``max_in_airspace``."""
    ix.require("aircraft", "holds")
    tol, dt = ix.tol, ix.dt
    h_start, h_end, h_edge, h_cell = ix.h.start, ix.h.end, ix.h.edge, ix.h.cell
    by_origin: dict[int, list[Aircraft]] = {}
    for a in ix.order:
        by_origin.setdefault(a.origin_cell, []).append(a)
    for c, lst in by_origin.items():
        lst.sort(key=lambda a: (a.release_s, a.row))
        last_entry = -math.inf
        waiting_before: Aircraft | None = None
        for a in lst:
            if a.status == "waiting":
                waiting_before = waiting_before or a
                continue
            if waiting_before is not None and waiting_before.release_s < a.entry_s - dt - tol:
                raise ix.fail("entry", a.id, c, a.entry_s,
                              f"entered before {waiting_before.id}, released earlier "
                              f"and still waiting")
            if a.entry_s < last_entry - tol:
                raise ix.fail("entry", a.id, c, a.entry_s,
                              "entered before an aircraft released earlier at the same "
                              "origin (first come, first served)")
            last_entry = a.entry_s
    # holders go first
    targets: dict[int, list[int]] = {}
    g = ix.g
    for k in range(len(h_start)):
        nb = int(g.neighbours[int(h_cell[k]), int(h_edge[k])])
        targets.setdefault(nb, []).append(k)
    for a in ix.order:
        if a.status == "waiting":
            continue
        T = a.entry_s - dt  # the step at which it was admitted
        for k in targets.get(a.origin_cell, []):
            if h_start[k] < T + dt - tol and h_end[k] > T + tol:
                raise ix.fail("entry", a.id, a.origin_cell, a.entry_s,
                              f"entered while {ix.t['holds']['aircraft_id'].iat[k]} "
                              f"was holding to enter the cell")
    _density_entries(ix)
    limit = ix.sc.holding.max_in_airspace
    if limit:
        for a, inside in _in_airspace_at_entries(ix):
            if inside >= limit:
                raise ix.fail("entry", a.id, a.origin_cell, a.entry_s,
                              f"entered with {inside} aircraft in the airspace, "
                              f"max_in_airspace is {limit}")


def _in_airspace_at_entries(ix: RunIndex) -> Iterator[tuple[Aircraft, int]]:
    """Every aircraft that entered, in admission order, with the aircraft in the airspace
    when it was admitted: a lower bound, since every aircraft that may have left by the
    admitting step counts as gone."""
    dt, tol = ix.dt, ix.tol
    entered = sorted((a for a in ix.order if a.status != "waiting"),
                     key=lambda a: (a.entry_s, a.release_s, a.row))
    exits = np.sort([a.exit_s for a in entered if a.status == "arrived"])
    for n, a in enumerate(entered):
        T = a.entry_s - dt  # the step at which it was admitted
        yield a, n - int(np.searchsorted(exits, T + dt + tol, "right"))


def _density_entries(ix: RunIndex) -> None:
    """docs/model.md, Extensions: with ``holding.max_density_at_origin`` and a range disc that
    covers the airspace (the density is then the aircraft in the airspace over the
    clipped area, the same at every origin), no entrant was admitted at or above it.
    (With a smaller disc the density needs positions, which the tables do not hold.)"""
    from ...model.kt import centre_area, range_covers_airspace

    mdo = ix.sc.holding.max_density_at_origin
    if not mdo or not range_covers_airspace(ix.g, ix.sc.kt.range_miles, 0.01):
        return
    area = centre_area(ix.g, ix.sc.kt.range_miles)
    for a, inside in _in_airspace_at_entries(ix):
        if inside / area >= mdo:
            raise ix.fail("entry", a.id, a.origin_cell, a.entry_s,
                          f"entered at a density of {inside / area:.6g} per sq mi around "
                          f"its origin, max_density_at_origin is {mdo:g}")
