"""A run as a BlueSky scenario (``RUN_DIR/bluesky/run.scn``): every aircraft that
entered is created at its entry, flies the cell-edge midpoints it crossed, and is
deleted when it leaves the airspace (or at the run end).

Lines are ``HH:MM:SS.hh>COMMAND`` (BlueSky's scenario format), in time order; within a
time stamp BlueSky keeps the file's order. The file starts with ``CASMACHTHR 0`` so
that no speed is read as a Mach number. Per aircraft (callsign :func:`~hexbridge.
export.trajectories.callsign`, type from its fleet class, default A320):

* ``CRE acid,type,lat,lon,hdg,alt,cas`` at ``entry_s``, at its origin-edge midpoint,
  heading for the first waypoint, at the export's altitude and the CAS of its speed
  there (:mod:`hexbridge.export.atmosphere`);
* waypoints (the default): ``ADDWPT acid,lat,lon,alt,cas`` at every cell-edge midpoint
  it flew through, in order (with the edge it held at before a hold timeout and the
  turning point of a U-turn), then ``LNAV acid,ON`` and ``VNAV acid,ON``. A hold has no BlueSky
  command: at its start a ``MOVE`` puts the aircraft on the held midpoint, after which
  BlueSky flies on along the route for the hold's duration; at its end a ``MOVE``
  puts it back on the held midpoint, heading for the next waypoint, and the rest of
  the route is given again (``DELRTE``, ``ADDWPT``..., ``LNAV ON``, ``VNAV ON``);
* ``exact``: a ``MOVE acid,lat,lon,alt,hdg,cas`` at every sample of its track (the
  track rebuilt from the tables every ``sample_s``) and at every turn, hold start and
  hold end (speed 0 while holding): a position-exact replay, without a route;
* ``DEL acid`` at ``exit_s`` (or at the run end for an aircraft still in the airspace).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ReportError
from ..model.geometry import HexGrid
from ..outputs import atomic_path
from . import flightpath
from .atmosphere import cas_kt_of_mph
from .trajectories import DEFAULT_ALT_FT, RunGeo, _tv_by, bearing_deg, callsign

DEFAULT_TYPE = "A320"
SCN_NAME = "run.scn"


def stamp(t: float) -> str:
    """``HH:MM:SS.hh`` of ``t`` seconds (hours may exceed 23)."""
    cs = int(round(t * 100.0))
    h, rest = divmod(cs, 360000)
    m, rest = divmod(rest, 6000)
    return f"{h:02d}:{m:02d}:{rest // 100:02d}.{rest % 100:02d}"


def route_points(grid: HexGrid, a: dict[str, Any], tv: pd.DataFrame, holds: pd.DataFrame
                 ) -> tuple[list[np.ndarray], list[tuple[float, float, int]]]:
    """The waypoints of aircraft ``a`` (miles; the first is its origin midpoint) and its
    holds as (start_s, end_s, index of the held waypoint)."""
    c0 = grid.index[(int(a["origin_q"]), int(a["origin_r"]))]
    pts = [grid.midpoints[c0, int(a["origin_edge"])]]
    hold_at: list[tuple[float, float, int]] = []
    hl = sorted(holds.itertuples(index=False), key=lambda h: h.start_s)
    used = 0
    for x in tv.itertuples(index=False):
        c = grid.index[(int(x.q), int(x.r))]
        cur, moved = int(x.entry_edge), False
        j = int(x.exit_edge)
        while (used < len(hl) and hl[used].start_s <= x.exit_s + flightpath.EPS_S
               and grid.index[(int(hl[used].q), int(hl[used].r))] == c):
            h = hl[used]
            used += 1
            e = int(h.held_edge)
            if e == cur and not moved:  # held at the edge it came in by: a U-turn
                pts.append(flightpath.uturn_point(grid, c, e))
            if e != cur or not moved:
                pts.append(grid.midpoints[c, e])
            hold_at.append((float(h.start_s), float(h.end_s), len(pts) - 1))
            cur, moved = e, True
        if j == cur and not moved:
            pts.append(flightpath.uturn_point(grid, c, j))
        if j != cur or not moved:
            pts.append(grid.midpoints[c, j])
    return pts, hold_at


class _Writer:
    """Collects (time, order, line) and writes them sorted by time."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, int, str]] = []

    def add(self, t: float, line: str) -> None:
        self.rows.append((round(t, 2), len(self.rows), line))

    def text(self, header: list[str]) -> str:
        body = [f"{stamp(t)}>{line}" for t, _k, line in sorted(self.rows)]
        return "\n".join(header + body) + "\n"


def _ll(rg: RunGeo, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lon, lat = rg.frame.lonlat(pts[:, 0], pts[:, 1])
    return np.asarray(lat), np.asarray(lon)


def _route_lines(w: _Writer, t: float, cs: str, lat: np.ndarray, lon: np.ndarray,
                 alt: float, cas: float) -> None:
    for la, lo in zip(lat, lon, strict=True):
        w.add(t, f"ADDWPT {cs},{la:.7f},{lo:.7f},{alt:.0f},{cas:.2f}")
    w.add(t, f"LNAV {cs},ON")
    w.add(t, f"VNAV {cs},ON")


def _waypoint_aircraft(w: _Writer, rg: RunGeo, a: dict[str, Any], cs: str, actype: str,
                       tv: pd.DataFrame, holds: pd.DataFrame, alt: float, cas: float) -> None:
    pts, hold_at = route_points(rg.grid, a, tv, holds)
    lat, lon = _ll(rg, np.asarray(pts))
    hdg = bearing_deg(lon[:-1], lat[:-1], lon[1:], lat[1:]) if len(pts) > 1 else np.zeros(1)
    t0 = float(a["entry_s"])
    w.add(t0, f"CRE {cs},{actype},{lat[0]:.7f},{lon[0]:.7f},{hdg[0]:.2f},{alt:.0f},{cas:.2f}")
    if len(pts) > 1:
        _route_lines(w, t0, cs, lat[1:], lon[1:], alt, cas)
    for start, end, k in hold_at:
        h_in = hdg[k - 1] if k >= 1 else hdg[0]
        w.add(start, f"MOVE {cs},{lat[k]:.7f},{lon[k]:.7f},{alt:.0f},{h_in:.2f},{cas:.2f}")
        if k + 1 < len(pts):
            w.add(end, f"MOVE {cs},{lat[k]:.7f},{lon[k]:.7f},{alt:.0f},{hdg[k]:.2f},"
                       f"{cas:.2f}")
            w.add(end, f"DELRTE {cs}")
            _route_lines(w, end, cs, lat[k + 1:], lon[k + 1:], alt, cas)


def _exact_times(samples: np.ndarray, kt: np.ndarray) -> np.ndarray:
    """The MOVE times of one aircraft, unrounded: every sample and every knot, one per
    time to the file's 0.01 s, a knot where a sample rounds to the same time."""
    raw = np.concatenate([kt, samples])  # knots first: np.unique keeps the first
    _, first = np.unique(np.round(raw, 2), return_index=True)
    return raw[first]  # in the order of the rounded times, so in time order


def _exact_aircraft(w: _Writer, rg: RunGeo, a: dict[str, Any], cs: str, actype: str,
                    knots: tuple[np.ndarray, np.ndarray], sample_s: float, alt: float,
                    cas: float) -> None:
    kt, kp = knots
    # every sample and every knot (a turn, a hold's start and end): straight flight in
    # between, so BlueSky flies the same line. The file's times have 2 decimals; the
    # position, track and speed are those of the exact time (a knot's of the leg that
    # starts there), so a knot's time rounded to just before it does not give the MOVE
    # the old leg's track (BlueSky would fly on along it until the next MOVE).
    t = _exact_times(flightpath.sample_times(float(kt[0]), float(kt[-1]), sample_s), kt)
    xy = flightpath.positions(kt, kp, t)
    v = flightpath.velocities(kt, kp, t)
    from .trajectories import true_track

    trk = pd.Series(np.where(np.linalg.norm(v, axis=1) > 0, true_track(rg.frame, xy, v),
                             np.nan)).ffill().bfill().fillna(0.0).to_numpy()
    moving = np.linalg.norm(v, axis=1) > 0
    lat, lon = _ll(rg, xy)
    w.add(t[0], f"CRE {cs},{actype},{lat[0]:.7f},{lon[0]:.7f},{trk[0]:.2f},{alt:.0f},"
                f"{cas:.2f}")
    for k in range(1, len(t)):
        spd = cas if moving[k] else 0.0
        w.add(t[k], f"MOVE {cs},{lat[k]:.7f},{lon[k]:.7f},{alt:.0f},{trk[k]:.2f},{spd:.2f}")


def aircraft_types(rg: RunGeo, types: dict[str, str] | None) -> dict[str, str]:
    """The BlueSky type of every fleet class of the run (``types`` by class name,
    default A320); ReportError naming a class the run does not have."""
    classes = sorted({str(c) for c in rg.tables["aircraft"]["class"].dropna().unique()})
    out = {c: DEFAULT_TYPE for c in classes}
    for name, actype in (types or {}).items():
        if name not in out:
            raise ReportError(f"--aircraft-type {name}={actype}: the run has no fleet class "
                              f"{name!r} (it has {', '.join(classes) or 'none'})")
        if not actype or not actype.replace("-", "").isalnum():
            raise ReportError(f"--aircraft-type {name}={actype}: a type is letters and "
                              f"digits, such as A320 or B738")
        out[name] = actype.upper()
    return out


def scenario_text(rg: RunGeo, *, alt_ft: float = DEFAULT_ALT_FT,
                  types: dict[str, str] | None = None, exact: bool = False,
                  sample_s: float | None = None) -> str:
    """The BlueSky scenario of the run (module docstring)."""
    if not (math.isfinite(alt_ft) and 0.0 <= alt_ft <= 36089.0):
        raise ReportError(f"--altitude-ft: must be within 0..36089 ft (the troposphere), "
                          f"got {alt_ft:g}")
    step = sample_s if sample_s is not None else rg.scenario.flight.step_s
    if not (math.isfinite(step) and step > 0):
        raise ReportError(f"--sample-s: must be a positive number of seconds, got {step}")
    by_class = aircraft_types(rg, types)
    tv_by, h_by = _tv_by(rg)
    tv0, h0 = rg.tables["traversals"].iloc[:0], rg.tables["holds"].iloc[:0]
    knots = None
    if exact:
        from .trajectories import aircraft_knots

        knots = aircraft_knots(rg)
    w = _Writer()
    for a in rg.tables["aircraft"].to_dict("records"):
        if not math.isfinite(float(a["entry_s"])):
            continue
        aid = a["aircraft_id"]
        cs = callsign(aid)
        cas = cas_kt_of_mph(float(a["speed_mph"]), alt_ft)
        actype = by_class.get(str(a.get("class")), DEFAULT_TYPE)
        if knots is not None:
            _exact_aircraft(w, rg, a, cs, actype, knots[aid], step, alt_ft, cas)
        else:
            _waypoint_aircraft(w, rg, a, cs, actype, tv_by.get(aid, tv0), h_by.get(aid, h0),
                               alt_ft, cas)
        t_out = float(a["exit_s"])
        w.add(t_out if math.isfinite(t_out) else rg.end_s, f"DEL {cs}")
    sc = rg.scenario
    lon, lat = rg.frame.origin
    header = [f"# hexbridge run {sc.name}, seed {sc.seed}: BlueSky scenario "
              f"({'exact: MOVE every ' + format(step, 'g') + ' s' if exact else 'waypoints'})",
              f"# grid centre {lon:.6f},{lat:.6f}; altitude {alt_ft:g} ft; speeds as CAS (kt)",
              "00:00:00.00>CASMACHTHR 0"]
    return w.text(header)


def write_scenario(rg: RunGeo, out: Path | None = None, **kw: Any) -> Path:
    """:func:`scenario_text` into ``out`` (default ``RUN_DIR/bluesky/run.scn``)."""
    path = Path(out) if out is not None else rg.run_dir / "bluesky" / SCN_NAME
    text = scenario_text(rg, **kw)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise ReportError(f"{path}: cannot write ({exc.strerror})") from None
    return path
