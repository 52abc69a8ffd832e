"""How faithfully BlueSky flies an exported run: arrival-time differences with
waypoints (fly-by turns cut corners), against the bound the turns give, and the
position error of the ``--exact`` replay. Needs the bluesky extra.

    python benchmarks/bluesky_fidelity.py RUN_DIR [--origin-lonlat LON,LAT] [--dt 0.5]

Exports RUN_DIR/bluesky/run.scn and exact.scn, flies both in BlueSky at time step
``--dt`` and prints the distributions, with the CPU seconds of each flight.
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

from hexbridge.report import flightpath  # noqa: E402
from hexbridge.report.bluesky import route_points, write_scenario  # noqa: E402
from hexbridge.report.trajectories import (  # noqa: E402
    _tv_by,
    aircraft_knots,
    load_run,
    parse_origin,
)


def _pct(x: np.ndarray) -> str:
    p = np.percentile(x, [0, 10, 50, 90, 99, 100])
    return ("min {:.2f}  p10 {:.2f}  median {:.2f}  p90 {:.2f}  p99 {:.2f}  max {:.2f}"
            .format(*p))


def arrivals(rg, f) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per arrived aircraft: how much earlier BlueSky reached the exit midpoint (s),
    the fly-by bound, and its closest approach to each waypoint (m)."""
    tv_by, h_by = _tv_by(rg)
    tv0, h0 = rg.tables["traversals"].iloc[:0], rg.tables["holds"].iloc[:0]
    early, bound, miss = [], [], []
    for a in rg.tables["aircraft"].to_dict("records"):
        if not math.isfinite(a["exit_s"]):
            continue
        pts, holds = route_points(rg.grid, a, tv_by.get(a["aircraft_id"], tv0),
                                  h_by.get(a["aircraft_id"], h0))
        xy = np.asarray(pts)
        lon, lat = rg.frame.lonlat(xy[:, 0], xy[:, 1])
        t, blat, blon = f.track(a["aircraft_id"].upper())
        for k in range(1, len(lat)):
            miss.append(H.closest_pass(t, blat, blon, lat[k], lon[k])[0])
        k0 = holds[-1][2] if holds else 0
        after = holds[-1][1] if holds else a["entry_s"]
        _d, t_arr = H.closest_pass(t, blat, blon, lat[-1], lon[-1], after=after)
        v = a["speed_mph"] * 1609.344 / 3600.0
        early.append(a["exit_s"] - t_arr)
        bound.append(H.flyby_lead_s(np.asarray(lat[k0:]), np.asarray(lon[k0:]), v))
    return np.asarray(early), np.asarray(bound), np.asarray(miss)


def exact_errors(rg, f) -> np.ndarray:
    errs = []
    for aid, (kt, kp) in aircraft_knots(rg).items():
        t, lat, lon = f.track(aid.upper())
        sel = (t >= kt[0]) & (t <= kt[-1])
        xy = flightpath.positions(kt, kp, t[sel])
        hlon, hlat = rg.frame.lonlat(xy[:, 0], xy[:, 1])
        errs.append(H.metres(lat[sel], lon[sel], hlat, hlon))
    return np.concatenate(errs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--origin-lonlat", default=None)
    ap.add_argument("--dt", type=float, default=0.5)
    a = ap.parse_args()
    rg = load_run(Path(a.run_dir), parse_origin(a.origin_lonlat) if a.origin_lonlat else None)
    wp = write_scenario(rg)
    ex = write_scenario(rg, rg.run_dir / "bluesky" / "exact.scn", exact=True)
    bs = H.start(Path(tempfile.mkdtemp(prefix="bluesky-work-")))
    c0 = time.process_time()
    f = H.fly(bs, wp, dt=a.dt)
    c1 = time.process_time()
    early, bound, miss = arrivals(rg, f)
    print(f"waypoints: {len(early)} arrivals, BlueSky {c1 - c0:.1f} s CPU, left {f.left}")
    print(f"  earlier than hexbridge (s): {_pct(early)}; mean {early.mean():.2f}")
    print(f"  fly-by bound (s):           {_pct(bound)}")
    print(f"  within the bound + 2 steps: {np.mean(early <= bound + 2 * a.dt):.3f}")
    print(f"  waypoint miss (m):          {_pct(miss)}")
    c0 = time.process_time()
    g = H.fly(bs, ex, dt=a.dt)
    c1 = time.process_time()
    err = exact_errors(rg, g)
    early_x = arrivals(rg, g)[0]
    print(f"exact: BlueSky {c1 - c0:.1f} s CPU, left {g.left}; position error (m): {_pct(err)}")
    print(f"  earlier than hexbridge (s): {_pct(early_x)}")


if __name__ == "__main__":
    main()
