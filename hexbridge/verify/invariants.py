"""Model invariants checked from a run's tables alone (engine-free: no SUMO).

:func:`check_tables` re-derives, from the Parquet tables of a run folder and the
scenario, that the run obeyed the model of SPEC.md; the first broken invariant
raises :class:`hexbridge.errors.InvariantError` with one line naming the
invariant, the aircraft, the cell ``(q, r)`` and the time. Checked:

* conservation (SPEC 9): every aircraft of the release schedule is in
  ``aircraft.parquet`` once, with a valid status and consistent times; the last
  timeseries row agrees with the statuses;
* continuity (SPEC 4, 5): each aircraft's traversals, ordered by exit time,
  start at its origin at its entry time, pass each exit edge into the neighbour
  through ``(e + 3) % 6`` at the same instant, and an arrived aircraft leaves
  through its destination edge at its exit time;
* capacity (SPEC 5): per cell, the occupancy intervals ``[enter, exit)`` of the
  traversals plus the open intervals of the aircraft still in the airspace never
  overlap (touching ends allowed, ``tol_s``);
* decisions acted on: every crossing starts with an ``enter`` decision at its
  entry time; hold timeouts continue the chain of exits; the last one is the
  recorded exit edge; ``map_records`` counts the traversals recorded before the
  decision, the aircraft's own previous traversal included;
* holding (SPEC 5): hold rows lie within a crossing and end by a hold timeout
  (after ``t_hold_s``) or by crossing through the held edge; a held aircraft
  enters at once (within a step) when the cell ahead empties; the excluded cells
  of a hold timeout are the occupied neighbours (``exclude-occupied``) or the one
  waited for (``exclude-waited``), excluded as the next cell (``next-cell``) or
  from the whole plan (``whole-plan``), as the run's ``holding.exclude_scope``
  says; entrants never take a cell an airborne
  aircraft is holding for, queue first come first served, respect
  ``max_in_airspace``;
* flight (SPEC 6): a crossing lasts at least its flown distance (edge-midpoint
  distances, ``4 s`` for a U-turn, hold-timeout moves included) over the speed
  plus its holds; an arrived aircraft's ``path_miles`` is that distance summed;
* pattern map (SPEC 2, 8): the traversals fed to a :class:`PatternMap` give the
  cumulative counts and the last timeseries row's three entropies;
* k_t (SPEC 7): the k_t history follows the update period and the curve (or the
  fixed value); each decision used the aircraft's current k_t;
* decisions optimal (SPEC 3, 4, 5): every decision's ``path_cost`` is the
  optimum of the model's routing query rebuilt from the first ``map_records``
  traversals, and its exit edge starts an optimal path; the recorded tied exits
  are the query's tied first exits, the exit taken is one of them and, under
  ``routing.tie_break = "lowest-edge"`` with the hexbridge router, the lowest.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvariantError
from ..model import costs as costs_mod
from ..model import entropy as entropy_mod
from ..model.config import Scenario
from ..model.geometry import MILE_M, N_EDGES, HexGrid, opposite
from ..model.kt import KtCurve
from ..model.patternmap import PatternMap
from ..model.router import Router
from ..outputs import REQUIRED_TABLES, TABLE_COLUMNS, TABLES, empty_table

STATUSES = ("arrived", "in_airspace", "gridlock", "waiting")  # of aircraft
COST_RTOL = 1e-6  # relative tolerance of path costs
LEN_TOL_M = 0.01  # per SUMO edge: netconvert writes lengths with 2 decimals
# the columns the checks read: each table's schema, and two more of the decisions
_COLUMNS = {**TABLE_COLUMNS,
            "decisions": (*TABLE_COLUMNS["decisions"], "map_records", "excluded_cells")}


# -- helpers -------------------------------------------------------------------------


def _fmt_t(t: Any) -> str:
    try:
        x = float(t)
    except (TypeError, ValueError):
        return "-"
    return "-" if math.isnan(x) else f"{x:.3f} s"


class _Fail:
    """Builds the one-line InvariantError messages."""

    def __init__(self, grid: HexGrid):
        self.grid = grid

    def __call__(self, kind: str, aircraft: str | None, cell: int | tuple[int, int] | None,
                 t: float | None, detail: str) -> InvariantError:
        if cell is None or (isinstance(cell, (int, np.integer)) and cell < 0):
            where = "cell -"
        elif isinstance(cell, tuple):
            where = f"cell ({cell[0]}, {cell[1]})"
        else:
            q, r = self.grid.coord(int(cell))
            where = f"cell ({q}, {r})"
        msg = f"{kind}: aircraft {aircraft or '-'} {where} t={_fmt_t(t)}: {detail}"
        return InvariantError(" ".join(msg.split()))


@dataclass
class _Crossing:
    """One stay of an aircraft in a cell: a traversal, or the open stay at the end."""

    cell: int
    entry: int
    enter_s: float
    exit: int = -1  # -1: still in the cell at the end
    exit_s: float = math.inf
    seq: int = -1
    decisions: list[int] = field(default_factory=list)  # rows of the decisions table
    targets: list[int] = field(default_factory=list)  # exits flown to, in order
    holds: list[int] = field(default_factory=list)  # rows of the holds table


@dataclass
class _Aircraft:
    row: int
    id: str
    status: str
    release_s: float
    entry_s: float
    exit_s: float
    origin_cell: int
    origin_edge: int
    dest_cell: int
    dest_edge: int
    dest_boundary: int
    crossings: list[_Crossing] = field(default_factory=list)


def _col(df: pd.DataFrame, name: str) -> np.ndarray:
    return df[name].to_numpy()


def _as_float(v: Any) -> float:
    if v is None or v is pd.NA:
        return math.nan
    return float(v)


@dataclass
class _DecisionCols:
    """The decisions table's columns the checks read, as arrays."""

    ids: Any
    ts: np.ndarray
    reason: Any
    ent: Any
    exi: Any
    held: list
    mrec: np.ndarray


class _Checker:
    def __init__(self, tables: dict[str, pd.DataFrame], sc: Scenario, grid: HexGrid,
                 tol_s: float):
        self.sc = sc
        self.g = grid
        self.tol = float(tol_s)
        self.dt = sc.flight.step_s
        self.v_mps = sc.flight.speed_mph / 3600.0  # miles per second
        self.fail = _Fail(grid)
        self.t: dict[str, pd.DataFrame] = {}
        for name in TABLES:
            df = tables.get(name)
            if df is None:
                if name in REQUIRED_TABLES:
                    raise self.fail("tables", None, None, None, f"table {name!r} is missing")
                df = empty_table(name)
            if len(df):
                miss = [c for c in _COLUMNS[name] if c not in df.columns]
                if miss:
                    raise self.fail("tables", None, None, None,
                                    f"table {name!r} lacks columns {miss}")
            self.t[name] = df.reset_index(drop=True)

    def cell_of(self, q: Any, r: Any, kind: str, aircraft: str | None, t: float) -> int:
        c = self.g.index.get((int(q), int(r)))
        if c is None:
            raise self.fail(kind, aircraft, (int(q), int(r)), t, "cell is not in the grid")
        return c

    # -- conservation ------------------------------------------------------------------
    def aircraft(self) -> None:
        ac = self.t["aircraft"]
        g, tol = self.g, self.tol
        self.ac: dict[str, _Aircraft] = {}
        self.order: list[_Aircraft] = []
        for k, row in enumerate(ac.itertuples(index=False)):
            aid = str(row.aircraft_id)
            if aid in self.ac:
                raise self.fail("conservation", aid, None, None, "listed twice in aircraft")
            st = str(row.status)
            if st not in STATUSES:
                raise self.fail("conservation", aid, None, None,
                                f"status {st!r} is not one of {', '.join(STATUSES)}")
            oc = self.cell_of(row.origin_q, row.origin_r, "conservation", aid, row.release_s)
            dc = self.cell_of(row.dest_q, row.dest_r, "conservation", aid, row.release_s)
            oe, de = int(row.origin_edge), int(row.dest_edge)
            for nm, c, e in (("origin", oc, oe), ("destination", dc, de)):
                if not 0 <= e < N_EDGES or g.neighbours[c, e] >= 0:
                    raise self.fail("conservation", aid, c, row.release_s,
                                    f"{nm} edge {e} is not a boundary edge")
            if (oc, oe) == (dc, de):
                raise self.fail("conservation", aid, oc, row.release_s,
                                "origin and destination are the same edge")
            a = _Aircraft(k, aid, st, float(row.release_s), float(row.entry_s),
                          float(row.exit_s), oc, oe, dc, de, g.boundary_index(dc, de))
            self.ac[aid] = a
            self.order.append(a)
            rel, ent, ext = a.release_s, a.entry_s, a.exit_s
            if not math.isfinite(rel) or rel < -tol:
                raise self.fail("conservation", aid, oc, rel, f"release time {rel!r}")
            entered = st != "waiting"
            if entered != math.isfinite(ent):
                raise self.fail("conservation", aid, oc, ent,
                                f"status {st} with entry time {ent!r}")
            if (st == "arrived") != math.isfinite(ext):
                raise self.fail("conservation", aid, dc, ext,
                                f"status {st} with exit time {ext!r}")
            if entered:
                if ent < rel - tol:
                    raise self.fail("conservation", aid, oc, ent,
                                    f"entered before its release at {rel:.3f} s")
                if abs(ent / self.dt - round(ent / self.dt)) > 1e-6:
                    raise self.fail("conservation", aid, oc, ent,
                                    "entry time is not a SUMO step time")
                if abs(float(row.entry_delay_s) - (ent - rel)) > tol:
                    raise self.fail("conservation", aid, oc, ent,
                                    f"entry_delay_s {row.entry_delay_s!r} != entry - release "
                                    f"{ent - rel:.6f}")
            if st == "arrived":
                if not ext > ent:
                    raise self.fail("conservation", aid, dc, ext, "exit not after entry")
                if abs(float(row.travel_s) - (ext - ent)) > tol:
                    raise self.fail("conservation", aid, dc, ext,
                                    f"travel_s {row.travel_s!r} != exit - entry {ext - ent:.6f}")
            elif not math.isnan(float(row.travel_s)):
                raise self.fail("conservation", aid, oc, ent,
                                f"status {st} with travel_s {row.travel_s!r}")
        statuses = {a.status for a in self.order}
        if "gridlock" in statuses and "in_airspace" in statuses:
            raise self.fail("conservation", None, None, None,
                            "both 'gridlock' and 'in_airspace' aircraft in one run")
        self._schedule()

    def _schedule(self) -> None:
        """The aircraft table holds exactly the scenario's releases, in creation order."""
        tr, g, tol = self.sc.traffic, self.g, self.tol
        rel = [a.release_s for a in self.order]
        if tr.kind == "pairs":
            want = sorted(range(len(tr.pairs)), key=lambda k: (tr.pairs[k].release_s, k))
            if len(rel) != len(want):
                raise self.fail("conservation", None, None, None,
                                f"{len(rel)} aircraft for {len(want)} pairs")
            for a, k in zip(self.order, want, strict=True):
                p = tr.pairs[k]
                o = (*g.coord(a.origin_cell), a.origin_edge)
                d = (*g.coord(a.dest_cell), a.dest_edge)
                if abs(a.release_s - p.release_s) > tol or o != tuple(p.origin) or d != tuple(
                        p.dest):
                    raise self.fail("conservation", a.id, a.origin_cell, a.release_s,
                                    f"is {o}->{d} released {a.release_s:g} s; pair {k} is "
                                    f"{tuple(p.origin)}->{tuple(p.dest)} at {p.release_s:g} s")
            return
        closed = {g.index[(q, r)] for q, r in self.sc.grid.closed}
        for a in self.order:  # drawn pairs: distinct, no shared vertex (SPEC 9), open cells
            ob = g.boundary_index(a.origin_cell, a.origin_edge)
            if g.boundary_adjacency[ob, a.dest_boundary]:
                raise self.fail("conservation", a.id, a.origin_cell, a.release_s,
                                "origin and destination share a vertex")
            if a.origin_cell in closed or a.dest_cell in closed:
                raise self.fail("conservation", a.id, a.origin_cell, a.release_s,
                                "origin or destination in a closed cell")
        if tr.kind == "sweep":  # every open boundary edge once at each release time
            origins = sorted(b for b in range(g.n_boundary)
                             if int(g.boundary[b, 0]) not in closed)
            by_t: dict[float, list[int]] = {}
            for a in self.order:
                by_t.setdefault(a.release_s, []).append(
                    g.boundary_index(a.origin_cell, a.origin_edge))
            want = {float(t): origins for t in tr.releases_s}
            got = {t: sorted(v) for t, v in by_t.items()}
            if len(self.order) != len(tr.releases_s) * len(origins) or got != want:
                raise self.fail("conservation", None, None, None,
                                f"{len(self.order)} aircraft; a sweep of {len(origins)} "
                                f"origins at {len(tr.releases_s)} release times needs one "
                                f"per origin and time")
            return
        if tr.kind == "batches":
            want_t = sorted(t for t, n in zip(tr.batch_times_s, tr.batch_sizes, strict=True)
                            for _ in range(n))
        elif tr.kind == "releases":
            want_t = sorted(tr.releases_s)
        else:  # constant: the first `volume` at 0, then one per arrival before duration_s
            spawned = sorted(a.exit_s for a in self.order
                             if a.status == "arrived" and a.exit_s < tr.duration_s)
            want_t = [0.0] * tr.volume + spawned
            got = rel[:tr.volume] + sorted(rel[tr.volume:])
            if len(got) != len(want_t) or any(abs(x - y) > tol for x, y in zip(
                    got, want_t, strict=True)):
                raise self.fail("conservation", None, None, None,
                                f"{len(rel)} aircraft; constant traffic of volume {tr.volume} "
                                f"with {len(spawned)} arrivals before {tr.duration_s:g} s "
                                f"needs {len(want_t)} with matching release times")
            return
        if len(rel) != len(want_t):
            raise self.fail("conservation", None, None, None,
                            f"{len(rel)} aircraft in the table, the schedule releases "
                            f"{len(want_t)}")
        for a, t in zip(self.order, want_t, strict=True):
            if abs(a.release_s - t) > tol:
                raise self.fail("conservation", a.id, a.origin_cell, a.release_s,
                                f"release time does not match the schedule ({t:g} s)")

    # -- continuity --------------------------------------------------------------------
    def continuity(self) -> None:
        tv = self.t["traversals"]
        g, tol = self.g, self.tol
        n = len(tv)
        seq = _col(tv, "seq").astype(np.int64) if "seq" in tv.columns and n else np.arange(n)
        if n and not np.array_equal(np.sort(seq), np.arange(n)):
            raise self.fail("continuity", None, None, None,
                            "traversal seq is not a permutation of 0..n-1")
        self.tv_seq_order = np.argsort(seq, kind="stable")  # table rows by seq
        self.tv_cell = np.empty(n, dtype=np.int64)
        by_ac: dict[str, list[int]] = {}
        ids = _col(tv, "aircraft_id")
        qs, rs = _col(tv, "q"), _col(tv, "r")
        ent, exi = _col(tv, "entry_edge"), _col(tv, "exit_edge")
        t0s, t1s = _col(tv, "enter_s").astype(float), _col(tv, "exit_s").astype(float)
        for k in range(n):
            aid = str(ids[k])
            c = self.cell_of(qs[k], rs[k], "continuity", aid, t1s[k])
            self.tv_cell[k] = c
            if aid not in self.ac:
                raise self.fail("conservation", aid, c, t1s[k],
                                "has traversals but is not in the aircraft table")
            if not (0 <= ent[k] < N_EDGES and 0 <= exi[k] < N_EDGES):
                raise self.fail("continuity", aid, c, t1s[k],
                                f"edges ({ent[k]}, {exi[k]}) out of 0..5")
            by_ac.setdefault(aid, []).append(k)
        for a in self.order:
            rows = by_ac.get(a.id, [])
            rows.sort(key=lambda k: (t1s[k], seq[k]))
            if a.status == "waiting":
                if rows:
                    raise self.fail("continuity", a.id, a.origin_cell, t1s[rows[0]],
                                    "never entered but has traversals")
                continue
            cell, entry, t_in = a.origin_cell, a.origin_edge, a.entry_s
            for k in rows:
                c = int(self.tv_cell[k])
                if c != cell or int(ent[k]) != entry:
                    raise self.fail("continuity", a.id, c, t0s[k],
                                    f"traversal enters through edge {int(ent[k])}; the aircraft "
                                    f"is in {g.coord(cell)} through edge {entry}")
                if abs(t0s[k] - t_in) > tol:
                    raise self.fail("continuity", a.id, c, t0s[k],
                                    f"enters at {t0s[k]:.6f} s, previous exit at {t_in:.6f} s")
                if not t1s[k] > t0s[k]:
                    raise self.fail("continuity", a.id, c, t1s[k], "leaves before it entered")
                j = int(exi[k])
                a.crossings.append(_Crossing(c, entry, float(t0s[k]), j, float(t1s[k]),
                                             int(seq[k])))
                nb = int(g.neighbours[c, j])
                if nb < 0:
                    if (c, j) != (a.dest_cell, a.dest_edge):
                        raise self.fail("continuity", a.id, c, t1s[k],
                                        f"leaves the airspace through edge {j}, not its "
                                        f"destination {g.coord(a.dest_cell)} edge {a.dest_edge}")
                    if k != rows[-1]:
                        raise self.fail("continuity", a.id, c, t1s[k],
                                        "has traversals after leaving the airspace")
                    cell = -1
                else:
                    cell, entry = nb, opposite(j)
                t_in = float(t1s[k])
            if a.status == "arrived":
                if cell != -1:
                    raise self.fail("continuity", a.id, cell if cell >= 0 else None, a.exit_s,
                                    "arrived but its last traversal does not leave through its "
                                    "destination edge")
                if abs(t_in - a.exit_s) > tol:
                    raise self.fail("continuity", a.id, a.dest_cell, a.exit_s,
                                    f"exit_s {a.exit_s:.6f} != last traversal's {t_in:.6f}")
            else:
                if cell == -1:
                    raise self.fail("continuity", a.id, a.dest_cell, t_in,
                                    f"left the airspace but has status {a.status}")
                a.crossings.append(_Crossing(cell, entry, t_in))
        cells = _col(self.t["aircraft"], "cells")
        for a in self.order:
            if int(cells[a.row]) != len(a.crossings):
                raise self.fail("continuity", a.id, a.origin_cell, a.entry_s,
                                f"cells = {int(cells[a.row])}, crossed {len(a.crossings)}")

    # -- capacity ----------------------------------------------------------------------
    def capacity(self) -> None:
        per_cell: dict[int, list[tuple[float, float, str]]] = {}
        for a in self.order:
            for x in a.crossings:
                per_cell.setdefault(x.cell, []).append((x.enter_s, x.exit_s, a.id))
        self.occ: dict[int, list[tuple[float, float, str]]] = {}
        for c, iv in per_cell.items():
            iv.sort()
            for (s0, e0, a0), (s1, _e1, a1) in zip(iv, iv[1:], strict=False):
                if s1 < e0 - self.tol:
                    raise self.fail("capacity", a1, c, s1,
                                    f"enters while {a0} occupies the cell "
                                    f"[{s0:.3f}, {e0:.3f}) s")
            self.occ[c] = iv
        self.occ_starts = {c: [s for s, _e, _a in iv] for c, iv in self.occ.items()}

    def _occupant_interval(self, cell: int, t0: float, t1: float) -> tuple | None:
        """An occupancy interval of ``cell`` meeting ``[t0, t1]`` (start <= t1, end > t0)."""
        iv = self.occ.get(cell)
        if not iv:
            return None
        k = bisect.bisect_right(self.occ_starts[cell], t1)
        if k and iv[k - 1][1] > t0:
            return iv[k - 1]
        return None

    # -- decisions acted on, holds -------------------------------------------------
    def decisions_and_holds(self) -> None:
        """Every crossing has its 'enter' decision (then its hold-timeout decisions), every
        decision and hold belongs to a crossing, the aircraft table's hold counts match the
        holds table, and each decision saw the pattern-map records it should have."""
        de = self.t["decisions"]
        n = len(de)
        ids = _col(de, "aircraft_id") if n else np.array([])
        self.de_cell = np.empty(n, dtype=np.int64)
        ts = _col(de, "t_s").astype(float) if n else np.array([])
        reason = _col(de, "reason") if n else np.array([])
        ent = _col(de, "entry_edge") if n else np.array([])
        exi = _col(de, "exit_edge") if n else np.array([])
        held = [(_as_float(x)) for x in _col(de, "held_edge")] if n else []
        mrec = _col(de, "map_records").astype(np.int64) if n else np.array([], dtype=np.int64)
        excl_raw = _col(de, "excluded_cells") if n else []
        self.de_excl = [tuple(int(c) for c in (x if x is not None else ())) for x in excl_raw]
        cols = _DecisionCols(ids, ts, reason, ent, exi, held, mrec)
        by_ac = self._decision_rows(cols)
        hrows = self._hold_rows()
        h_start = self.h[0]
        ac_tab = self.t["aircraft"]
        holds_col, hold_s_col = _col(ac_tab, "holds"), _col(ac_tab, "hold_s")
        self.currently_holding = 0
        for a in self.order:
            drows = by_ac.pop(a.id, [])
            if a.status == "waiting":
                if drows:
                    raise self.fail("decisions", a.id, a.origin_cell, ts[drows[0]],
                                    "never entered but has decisions")
                if hrows.get(a.id):
                    raise self.fail("holding", a.id, a.origin_cell, None,
                                    "never entered but has holds")
                continue
            self._match_decisions(a, drows, cols)
            self._holds_of(a, hrows.pop(a.id, []), ts, held)
            self._hold_counts(a, holds_col, hold_s_col)
        for aid, rows in by_ac.items():  # pragma: no cover - caught above
            raise self.fail("decisions", aid, None, ts[rows[0]], "aircraft unknown")
        for aid, rows in hrows.items():  # pragma: no cover - caught above
            raise self.fail("holding", aid, None, h_start[rows[0]], "aircraft unknown")
        self._decision_map_times(cols)
        self._exclusions(ts, held, reason)

    def _decision_rows(self, cols: _DecisionCols) -> dict[str, list[int]]:
        """The decision rows of each aircraft; cells, reasons and map_records checked."""
        de = self.t["decisions"]
        ids, ts, reason, mrec = cols.ids, cols.ts, cols.reason, cols.mrec
        n = len(de)
        by_ac: dict[str, list[int]] = {}
        for k in range(n):
            aid = str(ids[k])
            c = self.cell_of(de["q"].iat[k], de["r"].iat[k], "decisions", aid, ts[k])
            self.de_cell[k] = c
            if aid not in self.ac:
                raise self.fail("decisions", aid, c, ts[k], "not in the aircraft table")
            if reason[k] not in ("enter", "hold_timeout"):
                raise self.fail("decisions", aid, c, ts[k], f"reason {reason[k]!r}")
            by_ac.setdefault(aid, []).append(k)
        if n and (np.diff(mrec) < 0).any():
            k = int(np.argmax(np.diff(mrec) < 0)) + 1
            raise self.fail("pattern map", str(ids[k]), int(self.de_cell[k]), ts[k],
                            "map_records decreases along the decisions table")
        ntv = len(self.t["traversals"])
        if n and (mrec.max() > ntv or mrec.min() < 0):
            k = int(np.argmax(mrec))
            raise self.fail("pattern map", str(ids[k]), int(self.de_cell[k]), ts[k],
                            f"map_records {int(mrec[k])} outside 0..{ntv} traversals")
        return by_ac

    def _hold_rows(self) -> dict[str, list[int]]:
        """The hold rows of each aircraft (``self.h``: their start, end, edge, cell)."""
        ho, tol = self.t["holds"], self.tol
        hrows: dict[str, list[int]] = {}
        hn = len(ho)
        h_ids = _col(ho, "aircraft_id") if hn else []
        h_start = _col(ho, "start_s").astype(float) if hn else np.array([])
        h_end = _col(ho, "end_s").astype(float) if hn else np.array([])
        h_edge = _col(ho, "held_edge").astype(np.int64) if hn else np.array([], dtype=np.int64)
        h_cell = np.empty(hn, dtype=np.int64)
        for k in range(hn):
            aid = str(h_ids[k])
            h_cell[k] = self.cell_of(ho["q"].iat[k], ho["r"].iat[k], "holding", aid, h_start[k])
            if aid not in self.ac:
                raise self.fail("holding", aid, int(h_cell[k]), h_start[k],
                                "not in the aircraft table")
            if not h_end[k] >= h_start[k] - tol:
                raise self.fail("holding", aid, int(h_cell[k]), h_start[k], "ends before it starts")
            hrows.setdefault(aid, []).append(k)
        self.h = (h_start, h_end, h_edge, h_cell)
        return hrows

    def _match_decisions(self, a: _Aircraft, drows: list[int], cols: _DecisionCols) -> None:
        """Each crossing of ``a`` takes its 'enter' decision, then the hold-timeout
        decisions made while in the cell; its exit is the last one's edge."""
        g, tol = self.g, self.tol
        ts, reason, ent, exi, held, mrec = (cols.ts, cols.reason, cols.ent, cols.exi,
                                            cols.held, cols.mrec)
        pos = 0
        prev_seq = -1
        for xi, x in enumerate(a.crossings):
            if pos >= len(drows):
                raise self.fail("decisions", a.id, x.cell, x.enter_s,
                                "no routing decision on entering the cell")
            k = drows[pos]
            if (reason[k] != "enter" or int(self.de_cell[k]) != x.cell
                    or int(ent[k]) != x.entry or abs(ts[k] - x.enter_s) > tol):
                raise self.fail("decisions", a.id, x.cell, x.enter_s,
                                f"expected an 'enter' decision in this cell through edge "
                                f"{x.entry} at entry; found {reason[k]!r} in "
                                f"{g.coord(int(self.de_cell[k]))} edge {int(ent[k])} at "
                                f"{ts[k]:.3f} s")
            if self.de_excl[k]:
                raise self.fail("decisions", a.id, x.cell, ts[k],
                                "an 'enter' decision with excluded cells")
            if xi > 0 and int(mrec[k]) != prev_seq + 1:
                raise self.fail("pattern map", a.id, x.cell, ts[k],
                                f"decision saw {int(mrec[k])} records; its own previous "
                                f"traversal is record {prev_seq} (expected "
                                f"{prev_seq + 1})")
            x.decisions.append(k)
            x.targets.append(int(exi[k]))
            pos += 1
            while pos < len(drows) and reason[drows[pos]] == "hold_timeout":
                k = drows[pos]
                if (int(self.de_cell[k]) != x.cell or int(ent[k]) != x.entry
                        or not (x.enter_s - tol <= ts[k] <= x.exit_s + tol)):
                    break
                if math.isnan(held[k]) or int(held[k]) != x.targets[-1]:
                    raise self.fail("decisions", a.id, x.cell, ts[k],
                                    f"hold timeout at edge {held[k]!r}; the aircraft was "
                                    f"flying to edge {x.targets[-1]}")
                x.decisions.append(k)
                x.targets.append(int(exi[k]))
                pos += 1
            if x.exit >= 0 and x.targets[-1] != x.exit:
                raise self.fail("decisions", a.id, x.cell, x.exit_s,
                                f"left through edge {x.exit}, decided edge {x.targets[-1]}")
            if x.exit >= 0:
                prev_seq = x.seq
        if pos != len(drows):
            k = drows[pos]
            raise self.fail("decisions", a.id, int(self.de_cell[k]), ts[k],
                            f"decision ({reason[k]}) that no crossing of the aircraft "
                            f"accounts for")

    def _hold_counts(self, a: _Aircraft, holds_col: np.ndarray, hold_s_col: np.ndarray) -> None:
        """The aircraft table's holds and hold_s of ``a`` against its crossings' holds."""
        tol = self.tol
        h_start, h_end = self.h[0], self.h[1]
        nh = sum(len(x.holds) for x in a.crossings)
        extra = int(holds_col[a.row]) - nh
        hs = sum(h_end[k] - h_start[k] for x in a.crossings for k in x.holds)
        last = a.crossings[-1]
        if a.status == "arrived":
            if extra != 0 or abs(float(hold_s_col[a.row]) - hs) > tol * (nh + 1):
                raise self.fail("holding", a.id, a.dest_cell, a.exit_s,
                                f"holds = {int(holds_col[a.row])}, hold_s = "
                                f"{float(hold_s_col[a.row]):.3f}; the holds table has "
                                f"{nh} lasting {hs:.3f} s")
        else:
            if extra not in (0, 1) or float(hold_s_col[a.row]) < hs - tol * (nh + 1):
                raise self.fail("holding", a.id, last.cell, last.enter_s,
                                f"holds = {int(holds_col[a.row])}, hold_s = "
                                f"{float(hold_s_col[a.row]):.3f}; the holds table has "
                                f"{nh} ended holds lasting {hs:.3f} s")
            self.currently_holding += extra

    def _decision_map_times(self, cols: _DecisionCols) -> None:
        """Decision times versus the traversals recorded before and after them."""
        ids, ts, mrec = cols.ids, cols.ts, cols.mrec
        n, dt, tol = len(ts), self.dt, self.tol
        tv = self.t["traversals"]
        ntv = len(tv)
        tv_exit_by_seq = _col(tv, "exit_s").astype(float)[self.tv_seq_order] if ntv else None
        if n and ntv:
            for k in range(n):
                m = int(mrec[k])
                if m > 0 and tv_exit_by_seq[m - 1] > ts[k] + dt + tol:
                    raise self.fail("pattern map", str(ids[k]), int(self.de_cell[k]), ts[k],
                                    f"saw record {m - 1} stamped {tv_exit_by_seq[m - 1]:.3f} s, "
                                    f"after the decision's step")
                if m < ntv and tv_exit_by_seq[m] < ts[k] - dt - tol:
                    raise self.fail("pattern map", str(ids[k]), int(self.de_cell[k]), ts[k],
                                    f"did not see record {m} stamped "
                                    f"{tv_exit_by_seq[m]:.3f} s, a step before the decision")

    def _holds_of(self, a: _Aircraft, rows: list[int], ts: np.ndarray, held: list) -> None:
        """Assign the aircraft's hold rows to its crossings and check how each ended."""
        h_start, h_end, h_edge, h_cell = self.h
        tol, t_hold = self.tol, self.sc.holding.t_hold_s
        # timeout decisions by (cell, held edge, time)
        for k in rows:
            c, e, s0, s1 = int(h_cell[k]), int(h_edge[k]), h_start[k], h_end[k]
            x = next((x for x in a.crossings if x.cell == c and x.enter_s - tol <= s0
                      and s1 <= x.exit_s + tol), None)
            if x is None:
                raise self.fail("holding", a.id, c, s0,
                                f"hold [{s0:.3f}, {s1:.3f}] s outside every stay in the cell")
            if e not in x.targets:
                raise self.fail("holding", a.id, c, s0,
                                f"holds at edge {e}, never flown to in this crossing")
            nb = int(self.g.neighbours[c, e])
            if nb < 0 or self._occupant_interval(nb, s0 - tol, s0 + self.dt + tol) is None:
                raise self.fail("holding", a.id, c, s0,
                                f"holds at edge {e} while the cell ahead is empty")
            x.holds.append(k)
        for x in a.crossings:
            # each target but the last is left by a timeout decision that ended a hold there
            for m, dk in enumerate(x.decisions[1:], start=1):
                e = x.targets[m - 1]
                match = [k for k in x.holds if int(h_edge[k]) == e
                         and abs(h_end[k] - ts[dk]) <= tol]
                if not match:
                    raise self.fail("holding", a.id, x.cell, ts[dk],
                                    f"hold timeout at edge {e} without a hold there ending then")
                k = match[0]
                if ts[dk] < h_start[k] + t_hold - tol:
                    raise self.fail("holding", a.id, x.cell, ts[dk],
                                    f"hold timeout after {ts[dk] - h_start[k]:.3f} s of holding, "
                                    f"t_hold_s is {t_hold:g}")
            ended_by_timeout = {k for m, dk in enumerate(x.decisions[1:], start=1)
                                for k in x.holds if abs(h_end[k] - ts[dk]) <= tol
                                and int(h_edge[k]) == x.targets[m - 1]}
            for k in x.holds:
                if k in ended_by_timeout:
                    continue
                if not (int(h_edge[k]) == x.exit and abs(h_end[k] - x.exit_s) <= tol):
                    raise self.fail("holding", a.id, x.cell, h_end[k],
                                    f"hold at edge {int(h_edge[k])} ended neither by a hold "
                                    f"timeout nor by crossing that edge")
                self._hold_released_at_once(a, x, k)

    def _hold_released_at_once(self, a: _Aircraft, x: _Crossing, k: int) -> None:
        """A hold that ended by crossing: the cell ahead was not free a whole step before."""
        h_start, h_end, h_edge, _ = self.h
        g, tol, dt = self.g, self.tol, self.dt
        s0, s1, e = h_start[k], h_end[k], int(h_edge[k])
        nb = int(g.neighbours[x.cell, e])
        iv = self.occ.get(nb, [])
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
                raise self.fail("holding", a.id, x.cell, s1,
                                f"kept holding at edge {e} until {s1:.3f} s although "
                                f"{g.coord(nb)} was free from {free_from:.3f} s")

    def _exclusions(self, ts: np.ndarray, held: list, reason: np.ndarray) -> None:
        """The cells excluded by a hold timeout are the ones the policy names."""
        g, tol, dt = self.g, self.tol, self.dt
        ids = _col(self.t["decisions"], "aircraft_id") if len(ts) else []
        policy = self.sc.holding.policy
        for k in range(len(ts)):
            if reason[k] != "hold_timeout":
                continue
            aid, c, T = str(ids[k]), int(self.de_cell[k]), float(ts[k])
            he = int(held[k])
            nb_held = int(g.neighbours[c, he])
            excl = set(self.de_excl[k])
            if abs(T / dt - round(T / dt)) > 1e-6:
                raise self.fail("holding", aid, c, T, "hold timeout off the step grid")
            if nb_held < 0 or nb_held not in excl:
                raise self.fail("holding", aid, c, T,
                                f"hold timeout does not exclude the cell waited for "
                                f"(across edge {he})")
            nbs = {int(n) for n in g.neighbours[c] if n >= 0}
            if not excl <= nbs:
                raise self.fail("holding", aid, c, T,
                                f"excludes {sorted(excl - nbs)}, not neighbours of the cell")
            if policy == "exclude-waited":
                if excl != {nb_held}:
                    raise self.fail("holding", aid, c, T,
                                    f"exclude-waited excludes {sorted(excl)}")
                continue
            for n in nbs:
                # not free at T: occupied, or left after T; entered earlier in the step counts
                may = self._occupant_interval(n, T - tol, T + dt + tol) is not None
                must = self._occupant_interval(n, T + tol, T - tol) is not None
                if n in excl and not may:
                    raise self.fail("holding", aid, c, T,
                                    f"excludes {g.coord(n)}, which is empty")
                if n not in excl and must:
                    raise self.fail("holding", aid, c, T,
                                    f"does not exclude {g.coord(n)}, occupied then")

    # -- entries -----------------------------------------------------------------------
    def entries(self) -> None:
        """Entrants: FCFS per origin, never into a cell held for, max_in_airspace."""
        tol, dt = self.tol, self.dt
        h_start, h_end, h_edge, h_cell = self.h
        by_origin: dict[int, list[_Aircraft]] = {}
        for a in self.order:
            by_origin.setdefault(a.origin_cell, []).append(a)
        for c, lst in by_origin.items():
            lst.sort(key=lambda a: (a.release_s, a.row))
            last_entry = -math.inf
            waiting_before: _Aircraft | None = None
            for a in lst:
                if a.status == "waiting":
                    waiting_before = waiting_before or a
                    continue
                if waiting_before is not None and waiting_before.release_s < a.entry_s - dt - tol:
                    raise self.fail("entry", a.id, c, a.entry_s,
                                    f"entered before {waiting_before.id}, released earlier "
                                    f"and still waiting")
                if a.entry_s < last_entry - tol:
                    raise self.fail("entry", a.id, c, a.entry_s,
                                    "entered before an aircraft released earlier at the same "
                                    "origin (first come, first served)")
                last_entry = a.entry_s
        # holders go first
        targets: dict[int, list[int]] = {}
        g = self.g
        for k in range(len(h_start)):
            nb = int(g.neighbours[int(h_cell[k]), int(h_edge[k])])
            targets.setdefault(nb, []).append(k)
        for a in self.order:
            if a.status == "waiting":
                continue
            T = a.entry_s - dt  # the step at which it was admitted
            for k in targets.get(a.origin_cell, []):
                if h_start[k] < T + dt - tol and h_end[k] > T + tol:
                    raise self.fail("entry", a.id, a.origin_cell, a.entry_s,
                                    f"entered while {self.t['holds']['aircraft_id'].iat[k]} "
                                    f"was holding to enter the cell")
        limit = self.sc.holding.max_in_airspace
        if limit:
            entered = sorted((a for a in self.order if a.status != "waiting"),
                             key=lambda a: (a.entry_s, a.release_s, a.row))
            exits = np.sort([a.exit_s for a in entered if a.status == "arrived"])
            for n, a in enumerate(entered):
                T = a.entry_s - dt
                # a lower bound: every aircraft that may have left by the admitting step left
                inside = n - int(np.searchsorted(exits, T + dt + tol, "right"))
                if inside >= limit:
                    raise self.fail("entry", a.id, a.origin_cell, a.entry_s,
                                    f"entered with {inside} aircraft in the airspace, "
                                    f"max_in_airspace is {limit}")

    # -- flight ------------------------------------------------------------------------
    def flight(self) -> None:
        g, tol = self.g, self.tol
        U = g.U  # flown distances (u_scale scales costs, not distances)
        h_start, h_end, _h_edge, _ = self.h
        paths = _col(self.t["aircraft"], "path_miles")
        for a in self.order:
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
                need = dist / self.v_mps + held_s
                # SUMO's lane lengths are rounded (netconvert writes 2 decimals)
                slack = tol + nseg_x * LEN_TOL_M / (self.v_mps * MILE_M)
                if x.exit_s - x.enter_s < need - slack:
                    raise self.fail("flight", a.id, x.cell, x.exit_s,
                                    f"crossing {x.entry}->{x.exit} took "
                                    f"{x.exit_s - x.enter_s:.3f} s, needs {need:.3f} s "
                                    f"({dist:.4f} mi at {self.sc.flight.speed_mph:g} mph + "
                                    f"{held_s:.3f} s holding)")
            if a.status == "arrived":
                got = float(paths[a.row])
                if abs(got - total) > LEN_TOL_M * max(nseg, 1) / MILE_M + 1e-9:
                    raise self.fail("flight", a.id, a.dest_cell, a.exit_s,
                                    f"path_miles {got:.6f}, its crossings add up to "
                                    f"{total:.6f}")

    # -- timeseries, pattern map -----------------------------------------------------
    def timeseries(self) -> None:
        ts = self.t["timeseries"]
        if not len(ts):
            if any(a.status != "waiting" for a in self.order):
                raise self.fail("conservation", None, None, None,
                                "aircraft entered but the timeseries is empty")
            return
        tol, dt = self.tol, self.dt
        t = _col(ts, "t_s").astype(float)
        if (np.diff(t) <= 0).any():
            k = int(np.argmax(np.diff(t) <= 0)) + 1
            raise self.fail("conservation", None, None, t[k], "timeseries times not increasing")
        # a sample at T is the state at T, before the events of the step (T, T + dt]:
        # entries with entry_s <= T are in; exits stamped exactly T may be either side
        entries = np.sort([a.entry_s for a in self.order if a.status != "waiting"])
        exits = np.sort([a.exit_s for a in self.order if a.status == "arrived"])
        inside = _col(ts, "in_airspace").astype(np.int64)
        n_in = np.searchsorted(entries, t + tol, "right")
        lo = n_in - np.searchsorted(exits, t + tol, "right")
        hi = n_in - np.searchsorted(exits, t - tol, "left")
        bad = np.flatnonzero((inside < lo) | (inside > hi))
        if bad.size:
            k = int(bad[0])
            raise self.fail("conservation", None, None, t[k],
                            f"in_airspace {int(inside[k])}, the aircraft table gives "
                            f"{int(lo[k])}..{int(hi[k])}")
        if "arrived" in ts.columns:
            arr = _col(ts, "arrived").astype(np.int64)
            lo = np.searchsorted(exits, t - tol, "left")
            hi = np.searchsorted(exits, t + tol, "right")
            bad = np.flatnonzero((arr < lo) | (arr > hi))
            if bad.size:
                k = int(bad[0])
                raise self.fail("conservation", None, None, t[k],
                                f"arrived {int(arr[k])}, the aircraft table gives "
                                f"{int(lo[k])}..{int(hi[k])}")
        last = ts.iloc[-1]
        T = float(last["t_s"])
        n_arr = sum(a.status == "arrived" for a in self.order)
        n_in = sum(a.status in ("in_airspace", "gridlock") for a in self.order)
        # the sample at T describes the state before step T's events: the aircraft queued
        # by then were released up to the step before (one released later, up to T, is
        # "waiting" in the aircraft table but not queued yet)
        w_lo = sum(a.status == "waiting" and a.release_s <= T - dt - tol for a in self.order)
        w_hi = sum(a.status == "waiting" and a.release_s <= T - dt + tol for a in self.order)
        if "arrived" in ts.columns and int(last["arrived"]) != n_arr:
            raise self.fail("conservation", None, None, T,
                            f"last timeseries row: arrived {int(last['arrived'])}, aircraft "
                            f"table {n_arr}")
        if int(last["in_airspace"]) != n_in:
            raise self.fail("conservation", None, None, T,
                            f"last timeseries row: in_airspace {int(last['in_airspace'])}, "
                            f"aircraft table {n_in}")
        if not w_lo <= int(last["waiting"]) <= w_hi:
            raise self.fail("conservation", None, None, T,
                            f"last timeseries row: waiting {int(last['waiting'])}, aircraft "
                            f"table {w_lo}..{w_hi} released and not entered")
        if "holding" in ts.columns and int(last["holding"]) != self.currently_holding:
            raise self.fail("conservation", None, None, T,
                            f"last timeseries row: holding {int(last['holding'])}, the aircraft "
                            f"and holds tables give {self.currently_holding}")
        last_exit = max((x.exit_s for a in self.order for x in a.crossings
                         if x.exit >= 0), default=-math.inf)
        if last_exit > T + dt + tol:
            raise self.fail("conservation", None, None, last_exit,
                            f"a traversal after the last timeseries row ({T:.3f} s)")
        self.t_last = T

    def pattern_map(self) -> None:
        tv = self.t["traversals"]
        g = self.g
        n = len(tv)
        pm = PatternMap(g.n_cells)
        ref = np.zeros((g.n_cells, N_EDGES, N_EDGES))
        if n:
            order = self.tv_seq_order
            cells = self.tv_cell[order]
            ent = _col(tv, "entry_edge").astype(np.int64)[order]
            exi = _col(tv, "exit_edge").astype(np.int64)[order]
            t1 = _col(tv, "exit_s").astype(float)[order]
            for c, i, j, t in zip(cells.tolist(), ent.tolist(), exi.tolist(), t1.tolist(),
                                  strict=True):
                pm.record(c, i, j, t)
            np.add.at(ref, (cells, ent, exi), 1.0)
        cum = pm.cumulative()
        if not np.array_equal(cum, ref):
            c = int(np.argmax(np.abs(cum - ref).reshape(g.n_cells, -1).max(axis=1)))
            raise self.fail("pattern map", None, c, None, "PatternMap counts differ")
        ts = self.t["timeseries"]
        if not len(ts):
            return
        last = ts.iloc[-1]
        T = float(last["t_s"])
        win = pm.windowed(T, self.sc.routing.window_s)
        for col, val in (("entropy", entropy_mod.airspace_entropy(cum)),
                         ("entropy_weighted", entropy_mod.weighted_entropy(cum)),
                         ("entropy_windowed", entropy_mod.airspace_entropy(win))):
            got = float(last[col])
            if not math.isclose(got, val, rel_tol=1e-9, abs_tol=1e-9):
                raise self.fail("pattern map", None, None, T,
                                f"{col} {got!r} in the last timeseries row, the traversals "
                                f"give {val!r}")

    # -- k_t ---------------------------------------------------------------------------
    def kt(self) -> None:
        kt = self.t["kt"]
        sc, tol, dt = self.sc, self.tol, self.dt
        by_ac: dict[str, list[tuple[float, float, float]]] = {}
        if len(kt):
            for aid, t, k, rho in zip(_col(kt, "aircraft_id"), _col(kt, "t_s").astype(float),
                                      _col(kt, "k_t").astype(float),
                                      _col(kt, "rho").astype(float), strict=True):
                by_ac.setdefault(str(aid), []).append((t, k, rho))
        curve = KtCurve(sc.kt.k_max, sc.kt.slope, sc.kt.intercept)
        upd = sc.kt.update_s
        self.kt_hist: dict[str, tuple[list[float], list[float]]] = {}
        for a in self.order:
            rows = by_ac.pop(a.id, [])
            if a.status == "waiting":
                if rows:
                    raise self.fail("k_t", a.id, a.origin_cell, rows[0][0],
                                    "never entered but has k_t updates")
                continue
            rows.sort(key=lambda r: r[0])
            if not rows or abs(rows[0][0] - a.entry_s) > tol:
                raise self.fail("k_t", a.id, a.origin_cell, a.entry_s,
                                "no k_t set on entering the airspace")
            # entrants admitted at the last step stand at their origin a step later
            end = a.exit_s if a.status == "arrived" else getattr(self, "t_last", math.inf) + dt
            for n, (t, k, rho) in enumerate(rows):
                due = a.entry_s + n * upd
                if not (due - tol <= t <= due + dt + tol) or t > end + tol:
                    raise self.fail("k_t", a.id, None, t,
                                    f"k_t update {n} at {t:.3f} s, due at {due:.3f} s")
                if sc.kt.mode == "fixed":
                    if k != sc.kt.value:
                        raise self.fail("k_t", a.id, None, t,
                                        f"k_t {k!r} in fixed mode with value {sc.kt.value!r}")
                elif not (rho > 0 and math.isclose(k, float(curve(rho)), rel_tol=1e-12,
                                                   abs_tol=1e-15)):
                    raise self.fail("k_t", a.id, None, t,
                                    f"k_t {k!r} is not the curve at rho = {rho!r}")
            if math.isfinite(end) and end - rows[-1][0] > upd + dt + tol:
                raise self.fail("k_t", a.id, None, rows[-1][0] + upd,
                                "k_t update missing before the exit")
            self.kt_hist[a.id] = ([r[0] for r in rows], [r[1] for r in rows])
        for aid, rows in by_ac.items():
            raise self.fail("k_t", aid, None, rows[0][0], "not in the aircraft table")
        de = self.t["decisions"]
        if not len(de):
            return
        for k, (aid, t, kv) in enumerate(zip(_col(de, "aircraft_id"),
                                             _col(de, "t_s").astype(float),
                                             _col(de, "k_t").astype(float), strict=True)):
            times, vals = self.kt_hist[str(aid)]
            hi = bisect.bisect_right(times, t + tol) - 1
            lo = bisect.bisect_left(times, t - tol) - 1
            ok = {float(vals[m]) for m in (lo, hi) if m >= 0}
            if float(kv) not in ok:
                raise self.fail("k_t", str(aid), int(self.de_cell[k]), t,
                                f"decision used k_t {float(kv)!r}, the aircraft's k_t was "
                                f"{' or '.join(map(repr, sorted(ok))) or 'never set'}")

    # -- decisions optimal -------------------------------------------------------------
    def optimal(self) -> None:
        de, tv = self.t["decisions"], self.t["traversals"]
        n = len(de)
        if not n:
            return
        g, sc = self.g, self.sc
        ro = sc.routing
        U_cells, closed = costs_mod.cost_model(g, sc.grid.u_scale, sc.grid.closed)
        router = Router(g)
        pm = PatternMap(g.n_cells)
        order = self.tv_seq_order
        if len(tv):
            rc = self.tv_cell[order].tolist()
            ri = _col(tv, "entry_edge").astype(np.int64)[order].tolist()
            rj = _col(tv, "exit_edge").astype(np.int64)[order].tolist()
            rt = _col(tv, "exit_s").astype(float)[order].tolist()
        done = 0
        ids = _col(de, "aircraft_id")
        ts = _col(de, "t_s").astype(float)
        ent = _col(de, "entry_edge").astype(np.int64)
        exi = _col(de, "exit_edge").astype(np.int64)
        kts = _col(de, "k_t").astype(float)
        pc = _col(de, "path_cost").astype(float)
        reason = _col(de, "reason")
        held = [_as_float(x) for x in _col(de, "held_edge")]
        mrec = _col(de, "map_records").astype(np.int64)
        tied_col = _col(de, "tied_exits") if "tied_exits" in de.columns else None
        mac = ro.min_arc_cost
        next_cell = sc.holding.exclude_scope == "next-cell"
        lowest = ro.tie_break == "lowest-edge" and ro.router == "hexbridge"
        cache_key = None
        C = view = None
        for k in range(n):
            m = int(mrec[k])
            while done < m:
                pm.record(rc[done], ri[done], rj[done], rt[done])
                done += 1
            t = float(ts[k])
            key = (m, t, float(kts[k]))
            if key != cache_key:
                if ro.view == "windowed":
                    view = pm.windowed(t, ro.window_s)
                elif ro.view == "decayed":
                    view = pm.decayed(t, ro.tau_s)
                else:
                    view = pm.cumulative()
                C = costs_mod.cell_costs(U_cells, view, float(kts[k]), mac, closed)
                cache_key = key
            aid = str(ids[k])
            a = self.ac[aid]
            c, i, j = int(self.de_cell[k]), int(ent[k]), int(exi[k])
            excl = self.de_excl[k]
            first = None
            if reason[k] == "hold_timeout":
                first = costs_mod.hold_first_arc_costs(U_cells[c], view[c], float(kts[k]), i,
                                                       int(held[k]), mac)
                if next_cell and excl:  # excluded as the next cell only
                    for e in range(N_EDGES):
                        if int(g.neighbours[c, e]) in excl:
                            first[e] = math.inf
                    excl = ()
            plan = router.plan(C, c, i, a.dest_boundary, excluded=excl, first_arc_costs=first)
            if plan is None:
                raise self.fail("decision", aid, c, t,
                                f"{reason[k]} decision (exit {j}) where the model finds no path")
            if not math.isclose(float(pc[k]), plan.cost, rel_tol=COST_RTOL):
                raise self.fail("decision", aid, c, t,
                                f"{reason[k]} path_cost {float(pc[k])!r}, optimum {plan.cost!r} "
                                f"(exit {plan.exit_edge}; decided {j})")
            if j != plan.exit_edge:  # a tie: the decided first arc must start an optimal path
                fac = C[c, i, :] if first is None else first
                self._optimal_first_arc(router, C, fac, a, c, j, excl, plan, t)
            if tied_col is not None:
                self._tie(aid, c, t, j, tuple(int(e) for e in tied_col[k]), plan.tied, lowest)

    def _optimal_first_arc(self, router: Router, C: np.ndarray, fac: np.ndarray,
                           a: _Aircraft, c: int, j: int, excl: tuple[int, ...], plan: Any,
                           t: float) -> None:
        """Exit ``j`` of cell ``c`` (first-arc costs ``fac``) starts a path as cheap as
        the optimum ``plan``."""
        g, aid = self.g, a.id
        if (c, j) == (a.dest_cell, a.dest_edge):
            via = float(fac[j])
        else:
            nb = int(g.neighbours[c, j])
            if nb < 0 or nb in excl:
                where = "outside" if nb < 0 else "into an excluded cell"
                raise self.fail("decision", aid, c, t, f"exit {j} leads {where}")
            rest = router.plan(C, nb, opposite(j), a.dest_boundary, excluded=excl)
            via = math.inf if rest is None else float(fac[j]) + rest.cost
        if not math.isclose(via, plan.cost, rel_tol=COST_RTOL):
            raise self.fail("decision", aid, c, t,
                            f"exit {j} starts a path of cost {via!r}, optimum "
                            f"{plan.cost!r} through exit {plan.exit_edge}")

    def _tie(self, aid: str, c: int, t: float, j: int, recorded: tuple[int, ...],
             tied: tuple[int, ...], lowest: bool) -> None:
        """SPEC section 4: the decision's tied exits are the query's, it took one of them
        (the lowest under the lowest-edge rule)."""
        if recorded != tied:
            raise self.fail("decision", aid, c, t,
                            f"tied exits recorded {list(recorded)}, the query's are {list(tied)}")
        if j not in tied:
            raise self.fail("decision", aid, c, t, f"exit {j} is not among the tied exits "
                                                   f"{list(tied)}")
        if lowest and j != tied[0]:
            raise self.fail("decision", aid, c, t, f"lowest-edge rule: took exit {j} of the "
                                                   f"tied exits {list(tied)}")

    def run(self) -> None:
        self.aircraft()
        self.continuity()
        self.capacity()
        self.decisions_and_holds()
        self.entries()
        self.flight()
        self.timeseries()
        self.pattern_map()
        self.kt()
        self.optimal()


def check_tables(tables: dict[str, pd.DataFrame], sc: Scenario, grid: HexGrid,
                 tol_s: float) -> None:
    """Check the model invariants (module docstring) on a run's tables.

    ``tables`` as :func:`load_tables` returns them, ``sc`` the run's scenario,
    ``grid`` its grid, ``tol_s`` the time tolerance in seconds (1e-6 suits the
    controller's own times). Raises :class:`InvariantError` (one line: invariant,
    aircraft, cell (q, r), time, what broke) at the first broken invariant.
    """
    _Checker(tables, sc, grid, tol_s).run()
