"""An exported demo run flown in BlueSky itself (``pip install "hexbridge[bluesky]"``;
``python -m pytest -m bluesky tests/test_bluesky.py``): every aircraft is created,
passes each of its waypoints within the distance a fly-by turn cuts, reaches its exit
within a time step of when BlueSky's own fly-by turns, traced turn by turn
(tests/bluesky_lnav.py), bring it there, and is deleted; the ``--exact`` replay is
within 100 m of hexbridge's positions at every BlueSky step."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyproj")
pytest.importorskip("bluesky")

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bluesky_harness as H  # noqa: E402

from hexbridge.export import flightpath  # noqa: E402
from hexbridge.export.bluesky import route_points, write_scenario  # noqa: E402
from hexbridge.export.trajectories import (  # noqa: E402
    DEFAULT_ALT_FT,
    _tv_by,
    aircraft_knots,
    load_run,
)
from hexbridge.model.config import load_scenario  # noqa: E402
from hexbridge.sim.run import run_scenario  # noqa: E402

pytestmark = pytest.mark.bluesky
REPO = Path(__file__).resolve().parents[1]
DT = 0.5  # BlueSky's time step in these flights (s)
ALT_M = DEFAULT_ALT_FT * 0.3048  # the export's altitude


@pytest.fixture(scope="module")
def flown(tmp_path_factory, hexbridge_cache):
    """The demo run over Frankfurt, exported both ways and flown in BlueSky."""
    base = tmp_path_factory.mktemp("bluesky")
    sc = load_scenario(REPO / "scenarios" / "demo.toml",
                       {"grid.origin_lonlat": [8.570556, 50.033333]})
    run_scenario(sc, base / "run")
    rg = load_run(base / "run")
    wp = write_scenario(rg)
    ex = write_scenario(rg, rg.run_dir / "bluesky" / "exact.scn", exact=True)
    bs = H.start(base / "bluesky-work")
    return rg, H.fly(bs, wp, dt=DT), H.fly(bs, ex, dt=DT)


def _entered(rg):
    ac = rg.tables["aircraft"]
    return ac[np.isfinite(ac["entry_s"])].to_dict("records")


def test_every_aircraft_is_created_and_deleted(flown):
    rg, wp, ex = flown
    for f in (wp, ex):
        assert f.left == []
        for a in _entered(rg):
            t = f.track(a["aircraft_id"].upper())[0]
            assert abs(t[0] - a["entry_s"]) <= DT + 1e-6
            t_out = a["exit_s"] if math.isfinite(a["exit_s"]) else rg.end_s
            assert abs(t[-1] - t_out) <= DT + 1e-6


def _route(rg, a):
    tv_by, h_by = _tv_by(rg)
    pts, holds = route_points(rg.grid, a, tv_by.get(a["aircraft_id"], rg.tables[
        "traversals"].iloc[:0]), h_by.get(a["aircraft_id"], rg.tables["holds"].iloc[:0]))
    lon, lat = rg.frame.lonlat(np.asarray(pts)[:, 0], np.asarray(pts)[:, 1])
    return np.asarray(lat), np.asarray(lon), holds


def test_waypoints_and_arrivals_are_those_of_the_fly_by_turns(flown):
    """BlueSky's fly-by turns cut corners (25 deg of bank, anticipation from the
    bearing at the last switch, the first turn after each route at a higher speed:
    tests/bluesky_lnav.py). Traced as its code flies them, part by part between holds,
    they say how close it passes each waypoint and when it reaches the exit: BlueSky
    is within a step of flight and a time step of that, and reaches the exit before
    hexbridge by the flight its turns saved (later by hexbridge's whole-step crossings
    and hold edges). A part that turns on a waypoint the aircraft stands on cannot be
    traced (``Traced.degenerate``): that is only a U-turn back to where the part
    started, and it is skipped."""
    rg, wp, _ex = flown
    early = []
    for a in _entered(rg):
        cs = a["aircraft_id"].upper()
        v = a["speed_mph"] * 1609.344 / 3600.0
        rlat, rlon, holds = _route(rg, a)
        exit_s = a["exit_s"] if math.isfinite(a["exit_s"]) else rg.end_s
        c = H.compare(wp, cs, rlat, rlon, holds, a["entry_s"], exit_s, v, ALT_M, DT)
        traced = np.isfinite(c.miss_traced)
        worst = np.abs(c.miss_bs - c.miss_traced)[traced]
        assert (worst <= v * DT).all(), (cs, c.miss_bs, c.miss_traced)
        for k0 in c.untraced:  # only where the route comes back to the part's start
            back = H.metres(rlat[k0 + 1:], rlon[k0 + 1:], rlat[k0], rlon[k0])
            assert (back < 1.0).any(), (cs, k0)
        if not math.isfinite(a["exit_s"]) or c.traced.degenerate:
            continue
        if c.cut_off:  # its turns take it past its exit time: deleted on the way
            assert c.t_arr >= wp.track(cs)[0][-1] - DT, (cs, c.t_arr)
            continue
        assert abs(c.t_arr - c.t_traced) <= DT, (cs, c.t_arr, c.t_traced)
        early.append(a["exit_s"] - c.t_arr)
    assert early and max(early) > 0  # some turns were cut


def test_exact_replay_is_within_100_m(flown):
    rg, _wp, ex = flown
    worst = 0.0
    for aid, (kt, kp) in aircraft_knots(rg).items():
        t, lat, lon = ex.track(aid.upper())
        sel = (t >= kt[0]) & (t <= kt[-1])
        xy = flightpath.positions(kt, kp, t[sel])
        hlon, hlat = rg.frame.lonlat(xy[:, 0], xy[:, 1])
        worst = max(worst, float(H.metres(lat[sel], lon[sel], hlat, hlon).max()))
    assert worst < 100.0
