"""``hexbridge export --trajectories`` and ``--bluesky`` without BlueSky: the standard
atmosphere's CAS, the callsigns, SUMO's fcd positions against the ones rebuilt from the
tables (real SUMO runs), the columns ``traffic.core.Traffic`` reads (its published
contract: the traffic library itself cannot share this environment, see
tests/test_traffic_library.py) and the BlueSky scenario's lines. Needs the ``geo``
extra (pyproj)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("pyproj")

from hexbridge.cli import main  # noqa: E402
from hexbridge.errors import ReportError  # noqa: E402
from hexbridge.export import atmosphere  # noqa: E402
from hexbridge.export.bluesky import scenario_text, stamp  # noqa: E402
from hexbridge.export.trajectories import (  # noqa: E402
    callsign,
    icao24,
    load_run,
    trajectories,
)
from hexbridge.model.config import load_scenario  # noqa: E402
from hexbridge.sim.run import run_scenario  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FRANKFURT = (8.570556, 50.033333)


def _geod_m(lat1, lon1, lat2, lon2) -> np.ndarray:
    import pyproj

    _a, _b, d = pyproj.Geod(ellps="WGS84").inv(lon1, lat1, lon2, lat2)
    return np.asarray(d)


def test_250_mph_is_208_1_kt_cas_at_3000_ft():
    assert 250 * atmosphere.MPH_KT == pytest.approx(217.2, abs=0.05)
    assert atmosphere.cas_kt_of_mph(250, 3000) == pytest.approx(208.1, abs=0.05)
    # at sea level CAS is TAS; the ISA pressure at 3,000 ft is 908.1 hPa
    assert atmosphere.cas_kt_of_mph(250, 0) == pytest.approx(250 * atmosphere.MPH_KT)
    assert atmosphere.isa(3000 * atmosphere.FT_M)[1] == pytest.approx(90812, rel=2e-4)
    with pytest.raises(ValueError, match="altitude"):
        atmosphere.isa(12000.0)


def test_callsigns_are_bluesky_ids():
    assert callsign("a00012") == "A00012"
    assert icao24("a00012") == "00000c"
    with pytest.raises(ReportError, match="callsign"):
        callsign("a 1")
    with pytest.raises(ReportError, match="callsign"):
        callsign("a0000000")


def test_time_stamps():
    assert stamp(0) == "00:00:00.00"
    assert stamp(3725.456) == "01:02:05.46"
    assert stamp(40000.0) == "11:06:40.00"


@pytest.fixture(scope="module", params=["geo", "plain"])
def fcd_run(request, tmp_path_factory, hexbridge_cache):
    """A demo run (20 aircraft, holds) with SUMO's fcd output: geo-referenced (fcd in
    longitude/latitude) or not (fcd in network metres, placed by the origin)."""
    out = tmp_path_factory.mktemp("traj") / request.param
    keys = {"output.fcd": True, "traffic.batch_sizes": [10, 10],
            "traffic.batch_times_s": [0, 300]}
    if request.param == "geo":
        keys["grid.origin_lonlat"] = list(FRANKFURT)
    run_scenario(load_scenario(REPO / "scenarios" / "demo.toml", keys), out)
    return load_run(out, None if request.param == "geo" else FRANKFURT)


def test_fcd_and_rebuilt_positions_agree(fcd_run):
    """SUMO moves in whole steps while the tables hold continuous times: a rebuilt
    position lies within half a step of flight of SUMO's, in the same cell, holding
    at the same samples."""
    rg = fcd_run
    fcd = trajectories(rg, source="fcd")
    reb = trajectories(rg, source="tables", sample_s=rg.scenario.flight.step_s)
    m = fcd.merge(reb, on=["aircraft_id", "timestamp"], suffixes=("_f", "_r"))
    assert len(m) > 0.95 * len(fcd) and m["holding_f"].any()
    d = _geod_m(m["latitude_f"], m["longitude_f"], m["latitude_r"], m["longitude_r"])
    v_m_s = rg.scenario.flight.speed_mph * 1609.344 / 3600.0
    assert d.max() < 0.5 * v_m_s * rg.scenario.flight.step_s
    assert (m["cell_q_f"] == m["cell_q_r"]).all() and (m["cell_r_f"] == m["cell_r_r"]).all()
    assert (m["holding_f"] == m["holding_r"]).all()
    moving = ~m["holding_f"]
    # both move at the aircraft's speed but around a hold: SUMO slows into its stop
    # and speeds up out of it, so a move out of a hold takes longer than at cruise
    cruise = rg.scenario.flight.speed_mph * 1609.344 / 1852.0
    for k in ("groundspeed_f", "groundspeed_r"):
        assert (m[k] <= cruise * 1.01).all()  # a bowed hold-timeout move: +0.4 %
        assert m[k][moving].median() == pytest.approx(cruise, rel=1e-4)
    dtrk = (m["track_f"] - m["track_r"] + 180.0) % 360.0 - 180.0
    assert np.percentile(np.abs(dtrk[moving]), 95) < 0.1


def test_trajectories_keep_the_traffic_column_contract(fcd_run, tmp_path):
    """traffic.core.Traffic: ``timestamp`` (UTC, timezone-aware), ``icao24`` (six hex
    digits), ``callsign``, ``flight_id``, ``latitude``/``longitude`` (WGS84 degrees),
    ``altitude`` (ft), ``groundspeed`` (kt), ``track`` (degrees from true north)."""
    rg = fcd_run
    assert main(["export", str(rg.run_dir), "--trajectories", "--csv", "--t0",
                 "2026-03-01T06:00"] + ([] if rg.scenario.grid.origin_lonlat else
                                         ["--origin-lonlat", "8.570556,50.033333"])) == 0
    df = pd.read_parquet(rg.run_dir / "trajectories.parquet")
    assert str(df["timestamp"].dtype).startswith("datetime64") and \
        str(df["timestamp"].dt.tz) == "UTC"
    assert df["timestamp"].min() >= pd.Timestamp("2026-03-01T06:00Z")
    assert df["icao24"].str.fullmatch(r"[0-9a-f]{6}").all()
    assert df["callsign"].str.fullmatch(r"[A-Z][A-Z0-9]{0,6}").all()
    ac = pd.read_parquet(rg.run_dir / "aircraft.parquet")
    assert set(df["flight_id"]) == set(ac.loc[np.isfinite(ac["entry_s"]), "aircraft_id"])
    per = df.groupby("flight_id").agg(n_icao=("icao24", "nunique"),
                                      n_cs=("callsign", "nunique"))
    assert (per == 1).all().all() and df.groupby("icao24")["flight_id"].nunique().max() == 1
    for k in ("latitude", "longitude", "altitude", "groundspeed", "track", "k_t"):
        assert df[k].dtype == np.float64, k
    assert df["latitude"].between(49.8, 50.3).all() and df["longitude"].between(8.2, 9.0).all()
    assert (df["altitude"] == 3000.0).all() and df["track"].between(0, 360).all()
    assert df["groundspeed"].between(0.0, 217.25).all()
    assert df.loc[~df["holding"], "groundspeed"].median() == pytest.approx(217.24, abs=0.01)
    assert df["holding"].dtype == bool and df["cell_q"].dtype == np.int64
    assert df.groupby("flight_id")["timestamp"].apply(lambda s: s.is_monotonic_increasing).all()
    csv = pd.read_csv(rg.run_dir / "trajectories.csv")
    assert list(csv.columns) == list(df.columns) and len(csv) == len(df)


def test_bluesky_scenario_lines(fcd_run):
    rg = fcd_run
    text = scenario_text(rg, types={"ownship": "B738"})
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    assert lines[0] == "00:00:00.00>CASMACHTHR 0"
    times = [int(ln[0:2]) * 3600 + int(ln[3:5]) * 60 + float(ln[6:11]) for ln in lines]
    assert all(re.fullmatch(r"\d\d:\d\d:\d\d\.\d\d>\S.*", ln) for ln in lines)
    assert times == sorted(times)
    cmds = [ln[12:] for ln in lines]
    ac = rg.tables["aircraft"]
    entered = ac[np.isfinite(ac["entry_s"])]
    cre = [c for c in cmds if c.startswith("CRE ")]
    dele = [c for c in cmds if c.startswith("DEL ")]
    assert len(cre) == len(dele) == len(entered)
    for c in cre:
        acid, actype, lat, lon, hdg, alt, cas = c[4:].split(",")
        assert actype == "B738" and alt == "3000" and float(cas) == pytest.approx(208.11)
    # one waypoint per exit crossed (no hold timeouts or U-turns in this check's count)
    tv = rg.tables["traversals"]
    first = {}
    for c in cmds:
        if c.startswith("ADDWPT "):
            first.setdefault(c.split(",")[0][7:], 0)
            first[c.split(",")[0][7:]] += 1
    n_cross = tv.groupby("aircraft_id").size()
    for aid, n in n_cross.items():
        assert first[callsign(aid)] >= n
    exact = scenario_text(rg, exact=True)
    assert "ADDWPT" not in exact and exact.count("CRE ") == len(entered)


def test_exact_moves_point_along_the_leg_they_start(fcd_run):
    """Between two MOVEs of the --exact file BlueSky flies straight on at the first's
    track and speed: each MOVE of a moving aircraft must point at the next one, and a
    knot's MOVE (a turn) must carry the new leg's track, not the old one's."""
    rg = fcd_run
    moves: dict[str, list[tuple[float, float, float, float, float]]] = {}
    for ln in scenario_text(rg, exact=True).splitlines():
        if ">MOVE " not in ln:
            continue
        t = int(ln[0:2]) * 3600 + int(ln[3:5]) * 60 + float(ln[6:11])
        cs, lat, lon, _alt, hdg, spd = ln.split(">MOVE ")[1].split(",")
        moves.setdefault(cs, []).append((t, float(lat), float(lon), float(hdg), float(spd)))
    import pyproj

    geod = pyproj.Geod(ellps="WGS84")
    turns = 0
    for cs, m in moves.items():
        a = np.array(m)
        go = (a[:-1, 4] > 0) & (np.diff(a[:, 0]) > 0.05)
        az, _baz, dist = geod.inv(a[:-1, 2], a[:-1, 1], a[1:, 2], a[1:, 1])
        go &= dist > 5.0  # a bearing over a few metres is well defined
        off = np.abs((az[go] - a[:-1, 3][go] + 180.0) % 360.0 - 180.0)
        assert off.max(initial=0.0) < 0.5, (cs, float(off.max()))
        turns += int((np.abs((np.diff(a[:, 3]) + 180.0) % 360.0 - 180.0) > 30).sum())
    assert turns > 0  # the run turns, so knots were checked


def test_bad_options_get_one_line(fcd_run, capsys):
    d = str(fcd_run.run_dir)
    geo = bool(fcd_run.scenario.grid.origin_lonlat)
    for argv, msg in ((["--bluesky", "--origin-lonlat", "8"], "--origin-lonlat"),
                      (["--bluesky", "--aircraft-type", "jet"], "--aircraft-type"),
                      (["--csv"], "say what"), (["--trajectories", "--exact"], "--exact"),
                      (["--bluesky", "--altitude-ft", "50000"], "--altitude-ft")):
        if not geo and argv[1:2] != ["--origin-lonlat"]:
            argv = argv + ["--origin-lonlat", "8.57,50.03"]
        assert main(["export", d] + argv) != 0
        err = capsys.readouterr().err.strip()
        assert msg in err and "\n" not in err, err
    if not geo:
        assert main(["export", d, "--bluesky"]) != 0
        assert "--origin-lonlat" in capsys.readouterr().err
    assert not math.isnan(fcd_run.end_s)
