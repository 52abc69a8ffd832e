"""The geo-referenced airspace (docs/model.md, Extensions): ``grid.origin_lonlat`` gives the SUMO
network a UTM projection (real netconvert, read back with sumolib), SUMO's fcd output
longitude/latitude, and ``hexbridge export --geojson`` files that shapely reads back
with the right coordinates. Needs the ``geo`` extra (pyproj, shapely)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pyproj = pytest.importorskip("pyproj")
shapely = pytest.importorskip("shapely")

from shapely.geometry import Point, shape  # noqa: E402

from hexbridge.cli import main  # noqa: E402
from hexbridge.errors import ConfigError  # noqa: E402
from hexbridge.model.config import load_scenario, scenario_from_dict  # noqa: E402
from hexbridge.model.geo import GeoFrame, great_circle_miles, utm_zone  # noqa: E402
from hexbridge.model.geometry import MILE_M, HexGrid  # noqa: E402
from hexbridge.sim.run import net_key, run_scenario  # noqa: E402
from hexbridge.sumo.netgen import generate_network, network_matches  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FRANKFURT = (8.570556, 50.033333)
SYDNEY = (151.177222, -33.946111)  # southern hemisphere: a +south UTM zone


@pytest.mark.parametrize("origin", [FRANKFURT, SYDNEY])
def test_the_network_carries_the_projection(tmp_path, sumo_home, origin):
    import sumolib

    generate_network(5, 2.5, tmp_path, origin_lonlat=origin)
    net = sumolib.net.readNet(str(tmp_path / "hex.net.xml"))
    assert net.hasGeoProj()
    zone, south = utm_zone(*origin)
    proj = net._location["projParameter"]
    assert f"+zone={zone}" in proj and ("+south" in proj) == south
    # the centre of cell (0, 0) is the origin
    lon, lat = net.convertXY2LonLat(0.0, 0.0)
    assert abs(lon - origin[0]) < 1e-6 and abs(lat - origin[1]) < 1e-6
    # great-circle distances between boundary midpoints match the grid's miles
    g = HexGrid(5, 2.5)
    mids = g.midpoints[g.boundary[:, 0], g.boundary[:, 1]]
    for a, b in ((0, g.n_boundary // 2), (5, 40), (12, 13 + g.n_boundary // 3)):
        pa = net.convertXY2LonLat(*(mids[a] * MILE_M))
        pb = net.convertXY2LonLat(*(mids[b] * MILE_M))
        grid_mi = float(np.hypot(*(mids[a] - mids[b])))
        assert abs(great_circle_miles(*pa, *pb) / grid_mi - 1.0) < 0.005
    # the nodes are where the plain network has them: only the projection is new
    assert network_matches(tmp_path, 5, 2.5, origin)
    assert not network_matches(tmp_path, 5, 2.5)
    assert not network_matches(tmp_path, 5, 2.5, (origin[0] + 1.0, origin[1]))


def test_the_cache_key_holds_the_origin():
    plain = scenario_from_dict({})
    geo = scenario_from_dict({"grid": {"origin_lonlat": list(FRANKFURT)}})
    other = scenario_from_dict({"grid": {"origin_lonlat": [FRANKFURT[0], 50.1]}})
    assert net_key(plain) == "r5_s2.5"
    assert len({net_key(plain), net_key(geo), net_key(other)}) == 3


@pytest.mark.parametrize(("value", "field"), [
    ([200.0, 10.0], "grid.origin_lonlat[0]"), ([10.0, 85.0], "grid.origin_lonlat[1]"),
    ([10.0], "grid.origin_lonlat"), (["a", 1.0], "grid.origin_lonlat[0]"),
])
def test_a_bad_origin_gets_a_one_line_error(value, field):
    with pytest.raises(ConfigError) as e:
        scenario_from_dict({"grid": {"origin_lonlat": value}})
    assert str(e.value).startswith(field + ":")


def test_plain_scenarios_never_import_pyproj(tmp_path, sumo_home):
    code = ("import sys\n"
            "from hexbridge.sumo.netgen import NetworkSpec\n"
            "from hexbridge.model.geometry import HexGrid\n"
            "import hexbridge.export.geojson, hexbridge.model.geo, hexbridge.cli\n"
            "''.join(NetworkSpec(HexGrid(2, 2.5)).node_xml())\n"
            "print('pyproj' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "False"


@pytest.fixture(scope="module")
def geo_run(tmp_path_factory, hexbridge_cache):
    out = tmp_path_factory.mktemp("geo") / "run"
    sc = load_scenario(REPO / "scenarios" / "demo.toml", {
        "grid.origin_lonlat": list(FRANKFURT), "output.fcd": True,
        "end.max_time_s": 6000.0})
    res, _ = run_scenario(sc, out)
    return sc, out, res


def test_fcd_output_is_longitude_latitude(geo_run):
    sc, out, _res = geo_run
    frame = GeoFrame(FRANKFURT)
    tv = pd.read_parquet(out / "traversals.parquet")
    n = 0
    for _ev, el in ET.iterparse(out / "fcd.xml"):
        if el.tag == "vehicle":
            lon, lat = float(el.get("x")), float(el.get("y"))
            x, y = frame.miles(lon, lat)
            # within the airspace's 12.5 mi plus the 200 m stubs of the centre
            assert math.hypot(float(x), float(y)) < 11.0
            n += 1
        elif el.tag == "timestep":
            el.clear()
    assert n > 1000 and len(tv)


def test_geojson_export_reads_back_with_the_right_coordinates(geo_run, tmp_path):
    sc, out, _res = geo_run
    assert main(["export", str(out), "--geojson", "--pattern-figure", "--out",
                 str(tmp_path)]) == 0
    g = sc.make_grid()
    frame = GeoFrame(FRANKFURT)
    tv = pd.read_parquet(out / "traversals.parquet")
    holds = pd.read_parquet(out / "holds.parquet")
    ac = pd.read_parquet(out / "aircraft.parquet")
    cells = json.loads((tmp_path / "cells.geojson").read_text())["features"]
    assert len(cells) == g.n_cells
    for f in cells:
        poly = shape(f["geometry"])
        p = f["properties"]
        c = g.index[(p["q"], p["r"])]
        lon, lat = frame.lonlat([g.centres[c, 0]], [g.centres[c, 1]])
        assert poly.is_valid and poly.contains(Point(float(lon[0]), float(lat[0])))
        if (p["q"], p["r"]) == (0, 0):
            assert poly.centroid.distance(Point(*FRANKFURT)) < 1e-4
        assert p["traversals"] == int((tv["cell"] == c).sum())
        assert p["holds"] == int((holds["cell"] == c).sum())
        assert 0.0 <= p["entropy"] <= math.log2(36)
    assert sum(f["properties"]["traversals"] for f in cells) == len(tv)
    pattern = json.loads((tmp_path / "patternmap.geojson").read_text())["features"]
    assert sum(f["properties"]["count"] for f in pattern) == len(tv)
    for f in pattern:
        line = shape(f["geometry"])
        p = f["properties"]
        c = g.index[(p["q"], p["r"])]
        mi, mj = g.midpoints[c, p["entry_edge"]], g.midpoints[c, p["exit_edge"]]
        lon, lat = frame.lonlat([mi[0], mj[0]], [mi[1], mj[1]])
        assert line.coords[0] == pytest.approx((lon[0], lat[0]), abs=1e-7)
        assert line.coords[-1] == pytest.approx((lon[1], lat[1]), abs=1e-7)
    tracks = json.loads((tmp_path / "tracks.geojson").read_text())["features"]
    assert len(tracks) == int(ac["entry_s"].notna().sum())
    for f in tracks:
        p = f["properties"]
        a = ac[ac["aircraft_id"] == p["aircraft_id"]].iloc[0]
        line = shape(f["geometry"])
        o = g.midpoints[g.index[(a.origin_q, a.origin_r)], a.origin_edge]
        lon, lat = frame.lonlat([o[0]], [o[1]])
        assert line.coords[0] == pytest.approx((lon[0], lat[0]), abs=1e-7)
        if a.status == "arrived":
            d = g.midpoints[g.index[(a.dest_q, a.dest_r)], a.dest_edge]
            lon, lat = frame.lonlat([d[0]], [d[1]])
            assert line.coords[-1] == pytest.approx((lon[0], lat[0]), abs=1e-7)
            # the track's ground length is the flown path (U-turns drawn as a V)
            geod = pyproj.Geod(ellps="WGS84")
            length_mi = geod.geometry_length(line) / MILE_M
            assert length_mi <= a.path_miles * 1.005 + 1e-6
    assert (tmp_path / "pattern-lonlat.png").stat().st_size > 10_000


def test_export_of_a_plain_run_says_why_not(tmp_path, hexbridge_cache, capsys):
    sc = load_scenario(REPO / "scenarios" / "demo.toml", {"traffic.batch_sizes": [2, 0, 0]})
    run_scenario(sc, tmp_path / "plain")
    assert main(["export", str(tmp_path / "plain"), "--geojson"]) == 2
    err = capsys.readouterr().err.strip()
    assert "not geo-referenced" in err and "\n" not in err


def test_the_run_report_of_a_geo_run_has_its_pattern_map_in_lon_lat(geo_run, tmp_path):
    from hexbridge.report.run.report import write_run_report

    _sc, out, _res = geo_run
    rep = write_run_report(out, tmp_path / "rep")
    assert rep.figures["pattern_lonlat"].stat().st_size > 10_000
    assert "longitude and latitude" in rep.html.read_text()
