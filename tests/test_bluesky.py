"""An exported demo run flown in BlueSky itself (``pip install "hexbridge[bluesky]"``;
``python -m pytest -m bluesky tests/test_bluesky.py``): every aircraft is created,
passes each of its waypoints within the distance a fly-by turn cuts, arrives no later
than hexbridge and no earlier than the turns it cut allow, and is deleted; the
``--exact`` replay is within 100 m of hexbridge's positions at every BlueSky step."""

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

from hexbridge.model.config import load_scenario  # noqa: E402
from hexbridge.report import flightpath  # noqa: E402
from hexbridge.report.bluesky import route_points, write_scenario  # noqa: E402
from hexbridge.report.trajectories import _tv_by, aircraft_knots, load_run  # noqa: E402
from hexbridge.sim.run import run_scenario  # noqa: E402

pytestmark = pytest.mark.bluesky
REPO = Path(__file__).resolve().parents[1]
DT = 0.5  # BlueSky's time step in these flights (s)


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


def test_waypoints_are_passed_and_arrivals_match_the_fly_by_bound(flown):
    """BlueSky's fly-by turns cut corners at 25 deg of bank: it may pass a waypoint
    at R (1/cos(dpsi/2) - 1) and arrive earlier by what the turns after the last hold
    cut (:func:`bluesky_harness.flyby_lead_s`); never later than a step or two."""
    rg, wp, _ex = flown
    leads = []
    for a in _entered(rg):
        cs = a["aircraft_id"].upper()
        t, lat, lon = wp.track(cs)
        v = a["speed_mph"] * 1609.344 / 3600.0
        rlat, rlon, holds = _route(rg, a)
        tol = H.miss_tolerance_m(rlat, rlon, v, DT)
        for k in range(1, len(rlat)):
            d, _t = H.closest_pass(t, lat, lon, rlat[k], rlon[k])
            assert d <= tol[k - 1], (cs, k, d, tol[k - 1])
        if not math.isfinite(a["exit_s"]):
            continue
        k0 = holds[-1][2] if holds else 0
        after = holds[-1][1] if holds else a["entry_s"]
        _d, t_arr = H.closest_pass(t, lat, lon, rlat[-1], rlon[-1], after=after)
        bound = H.flyby_lead_s(rlat[k0:], rlon[k0:], v)
        early = a["exit_s"] - t_arr
        assert -2 * DT <= early <= bound + 2 * DT, (cs, early, bound)
        leads.append(early)
    assert leads and max(leads) > 0  # some turns were cut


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
