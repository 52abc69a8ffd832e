"""Decisions acted on (docs/model.md sections 4, 5): every crossing starts with a decision,
hold timeouts continue the chain, each decision saw the pattern map recorded before it."""

from __future__ import annotations

from ..index import RunIndex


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
