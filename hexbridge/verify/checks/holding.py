"""Holding (docs/model.md section 5): where holds lie, how they end, the hold counts, and the
cells a hold timeout excludes."""

from __future__ import annotations

import math
from typing import Any

from ..index import Aircraft, RunIndex, col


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
