"""One function per invariant of :mod:`hexbridge.verify.invariants`, each reading a
:class:`~hexbridge.verify.index.RunIndex` only and raising the first
:class:`~hexbridge.errors.InvariantError` it finds. Each first raises the
structural error found building the parts of the index it reads
(:meth:`RunIndex.require`), so any one can run alone."""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from ..model import costs as costs_mod
from ..model import entropy as entropy_mod
from ..model.geometry import MILE_M, N_EDGES, opposite
from ..model.kt import KtCurve
from ..model.patternmap import PatternMap
from ..model.policies import (
    Curve,
    Fixed,
    call_following,
    following_costs,
    following_hold_costs,
    load_policy,
    spec_of,
)
from ..model.router import Router
from .index import Aircraft, RunIndex, as_float, col

STATUSES = ("arrived", "in_airspace", "gridlock", "waiting")  # of aircraft
COST_RTOL = 1e-6  # relative tolerance of path costs
LEN_TOL_M = 0.01  # per SUMO edge: netconvert writes lengths with 2 decimals


# -- conservation (docs/model.md section 10) ---------------------------------------------


def _aircraft_row(ix: RunIndex, a: Aircraft, row: Any) -> None:
    """One aircraft record (``row``, of the table's ``itertuples``): status, boundary
    edges, consistent times."""
    g, tol, fail, dt = ix.g, ix.tol, ix.fail, ix.dt
    aid, st = a.id, a.status
    if st not in STATUSES:
        raise fail("conservation", aid, None, None,
                   f"status {st!r} is not one of {', '.join(STATUSES)}")
    for nm, c, e in (("origin", a.origin_cell, a.origin_edge),
                     ("destination", a.dest_cell, a.dest_edge)):
        if not 0 <= e < N_EDGES or g.neighbours[c, e] >= 0:
            raise fail("conservation", aid, c, row.release_s,
                       f"{nm} edge {e} is not a boundary edge")
    oc, dc = a.origin_cell, a.dest_cell
    if (oc, a.origin_edge) == (dc, a.dest_edge):
        raise fail("conservation", aid, oc, row.release_s,
                   "origin and destination are the same edge")
    rel, ent, ext = a.release_s, a.entry_s, a.exit_s
    if not math.isfinite(rel) or rel < -tol:
        raise fail("conservation", aid, oc, rel, f"release time {rel!r}")
    entered = st != "waiting"
    if entered != math.isfinite(ent):
        raise fail("conservation", aid, oc, ent, f"status {st} with entry time {ent!r}")
    if (st == "arrived") != math.isfinite(ext):
        raise fail("conservation", aid, dc, ext, f"status {st} with exit time {ext!r}")
    if entered:
        if ent < rel - tol:
            raise fail("conservation", aid, oc, ent, f"entered before its release at {rel:.3f} s")
        if abs(ent / dt - round(ent / dt)) > 1e-6:
            raise fail("conservation", aid, oc, ent, "entry time is not a SUMO step time")
        if abs(float(row.entry_delay_s) - (ent - rel)) > tol:
            raise fail("conservation", aid, oc, ent,
                       f"entry_delay_s {row.entry_delay_s!r} != entry - release {ent - rel:.6f}")
    if st == "arrived":
        if not ext > ent:
            raise fail("conservation", aid, dc, ext, "exit not after entry")
        if abs(float(row.travel_s) - (ext - ent)) > tol:
            raise fail("conservation", aid, dc, ext,
                       f"travel_s {row.travel_s!r} != exit - entry {ext - ent:.6f}")
    elif not math.isnan(float(row.travel_s)):
        raise fail("conservation", aid, oc, ent, f"status {st} with travel_s {row.travel_s!r}")


def check_conservation(ix: RunIndex) -> None:
    """docs/model.md section 10: every aircraft of the release schedule is in the aircraft table
    once, with a valid status and consistent times, in the scenario's release order."""
    ix.require("aircraft")
    for a, row in zip(ix.order, ix.t["aircraft"].itertuples(index=False), strict=True):
        _aircraft_row(ix, a, row)
    statuses = {a.status for a in ix.order}
    if "gridlock" in statuses and "in_airspace" in statuses:
        raise ix.fail("conservation", None, None, None,
                      "both 'gridlock' and 'in_airspace' aircraft in one run")
    tr = ix.sc.traffic
    if tr.kind == "pairs":
        _schedule_pairs(ix)
        return
    _schedule_drawn(ix)
    if tr.kind == "sweep":
        _schedule_sweep(ix)
    elif tr.kind in ("batches", "releases"):
        _schedule_times(ix)
    else:
        _schedule_constant(ix)


def _schedule_pairs(ix: RunIndex) -> None:
    """Pairs traffic: the aircraft are the pairs, by release time."""
    tr, g, tol = ix.sc.traffic, ix.g, ix.tol
    want = sorted(range(len(tr.pairs)), key=lambda k: (tr.pairs[k].release_s, k))
    if len(ix.order) != len(want):
        raise ix.fail("conservation", None, None, None,
                      f"{len(ix.order)} aircraft for {len(want)} pairs")
    for a, k in zip(ix.order, want, strict=True):
        p = tr.pairs[k]
        o = (*g.coord(a.origin_cell), a.origin_edge)
        d = (*g.coord(a.dest_cell), a.dest_edge)
        if abs(a.release_s - p.release_s) > tol or o != tuple(p.origin) or d != tuple(p.dest):
            raise ix.fail("conservation", a.id, a.origin_cell, a.release_s,
                          f"is {o}->{d} released {a.release_s:g} s; pair {k} is "
                          f"{tuple(p.origin)}->{tuple(p.dest)} at {p.release_s:g} s")


def _closed(ix: RunIndex) -> set[int]:
    return {ix.g.index[(q, r)] for q, r in ix.sc.grid.closed}


def _schedule_drawn(ix: RunIndex) -> None:
    """Drawn pairs: distinct, no shared vertex (docs/model.md section 10), in open cells."""
    g, closed = ix.g, _closed(ix)
    for a in ix.order:
        ob = g.boundary_index(a.origin_cell, a.origin_edge)
        if g.boundary_adjacency[ob, a.dest_boundary]:
            raise ix.fail("conservation", a.id, a.origin_cell, a.release_s,
                          "origin and destination share a vertex")
        if a.origin_cell in closed or a.dest_cell in closed:
            raise ix.fail("conservation", a.id, a.origin_cell, a.release_s,
                          "origin or destination in a closed cell")


def _schedule_sweep(ix: RunIndex) -> None:
    """Sweep traffic: every open boundary edge once at each release time."""
    tr, g, closed = ix.sc.traffic, ix.g, _closed(ix)
    origins = sorted(b for b in range(g.n_boundary) if int(g.boundary[b, 0]) not in closed)
    by_t: dict[float, list[int]] = {}
    for a in ix.order:
        by_t.setdefault(a.release_s, []).append(g.boundary_index(a.origin_cell, a.origin_edge))
    want = {float(t): origins for t in tr.releases_s}
    got = {t: sorted(v) for t, v in by_t.items()}
    if len(ix.order) != len(tr.releases_s) * len(origins) or got != want:
        raise ix.fail("conservation", None, None, None,
                      f"{len(ix.order)} aircraft; a sweep of {len(origins)} "
                      f"origins at {len(tr.releases_s)} release times needs one "
                      f"per origin and time")


def _schedule_constant(ix: RunIndex) -> None:
    """Constant traffic: the first ``volume`` at 0, then one per arrival before
    ``duration_s``."""
    tr, tol = ix.sc.traffic, ix.tol
    rel = [a.release_s for a in ix.order]
    spawned = sorted(a.exit_s for a in ix.order
                     if a.status == "arrived" and a.exit_s < tr.duration_s)
    want_t = [0.0] * tr.volume + spawned
    got = rel[:tr.volume] + sorted(rel[tr.volume:])
    if len(got) != len(want_t) or any(abs(x - y) > tol for x, y in zip(
            got, want_t, strict=True)):
        raise ix.fail("conservation", None, None, None,
                      f"{len(rel)} aircraft; constant traffic of volume {tr.volume} "
                      f"with {len(spawned)} arrivals before {tr.duration_s:g} s "
                      f"needs {len(want_t)} with matching release times")


def _schedule_times(ix: RunIndex) -> None:
    """Batches or releases: the release times of the schedule, in order."""
    tr, tol = ix.sc.traffic, ix.tol
    if tr.kind == "batches":
        want_t = sorted(t for t, n in zip(tr.batch_times_s, tr.batch_sizes, strict=True)
                        for _ in range(n))
    else:
        want_t = sorted(tr.releases_s)
    if len(ix.order) != len(want_t):
        raise ix.fail("conservation", None, None, None,
                      f"{len(ix.order)} aircraft in the table, the schedule releases "
                      f"{len(want_t)}")
    for a, t in zip(ix.order, want_t, strict=True):
        if abs(a.release_s - t) > tol:
            raise ix.fail("conservation", a.id, a.origin_cell, a.release_s,
                          f"release time does not match the schedule ({t:g} s)")


# -- continuity (docs/model.md sections 4, 5), capacity (docs/model.md section 5) --------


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


# -- decisions acted on ----------------------------------------------------------------


def check_decisions(ix: RunIndex) -> None:
    """docs/model.md sections 4, 5: every crossing starts with an ``enter`` decision at its entry
    time; hold timeouts continue the chain of exits; the last one is the recorded exit edge;
    ``map_records`` counts the traversals recorded before the decision (the
    aircraft's own previous traversal included), and no record stamped after it."""
    ix.require("aircraft", "traversals", "decisions")
    de = ix.de
    for a in ix.order:
        drows = de.rows_by_ac.get(a.id, [])
        if a.status == "waiting":
            if drows:
                raise ix.fail("decisions", a.id, a.origin_cell, de.ts[drows[0]],
                              "never entered but has decisions")
            continue
        if a.id in ix.match_errors:
            raise ix.match_errors[a.id]
    _decision_map_times(ix)


def _decision_map_times(ix: RunIndex) -> None:
    """Decision times versus the traversals recorded before and after them."""
    de, dt, tol = ix.de, ix.dt, ix.tol
    ids, ts, mrec = de.ids, de.ts, de.mrec
    n, ntv = len(ts), len(ix.tv.t1)
    if not (n and ntv):
        return
    tv_exit_by_seq = ix.tv.t1[ix.tv.seq_order]
    for k in range(n):
        m = int(mrec[k])
        if m > 0 and tv_exit_by_seq[m - 1] > ts[k] + dt + tol:
            raise ix.fail("pattern map", str(ids[k]), int(de.cell[k]), ts[k],
                          f"saw record {m - 1} stamped {tv_exit_by_seq[m - 1]:.3f} s, "
                          f"after the decision's step")
        if m < ntv and tv_exit_by_seq[m] < ts[k] - dt - tol:
            raise ix.fail("pattern map", str(ids[k]), int(de.cell[k]), ts[k],
                          f"did not see record {m} stamped "
                          f"{tv_exit_by_seq[m]:.3f} s, a step before the decision")


# -- holding (docs/model.md section 5) ---------------------------------------------------


def check_holding(ix: RunIndex) -> None:
    """docs/model.md section 5: hold rows lie within a crossing and end by a hold timeout (after
    ``t_hold_s``) or by crossing through the held edge; a held aircraft enters at once
    (within a step) when the cell ahead empties; the aircraft table's hold counts
    match the holds table; the cells a hold timeout excludes are the ones the
    ``holding.policy`` names."""
    ix.require("aircraft", "traversals", "decisions", "holds")
    for a in ix.order:
        rows = ix.h.rows_by_ac.get(a.id, [])
        if a.status == "waiting":
            if rows:
                raise ix.fail("holding", a.id, a.origin_cell, None,
                              "never entered but has holds")
            continue
        _holds_placed(ix, a, rows)
        for x in a.crossings:
            _holds_ended(ix, a, x)
        _hold_counts(ix, a)
    _exclusions(ix)


def _holds_placed(ix: RunIndex, a: Aircraft, rows: list[int]) -> None:
    """Each hold row of ``a`` lies within a crossing, at an edge flown to, with the
    cell ahead occupied."""
    h, tol = ix.h, ix.tol
    for k in rows:
        c, e, s0, s1 = int(h.cell[k]), int(h.edge[k]), h.start[k], h.end[k]
        x = ix.hold_crossing.get(k)
        if x is None:
            raise ix.fail("holding", a.id, c, s0,
                          f"hold [{s0:.3f}, {s1:.3f}] s outside every stay in the cell")
        if e not in x.targets:
            raise ix.fail("holding", a.id, c, s0,
                          f"holds at edge {e}, never flown to in this crossing")
        nb = int(ix.g.neighbours[c, e])
        if nb < 0 or ix.occupant_interval(nb, s0 - tol, s0 + ix.dt + tol) is None:
            raise ix.fail("holding", a.id, c, s0,
                          f"holds at edge {e} while the cell ahead is empty")


def _holds_ended(ix: RunIndex, a: Aircraft, x: Any) -> None:
    """Each target of crossing ``x`` but the last is left by a timeout decision that
    ended a hold there (after ``t_hold_s``); every other hold ends by crossing."""
    h, tol, ts = ix.h, ix.tol, ix.de.ts
    t_hold = ix.sc.holding.t_hold_s
    # a direct aircraft's later crossings start from its plan, with no decision
    off = 0 if x.planned else 1
    for m, dk in enumerate(x.decisions[off:], start=1):
        e = x.targets[m - 1]
        match = [k for k in x.holds if int(h.edge[k]) == e and abs(h.end[k] - ts[dk]) <= tol]
        if not match:
            raise ix.fail("holding", a.id, x.cell, ts[dk],
                          f"hold timeout at edge {e} without a hold there ending then")
        k = match[0]
        if ts[dk] < h.start[k] + t_hold - tol:
            raise ix.fail("holding", a.id, x.cell, ts[dk],
                          f"hold timeout after {ts[dk] - h.start[k]:.3f} s of holding, "
                          f"t_hold_s is {t_hold:g}")
    ended_by_timeout = {k for m, dk in enumerate(x.decisions[off:], start=1)
                        for k in x.holds if abs(h.end[k] - ts[dk]) <= tol
                        and int(h.edge[k]) == x.targets[m - 1]}
    for k in x.holds:
        if k in ended_by_timeout:
            continue
        if not (int(h.edge[k]) == x.exit and abs(h.end[k] - x.exit_s) <= tol):
            raise ix.fail("holding", a.id, x.cell, h.end[k],
                          f"hold at edge {int(h.edge[k])} ended neither by a hold "
                          f"timeout nor by crossing that edge")
        _hold_released_at_once(ix, a, x, k)


def _hold_released_at_once(ix: RunIndex, a: Aircraft, x: Any, k: int) -> None:
    """A hold that ended by crossing: the cell ahead was not free a whole step before."""
    g, tol, dt = ix.g, ix.tol, ix.dt
    s0, s1, e = ix.h.start[k], ix.h.end[k], int(ix.h.edge[k])
    nb = int(g.neighbours[x.cell, e])
    iv = ix.occ.get(nb, [])
    # gaps of the neighbour's occupancy inside the hold
    for (_s, e0, _a), (s_next, _e, b_id) in zip(iv, [*iv[1:], (math.inf, math.inf, "")],
                                                strict=True):
        if e0 >= s1 - tol or s_next <= s0 + tol:
            continue
        # the holder looks at the first step after the cell emptied and enters then;
        # an aircraft handled before it in that step may take the cell during the step
        free_from = max(e0, s0)
        deadline = (math.floor((free_from + tol) / dt) + 1) * dt
        if b_id == a.id and abs(s_next - s1) <= tol:
            late = s1 > deadline + tol  # nobody else took it: it had to go at once
        else:
            late = s_next > deadline + dt + tol and s1 > deadline + tol
        if late:
            raise ix.fail("holding", a.id, x.cell, s1,
                          f"kept holding at edge {e} until {s1:.3f} s although "
                          f"{g.coord(nb)} was free from {free_from:.3f} s")


def _hold_counts(ix: RunIndex, a: Aircraft) -> None:
    """The aircraft table's holds and hold_s of ``a`` against its crossings' holds."""
    tol, h = ix.tol, ix.h
    ac_tab = ix.t["aircraft"]
    holds, hold_s = int(col(ac_tab, "holds")[a.row]), float(col(ac_tab, "hold_s")[a.row])
    nh = sum(len(x.holds) for x in a.crossings)
    extra = holds - nh
    hs = sum(h.end[k] - h.start[k] for x in a.crossings for k in x.holds)
    last = a.crossings[-1]
    if a.status == "arrived":
        if extra != 0 or abs(hold_s - hs) > tol * (nh + 1):
            raise ix.fail("holding", a.id, a.dest_cell, a.exit_s,
                          f"holds = {holds}, hold_s = {hold_s:.3f}; the holds table has "
                          f"{nh} lasting {hs:.3f} s")
    elif extra not in (0, 1) or hold_s < hs - tol * (nh + 1):
        raise ix.fail("holding", a.id, last.cell, last.enter_s,
                      f"holds = {holds}, hold_s = {hold_s:.3f}; the holds table has "
                      f"{nh} ended holds lasting {hs:.3f} s")


def _exclusions(ix: RunIndex) -> None:
    """The cells excluded by a hold timeout are the ones the policy names."""
    g, tol, dt, de = ix.g, ix.tol, ix.dt, ix.de
    policy = ix.sc.holding.policy
    for k in range(len(de.ts)):
        if de.reason[k] != "hold_timeout":
            continue
        aid, c, T = str(de.ids[k]), int(de.cell[k]), float(de.ts[k])
        he = int(de.held[k])
        nb_held = int(g.neighbours[c, he])
        excl = set(de.excl[k])
        if abs(T / dt - round(T / dt)) > 1e-6:
            raise ix.fail("holding", aid, c, T, "hold timeout off the step grid")
        if nb_held < 0 or nb_held not in excl:
            raise ix.fail("holding", aid, c, T,
                          f"hold timeout does not exclude the cell waited for "
                          f"(across edge {he})")
        nbs = {int(n) for n in g.neighbours[c] if n >= 0}
        if not excl <= nbs:
            raise ix.fail("holding", aid, c, T,
                          f"excludes {sorted(excl - nbs)}, not neighbours of the cell")
        if policy == "exclude-waited":
            if excl != {nb_held}:
                raise ix.fail("holding", aid, c, T, f"exclude-waited excludes {sorted(excl)}")
            continue
        for n in nbs:
            # not free at T: occupied, or left after T; entered earlier in the step counts
            may = ix.occupant_interval(n, T - tol, T + dt + tol) is not None
            must = ix.occupant_interval(n, T + tol, T - tol) is not None
            if n in excl and not may:
                raise ix.fail("holding", aid, c, T, f"excludes {g.coord(n)}, which is empty")
            if n not in excl and must:
                raise ix.fail("holding", aid, c, T,
                              f"does not exclude {g.coord(n)}, occupied then")


# -- entries (docs/model.md section 5) ---------------------------------------------------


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
    from ..model.kt import centre_area, range_covers_airspace

    mdo = ix.sc.holding.max_density_at_origin
    if not mdo or not range_covers_airspace(ix.g, ix.sc.kt.range_miles, 0.01):
        return
    area = centre_area(ix.g, ix.sc.kt.range_miles)
    for a, inside in _in_airspace_at_entries(ix):
        if inside / area >= mdo:
            raise ix.fail("entry", a.id, a.origin_cell, a.entry_s,
                          f"entered at a density of {inside / area:.6g} per sq mi around "
                          f"its origin, max_density_at_origin is {mdo:g}")


# -- flight (docs/model.md section 7) ----------------------------------------------------


def check_flight(ix: RunIndex) -> None:
    """docs/model.md section 7: a crossing lasts at least its flown distance (edge-midpoint
    distances, ``4 s`` for a U-turn, hold-timeout moves included) over the speed plus its holds;
    an arrived aircraft's ``path_miles`` is that distance summed."""
    ix.require("aircraft", "traversals", "decisions", "holds")
    g, tol = ix.g, ix.tol
    U = g.U  # flown distances (u_scale scales costs, not distances)
    h_start, h_end = ix.h.start, ix.h.end
    paths = col(ix.t["aircraft"], "path_miles")
    for a in ix.order:
        total = 0.0
        nseg = 0
        for x in a.crossings:
            if x.exit < 0:
                continue
            chain = [x.entry, *x.targets]
            dist = sum(float(U[i, j]) for i, j in zip(chain, chain[1:], strict=False))
            total += dist
            nseg_x = len(chain) - 1 + (2 if x.entry == x.targets[0] else 0)
            nseg += nseg_x
            held_s = sum(h_end[k] - h_start[k] for k in x.holds)
            v = ix.v_mps if math.isnan(a.v_mps) else a.v_mps
            need = dist / v + held_s
            # SUMO's lane lengths are rounded (netconvert writes 2 decimals)
            slack = tol + nseg_x * LEN_TOL_M / (v * MILE_M)
            if x.exit_s - x.enter_s < need - slack:
                raise ix.fail("flight", a.id, x.cell, x.exit_s,
                              f"crossing {x.entry}->{x.exit} took "
                              f"{x.exit_s - x.enter_s:.3f} s, needs {need:.3f} s "
                              f"({dist:.4f} mi at {v * 3600.0:g} mph + "
                              f"{held_s:.3f} s holding)")
        if a.status == "arrived":
            got = float(paths[a.row])
            if abs(got - total) > LEN_TOL_M * max(nseg, 1) / MILE_M + 1e-9:
                raise ix.fail("flight", a.id, a.dest_cell, a.exit_s,
                              f"path_miles {got:.6f}, its crossings add up to "
                              f"{total:.6f}")


# -- timeseries (docs/model.md section 10), pattern map (docs/model.md sections 2, 9) ----


def check_timeseries(ix: RunIndex) -> None:
    """docs/model.md section 10: the timeseries counts (in the airspace, arrived, waiting, holding)
    agree with the aircraft and holds tables at every sample and at the last."""
    ix.require("aircraft", "traversals", "decisions", "holds")
    ts = ix.t["timeseries"]
    if not len(ts):
        if any(a.status != "waiting" for a in ix.order):
            raise ix.fail("conservation", None, None, None,
                          "aircraft entered but the timeseries is empty")
        return
    tol, dt = ix.tol, ix.dt
    t = col(ts, "t_s").astype(float)
    if (np.diff(t) <= 0).any():
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise ix.fail("conservation", None, None, t[k], "timeseries times not increasing")
    # a sample at T is the state at T, before the events of the step (T, T + dt]:
    # entries with entry_s <= T are in; exits stamped exactly T may be either side
    entries = np.sort([a.entry_s for a in ix.order if a.status != "waiting"])
    exits = np.sort([a.exit_s for a in ix.order if a.status == "arrived"])
    inside = col(ts, "in_airspace").astype(np.int64)
    n_in = np.searchsorted(entries, t + tol, "right")
    lo = n_in - np.searchsorted(exits, t + tol, "right")
    hi = n_in - np.searchsorted(exits, t - tol, "left")
    bad = np.flatnonzero((inside < lo) | (inside > hi))
    if bad.size:
        k = int(bad[0])
        raise ix.fail("conservation", None, None, t[k],
                      f"in_airspace {int(inside[k])}, the aircraft table gives "
                      f"{int(lo[k])}..{int(hi[k])}")
    if "arrived" in ts.columns:
        arr = col(ts, "arrived").astype(np.int64)
        lo = np.searchsorted(exits, t - tol, "left")
        hi = np.searchsorted(exits, t + tol, "right")
        bad = np.flatnonzero((arr < lo) | (arr > hi))
        if bad.size:
            k = int(bad[0])
            raise ix.fail("conservation", None, None, t[k],
                          f"arrived {int(arr[k])}, the aircraft table gives "
                          f"{int(lo[k])}..{int(hi[k])}")
    last = ts.iloc[-1]
    T = float(last["t_s"])
    n_arr = sum(a.status == "arrived" for a in ix.order)
    n_in = sum(a.status in ("in_airspace", "gridlock") for a in ix.order)
    # the sample at T describes the state before step T's events: the aircraft queued
    # by then were released up to the step before (one released later, up to T, is
    # "waiting" in the aircraft table but not queued yet)
    w_lo = sum(a.status == "waiting" and a.release_s <= T - dt - tol for a in ix.order)
    w_hi = sum(a.status == "waiting" and a.release_s <= T - dt + tol for a in ix.order)
    if "arrived" in ts.columns and int(last["arrived"]) != n_arr:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: arrived {int(last['arrived'])}, aircraft "
                      f"table {n_arr}")
    if int(last["in_airspace"]) != n_in:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: in_airspace {int(last['in_airspace'])}, "
                      f"aircraft table {n_in}")
    if not w_lo <= int(last["waiting"]) <= w_hi:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: waiting {int(last['waiting'])}, aircraft "
                      f"table {w_lo}..{w_hi} released and not entered")
    if "holding" in ts.columns and int(last["holding"]) != ix.currently_holding:
        raise ix.fail("conservation", None, None, T,
                      f"last timeseries row: holding {int(last['holding'])}, the aircraft "
                      f"and holds tables give {ix.currently_holding}")
    last_exit = max((x.exit_s for a in ix.order for x in a.crossings
                     if x.exit >= 0), default=-math.inf)
    if last_exit > T + dt + tol:
        raise ix.fail("conservation", None, None, last_exit,
                      f"a traversal after the last timeseries row ({T:.3f} s)")


def check_pattern_map(ix: RunIndex) -> None:
    """docs/model.md sections 2, 9: the traversals fed to a :class:`PatternMap` give the cumulative
    counts and the last timeseries row's three entropies."""
    ix.require("traversals")
    tv = ix.t["traversals"]
    g = ix.g
    n = len(tv)
    pm = PatternMap(g.n_cells)
    ref = np.zeros((g.n_cells, N_EDGES, N_EDGES))
    if n:
        order = ix.tv.seq_order
        cells = ix.tv.cell[order]
        ent = ix.tv.ent.astype(np.int64)[order]
        exi = ix.tv.exi.astype(np.int64)[order]
        t1 = ix.tv.t1[order]
        for c, i, j, t in zip(cells.tolist(), ent.tolist(), exi.tolist(), t1.tolist(),
                              strict=True):
            pm.record(c, i, j, t)
        np.add.at(ref, (cells, ent, exi), 1.0)
    cum = pm.cumulative()
    if not np.array_equal(cum, ref):
        c = int(np.argmax(np.abs(cum - ref).reshape(g.n_cells, -1).max(axis=1)))
        raise ix.fail("pattern map", None, c, None, "PatternMap counts differ")
    ts = ix.t["timeseries"]
    if not len(ts):
        return
    last = ts.iloc[-1]
    T = float(last["t_s"])
    win = pm.windowed(T, ix.sc.routing.window_s)
    for name, val in (("entropy", entropy_mod.airspace_entropy(cum)),
                     ("entropy_weighted", entropy_mod.weighted_entropy(cum)),
                     ("entropy_windowed", entropy_mod.airspace_entropy(win))):
        got = float(last[name])
        if not math.isclose(got, val, rel_tol=1e-9, abs_tol=1e-9):
            raise ix.fail("pattern map", None, None, T,
                          f"{name} {got!r} in the last timeseries row, the traversals "
                          f"give {val!r}")


# -- k_t (docs/model.md section 8) -------------------------------------------------------


def check_kt(ix: RunIndex) -> None:
    """docs/model.md section 8: the k_t history follows the update period and the curve (or the
    fixed value); each decision used the aircraft's current k_t."""
    ix.require("aircraft", "decisions")
    sc, tol, dt = ix.sc, ix.tol, ix.dt
    by_ac = {aid: list(rows) for aid, rows in ix.kt_rows.items()}
    fixed, curve = _builtin_law(sc)
    upd = sc.kt.update_s
    kt_hist: dict[str, tuple[list[float], list[float]]] = {}
    for a in ix.order:
        rows = by_ac.pop(a.id, [])
        if a.status == "waiting":
            if rows:
                raise ix.fail("k_t", a.id, a.origin_cell, rows[0][0],
                              "never entered but has k_t updates")
            continue
        rows.sort(key=lambda r: r[0])
        if a.direct:  # docs/model.md, Extensions: k_t = 0 for good, never updated
            if rows:
                raise ix.fail("k_t", a.id, None, rows[0][0],
                              "a direct aircraft has k_t updates")
            kt_hist[a.id] = ([a.entry_s], [0.0])
            continue
        if not rows or abs(rows[0][0] - a.entry_s) > tol:
            raise ix.fail("k_t", a.id, a.origin_cell, a.entry_s,
                          "no k_t set on entering the airspace")
        # entrants admitted at the last step stand at their origin a step later
        end = a.exit_s if a.status == "arrived" else ix.t_last + dt
        for n, (t, k, rho) in enumerate(rows):
            due = a.entry_s + n * upd
            if not (due - tol <= t <= due + dt + tol) or t > end + tol:
                raise ix.fail("k_t", a.id, None, t,
                              f"k_t update {n} at {t:.3f} s, due at {due:.3f} s")
            if fixed is not None:
                if k != fixed:
                    raise ix.fail("k_t", a.id, None, t,
                                  f"k_t {k!r} in fixed mode with value {fixed!r}")
            elif curve is not None:
                if not (rho > 0 and math.isclose(k, float(curve(rho)), rel_tol=1e-12,
                                                 abs_tol=1e-15)):
                    raise ix.fail("k_t", a.id, None, t,
                                  f"k_t {k!r} is not the curve at rho = {rho!r}")
            elif not math.isfinite(k):  # a policy's own law: any finite k_t
                raise ix.fail("k_t", a.id, None, t, f"k_t {k!r} is not finite")
        if math.isfinite(end) and end - rows[-1][0] > upd + dt + tol:
            raise ix.fail("k_t", a.id, None, rows[-1][0] + upd,
                          "k_t update missing before the exit")
        kt_hist[a.id] = ([r[0] for r in rows], [r[1] for r in rows])
    for aid, rows in by_ac.items():
        raise ix.fail("k_t", aid, None, rows[0][0], "not in the aircraft table")
    de = ix.t["decisions"]
    if not len(de):
        return
    for k, (aid, t, kv) in enumerate(zip(col(de, "aircraft_id"),
                                         col(de, "t_s").astype(float),
                                         col(de, "k_t").astype(float), strict=True)):
        times, vals = kt_hist[str(aid)]
        hi = bisect.bisect_right(times, t + tol) - 1
        lo = bisect.bisect_left(times, t - tol) - 1
        ok = {float(vals[m]) for m in (lo, hi) if m >= 0}
        if float(kv) not in ok:
            raise ix.fail("k_t", str(aid), int(ix.de.cell[k]), t,
                          f"decision used k_t {float(kv)!r}, the aircraft's k_t was "
                          f"{' or '.join(map(repr, sorted(ok))) or 'never set'}")


def _builtin_law(sc: Any) -> tuple[float | None, KtCurve | None]:
    """The fixed value or the curve of a run whose policy is a built-in (docs/policies.md);
    (None, None) for a policy of its own, whose k_t is only required finite."""
    name, params = spec_of(sc.kt)
    if name == "fixed":
        return Fixed(**params).value, None
    if name == "curve":
        return None, Curve(**params).curve
    return None, None


# -- decisions optimal (docs/model.md sections 3, 4, 5) ----------------------------------


def check_optimal(ix: RunIndex) -> None:
    """docs/model.md sections 3, 4, 5: every decision's ``path_cost`` is the optimum of the model's
    routing query rebuilt from the first ``map_records`` traversals, and its exit edge
    starts an optimal path; the recorded tied exits are the query's tied first exits,
    the exit taken is one of them and, under ``routing.tie_break = "lowest-edge"``
    with the hexbridge router, the lowest."""
    ix.require("aircraft", "traversals", "decisions")
    de, tv = ix.t["decisions"], ix.t["traversals"]
    n = len(de)
    if not n:
        return
    g, sc = ix.g, ix.sc
    ro = sc.routing
    U_cells, closed = costs_mod.cost_model(g, sc.grid.u_scale, sc.grid.closed)
    router = Router(g)
    pm = PatternMap(g.n_cells)
    order = ix.tv.seq_order
    if len(tv):
        rc = ix.tv.cell[order].tolist()
        ri = ix.tv.ent.astype(np.int64)[order].tolist()
        rj = ix.tv.exi.astype(np.int64)[order].tolist()
        rt = ix.tv.t1[order].tolist()
    done = 0
    ids = col(de, "aircraft_id")
    ts = col(de, "t_s").astype(float)
    ent = col(de, "entry_edge").astype(np.int64)
    exi = col(de, "exit_edge").astype(np.int64)
    kts = col(de, "k_t").astype(float)
    pc = col(de, "path_cost").astype(float)
    reason = col(de, "reason")
    held = [as_float(x) for x in col(de, "held_edge")]
    mrec = col(de, "map_records").astype(np.int64)
    tied_col = col(de, "tied_exits") if "tied_exits" in de.columns else None
    mac = ro.min_arc_cost
    next_cell = sc.holding.exclude_scope == "next-cell"
    lowest = ro.tie_break == "lowest-edge" and ro.router == "hexbridge"
    cache_key = None
    C = view = F = None
    # a policy's own following term, called again from the recorded policy
    follow = load_policy(sc.kt) if sc.kt.mode == "policy" else None
    for k in range(n):
        m = int(mrec[k])
        while done < m:
            pm.record(rc[done], ri[done], rj[done], rt[done])
            done += 1
        t = float(ts[k])
        direct = ix.ac[str(ids[k])].direct  # least-U, the publication's term at k_t = 0
        key = (m, t, float(kts[k]), direct)
        if key != cache_key:
            view = _view(pm, ro, t)
            C, F = _costs(None if direct else follow, U_cells, view, float(kts[k]), mac,
                          closed, str(ids[k]), t)
            cache_key = key
        aid = str(ids[k])
        a = ix.ac[aid]
        c, i, j = int(ix.de.cell[k]), int(ent[k]), int(exi[k])
        excl = ix.de.excl[k]
        first = None
        if reason[k] == "hold_timeout":
            first = (costs_mod.hold_first_arc_costs(U_cells[c], view[c], float(kts[k]), i,
                                                    int(held[k]), mac) if F is None else
                     following_hold_costs(U_cells[c], F[c], i, int(held[k]), mac))
            if next_cell and excl:  # excluded as the next cell only
                first, excl = _next_cell_only(ix, c, first, excl), ()
        plan = router.plan(C, c, i, a.dest_boundary, excluded=excl, first_arc_costs=first)
        if plan is None:
            raise ix.fail("decision", aid, c, t,
                          f"{reason[k]} decision (exit {j}) where the model finds no path")
        if not math.isclose(float(pc[k]), plan.cost, rel_tol=COST_RTOL):
            raise ix.fail("decision", aid, c, t,
                          f"{reason[k]} path_cost {float(pc[k])!r}, optimum {plan.cost!r} "
                          f"(exit {plan.exit_edge}; decided {j})")
        if j != plan.exit_edge:  # a tie: the decided first arc must start an optimal path
            fac = C[c, i, :] if first is None else first
            _optimal_first_arc(ix, router, C, fac, a, c, j, excl, plan, t)
        if tied_col is not None:
            _tie(ix, aid, c, t, j, tuple(int(e) for e in tied_col[k]), plan.tied, lowest)


def _costs(policy: Any, U_cells: np.ndarray, view: np.ndarray, kt: float, mac: float,
           closed: np.ndarray, aid: str, t: float) -> tuple[np.ndarray, np.ndarray | None]:
    """The cost array of a decision and the policy's following term (None for the
    publication's term, then the costs are ``cell_costs``)."""
    if policy is None or policy.following is None:
        return costs_mod.cell_costs(U_cells, view, kt, mac, closed), None
    F = call_following(policy.name, policy.following, view, kt, aid, t)
    return following_costs(U_cells, F, mac, closed if closed.any() else None), F


def _view(pm: PatternMap, ro: Any, t: float) -> np.ndarray:
    """The routing view of the pattern map at ``t`` (``routing.view``)."""
    if ro.view == "windowed":
        return pm.windowed(t, ro.window_s)
    if ro.view == "decayed":
        return pm.decayed(t, ro.tau_s)
    return pm.cumulative()


def _next_cell_only(ix: RunIndex, c: int, first: np.ndarray, excl: tuple[int, ...]
                    ) -> np.ndarray:
    """First-arc costs of cell ``c`` with the exits into the excluded cells barred."""
    for e in range(N_EDGES):
        if int(ix.g.neighbours[c, e]) in excl:
            first[e] = math.inf
    return first


def _optimal_first_arc(ix: RunIndex, router: Router, C: np.ndarray, fac: np.ndarray,
                       a: Aircraft, c: int, j: int, excl: tuple[int, ...], plan: Any,
                       t: float) -> None:
    """Exit ``j`` of cell ``c`` (first-arc costs ``fac``) starts a path as cheap as
    the optimum ``plan``."""
    g, aid = ix.g, a.id
    if (c, j) == (a.dest_cell, a.dest_edge):
        via = float(fac[j])
    else:
        nb = int(g.neighbours[c, j])
        if nb < 0 or nb in excl:
            where = "outside" if nb < 0 else "into an excluded cell"
            raise ix.fail("decision", aid, c, t, f"exit {j} leads {where}")
        rest = router.plan(C, nb, opposite(j), a.dest_boundary, excluded=excl)
        via = math.inf if rest is None else float(fac[j]) + rest.cost
    if not math.isclose(via, plan.cost, rel_tol=COST_RTOL):
        raise ix.fail("decision", aid, c, t,
                      f"exit {j} starts a path of cost {via!r}, optimum "
                      f"{plan.cost!r} through exit {plan.exit_edge}")


def _tie(ix: RunIndex, aid: str, c: int, t: float, j: int, recorded: tuple[int, ...],
         tied: tuple[int, ...], lowest: bool) -> None:
    """docs/model.md section 4: the decision's tied exits are the query's, it took one of them
    (the lowest under the lowest-edge rule)."""
    if recorded != tied:
        raise ix.fail("decision", aid, c, t,
                      f"tied exits recorded {list(recorded)}, the query's are {list(tied)}")
    if j not in tied:
        raise ix.fail("decision", aid, c, t, f"exit {j} is not among the tied exits "
                                               f"{list(tied)}")
    if lowest and j != tied[0]:
        raise ix.fail("decision", aid, c, t, f"lowest-edge rule: took exit {j} of the "
                                               f"tied exits {list(tied)}")
