"""Co-simulation tests: real SUMO (libsumo) driven by the hexbridge controller.

Every run goes through ``run_scenario`` and its run folder is checked with
``hexbridge.verify.invariants.check_tables`` (capacity, continuity, conservation,
holding rules, flight times, pattern map, k_t and optimality of every routing
decision). The constructed cases use the 7-cell (rings = 1) and 19-cell
(rings = 2) airspaces with explicit origin/destination pairs:

* head-on through the centre: a hold and a hold-timeout replan;
* a corridor with closed cells whose detour makes a U-turn optimal;
* two aircraft at one origin: the entry queue;
* two aircraft whose destination cell is each other's cell, under the whole-plan
  hold-timeout scope: gridlock (tests/test_hold_rules.py has the next-cell case).

Expected lengths and times are computed here from SPEC formulas, not from
hexbridge's own geometry.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sumolib

from hexbridge.errors import InvariantError
from hexbridge.model.config import load_scenario, load_toml, scenario_from_dict
from hexbridge.sim.run import run_scenario
from hexbridge.verify import check_tables, load_tables

pytestmark = pytest.mark.sumo

REPO = Path(__file__).resolve().parents[1]
MILE_M = 1609.344
SQRT3 = math.sqrt(3.0)
TOL_S = 1e-6  # controller times are continuous; 1e-6 s is float noise
SPEC_DIRS = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]
FIXED_K0 = {"mode": "fixed", "value": 0.0}  # traffic term 1 everywhere: static costs


def spec_u(i: int, j: int, s: float) -> float:
    """docs/model.md section 3: midpoint distance of edges i and j (miles); U-turn 4 s."""
    if i == j:
        return 4.0 * s
    d = min(abs(i - j), 6 - abs(i - j))
    return {1: SQRT3 / 2.0 * s, 2: 1.5 * s, 3: SQRT3 * s}[d]


def spec_cells(R: int) -> list[tuple[int, int]]:
    return [(q, r) for q in range(-R, R + 1) for r in range(-R, R + 1)
            if max(abs(q), abs(r), abs(q + r)) <= R]


def crossing_s(miles: float, mph: float = 250.0) -> float:
    return miles / mph * 3600.0


def run_checked(sc, out: Path):
    """run_scenario (with the controller's own run-time checks on) + the invariants on
    the run folder's tables."""
    res, folder = run_scenario(sc, out, check_invariants=True)
    tables = load_tables(folder)
    check_tables(tables, sc, sc.make_grid(), TOL_S)
    return res, folder, tables


def pairs(*triples) -> list[dict]:
    return [{"release_s": t, "origin": list(o), "dest": list(d)} for t, o, d in triples]


def read_tripinfo(folder: Path) -> dict[str, dict[str, float]]:
    attrs = ["id", "depart", "arrival", "duration", "routeLength", "stopTime"]
    out = {}
    for t in sumolib.xml.parse_fast(str(folder / "tripinfo.xml"), "tripinfo", attrs):
        assert t.id not in out, f"{t.id} twice in tripinfo.xml"
        out[t.id] = {a: float(getattr(t, a)) for a in attrs[1:]}
    return out


def check_tripinfo(folder: Path, tables: dict[str, pd.DataFrame], sc) -> int:
    """SUMO's own record of every aircraft agrees with the controller's tables.
    Returns the number of arrived aircraft checked."""
    step_s, s_mi = sc.flight.step_s, sc.grid.edge_miles
    trips = read_tripinfo(folder)
    ac = tables["aircraft"]
    entered = ac[ac["status"] != "waiting"]
    assert set(trips) == set(entered["aircraft_id"]), "tripinfo lists exactly the entered"
    n = 0
    for a in entered.itertuples(index=False):
        t = trips[a.aircraft_id]
        # inserted at the step before it stands at its origin midpoint
        assert t["depart"] == pytest.approx(a.entry_s - step_s, abs=1e-6), a.aircraft_id
        if a.status != "arrived":
            assert t["arrival"] == -1.0, a.aircraft_id
            continue
        n += 1
        # SUMO stamps the arrival with the step during which it passes the midpoint
        assert a.exit_s - step_s - 1e-6 <= t["arrival"] <= a.exit_s + 1e-6, a.aircraft_id
        assert abs(t["arrival"] / step_s - round(t["arrival"] / step_s)) < 1e-6
        # distance driven by SUMO = the controller's path (a centimetre per cell crossed)
        assert t["routeLength"] == pytest.approx(a.path_miles * MILE_M, abs=0.01 * a.cells)
        # SUMO counts stop time in whole steps: up to one step short per hold
        assert a.hold_s - a.holds * step_s - 1e-6 <= t["stopTime"] <= a.hold_s + 1e-6
    # an aircraft without hold-timeout moves flies exactly its pairs: SPEC lengths
    tv, de = tables["traversals"], tables["decisions"]
    timeouts = set(de.loc[de["reason"] == "hold_timeout", "aircraft_id"])
    for a in entered[entered["status"] == "arrived"].itertuples(index=False):
        if a.aircraft_id in timeouts:
            continue
        rows = tv[tv["aircraft_id"] == a.aircraft_id]
        miles = sum(spec_u(int(i), int(j), s_mi) for i, j in zip(rows["entry_edge"],
                                                               rows["exit_edge"], strict=True))
        assert trips[a.aircraft_id]["routeLength"] == pytest.approx(miles * MILE_M,
                                                                     abs=1.0 * len(rows))
    return n


# -- constructed scenarios ------------------------------------------------------------

HEAD_ON = {
    "name": "headon", "grid": {"rings": 1}, "kt": FIXED_K0,
    "traffic": {"kind": "pairs", "pairs": pairs((0, (-1, 0, 3), (1, 0, 0)),
                                                (0, (1, 0, 0), (-1, 0, 3)))},
}

_UTURN_OPEN = {(-2, 0), (-1, 0), (0, 0), (1, 0), (2, 0),  # the corridor
               (2, -1),  # the pocket Y beside (1, 0), cheap to U-turn in
               (2, -2), (1, -2), (0, -2), (-1, -1)}  # a long, costly detour
UTURN = {
    "name": "uturn", "kt": FIXED_K0,
    "grid": {"rings": 2,
             "closed": [[q, r] for q, r in spec_cells(2) if (q, r) not in _UTURN_OPEN],
             "u_scale": [[2, -1, 0.1], [2, -2, 2.0], [1, -2, 2.0], [0, -2, 2.0],
                         [-1, -1, 2.0]]},
    "traffic": {"kind": "pairs", "pairs": pairs((0, (-2, 0, 3), (2, 0, 0)),
                                                (0, (2, 0, 0), (-2, 0, 3)))},
}

QUEUE = {
    "name": "queue", "grid": {"rings": 1},
    "traffic": {"kind": "pairs", "pairs": pairs((0, (-1, 0, 3), (1, 0, 0)),
                                                (0, (-1, 0, 3), (0, 1, 1)))},
}

# each aircraft's destination cell is the other's origin cell, and they face each other;
# with the exclusions of a hold timeout removed from the whole plan neither can plan
GRIDLOCK = {
    "name": "gridlock", "grid": {"rings": 1}, "end": {"gridlock_s": 300.0},
    "holding": {"exclude_scope": "whole-plan"},
    "traffic": {"kind": "pairs", "pairs": pairs((0, (1, 0, 1), (1, -1, 4)),
                                                (0, (1, -1, 4), (1, 0, 1)))},
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory, hexbridge_cache):
    """Runs each named scenario once per module: name -> (scenario, result, folder, tables)."""
    done: dict[str, tuple] = {}
    base = tmp_path_factory.mktemp("cosim")

    def get(name: str, data: dict | None = None):
        if name not in done:
            sc = scenario_from_dict(data)
            res, folder, tables = run_checked(sc, base / name)
            done[name] = (sc, res, folder, tables)
        return done[name]

    return get


def demo_scenario(**sections):
    data = load_toml(REPO / "scenarios" / "demo.toml")
    for sec, vals in sections.items():
        data[sec] = {**data.get(sec, {}), **vals}
    return data


# -- holding ----------------------------------------------------------------------


def test_head_on_hold_and_hold_timeout_replan(runs):
    sc, res, folder, t = runs("headon", HEAD_ON)
    ac, tv, de, ho = t["aircraft"], t["traversals"], t["decisions"], t["holds"]
    assert res.status == "complete"
    assert list(ac["status"]) == ["arrived", "arrived"]
    # A (a00000, westerly origin, handled first) takes the centre; B holds at (1, 0)
    # edge 3 facing it, A then holds at the centre's edge 0 facing B
    b_hold = ho[(ho["aircraft_id"] == "a00001")].iloc[0]
    assert (b_hold["q"], b_hold["r"], b_hold["held_edge"]) == (1, 0, 3)
    assert b_hold["start_s"] == pytest.approx(1.0 + crossing_s(SQRT3 * 2.5), abs=1e-3)
    a_hold = ho[(ho["aircraft_id"] == "a00000")].iloc[0]
    assert (a_hold["q"], a_hold["r"], a_hold["held_edge"]) == (0, 0, 0)
    # B times out first (it began holding first): a replan from the held edge that
    # excludes the occupied centre; A's own timeout would exclude its destination cell
    to = de[de["reason"] == "hold_timeout"]
    assert len(to) == 1
    row = to.iloc[0]
    assert row["aircraft_id"] == "a00001" and row["held_edge"] == 3
    assert (row["q"], row["r"], row["entry_edge"]) == (1, 0, 0)
    assert row["t_s"] == pytest.approx(math.ceil(b_hold["start_s"] + sc.holding.t_hold_s))
    assert b_hold["end_s"] == row["t_s"]
    centre = sc.make_grid().index[(0, 0)]
    assert list(row["excluded_cells"]) == [centre]
    assert row["exit_edge"] not in (0, 3)  # neither back out nor into the centre
    # A is released the step after B left (1, 0): at once
    b_left = tv[(tv["aircraft_id"] == "a00001") & (tv["q"] == 1) & (tv["r"] == 0)]
    assert a_hold["end_s"] == math.floor(b_left["exit_s"].iloc[0]) + 1.0
    # the hold-timeout move: B flew edge 3 -> new exit inside (1, 0) before leaving it
    hold_move = crossing_s(spec_u(3, int(row["exit_edge"]), 2.5))
    assert b_left["exit_s"].iloc[0] == pytest.approx(row["t_s"] + hold_move, abs=1e-3)
    assert ac.loc[1, "holds"] == 1 and ac.loc[0, "holds"] == 1
    assert check_tripinfo(folder, t, sc) == 2


def test_uturn_is_flown_when_optimal(runs):
    sc, res, folder, t = runs("uturn", UTURN)
    ac, tv, de = t["aircraft"], t["traversals"], t["decisions"]
    assert res.status == "complete"
    assert (ac["status"] == "arrived").all()
    u = tv[tv["entry_edge"] == tv["exit_edge"]]
    assert len(u) == 1, u
    row = u.iloc[0]
    # B, after its hold timeout at (1, 0), went into the pocket (2, -1) and turned back
    assert (row["aircraft_id"], row["q"], row["r"], row["entry_edge"]) == ("a00001", 2, -1, 2)
    s = sc.grid.edge_miles
    assert row["exit_s"] - row["enter_s"] == pytest.approx(crossing_s(4.0 * s), abs=1e-3)
    dec = de[(de["aircraft_id"] == "a00001") & (de["q"] == 2) & (de["r"] == -1)]
    assert list(dec["exit_edge"]) == [2] and list(dec["reason"]) == ["enter"]
    # B's path: every pair at its SPEC length (U-turn 4 s) plus the hold-timeout move
    b = tv[tv["aircraft_id"] == "a00001"].sort_values("exit_s")
    to = de[(de["aircraft_id"] == "a00001") & (de["reason"] == "hold_timeout")].iloc[0]
    miles = 0.0
    for r_ in b.itertuples(index=False):
        if (r_.q, r_.r) == (to["q"], to["r"]) and r_.enter_s <= to["t_s"] <= r_.exit_s:
            miles += spec_u(r_.entry_edge, int(to["held_edge"]), s)
            miles += spec_u(int(to["held_edge"]), r_.exit_edge, s)
        else:
            miles += spec_u(r_.entry_edge, r_.exit_edge, s)
    assert ac.loc[1, "path_miles"] == pytest.approx(miles, abs=1e-4)
    # (2,0) 0-3, (1,0) 0-3 + hold move 3-5, U-turn in (2,-1), (1,0) 5-3, three more 0-3
    assert miles == pytest.approx(5 * SQRT3 * s + 1.5 * s + 4.0 * s + 1.5 * s, abs=1e-9)
    trips = read_tripinfo(folder)
    assert trips["a00001"]["routeLength"] == pytest.approx(miles * MILE_M, abs=0.1)
    check_tripinfo(folder, t, sc)


# -- entry ----------------------------------------------------------------------------


def test_entry_queue_waits_for_the_origin_cell(runs):
    sc, res, folder, t = runs("queue", QUEUE)
    ac, tv = t["aircraft"], t["traversals"]
    assert res.status == "complete" and (ac["status"] == "arrived").all()
    first, second = ac.iloc[0], ac.iloc[1]
    assert first["entry_delay_s"] == pytest.approx(sc.flight.step_s)
    assert second["entry_delay_s"] > sc.flight.step_s
    left = tv[(tv["aircraft_id"] == first["aircraft_id"]) & (tv["q"] == -1) & (tv["r"] == 0)]
    t_left = float(left["exit_s"].iloc[0])
    assert t_left == pytest.approx(1.0 + crossing_s(SQRT3 * 2.5), abs=1e-3)
    # enters once the first has left its origin cell, at the first step it may
    assert t_left <= second["entry_s"] <= t_left + sc.flight.step_s + 1e-9
    assert second["entry_s"] == math.floor(t_left) + 1.0
    ts = t["timeseries"]
    mid = ts[(ts["t_s"] > 1.0) & (ts["t_s"] < math.floor(t_left))]
    assert len(mid) and (mid["waiting"] == 1).all() and (mid["in_airspace"] == 1).all()
    check_tripinfo(folder, t, sc)


# -- gridlock -------------------------------------------------------------------------


def test_constructed_gridlock_is_detected_and_kept(runs):
    sc, res, folder, t = runs("gridlock", GRIDLOCK)
    ac, de = t["aircraft"], t["decisions"]
    assert res.status == "gridlock"
    assert "300 s" in res.message
    # nothing changed cell after both entered at t = 1
    assert res.end_s == 1.0 + sc.end.gridlock_s
    marker = json.loads((folder / "run.json").read_text())
    assert marker["complete"] is True and marker["status"] == "gridlock"
    assert marker["aircraft"] == 2 and marker["arrived"] == 0
    assert list(ac["status"]) == ["gridlock", "gridlock"]
    # both flew to the shared edge and hold there until the end (an open hold)
    reach = 1.0 + crossing_s(SQRT3 * 2.5)
    assert list(ac["holds"]) == [1, 1]
    assert ac["hold_s"].to_numpy() == pytest.approx([res.end_s - reach] * 2, abs=1e-3)
    assert ac["path_miles"].to_numpy() == pytest.approx([SQRT3 * 2.5] * 2, abs=1e-5)
    assert len(t["traversals"]) == 0 and len(t["holds"]) == 0
    assert list(de["reason"]) == ["enter", "enter"]
    kt = t["kt"]  # k_t kept updating every kt.update_s while they held
    assert (kt.groupby("aircraft_id")["t_s"].max() >= res.end_s - sc.kt.update_s).all()
    last = t["timeseries"].iloc[-1]
    assert (last["t_s"], last["in_airspace"], last["holding"]) == (res.end_s, 2, 2)
    trips = read_tripinfo(folder)
    assert set(trips) == {"a00000", "a00001"}
    assert all(v["arrival"] == -1.0 for v in trips.values())


# -- SUMO really flies them -----------------------------------------------------------


@pytest.fixture(scope="module")
def demo(runs):
    return runs("demo", demo_scenario())


def test_demo_scenario_runs_with_invariants(demo):
    sc, res, folder, t = demo
    ac = t["aircraft"]
    assert len(ac) == 30
    assert res.status in ("complete", "gridlock")
    marker = json.loads((folder / "run.json").read_text())
    assert marker["complete"] is True and marker["status"] == res.status
    assert marker["arrived"] == int((ac["status"] == "arrived").sum())
    if res.status == "complete":
        assert (ac["status"] == "arrived").all()
    else:  # the aircraft that never arrived are reported, none dropped
        stuck = ac[ac["status"] != "arrived"]
        assert len(stuck) >= 1 and set(stuck["status"]) <= {"gridlock", "waiting"}
        assert int(t["timeseries"]["in_airspace"].iloc[-1]) == int(
            (ac["status"] == "gridlock").sum())


def test_sumo_tripinfo_matches_the_tables(demo):
    sc, _res, folder, t = demo
    n = check_tripinfo(folder, t, sc)
    assert n >= 20


def test_same_seed_gives_identical_tables(demo, tmp_path):
    sc, _res, folder, _t = demo
    _res2, folder2, _t2 = run_checked(sc, tmp_path / "again")
    names = sorted(p.name for p in folder.glob("*.parquet"))
    assert names == sorted(p.name for p in folder2.glob("*.parquet"))
    assert {"aircraft.parquet", "traversals.parquet", "decisions.parquet",
            "timeseries.parquet", "kt.parquet", "holds.parquet"} <= set(names)
    for name in names:
        a, b = pd.read_parquet(folder / name), pd.read_parquet(folder2 / name)
        pd.testing.assert_frame_equal(a, b, check_exact=True, obj=name)

    def trips(f):
        return [ln for ln in (f / "tripinfo.xml").read_text().splitlines()
                if ln.strip().startswith("<tripinfo ")]

    assert trips(folder) == trips(folder2) and trips(folder)


# -- routing through SUMO ----------------------------------------------------------


DECISION_KEYS = ["aircraft_id", "t_s", "q", "r", "entry_edge", "exit_edge", "reason",
                 "held_edge", "map_records"]


def test_sumo_router_equals_hexbridge_router_without_ties(runs):
    spec = [(q, r) for q, r in spec_cells(2)]
    jitter = [[q, r, 1.0 + 0.003 * k] for k, (q, r) in enumerate(spec)]
    tabs = {}
    for router in ("hexbridge", "sumo"):
        data = demo_scenario(routing={"router": router})
        data["grid"] = {**data["grid"], "u_scale": jitter}
        _sc, _res, _f, t = runs(f"jitter-{router}", data)
        tabs[router] = t
    a, b = tabs["hexbridge"]["decisions"], tabs["sumo"]["decisions"]
    assert len(a) == len(b) and len(a) >= 100
    pd.testing.assert_frame_equal(a[DECISION_KEYS], b[DECISION_KEYS], check_exact=True)
    assert np.allclose(a["path_cost"], b["path_cost"], rtol=1e-6, atol=0)
    assert [list(x) for x in a["excluded_cells"]] == [list(x) for x in b["excluded_cells"]]
    pd.testing.assert_frame_equal(tabs["hexbridge"]["traversals"], tabs["sumo"]["traversals"])


def test_sumo_router_ties_on_the_paper_grid(runs):
    """Default settings (tie-rich): the runs agree decision by decision until the first
    exit-edge difference, which is a tie (same state, same optimal cost, more than one
    tied exit): the hexbridge router draws among the tied exits, SUMO's own choice
    stands. check_tables has replayed every decision of both runs against the model's
    router and found each exit among the tied ones."""
    out = {}
    for router in ("hexbridge", "sumo"):
        sc = load_scenario(REPO / "scenarios" / "paper.toml",
                           {"end.max_time_s": 600.0, "routing.router": router})
        out[router] = runs(f"paper600-{router}", sc.to_dict())[3]["decisions"]
    a, b = out["hexbridge"], out["sumo"]
    n = min(len(a), len(b))
    k = next((k for k in range(n) if a["exit_edge"].iat[k] != b["exit_edge"].iat[k]), n)
    # every decision before the first real tie (more than one tied exit) agrees
    first_tie = int((a["n_tied"] >= 2).to_numpy().argmax())
    assert k >= first_tie, (k, first_tie)
    assert a["n_tied"].iat[k] >= 2 and b["n_tied"].iat[k] >= 2
    same = ["aircraft_id", "t_s", "q", "r", "entry_edge", "reason", "map_records"]
    pd.testing.assert_frame_equal(a[DECISION_KEYS].iloc[:k], b[DECISION_KEYS].iloc[:k])
    assert np.allclose(a["path_cost"].iloc[:k], b["path_cost"].iloc[:k], rtol=1e-6, atol=0)
    assert k < n, "expected a tie broken differently by SUMO"
    # SUMO's own choice stands, and it is always one of the model's tied exits
    assert all(int(j) in {int(e) for e in ts} for j, ts in zip(b["exit_edge"], b["tied_exits"],
                                                                strict=True))
    for c in same:
        assert a[c].iat[k] == b[c].iat[k], c
    assert a["path_cost"].iat[k] == pytest.approx(b["path_cost"].iat[k], rel=1e-6)


# -- shipped scenarios ------------------------------------------------------------


@pytest.mark.slow
def test_paper_scenario_first_12000_s(runs):
    data = load_toml(REPO / "scenarios" / "paper.toml")
    data["end"] = {**data["end"], "max_time_s": 12000.0}
    sc, res, folder, t = runs("paper", data)
    ac = t["aircraft"]
    assert res.status in ("max_time", "complete", "gridlock")
    assert len(ac) == 279 == sum(sc.traffic.batch_sizes)
    assert set(ac["status"]) <= {"arrived", "in_airspace", "gridlock", "waiting"}
    # every release happened before 12000 s: each aircraft entered or is counted waiting
    assert (ac["release_s"] <= 11500.0).all()
    last = t["timeseries"].iloc[-1]
    counts = ac["status"].value_counts()
    assert int(last["arrived"]) == counts.get("arrived", 0)
    assert int(last["in_airspace"]) == counts.get("in_airspace", 0) + counts.get("gridlock", 0)
    assert int(last["waiting"]) == counts.get("waiting", 0)
    assert counts.get("arrived", 0) >= 100
    check_tripinfo(folder, t, sc)


# -- the invariant checker catches broken tables -----------------------------------


def _copy(tables):
    return {k: v.copy(deep=True) for k, v in tables.items()}


def _shift_aircraft(t, aid, dt):
    """Move every time of one aircraft by dt (its release stays)."""
    ac = t["aircraft"]
    m = ac["aircraft_id"] == aid
    for c in ("entry_s", "exit_s"):
        ac.loc[m, c] += dt
    ac.loc[m, "entry_delay_s"] += dt
    for name, cols in (("traversals", ("enter_s", "exit_s")), ("decisions", ("t_s",)),
                       ("kt", ("t_s",)), ("holds", ("start_s", "end_s"))):
        df = t[name]
        mm = df["aircraft_id"] == aid
        for c in cols:
            df.loc[mm, c] += dt


def test_checker_catches_capacity_breach(runs):
    sc, _res, _f, t = runs("queue", QUEUE)
    t = _copy(t)
    ac = t["aircraft"]
    delay = float(ac.loc[1, "entry_s"] - ac.loc[0, "entry_s"])
    _shift_aircraft(t, "a00001", -math.floor(delay / 2))
    with pytest.raises(InvariantError, match=r"^capacity: aircraft a00001 cell \(-1, 0\) t="):
        check_tables(t, sc, sc.make_grid(), TOL_S)


def _mutate_exit_edge(t):
    tv = t["traversals"]
    k = tv.index[(tv["aircraft_id"] == "a00000")][1]
    tv.loc[k, "exit_edge"] = (tv.loc[k, "exit_edge"] + 1) % 6
    return "continuity", "a00000"


def _mutate_path_cost(t):
    de = t["decisions"]
    k = de.index[-1]
    de.loc[k, "path_cost"] *= 1.0 + 1e-4
    return "decision", de.loc[k, "aircraft_id"]


def _mutate_decided_exit(t):
    de = t["decisions"]
    k = de.index[de["aircraft_id"] == "a00002"][0]
    de.loc[k, "exit_edge"] = (de.loc[k, "exit_edge"] + 2) % 6
    return "decisions", "a00002"


def _mutate_drop_aircraft(t):
    t["aircraft"] = t["aircraft"].iloc[1:].reset_index(drop=True)
    return "conservation", None


def _mutate_path_miles(t):
    ac = t["aircraft"]
    k = ac.index[ac["status"] == "arrived"][0]
    ac.loc[k, "path_miles"] += 0.01
    return "flight", ac.loc[k, "aircraft_id"]


def _mutate_hold_end(t):
    ho = t["holds"]
    ho.loc[ho.index[0], "end_s"] += 3.0
    return "holding", ho.loc[ho.index[0], "aircraft_id"]


def _mutate_entropy(t):
    ts = t["timeseries"]
    ts.loc[ts.index[-1], "entropy"] += 0.01
    return "pattern map", None


def _mutate_kt(t):
    de = t["decisions"]
    k = de.index[5]
    de.loc[k, "k_t"] += 0.5
    return "k_t", de.loc[k, "aircraft_id"]


def _mutate_map_records(t):
    de = t["decisions"]
    aid = de["aircraft_id"].value_counts().index[0]  # the aircraft with most decisions
    k = de.index[(de["aircraft_id"] == aid) & (de["reason"] == "enter")][2]
    de.loc[k, "map_records"] -= 1
    return "pattern map", aid


MUTATIONS = [_mutate_exit_edge, _mutate_path_cost, _mutate_decided_exit,
             _mutate_drop_aircraft, _mutate_path_miles, _mutate_hold_end, _mutate_entropy,
             _mutate_kt, _mutate_map_records]


@pytest.mark.parametrize("mutate", MUTATIONS, ids=[m.__name__[8:] for m in MUTATIONS])
def test_checker_catches_broken_demo_tables(demo, mutate):
    sc, _res, _f, tables = demo
    t = _copy(tables)
    kind, aid = mutate(t)
    with pytest.raises(InvariantError) as exc:
        check_tables(t, sc, sc.make_grid(), TOL_S)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{kind}: aircraft "), msg
    if aid is not None:
        assert f"aircraft {aid} cell (" in msg, msg
    assert " t=" in msg


def test_checker_catches_wrong_exclusions(runs):
    sc, _res, _f, tables = runs("headon", HEAD_ON)
    t = _copy(tables)
    de = t["decisions"]
    k = de.index[de["reason"] == "hold_timeout"][0]
    de.at[k, "excluded_cells"] = np.array([], dtype=np.int64)
    with pytest.raises(InvariantError, match=r"^holding: aircraft a00001 cell \(1, 0\) t=214"):
        check_tables(t, sc, sc.make_grid(), TOL_S)
    t = _copy(tables)
    sc2 = scenario_from_dict({**copy.deepcopy(sc.to_dict()),
                              "holding": {**sc.to_dict()["holding"], "t_hold_s": 200.0}})
    with pytest.raises(InvariantError, match=r"^holding: .*t_hold_s is 200"):
        check_tables(t, sc2, sc2.make_grid(), TOL_S)
