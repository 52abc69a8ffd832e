"""Decisions optimal (docs/model.md sections 3, 4, 5): every decision's path cost is the
optimum of the routing query rebuilt from the tables (with the run's policy's own
following term, docs/policies.md), its exit starts an optimal path, its tied exits the
query's."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...model import costs as costs_mod
from ...model.geometry import N_EDGES, opposite
from ...model.patternmap import PatternMap
from ...model.policies import (
    call_following,
    following_costs,
    following_hold_costs,
    load_policy,
)
from ...model.router import Router
from ..index import Aircraft, RunIndex, as_float, col

COST_RTOL = 1e-6  # relative tolerance of path costs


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
