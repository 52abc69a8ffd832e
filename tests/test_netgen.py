"""Tests of the SUMO network generation (docs/model.md sections 1, 4, 5).

Everything runs the real netconvert / sumo / libsumo. The expected network
(edge ids, lengths, node positions, legal successions) is recomputed here
straight from the SPEC formulas; hexbridge.sumo.netgen's own NetworkSpec is never
used as the reference.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import hexbridge.sumo.netgen as netgen
from hexbridge import cli
from hexbridge.sumo.netgen import NetgenError, generate_network

MILE_M = 1609.344
SQRT3 = math.sqrt(3.0)
SPEC_DIRS = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]
AIRCRAFT_SPEED = 111.76  # 250 mph in m/s
LEN_TOL = 0.006  # netconvert writes lengths and coordinates with 2 decimals
REPO = Path(__file__).resolve().parents[1]

# (rings, edge_miles) of the networks checked structurally
NETS = [(1, 2.5), (2, 1.0), (5, 2.5)]
NET_IDS = [f"R{r}_s{s:g}" for r, s in NETS]


# -- the expected network, from the SPEC ----------------------------------


def spec_cells(R):
    return sorted(
        (q, r)
        for q in range(-R, R + 1)
        for r in range(-R, R + 1)
        if max(abs(q), abs(r), abs(q + r)) <= R
    )


def spec_midpoint_m(q, r, e, s):
    """Midpoint of edge e of cell (q, r) in metres."""
    cx, cy = 1.5 * s * q, SQRT3 * s * (r + q / 2.0)
    a = math.radians(30.0 + 60.0 * e)
    h = SQRT3 / 2.0 * s
    return np.array([cx + h * math.cos(a), cy + h * math.sin(a)]) * MILE_M


def spec_centre_m(q, r, s):
    return np.array([1.5 * s * q, SQRT3 * s * (r + q / 2.0)]) * MILE_M


class Expected:
    """Edges of the network with their meaning and legal successors."""

    def __init__(self, R, s):
        self.R, self.s = R, s
        self.cells = spec_cells(R)
        cellset = set(self.cells)
        self.info = {}  # id -> (kind, q, r, entry, exit)
        self.succ = {}  # id -> set of successor ids
        self.length = {}  # id -> metres (None: not fixed by the spec)

        def across(q, r, e):
            dq, dr = SPEC_DIRS[e]
            n = (q + dq, r + dr)
            return n if n in cellset else None

        def after(q, r, j):
            """Legal successors of anything that arrives at the midpoint of edge j of (q, r)."""
            y = across(q, r, j)
            if y is None:
                return {f"out{q}_{r}_{j}"}
            jj = (j + 3) % 6
            yq, yr = y
            out = {f"c{yq}_{yr}_{jj}{m}" for m in range(6) if m != jj}
            out.add(f"c{yq}_{yr}_{jj}{jj}a")  # Y's U-turn back into X
            out |= {f"h{q}_{r}_{j}{k}" for k in range(6) if k != j}  # hold on in X
            return out

        def dist(q, r, i, j):
            return float(np.linalg.norm(spec_midpoint_m(q, r, i, s) - spec_midpoint_m(q, r, j, s)))

        for q, r in self.cells:
            for i in range(6):
                for j in range(6):
                    if i == j:
                        continue
                    eid = f"c{q}_{r}_{i}{j}"
                    self.info[eid] = ("pair", q, r, i, j)
                    self.succ[eid] = after(q, r, j)
                    self.length[eid] = dist(q, r, i, j)
                if across(q, r, i) is not None:
                    a, m, b = (f"c{q}_{r}_{i}{i}{x}" for x in "amb")
                    self.info[a] = ("uturn_a", q, r, i, i)
                    self.info[m] = ("uturn_m", q, r, i, i)
                    self.info[b] = ("uturn_b", q, r, i, i)
                    self.succ[a], self.succ[m], self.succ[b] = {m}, {b}, after(q, r, i)
                    self.length[a] = self.length[m] = self.length[b] = None
                    for k in range(6):
                        if k != i:
                            h = f"h{q}_{r}_{i}{k}"
                            self.info[h] = ("hold", q, r, i, k)
                            self.succ[h] = after(q, r, k)
                            self.length[h] = dist(q, r, i, k)
                else:
                    ein, eout = f"in{q}_{r}_{i}", f"out{q}_{r}_{i}"
                    self.info[ein] = ("in", q, r, i, i)
                    self.info[eout] = ("out", q, r, i, i)
                    self.succ[ein] = {f"c{q}_{r}_{i}{m}" for m in range(6) if m != i}
                    self.succ[eout] = set()
                    self.length[ein] = self.length[eout] = None

        mids = {
            tuple(np.round(spec_midpoint_m(q, r, e, s), 3)) for q, r in self.cells for e in range(6)
        }
        self.n_midpoints = len(mids)
        self.n_boundary = sum(1 for k in self.info.values() if k[0] == "in")
        self.n_uturns = sum(1 for k in self.info.values() if k[0] == "uturn_a")


ID_RE = re.compile(
    r"^(?:c(?P<cq>-?\d+)_(?P<cr>-?\d+)_(?P<ci>[0-5])(?P<cj>[0-5])(?P<cx>[amb]?)"
    r"|h(?P<hq>-?\d+)_(?P<hr>-?\d+)_(?P<hj>[0-5])(?P<hk>[0-5])"
    r"|(?P<sk>in|out)(?P<sq>-?\d+)_(?P<sr>-?\d+)_(?P<se>[0-5]))$"
)


def decode_id(eid):
    """(kind, q, r, entry, exit) as encoded in a SUMO edge id."""
    m = ID_RE.match(eid)
    assert m, f"unexpected edge id {eid!r}"
    g = m.groupdict()
    if g["cq"] is not None:
        i, j = int(g["ci"]), int(g["cj"])
        kind = {"": "pair", "a": "uturn_a", "m": "uturn_m", "b": "uturn_b"}[g["cx"]]
        assert (i == j) == (kind != "pair"), eid
        return kind, int(g["cq"]), int(g["cr"]), i, j
    if g["hq"] is not None:
        return "hold", int(g["hq"]), int(g["hr"]), int(g["hj"]), int(g["hk"])
    e = int(g["se"])
    return g["sk"], int(g["sq"]), int(g["sr"]), e, e


# -- fixtures --------------------------------------------------------------

_SUMOLIB_CACHE = {}


@pytest.fixture(scope="module", params=NETS, ids=NET_IDS)
def built(request, hex_net):
    """(folder, sumolib net, Expected) for one network."""
    import sumolib

    R, s = request.param
    folder = hex_net(R, s)
    if (R, s) not in _SUMOLIB_CACHE:
        net = sumolib.net.readNet(str(folder / "hex.net.xml"), withInternal=False)
        _SUMOLIB_CACHE[(R, s)] = (folder, net, Expected(R, s))
    return _SUMOLIB_CACHE[(R, s)]


@pytest.fixture(scope="module")
def built_r5(hex_net_r5):
    import sumolib

    key = (5, 2.5)
    if key not in _SUMOLIB_CACHE:
        net = sumolib.net.readNet(str(hex_net_r5 / "hex.net.xml"), withInternal=False)
        _SUMOLIB_CACHE[key] = (hex_net_r5, net, Expected(5, 2.5))
    return _SUMOLIB_CACHE[key]


# -- structure of the generated network -------------------------------------

@pytest.mark.sumo
def test_expected_sizes_of_default_network(built_r5):
    _, net, exp = built_r5
    assert exp.n_midpoints == 306 and exp.n_boundary == 66 and exp.n_uturns == 480
    n_pair, n_hold = 91 * 30, 480 * 5
    assert len(net.getEdges()) == n_pair + 3 * 480 + n_hold + 2 * 66 == 6702


@pytest.mark.sumo
def test_edge_ids_are_exactly_the_expected_ones(built):
    _, net, exp = built
    assert {e.getID() for e in net.getEdges()} == set(exp.info)


@pytest.mark.sumo
def test_pair_and_hold_lengths_equal_midpoint_distances(built):
    _, net, exp = built
    checked = 0
    for eid, L in exp.length.items():
        if L is None:
            continue
        got = net.getEdge(eid).getLength()
        assert abs(got - L) <= LEN_TOL, f"{eid}: {got} != {L}"
        for lane in net.getEdge(eid).getLanes():
            assert abs(lane.getLength() - L) <= LEN_TOL
        checked += 1
    assert checked == sum(1 for k in exp.info.values() if k[0] in ("pair", "hold"))
    # the three pair lengths of the SPEC (0.866 s, 1.5 s, sqrt(3) s)
    q, r = exp.cells[len(exp.cells) // 2]
    s_m = exp.s * MILE_M
    assert net.getEdge(f"c{q}_{r}_01").getLength() == pytest.approx(SQRT3 / 2 * s_m, abs=LEN_TOL)
    assert net.getEdge(f"c{q}_{r}_02").getLength() == pytest.approx(1.5 * s_m, abs=LEN_TOL)
    assert net.getEdge(f"c{q}_{r}_03").getLength() == pytest.approx(SQRT3 * s_m, abs=LEN_TOL)


@pytest.mark.sumo
def test_uturn_halves_sum_to_four_edges(built):
    _, net, exp = built
    s_m = exp.s * MILE_M
    for eid, (kind, q, r, i, _) in exp.info.items():
        if kind != "uturn_a":
            continue
        parts = [net.getEdge(f"c{q}_{r}_{i}{i}{x}") for x in "amb"]
        total = sum(p.getLength() for p in parts)
        assert abs(total - 4 * s_m) <= 3 * LEN_TOL, f"{eid}: {total}"
        a, m, b = parts
        # a -> m -> b is a chain that starts and ends at the midpoint of edge i
        assert a.getToNode() is m.getFromNode() and m.getToNode() is b.getFromNode()
        assert a.getFromNode() is b.getToNode()
        assert a.getLength() > 0 and m.getLength() > 0 and b.getLength() > 0
        # the via nodes lie inside cell (q, r)
        apothem = SQRT3 / 2 * s_m
        for node in (m.getFromNode(), m.getToNode()):
            d = np.linalg.norm(np.array(node.getCoord()) - spec_centre_m(q, r, exp.s))
            assert d < apothem


@pytest.mark.sumo
def test_nodes_sit_at_edge_midpoints(built):
    _, net, exp = built
    for eid, (kind, q, r, i, j) in exp.info.items():
        e = net.getEdge(eid)
        ends = []
        if kind in ("pair", "hold"):
            ends = [(e.getFromNode(), i), (e.getToNode(), j)]
        elif kind == "uturn_a" or kind == "out":
            ends = [(e.getFromNode(), i)]
        elif kind == "uturn_b" or kind == "in":
            ends = [(e.getToNode(), j)]
        for node, k in ends:
            want = spec_midpoint_m(q, r, k, exp.s)
            got = np.array(node.getCoord())
            assert np.abs(got - want).max() <= LEN_TOL, f"{eid}: node {node.getID()} at {got}"


@pytest.mark.sumo
def test_stubs_lie_outside_the_airspace(built):
    _, net, exp = built
    for eid, (kind, q, r, e, _) in exp.info.items():
        if kind not in ("in", "out"):
            continue
        edge = net.getEdge(eid)
        far = edge.getFromNode() if kind == "in" else edge.getToNode()
        mid = spec_midpoint_m(q, r, e, exp.s)
        outward = mid - spec_centre_m(q, r, exp.s)
        assert np.dot(np.array(far.getCoord()) - mid, outward) > 0
        assert edge.getLength() > 0
        assert far.getIncoming() == [] or far.getOutgoing() == []


@pytest.mark.sumo
def test_connections_are_exactly_the_legal_successions(built):
    _, net, exp = built
    got = {}
    for e in net.getEdges():
        outgoing = e.getOutgoing()
        got[e.getID()] = {t.getID() for t in outgoing}
        for conns in outgoing.values():
            for c in conns:
                assert c.getFromLane().getIndex() == 0 and c.getToLane().getIndex() == 0
    bad = {k: (got.get(k), v) for k, v in exp.succ.items() if got.get(k) != v}
    assert not bad, f"{len(bad)} edges with wrong successors, e.g. {next(iter(bad.items()))}"
    assert got == exp.succ
    for eid, (kind, q, r, e, _) in exp.info.items():
        if kind == "in":
            assert f"c{q}_{r}_{e}{e}a" not in got[eid]  # never a U-turn straight back out
            assert all(not t.startswith(("h", "out")) for t in got[eid])
        if kind == "out":
            assert got[eid] == set()


@pytest.mark.sumo
def test_no_two_consecutive_crossings_of_the_same_cell(built):
    """Leaving a cell means entering its neighbour: a pair is never followed by a pair
    of the same cell (hold moves, a separate vehicle class, are the exception)."""
    _, net, _ = built
    for e in net.getEdges():
        k, q, r, _, _ = decode_id(e.getID())
        if k in ("pair", "uturn_b"):
            for t in e.getOutgoing():
                tk, tq, tr, _, _ = decode_id(t.getID())
                if tk in ("pair", "uturn_a"):
                    assert (tq, tr) != (q, r), (e.getID(), t.getID())


@pytest.mark.sumo
def test_lane_permissions(built):
    _, net, exp = built
    for eid, (kind, *_rest) in exp.info.items():
        e = net.getEdge(eid)
        assert e.getLaneNumber() == 1
        perms = e.getLane(0).getPermissions()
        if kind == "hold":
            assert set(perms) == {"custom1"}, eid
            assert not e.allows("aircraft")
        else:
            assert "aircraft" in perms and e.allows("aircraft"), eid
            # a held vehicle switched to the hold class must still be able to go on
            assert "custom1" in perms, eid


@pytest.mark.sumo
def test_edge_table_matches_ids_and_net(built):
    folder, net, exp = built
    df = pd.read_parquet(folder / "edges.parquet")
    assert {"edge_id", "q", "r", "entry", "exit", "kind"} <= set(df.columns)
    assert df["edge_id"].is_unique
    assert set(df["edge_id"]) == {e.getID() for e in net.getEdges()}
    cell_index = {c: k for k, c in enumerate(exp.cells)}
    for row in df.itertuples(index=False):
        want = decode_id(row.edge_id)
        assert (row.kind, row.q, row.r, row.entry, row.exit) == want, row
        assert want == exp.info[row.edge_id]
        if "cell" in df.columns:
            assert row.cell == cell_index[(row.q, row.r)]
        e = net.getEdge(row.edge_id)
        if "length_m" in df.columns:
            assert abs(row.length_m - e.getLength()) <= LEN_TOL
        if "from_node" in df.columns:
            assert row.from_node == e.getFromNode().getID()
            assert row.to_node == e.getToNode().getID()


@pytest.mark.sumo
def test_junctions(built):
    folder, net, exp = built
    nodes = net.getNodes()
    # one junction per distinct cell-edge midpoint, two via nodes per U-turn,
    # one outer node per stub
    assert len(nodes) == exp.n_midpoints + 2 * exp.n_uturns + 2 * exp.n_boundary
    for node in nodes:
        inc, out = node.getIncoming(), node.getOutgoing()
        if inc and out:
            assert node.getType() == "unregulated", node.getID()
        else:
            # the far end of a stub, outside the airspace: netconvert makes it a
            # dead end; nothing passes through it
            assert len(inc) + len(out) == 1, node.getID()
            assert node.getType() in ("unregulated", "dead_end")
    n_ends = sum(1 for n in nodes if not (n.getIncoming() and n.getOutgoing()))
    assert n_ends == 2 * exp.n_boundary


@pytest.mark.sumo
def test_no_internal_links_and_fast_edges(built):
    folder, net, _ = built
    text = (folder / "hex.net.xml").read_text(encoding="utf-8")
    assert 'function="internal"' not in text
    root = ET.fromstring(text.encode("utf-8"))
    for c in root.iter("connection"):
        assert "via" not in c.attrib
        assert not c.get("from", "").startswith(":")
    for e in root.iter("edge"):
        assert not e.get("id").startswith(":")
    for e in net.getEdges():
        assert e.getSpeed() >= AIRCRAFT_SPEED, e.getID()
        assert e.getLane(0).getSpeed() >= AIRCRAFT_SPEED


@pytest.mark.sumo
def test_sumo_loads_network_without_connection_warnings(hex_net_r5, sumo_home):
    import sumolib

    env = dict(os.environ, SUMO_HOME=sumo_home)
    proc = subprocess.run(
        [sumolib.checkBinary("sumo"), "-n", str(hex_net_r5 / "hex.net.xml"), "--end", "1"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout + proc.stderr
    bad = [ln for ln in out.splitlines() if "connection" in ln.lower() and "warning" in ln.lower()]
    assert not bad, bad
    assert "error" not in out.lower()


# -- a vehicle in libsumo -------------------------------------------------


def _kinematic_type(ls, vt, vclass="aircraft"):
    ls.vehicletype.copy("DEFAULT_VEHTYPE", vt)
    ls.vehicletype.setVehicleClass(vt, vclass)
    ls.vehicletype.setLength(vt, 1.0)
    ls.vehicletype.setMinGap(vt, 0.0)
    ls.vehicletype.setAccel(vt, 1000.0)
    ls.vehicletype.setDecel(vt, 1000.0)
    ls.vehicletype.setEmergencyDecel(vt, 1000.0)
    ls.vehicletype.setImperfection(vt, 0.0)
    ls.vehicletype.setTau(vt, 0.1)
    ls.vehicletype.setMaxSpeed(vt, AIRCRAFT_SPEED)
    ls.vehicletype.setSpeedFactor(vt, 1.0)
    ls.vehicletype.setSpeedDeviation(vt, 0.0)


@pytest.fixture
def libsumo_sim(sumo_home):
    import libsumo

    def start(args):
        libsumo.start(["sumo", *args])
        return libsumo

    yield start
    if libsumo.isLoaded():
        libsumo.close()


@pytest.mark.sumo
def test_vehicle_crosses_the_grid_at_aircraft_speed(built_r5, libsumo_sim, tmp_path):
    import sumolib

    folder, net, exp = built_r5
    R, step = 5, 1.0
    # straight line through the centre along the q axis: enter (-R, 0) through its
    # (west-facing) edge 3, leave (R, 0) through the opposite edge 0
    cells = [(q, 0) for q in range(-R, R + 1)]
    assert spec_midpoint_m(-R, 0, 3, 2.5)[0] < 0 < spec_midpoint_m(R, 0, 0, 2.5)[0]
    np.testing.assert_allclose(spec_midpoint_m(-R, 0, 3, 2.5), -spec_midpoint_m(R, 0, 0, 2.5))
    pairs = [f"c{q}_{r}_30" for q, r in cells]
    route = [f"in{-R}_0_3", *pairs, f"out{R}_0_0"]
    path_m = sum(net.getEdge(p).getLength() for p in pairs)
    assert path_m == pytest.approx(len(cells) * SQRT3 * 2.5 * MILE_M, abs=len(cells) * LEN_TOL)

    trip = tmp_path / "trip.xml"
    ls = libsumo_sim([
        "-n", str(folder / "hex.net.xml"), "--step-length", str(step),
        "--time-to-teleport", "-1", "--collision.action", "none", "--no-step-log", "true",
        "--tripinfo-output", str(trip),
    ])
    _kinematic_type(ls, "kin")
    ls.route.add("cross", route)
    stub = ls.lane.getLength(f"in{-R}_0_3_0")
    ls.vehicle.add("v0", "cross", typeID="kin", depart="now", departPos=str(stub),
                   departSpeed="max", arrivalPos="0")
    arrived = False
    for _ in range(int(2 * path_m / AIRCRAFT_SPEED / step) + 10):
        ls.simulationStep()
        if "v0" in ls.simulation.getArrivedIDList():
            arrived = True
            break
    assert arrived
    ls.close()  # writes the tripinfo file

    infos = list(sumolib.xml.parse(str(trip), "tripinfo"))
    assert len(infos) == 1 and infos[0].id == "v0"
    assert infos[0].departLane == f"in{-R}_0_3_0"
    assert infos[0].arrivalLane == f"out{R}_0_0_0"
    assert float(infos[0].departPos) == pytest.approx(stub)
    assert float(infos[0].arrivalPos) == pytest.approx(0.0)
    assert float(infos[0].waitingTime) == 0.0 and float(infos[0].timeLoss) <= step
    duration, route_len = float(infos[0].duration), float(infos[0].routeLength)
    ideal = path_m / AIRCRAFT_SPEED
    assert abs(route_len - path_m) <= 1.0 * len(pairs)
    assert abs(duration - ideal) <= step * len(pairs), (duration, ideal)
    assert duration >= math.floor(ideal)  # never faster than the speed allows


@pytest.mark.sumo
def test_sumo_routing_avoids_hold_edges(built_r5, libsumo_sim):
    folder, _, _ = built_r5
    ls = libsumo_sim(["-n", str(folder / "hex.net.xml"), "--no-step-log", "true"])
    _kinematic_type(ls, "kin", "aircraft")
    _kinematic_type(ls, "holder", "custom1")
    # from the end of edge 0 of the centre cell into (0, 1) through its edge 4: the
    # hold edge h0_0_01 is the short way, but only for the hold class
    plane = ls.simulation.findRoute("c0_0_30", "c0_1_45", vType="kin")
    held = ls.simulation.findRoute("c0_0_30", "c0_1_45", vType="holder")
    assert plane.edges and not any(e.startswith("h") for e in plane.edges)
    assert list(held.edges) == ["c0_0_30", "h0_0_01", "c0_1_45"]
    assert held.length < plane.length
    ls.route.add("via_hold", ["c0_0_30", "h0_0_01", "c0_1_45"])
    with pytest.raises(ls.TraCIException):
        ls.vehicle.add("x", "via_hold", typeID="kin")
        ls.simulationStep()


# -- the committed network ------------------------------------------------


def _strip_header(text):
    """Drop netconvert's leading XML comment (it carries the generation time)."""
    return re.sub(r"<!--.*?-->", "", text, count=1, flags=re.S)


@pytest.mark.sumo
def test_committed_network_is_reproducible(tmp_path, sumo_home):
    committed = REPO / "sumo_net"
    if not (committed / "hex.net.xml").is_file():
        pytest.fail("sumo_net/hex.net.xml is not committed")
    out = tmp_path / "fresh"
    proc = subprocess.run(
        [sys.executable, "-m", "hexbridge.cli", "netgen", "--rings", "5", "--edge-miles", "2.5",
         "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    for name in ("hex.nod.xml", "hex.edg.xml", "hex.con.xml"):
        assert (out / name).read_bytes() == (committed / name).read_bytes(), name
    pd.testing.assert_frame_equal(pd.read_parquet(out / "edges.parquet"),
                                  pd.read_parquet(committed / "edges.parquet"))
    fresh_net = (out / "hex.net.xml").read_text(encoding="utf-8")
    old_net = (committed / "hex.net.xml").read_text(encoding="utf-8")
    assert "generated on" in fresh_net[:300]
    assert _strip_header(fresh_net) == _strip_header(old_net)
    assert json.loads((out / "netgen.json").read_text()) == json.loads(
        (committed / "netgen.json").read_text())
    assert netgen.network_matches(committed, 5, 2.5)
    assert not netgen.network_matches(committed, 4, 2.5)
    assert not netgen.network_matches(committed, 5, 2.0)
    assert not list(out.glob(".netgen-*"))


# -- bad input through the CLI --------------------------------------------


def _run_cli(argv, capsys):
    code = cli.main(["netgen", *argv])
    cap = capsys.readouterr()
    return code, cap.err


def _assert_clean_failure(code, err, out_dir, *words):
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w.lower() in lines[0].lower(), (w, lines[0])
    if out_dir.exists() and out_dir.is_dir():
        assert not (out_dir / "hex.net.xml").exists()
        assert not list(out_dir.glob(".netgen-*")), list(out_dir.iterdir())


@pytest.mark.parametrize("rings", ["0", "-1"])
def test_cli_rejects_bad_rings(rings, tmp_path, capsys):
    out = tmp_path / "net"
    code, err = _run_cli(["--rings", rings, "--out", str(out)], capsys)
    _assert_clean_failure(code, err, out, "--rings")
    assert not out.exists()


@pytest.mark.parametrize("edge", ["0", "-1", "-2.5", "nan", "inf"])
def test_cli_rejects_bad_edge_length(edge, tmp_path, capsys):
    out = tmp_path / "net"
    code, err = _run_cli(["--rings", "1", "--edge-miles", edge, "--out", str(out)], capsys)
    _assert_clean_failure(code, err, out, "edge-miles")
    assert not out.exists()


def test_cli_bad_input_exit_status_in_a_real_process(tmp_path):
    out = tmp_path / "net"
    proc = subprocess.run(
        [sys.executable, "-m", "hexbridge.cli", "netgen", "--rings", "0", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )
    _assert_clean_failure(proc.returncode, proc.stderr, out, "--rings")
    assert proc.stdout == ""


def test_cli_output_under_a_regular_file(tmp_path, capsys):
    blocker = tmp_path / "plain.txt"
    blocker.write_text("not a folder")
    code, err = _run_cli(["--rings", "1", "--out", str(blocker / "net")], capsys)
    _assert_clean_failure(code, err, blocker, "--out")
    assert blocker.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain.txt"]
    code, err = _run_cli(["--rings", "1", "--out", str(blocker)], capsys)
    _assert_clean_failure(code, err, blocker, "--out")
    assert blocker.read_text() == "not a folder"


def test_cli_netconvert_not_installed(tmp_path, capsys, monkeypatch):
    import sumolib

    # sumolib.checkBinary gives back the bare name when it finds nothing
    monkeypatch.setattr(sumolib, "checkBinary", lambda name, bindir=None: name)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "net"
    code, err = _run_cli(["--rings", "1", "--out", str(out)], capsys)
    _assert_clean_failure(code, err, out, "netconvert")
    assert "not found" in err


def test_cli_netconvert_path_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(netgen, "netconvert_binary", lambda: str(tmp_path / "no" / "netconvert"))
    out = tmp_path / "net"
    code, err = _run_cli(["--rings", "1", "--out", str(out)], capsys)
    _assert_clean_failure(code, err, out, "netconvert")


def test_generate_network_with_missing_binary(tmp_path):
    out = tmp_path / "net"
    with pytest.raises(NetgenError, match="netconvert"):
        generate_network(1, 2.5, out, netconvert=str(tmp_path / "nonexistent-netconvert"))
    assert not (out / "hex.net.xml").exists()
    assert not list(out.glob(".netgen-*"))


def _fake_netconvert(tmp_path, body):
    script = tmp_path / "fake-netconvert"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(script.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return str(script)


def test_cli_netconvert_fails(tmp_path, capsys, monkeypatch):
    fake = _fake_netconvert(tmp_path, 'echo "Error: fake netconvert refuses" >&2\nexit 1\n')
    monkeypatch.setattr(netgen, "netconvert_binary", lambda: fake)
    out = tmp_path / "net"
    code, err = _run_cli(["--rings", "1", "--out", str(out)], capsys)
    _assert_clean_failure(code, err, out, "netconvert failed", "exit 1", "fake netconvert refuses")


def test_netconvert_success_without_output_is_a_failure(tmp_path, capsys, monkeypatch):
    fake = _fake_netconvert(tmp_path, "echo Success.\nexit 0\n")
    monkeypatch.setattr(netgen, "netconvert_binary", lambda: fake)
    out = tmp_path / "net"
    code, err = _run_cli(["--rings", "1", "--out", str(out)], capsys)
    _assert_clean_failure(code, err, out, "netconvert")


@pytest.mark.sumo
def test_failed_regeneration_keeps_no_partial_files(tmp_path, monkeypatch):
    """A failure after a good run leaves the earlier, complete network untouched."""
    out = tmp_path / "net"
    generate_network(1, 2.5, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    fake = _fake_netconvert(tmp_path, "echo boom >&2\nexit 3\n")
    with pytest.raises(NetgenError, match="exit 3"):
        generate_network(2, 2.5, out, netconvert=fake)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert netgen.network_matches(out, 1, 2.5) and not netgen.network_matches(out, 2, 2.5)


def test_cli_never_writes_silently_into_a_folder(tmp_path, capsys):
    """No default --out (the committed sumo_net/ cannot be rewritten by accident); a
    non-empty folder without a network is refused unless --force; a network folder is
    replaced, and the command says so."""
    with pytest.raises(SystemExit):
        cli.main(["netgen", "--rings", "1"])
    assert "--out" in capsys.readouterr().err
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    code, err = _run_cli(["--rings", "1", "--out", str(busy)], capsys)
    _assert_clean_failure(code, err, busy, "--out", "not empty", "--force")
    assert sorted(p.name for p in busy.iterdir()) == ["notes.txt"]
    code, _ = _run_cli(["--rings", "1", "--out", str(busy), "--force"], capsys)
    assert code == 0 and (busy / "hex.net.xml").is_file() and (busy / "notes.txt").is_file()
    assert cli.main(["netgen", "--rings", "1", "--out", str(busy)]) == 0  # a network: replaced
    assert "replaced the network in" in capsys.readouterr().out
