"""Conservation (docs/model.md section 10): every aircraft of the release schedule in the aircraft
table once, with a valid status and consistent times, in the scenario's release order."""

from __future__ import annotations

import math
from typing import Any

from ...model.geometry import N_EDGES
from ..index import Aircraft, RunIndex

STATUSES = ("arrived", "in_airspace", "gridlock", "waiting")  # of aircraft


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
