"""One index of a run: everything the invariant checks share, derived once.

:func:`index_run` turns a run's tables into a :class:`RunIndex`: the aircraft with
their crossings (traversals, the open stay at the end, the decisions and holds of
each), the occupancy intervals per cell, the decision and hold rows per aircraft
and their decoded columns, the traversals in record order, the k_t rows per
aircraft. Building it raises the structural :class:`InvariantError` s found on the
way (a missing table or column, an unknown cell or aircraft, a traversal edge out
of range, a seq that is no permutation, a decision reason or ``map_records`` out
of range, a hold ending before it starts); what it cannot derive because an
invariant is broken (a crossing's decisions that do not chain) it records, and the
check of that invariant raises it (:mod:`hexbridge.verify.checks`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvariantError
from ..model.config import Scenario
from ..model.geometry import N_EDGES, HexGrid, opposite
from ..outputs import REQUIRED_TABLES, TABLE_COLUMNS, TABLES, empty_table

# the columns the checks read: each table's schema, and two more of the decisions
_COLUMNS = {**TABLE_COLUMNS,
            "decisions": (*TABLE_COLUMNS["decisions"], "map_records", "excluded_cells")}


def _fmt_t(t: Any) -> str:
    try:
        x = float(t)
    except (TypeError, ValueError):
        return "-"
    return "-" if math.isnan(x) else f"{x:.3f} s"


class Fail:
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
class Crossing:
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
    planned: bool = False  # its first exit came from a direct aircraft's plan, no decision


@dataclass
class Aircraft:
    """One row of the aircraft table, with the crossings its traversals make."""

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
    dest_boundary: int  # -1 when the destination is not a boundary edge
    crossings: list[Crossing] = field(default_factory=list)
    direct: bool = False  # a direct (non-equipped) aircraft, docs/model.md, Extensions
    v_mps: float = math.nan  # its speed, miles per second (nan: the scenario's)


def col(df: pd.DataFrame, name: str) -> np.ndarray:
    return df[name].to_numpy()


def as_float(v: Any) -> float:
    if v is None or v is pd.NA:
        return math.nan
    return float(v)


@dataclass(frozen=True)
class Traversals:
    """The traversals table decoded: per row, and the rows in record (seq) order."""

    seq: np.ndarray
    seq_order: np.ndarray  # table rows by seq
    cell: np.ndarray
    ent: np.ndarray
    exi: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    rows_by_ac: dict[str, list[int]]  # rows of each aircraft, by (exit_s, seq)


@dataclass(frozen=True)
class Decisions:
    """The decisions table's columns the checks read, as arrays, and rows per aircraft."""

    ids: Any
    ts: np.ndarray
    reason: Any
    ent: Any
    exi: Any
    held: list
    mrec: np.ndarray
    cell: np.ndarray
    excl: list[tuple[int, ...]]
    rows_by_ac: dict[str, list[int]]
    plans: list[tuple[int, ...]] | None = None  # exits of each decision's plan, if recorded


@dataclass(frozen=True)
class Holds:
    """The holds table decoded, and its rows per aircraft."""

    start: np.ndarray
    end: np.ndarray
    edge: np.ndarray
    cell: np.ndarray
    rows_by_ac: dict[str, list[int]]


@dataclass(frozen=True)
class RunIndex:
    """Everything the checks read about one run; built by :func:`index_run`."""

    sc: Scenario
    g: HexGrid
    tol: float
    dt: float
    v_mps: float  # miles per second
    fail: Fail
    t: dict[str, pd.DataFrame]  # the tables, every one present, index reset
    ac: dict[str, Aircraft]
    order: list[Aircraft]  # the aircraft table's order
    tv: Traversals
    occ: dict[int, list[tuple[float, float, str]]]  # per cell, sorted [enter, exit, id]
    occ_starts: dict[int, list[float]]
    de: Decisions
    h: Holds
    match_errors: dict[str, InvariantError]  # decisions no crossing chain accounts for
    hold_crossing: dict[int, Crossing | None]  # the crossing each hold row lies within
    currently_holding: int  # holds begun, not ended, per the aircraft table's counts
    t_last: float  # the last timeseries row's time (inf without one)
    kt_rows: dict[str, list[tuple[float, float, float]]]  # (t, k_t, rho) per aircraft
    errors: dict[str, InvariantError]  # per part (STAGES), the structural error found

    def require(self, *parts: str) -> None:
        """Raise the structural error found building the first of ``parts`` that has one."""
        for p in STAGES:
            if p in parts and p in self.errors:
                raise self.errors[p]

    def occupant_interval(self, cell: int, t0: float, t1: float) -> tuple | None:
        """An occupancy interval of ``cell`` meeting ``[t0, t1]`` (start <= t1, end > t0)."""
        iv = self.occ.get(cell)
        if not iv:
            return None
        k = bisect.bisect_right(self.occ_starts[cell], t1)
        if k and iv[k - 1][1] > t0:
            return iv[k - 1]
        return None


STAGES = ("aircraft", "traversals", "decisions", "holds")  # the parts built, in order


def _cell_of(g: HexGrid, fail: Fail, q: Any, r: Any, kind: str, aircraft: str | None,
             t: float) -> int:
    c = g.index.get((int(q), int(r)))
    if c is None:
        raise fail(kind, aircraft, (int(q), int(r)), t, "cell is not in the grid")
    return c


def _tables(tables: dict[str, pd.DataFrame], fail: Fail) -> dict[str, pd.DataFrame]:
    """Every table present (the optional ones empty) with the columns the checks read."""
    out: dict[str, pd.DataFrame] = {}
    for name in TABLES:
        df = tables.get(name)
        if df is None:
            if name in REQUIRED_TABLES:
                raise fail("tables", None, None, None, f"table {name!r} is missing")
            df = empty_table(name)
        if len(df):
            miss = [c for c in _COLUMNS[name] if c not in df.columns]
            if miss:
                raise fail("tables", None, None, None, f"table {name!r} lacks columns {miss}")
        out[name] = df.reset_index(drop=True)
    return out


def _aircraft(ac: pd.DataFrame, g: HexGrid, fail: Fail) -> list[Aircraft]:
    """The aircraft records, in table order; an aircraft listed twice or an unknown
    cell raise."""
    order: list[Aircraft] = []
    seen: set[str] = set()
    behaviour = col(ac, "behaviour") if "behaviour" in ac.columns else None
    speeds = col(ac, "speed_mph").astype(float) if "speed_mph" in ac.columns else None
    for k, row in enumerate(ac.itertuples(index=False)):
        aid = str(row.aircraft_id)
        if aid in seen:
            raise fail("conservation", aid, None, None, "listed twice in aircraft")
        seen.add(aid)
        oc = _cell_of(g, fail, row.origin_q, row.origin_r, "conservation", aid, row.release_s)
        dc = _cell_of(g, fail, row.dest_q, row.dest_r, "conservation", aid, row.release_s)
        oe, de = int(row.origin_edge), int(row.dest_edge)
        try:
            db = g.boundary_index(dc, de)
        except ValueError:
            db = -1
        order.append(Aircraft(k, aid, str(row.status), float(row.release_s),
                              float(row.entry_s), float(row.exit_s), oc, oe, dc, de, db,
                              direct=behaviour is not None and behaviour[k] == "direct",
                              v_mps=(float(speeds[k]) / 3600.0 if speeds is not None
                                     else math.nan)))
    return order


def _traversals(tv: pd.DataFrame, g: HexGrid, fail: Fail, ac: dict[str, Aircraft]
                ) -> Traversals:
    """The traversals decoded; a seq that is no permutation, an unknown cell or
    aircraft, an edge out of range raise."""
    n = len(tv)
    seq = col(tv, "seq").astype(np.int64) if "seq" in tv.columns and n else np.arange(n)
    if n and not np.array_equal(np.sort(seq), np.arange(n)):
        raise fail("continuity", None, None, None,
                   "traversal seq is not a permutation of 0..n-1")
    cell = np.empty(n, dtype=np.int64)
    by_ac: dict[str, list[int]] = {}
    ids = col(tv, "aircraft_id")
    qs, rs = col(tv, "q"), col(tv, "r")
    ent, exi = col(tv, "entry_edge"), col(tv, "exit_edge")
    t0s, t1s = col(tv, "enter_s").astype(float), col(tv, "exit_s").astype(float)
    for k in range(n):
        aid = str(ids[k])
        c = _cell_of(g, fail, qs[k], rs[k], "continuity", aid, t1s[k])
        cell[k] = c
        if aid not in ac:
            raise fail("conservation", aid, c, t1s[k],
                       "has traversals but is not in the aircraft table")
        if not (0 <= ent[k] < N_EDGES and 0 <= exi[k] < N_EDGES):
            raise fail("continuity", aid, c, t1s[k], f"edges ({ent[k]}, {exi[k]}) out of 0..5")
        by_ac.setdefault(aid, []).append(k)
    for rows in by_ac.values():
        rows.sort(key=lambda k: (t1s[k], seq[k]))
    return Traversals(seq, np.argsort(seq, kind="stable"), cell, ent, exi, t0s, t1s, by_ac)


def _crossings(order: list[Aircraft], tv: Traversals, g: HexGrid) -> None:
    """Each entered aircraft's crossings: its traversals in order, then its open stay
    (the cell its last exit leads into, or its origin) unless it arrived."""
    for a in order:
        if a.status == "waiting":
            continue
        cell, entry, t_in = a.origin_cell, a.origin_edge, a.entry_s
        for k in tv.rows_by_ac.get(a.id, []):
            c, j = int(tv.cell[k]), int(tv.exi[k])
            a.crossings.append(Crossing(c, int(tv.ent[k]), float(tv.t0[k]), j,
                                        float(tv.t1[k]), int(tv.seq[k])))
            nb = int(g.neighbours[c, j])
            cell, entry = (nb, opposite(j)) if nb >= 0 else (-1, entry)
            t_in = float(tv.t1[k])
        if a.status != "arrived" and cell != -1:
            a.crossings.append(Crossing(cell, entry, t_in))


def _occupancy(order: list[Aircraft]) -> dict[int, list[tuple[float, float, str]]]:
    """Per cell (in order of first crossing), the sorted occupancy intervals."""
    occ: dict[int, list[tuple[float, float, str]]] = {}
    for a in order:
        for x in a.crossings:
            occ.setdefault(x.cell, []).append((x.enter_s, x.exit_s, a.id))
    for iv in occ.values():
        iv.sort()
    return occ


def _decisions(de: pd.DataFrame, g: HexGrid, fail: Fail, ac: dict[str, Aircraft],
               ntv: int) -> Decisions:
    """The decisions decoded; an unknown cell, aircraft or reason, a ``map_records``
    that decreases or exceeds the traversals raise."""
    n = len(de)
    ids = col(de, "aircraft_id") if n else np.array([])
    cell = np.empty(n, dtype=np.int64)
    ts = col(de, "t_s").astype(float) if n else np.array([])
    reason = col(de, "reason") if n else np.array([])
    ent = col(de, "entry_edge") if n else np.array([])
    exi = col(de, "exit_edge") if n else np.array([])
    held = [(as_float(x)) for x in col(de, "held_edge")] if n else []
    mrec = col(de, "map_records").astype(np.int64) if n else np.array([], dtype=np.int64)
    excl_raw: Any = col(de, "excluded_cells") if n else []
    excl = [tuple(int(c) for c in (x if x is not None else ())) for x in excl_raw]
    by_ac: dict[str, list[int]] = {}
    for k in range(n):
        aid = str(ids[k])
        c = _cell_of(g, fail, de["q"].iat[k], de["r"].iat[k], "decisions", aid, ts[k])
        cell[k] = c
        if aid not in ac:
            raise fail("decisions", aid, c, ts[k], "not in the aircraft table")
        if reason[k] not in ("enter", "hold_timeout"):
            raise fail("decisions", aid, c, ts[k], f"reason {reason[k]!r}")
        by_ac.setdefault(aid, []).append(k)
    if n and (np.diff(mrec) < 0).any():
        k = int(np.argmax(np.diff(mrec) < 0)) + 1
        raise fail("pattern map", str(ids[k]), int(cell[k]), ts[k],
                   "map_records decreases along the decisions table")
    if n and (mrec.max() > ntv or mrec.min() < 0):
        k = int(np.argmax(mrec))
        raise fail("pattern map", str(ids[k]), int(cell[k]), ts[k],
                   f"map_records {int(mrec[k])} outside 0..{ntv} traversals")
    plans = None
    if n and "plan_exits" in de.columns:
        plans = [tuple(int(e) for e in x) if x is not None else () for x in
                 col(de, "plan_exits")]
    return Decisions(ids, ts, reason, ent, exi, held, mrec, cell, excl, by_ac, plans)


def _holds(ho: pd.DataFrame, g: HexGrid, fail: Fail, ac: dict[str, Aircraft],
           tol: float) -> Holds:
    """The holds decoded; an unknown cell or aircraft, a hold ending before it starts
    raise."""
    hrows: dict[str, list[int]] = {}
    hn = len(ho)
    h_ids: Any = col(ho, "aircraft_id") if hn else []
    h_start = col(ho, "start_s").astype(float) if hn else np.array([])
    h_end = col(ho, "end_s").astype(float) if hn else np.array([])
    h_edge = col(ho, "held_edge").astype(np.int64) if hn else np.array([], dtype=np.int64)
    h_cell = np.empty(hn, dtype=np.int64)
    for k in range(hn):
        aid = str(h_ids[k])
        h_cell[k] = _cell_of(g, fail, ho["q"].iat[k], ho["r"].iat[k], "holding", aid,
                             h_start[k])
        if aid not in ac:
            raise fail("holding", aid, int(h_cell[k]), h_start[k], "not in the aircraft table")
        if not h_end[k] >= h_start[k] - tol:
            raise fail("holding", aid, int(h_cell[k]), h_start[k], "ends before it starts")
        hrows.setdefault(aid, []).append(k)
    return Holds(h_start, h_end, h_edge, h_cell, hrows)


def match_decisions(a: Aircraft, drows: list[int], de: Decisions, g: HexGrid, fail: Fail,
                    tol: float) -> None:
    """Each crossing of ``a`` takes its 'enter' decision, then the hold-timeout
    decisions made while in the cell; its exit is the last one's edge. Fills the
    crossings' ``decisions`` and ``targets``; raises where the decisions do not chain."""
    ts, reason, ent, exi, mrec = de.ts, de.reason, de.ent, de.exi, de.mrec
    pos = 0
    prev_seq = -1
    ahead: list[int] = []  # a direct aircraft's planned exits still to fly
    for xi, x in enumerate(a.crossings):
        if a.direct and xi > 0:  # docs/model.md, Extensions: no decision, the plan goes on
            if not ahead:
                raise fail("decisions", a.id, x.cell, x.enter_s,
                           "direct aircraft entered a cell its plan does not reach")
            x.targets.append(ahead.pop(0))
            x.planned = True
            pos = _hold_timeouts(a, x, drows, pos, de, g, fail, tol)
            ahead = _plan_ahead(a, x, de, ahead, fail)
            if x.exit >= 0 and x.targets[-1] != x.exit:
                raise fail("decisions", a.id, x.cell, x.exit_s,
                           f"left through edge {x.exit}, its plan says edge {x.targets[-1]}")
            continue
        if pos >= len(drows):
            raise fail("decisions", a.id, x.cell, x.enter_s,
                       "no routing decision on entering the cell")
        k = drows[pos]
        if (reason[k] != "enter" or int(de.cell[k]) != x.cell
                or int(ent[k]) != x.entry or abs(ts[k] - x.enter_s) > tol):
            raise fail("decisions", a.id, x.cell, x.enter_s,
                       f"expected an 'enter' decision in this cell through edge "
                       f"{x.entry} at entry; found {reason[k]!r} in "
                       f"{g.coord(int(de.cell[k]))} edge {int(ent[k])} at {ts[k]:.3f} s")
        if de.excl[k]:
            raise fail("decisions", a.id, x.cell, ts[k],
                       "an 'enter' decision with excluded cells")
        if xi > 0 and int(mrec[k]) != prev_seq + 1:
            raise fail("pattern map", a.id, x.cell, ts[k],
                       f"decision saw {int(mrec[k])} records; its own previous "
                       f"traversal is record {prev_seq} (expected {prev_seq + 1})")
        x.decisions.append(k)
        x.targets.append(int(exi[k]))
        pos += 1
        pos = _hold_timeouts(a, x, drows, pos, de, g, fail, tol)
        if a.direct:
            ahead = _plan_ahead(a, x, de, [], fail)
        if x.exit >= 0 and x.targets[-1] != x.exit:
            raise fail("decisions", a.id, x.cell, x.exit_s,
                       f"left through edge {x.exit}, decided edge {x.targets[-1]}")
        if x.exit >= 0:
            prev_seq = x.seq
    if pos != len(drows):
        k = drows[pos]
        raise fail("decisions", a.id, int(de.cell[k]), ts[k],
                   f"decision ({reason[k]}) that no crossing of the aircraft accounts for")


def _hold_timeouts(a: Aircraft, x: Crossing, drows: list[int], pos: int, de: Decisions,
                   g: HexGrid, fail: Fail, tol: float) -> int:
    """The hold-timeout decisions of crossing ``x`` from ``drows[pos]`` on: they continue
    its chain of exits. Returns the position after them."""
    ts, reason, ent, exi, held = de.ts, de.reason, de.ent, de.exi, de.held
    while pos < len(drows) and reason[drows[pos]] == "hold_timeout":
        k = drows[pos]
        if (int(de.cell[k]) != x.cell or int(ent[k]) != x.entry
                or not (x.enter_s - tol <= ts[k] <= x.exit_s + tol)):
            break
        if math.isnan(held[k]) or int(held[k]) != x.targets[-1]:
            raise fail("decisions", a.id, x.cell, ts[k],
                       f"hold timeout at edge {held[k]!r}; the aircraft was "
                       f"flying to edge {x.targets[-1]}")
        x.decisions.append(k)
        x.targets.append(int(exi[k]))
        pos += 1
    return pos


def _plan_ahead(a: Aircraft, x: Crossing, de: Decisions, ahead: list[int],
                fail: Fail) -> list[int]:
    """A direct aircraft's exits still to fly after crossing ``x``: those of the plan of
    its last decision in ``x`` (the plan's first exit is the decision's), else
    ``ahead`` unchanged."""
    if not x.decisions:
        return ahead
    k = x.decisions[-1]
    if de.plans is None:
        raise fail("decisions", a.id, x.cell, de.ts[k],
                   "direct aircraft but the decisions table has no plan_exits")
    plan = list(de.plans[k])
    if not plan or plan[0] != int(de.exi[k]):
        raise fail("decisions", a.id, x.cell, de.ts[k],
                   f"plan_exits {plan} does not start with the exit taken {int(de.exi[k])}")
    return plan[1:]


def _assign_holds(order: list[Aircraft], h: Holds, tol: float) -> dict[int, Crossing | None]:
    """Each hold row of an entered aircraft to the crossing it lies within (None if
    none): the same cell, between its entry and exit."""
    where: dict[int, Crossing | None] = {}
    for a in order:
        if a.status == "waiting":
            continue
        for k in h.rows_by_ac.get(a.id, []):
            c, s0, s1 = int(h.cell[k]), h.start[k], h.end[k]
            x = next((x for x in a.crossings if x.cell == c and x.enter_s - tol <= s0
                      and s1 <= x.exit_s + tol), None)
            where[k] = x
            if x is not None:
                x.holds.append(k)
    return where


def _currently_holding(order: list[Aircraft], holds_col: np.ndarray) -> int:
    """The holds the aircraft table counts beyond the holds table's, of the aircraft
    still in the airspace: the holds going on at the end."""
    try:
        return sum(int(holds_col[a.row]) - sum(len(x.holds) for x in a.crossings)
                   for a in order if a.status not in ("waiting", "arrived"))
    except (TypeError, ValueError):  # not counts: the holding check says so
        return 0


def _kt_rows(kt: pd.DataFrame) -> dict[str, list[tuple[float, float, float]]]:
    by_ac: dict[str, list[tuple[float, float, float]]] = {}
    if len(kt):
        for aid, t, k, rho in zip(col(kt, "aircraft_id"), col(kt, "t_s").astype(float),
                                  col(kt, "k_t").astype(float), col(kt, "rho").astype(float),
                                  strict=True):
            by_ac.setdefault(str(aid), []).append((t, k, rho))
    return by_ac


def index_run(tables: dict[str, pd.DataFrame], sc: Scenario, grid: HexGrid,
              tol_s: float) -> RunIndex:
    """Index a run's tables (see the module docstring). A missing table or column
    raises; the other structural errors are kept in ``errors`` by part, for the
    checks reading that part to raise (:meth:`RunIndex.require`), so that the first
    broken invariant in the checks' order is the one reported."""
    g, fail, tol = grid, Fail(grid), float(tol_s)
    t = _tables(tables, fail)
    errors: dict[str, InvariantError] = {}

    def part(name: str, build: Any, default: Any) -> Any:
        try:
            return build()
        except InvariantError as e:
            errors[name] = e
            return default

    order = part("aircraft", lambda: _aircraft(t["aircraft"], g, fail), [])
    ac = {a.id: a for a in order}
    tv = part("traversals", lambda: _traversals(t["traversals"], g, fail, ac), None)
    if tv is None:
        tv = _traversals(t["traversals"].iloc[:0], g, fail, ac)
    _crossings(order, tv, g)
    occ = _occupancy(order)
    ntv = len(t["traversals"])
    de = part("decisions", lambda: _decisions(t["decisions"], g, fail, ac, ntv), None)
    if de is None:
        de = _decisions(t["decisions"].iloc[:0], g, fail, ac, ntv)
    match_errors: dict[str, InvariantError] = {}
    for a in order:
        if a.status != "waiting":
            try:
                match_decisions(a, de.rows_by_ac.get(a.id, []), de, g, fail, tol)
            except InvariantError as e:
                match_errors[a.id] = e
    h = part("holds", lambda: _holds(t["holds"], g, fail, ac, tol), None)
    if h is None:
        h = _holds(t["holds"].iloc[:0], g, fail, ac, tol)
    where = _assign_holds(order, h, tol)
    holding = _currently_holding(order, col(t["aircraft"], "holds")) if order else 0
    ts = t["timeseries"]
    t_last = float(ts["t_s"].iloc[-1]) if len(ts) else math.inf
    return RunIndex(sc, g, tol, sc.flight.step_s, sc.flight.speed_mph / 3600.0, fail, t, ac,
                    order, tv, occ, {c: [s for s, _e, _a in iv] for c, iv in occ.items()}, de,
                    h, match_errors, where, holding, t_last, _kt_rows(t["kt"]), errors)
