"""How faithfully BlueSky flies an exported run. Needs the bluesky extra.

    python benchmarks/bluesky_fidelity.py RUN_DIR [--origin-lonlat LON,LAT] [--dt 0.5]
                                          [--only waypoints|exact]

Exports RUN_DIR/bluesky/run.scn and exact.scn, flies both in BlueSky at time step
``--dt`` and prints, with the CPU seconds of each flight:

* waypoints: how much earlier than hexbridge each aircraft reached its exit midpoint
  after its last hold, split into hexbridge's own time over the straight legs beyond
  their length at its speed (whole-step crossings, bowed hold edges) and BlueSky's
  lead over those legs; BlueSky's arrival against its fly-by turns traced as its code
  flies them (tests/bluesky_lnav.py); the aircraft BlueSky deleted before they reached
  the exit; each turn's saving as BlueSky flew it (from the switches of its active
  waypoint), by the turn's angle, beside the arc tangent to both legs; the closest
  approach to each waypoint;
* exact: the position error against hexbridge's track at every BlueSky step, and the
  arrival differences.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import bluesky_harness as H  # noqa: E402
import bluesky_lnav as L  # noqa: E402

from hexbridge.export import flightpath  # noqa: E402
from hexbridge.export.bluesky import route_points, write_scenario  # noqa: E402
from hexbridge.export.trajectories import (  # noqa: E402
    DEFAULT_ALT_FT,
    _tv_by,
    aircraft_knots,
    load_run,
    parse_origin,
)

ALT_M = DEFAULT_ALT_FT * 0.3048


def _pct(x) -> str:
    x = np.asarray(x, float)
    if not len(x):
        return "none"
    p = np.percentile(x, [0, 10, 50, 90, 99, 100])
    return ("min {:.2f}  p10 {:.2f}  median {:.2f}  p90 {:.2f}  p99 {:.2f}  max {:.2f}"
            .format(*p) + f"  (n {len(x)})")


def _routes(rg):
    """Per entered aircraft: (row, lat, lon, holds) of its waypoint route."""
    tv_by, h_by = _tv_by(rg)
    tv0, h0 = rg.tables["traversals"].iloc[:0], rg.tables["holds"].iloc[:0]
    for a in rg.tables["aircraft"].to_dict("records"):
        if not math.isfinite(a["entry_s"]):
            continue
        pts, holds = route_points(rg.grid, a, tv_by.get(a["aircraft_id"], tv0),
                                  h_by.get(a["aircraft_id"], h0))
        xy = np.asarray(pts)
        lon, lat = rg.frame.lonlat(xy[:, 0], xy[:, 1])
        yield a, np.asarray(lat), np.asarray(lon), holds


def turn_savings(f, cs: str, lat, lon, t0: float, t_arr: float) -> np.ndarray:
    """Per point of the route (lat, lon) given at ``t0``, the flight BlueSky saved
    against the straight legs from its switch away from the point before to its switch
    away from this one (m; the last: to the arrival at ``t_arr``); the first is 0."""
    t, blat, blon = f.track(cs)
    iwp = np.asarray(f.iwp[cs])
    sel = (t > t0 + 1e-6) & (t <= t_arr + 1e-6)  # the sample at t0 is before the MOVE
    t, blat, blon, iwp = t[sel], blat[sel], blon[sel], iwp[sel]
    legs = H.metres(lat[:-1], lon[:-1], lat[1:], lon[1:])
    togo = np.concatenate([np.cumsum(legs[::-1])[::-1], [0.0]])
    plat, plon = np.concatenate([[lat[0]], blat]), np.concatenate([[lon[0]], blon])
    flown = np.concatenate([[0.0], np.cumsum(H.metres(plat[:-1], plon[:-1], plat[1:],
                                                      plon[1:]))])
    saved = [0.0]
    for n in np.flatnonzero(np.diff(iwp) > 0):  # decided at sample n, plat[n + 1]
        j = int(iwp[n]) + 1  # the point it switched away from (BlueSky's 0: point 1)
        d = float(H.metres(plat[n + 1], plon[n + 1], lat[j], lon[j]))
        saved += [np.nan] * (j - len(saved))
        saved.append(togo[0] - (d + togo[j]) - flown[n + 1])
    d_end = float(H.metres(plat[-1], plon[-1], lat[-1], lon[-1]))
    saved += [np.nan] * (len(lat) - 1 - len(saved))
    saved.append(togo[0] - d_end - flown[-1])
    return np.diff(np.asarray(saved[:len(lat)]))


def waypoint_figures(rg, f, dt: float) -> dict[str, list]:
    """The waypoint flight against hexbridge and against the traced turns."""
    out: dict[str, list] = {k: [] for k in (
        "early", "hx", "lead", "speedup", "vs_traced", "cut_off", "untraced", "miss",
        "miss_vs_traced", "turn_deg", "turn_saved", "turn_cut")}
    for a, lat, lon, holds in _routes(rg):
        cs = a["aircraft_id"].upper()
        v = a["speed_mph"] * 1609.344 / 3600.0
        exit_s = a["exit_s"] if math.isfinite(a["exit_s"]) else rg.end_s
        c = H.compare(f, cs, lat, lon, holds, a["entry_s"], exit_s, v, ALT_M, dt)
        out["miss"] += list(c.miss_bs)
        ok = np.isfinite(c.miss_traced)
        out["miss_vs_traced"] += list((c.miss_bs - c.miss_traced)[ok])
        out["untraced"] += [cs] * len(c.untraced)
        if not math.isfinite(a["exit_s"]):
            continue
        if c.cut_off:
            out["cut_off"].append(cs)
            continue
        k0 = holds[-1][2] if holds else 0
        t0 = holds[-1][1] if holds else a["entry_s"]
        legs = H.metres(lat[k0:-1], lon[k0:-1], lat[k0 + 1:], lon[k0 + 1:]).sum()
        out["early"].append(a["exit_s"] - c.t_arr)
        out["hx"].append(a["exit_s"] - t0 - legs / v)
        out["lead"].append(legs / v - (c.t_arr - t0))
        t, tas = f.track(cs)[0], np.asarray(f.tas[cs])
        s = (t > t0) & (t <= c.t_arr)
        out["speedup"].append(float(np.sum(tas[s] - v) * dt / v))
        if not c.traced.degenerate:
            out["vs_traced"].append(c.t_arr - c.t_traced)
        if len(lat) - k0 >= 3:
            dpsi = H.turns(lat[k0:], lon[k0:])[0]
            sv = turn_savings(f, cs, lat[k0:], lon[k0:], t0, c.t_arr)[1:]
            out["turn_deg"] += list(np.degrees(dpsi))
            out["turn_saved"] += list(sv)
            out["turn_cut"] += [L.isolated_cut_m(min(d, math.radians(179.0)), v)
                                for d in dpsi]
    return out


def print_waypoints(w: dict[str, list], v_ms: float) -> None:
    print(f"  earlier than hexbridge (s):  {_pct(w['early'])}; mean {np.mean(w['early']):.2f}")
    print(f"    = hexbridge's own (s):     {_pct(w['hx'])}")
    print(f"    + BlueSky's lead (s):      {_pct(w['lead'])}")
    print(f"      of it first-turn speed-up (s): {_pct(w['speedup'])}")
    print(f"  BlueSky - traced arrival (s): {_pct(w['vs_traced'])}")
    print(f"  deleted before the exit: {len(w['cut_off'])} {w['cut_off']}; untraced parts "
          f"(U-turn back): {len(w['untraced'])}")
    print(f"  waypoint miss (m):           {_pct(w['miss'])}")
    print(f"  miss, BlueSky - traced (m):  {_pct(w['miss_vs_traced'])}")
    deg, sv = np.asarray(w["turn_deg"]), np.asarray(w["turn_saved"])
    cut = np.asarray(w["turn_cut"])
    for a in (0, 30, 60, 90, 120, 180):
        s = (np.abs(deg - a) < 5) & np.isfinite(sv)
        if s.any():
            print(f"  turn {a:3d} deg: saved (s) {_pct(sv[s] / v_ms)}; tangent arc "
                  f"{np.median(cut[s]) / v_ms:.2f} s")


def exact_errors(rg, f) -> np.ndarray:
    errs = []
    for aid, (kt, kp) in aircraft_knots(rg).items():
        t, lat, lon = f.track(aid.upper())
        sel = (t >= kt[0]) & (t <= kt[-1])
        xy = flightpath.positions(kt, kp, t[sel])
        hlon, hlat = rg.frame.lonlat(xy[:, 0], xy[:, 1])
        errs.append(H.metres(lat[sel], lon[sel], hlat, hlon))
    return np.concatenate(errs)


def exact_arrivals(rg, f) -> np.ndarray:
    """Per arrived aircraft, how much earlier than hexbridge the exact replay came
    nearest its exit midpoint (s)."""
    early = []
    for a, lat, lon, holds in _routes(rg):
        if not math.isfinite(a["exit_s"]):
            continue
        t, blat, blon = f.track(a["aircraft_id"].upper())
        after = holds[-1][1] if holds else a["entry_s"]
        early.append(a["exit_s"] - H.closest_pass(t, blat, blon, lat[-1], lon[-1],
                                                  after=after)[1])
    return np.asarray(early)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--origin-lonlat", default=None)
    ap.add_argument("--dt", type=float, default=0.5)
    ap.add_argument("--only", choices=("waypoints", "exact"), default=None,
                    help="fly one of the two files (the exact file has a MOVE per aircraft "
                         "and sample: 603,202 lines for the region run)")
    a = ap.parse_args()
    rg = load_run(Path(a.run_dir), parse_origin(a.origin_lonlat) if a.origin_lonlat else None)
    wp = write_scenario(rg)
    ex = write_scenario(rg, rg.run_dir / "bluesky" / "exact.scn", exact=True)
    bs = H.start(Path(tempfile.mkdtemp(prefix="bluesky-work-")))
    if a.only != "exact":
        c0 = time.process_time()
        f = H.fly(bs, wp, dt=a.dt)
        c1 = time.process_time()
        v = float(rg.tables["aircraft"]["speed_mph"].median()) * 1609.344 / 3600.0
        w = waypoint_figures(rg, f, a.dt)
        print(f"waypoints: {len(w['early'])} arrivals, BlueSky {c1 - c0:.1f} s CPU, "
              f"left {f.left}")
        print_waypoints(w, v)
    if a.only == "waypoints":
        return
    c0 = time.process_time()
    g = H.fly(bs, ex, dt=a.dt)
    c1 = time.process_time()
    err = exact_errors(rg, g)
    print(f"exact: BlueSky {c1 - c0:.1f} s CPU, left {g.left}; position error (m): {_pct(err)}")
    print(f"  earlier than hexbridge (s): {_pct(exact_arrivals(rg, g))}")


if __name__ == "__main__":
    main()
