"""Fleet classes, direct (non-equipped) aircraft and density-limited entry
(docs/model.md, Extensions), on real SUMO: every run checks its invariants (conftest), direct
aircraft's decisions included (k_t = 0, decided at entry and hold timeouts only,
flown as planned)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.errors import ConfigError, InvariantError
from hexbridge.model.config import load_scenario, scenario_from_dict
from hexbridge.model.kt import centre_area
from hexbridge.outputs import load_tables
from hexbridge.sim.run import run_scenario
from hexbridge.verify.invariants import check_tables

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"
PAPER = REPO / "scenarios" / "paper.toml"

MIXED = [
    {"name": "jet", "share": 0.4, "speed_mph": 300.0, "behaviour": "ownship"},
    {"name": "prop", "share": 0.6, "speed_mph": 150.0, "speed_spread_mph": 40.0,
     "behaviour": "direct"},
]


def demo(**over):
    return load_scenario(DEMO, {"end.max_time_s": 8000.0, **over})


# -- configuration -------------------------------------------------------------------


@pytest.mark.parametrize(("classes", "step", "field"), [
    ([{"name": "a", "share": 0.5, "speed_mph": 250.0},
      {"name": "b", "share": 0.4, "speed_mph": 250.0}], 1.0, "fleet.classes: the shares"),
    ([{"name": "a", "share": 1.0, "speed_mph": 0.0}], 1.0, "fleet.classes[0].speed_mph"),
    ([{"name": "a", "share": 1.0, "speed_mph": 250.0, "behaviour": "tcas"}], 1.0,
     "fleet.classes[0].behaviour"),
    ([{"name": "a", "share": 1.0, "speed_mph": 100.0, "speed_spread_mph": 120.0}], 1.0,
     "fleet.classes[0].speed_spread_mph"),
    ([{"name": "a", "share": 0.5, "speed_mph": 100.0},
      {"name": "b", "share": 0.5, "speed_mph": 700.0, "speed_spread_mph": 100.0}], 10.0,
     "flight.step_s (fleet class 'b')"),
    ([{"name": "a", "share": 1.0}], 1.0, "fleet.classes[0].speed_mph: missing"),
    ([{"name": "a b", "share": 1.0, "speed_mph": 250.0}], 1.0, "fleet.classes[0].name"),
    ([{"name": "a", "share": 1.0, "speed_mph": 250.0, "colour": "red"}], 1.0,
     "fleet.classes[0].colour: unknown key"),
])
def test_bad_fleets_get_one_line_errors_naming_the_field(classes, step, field):
    with pytest.raises(ConfigError) as e:
        scenario_from_dict({"flight": {"step_s": step}, "fleet": {"classes": classes}})
    msg = str(e.value)
    assert msg.startswith(field), msg
    assert "\n" not in msg


def test_the_step_check_uses_the_fastest_speed_of_the_fleet():
    # 10 s is below the shortest crossing at 300 mph (25.98 s) but above it at 1000 mph
    scenario_from_dict({"flight": {"step_s": 10.0},
                        "fleet": {"classes": [{"name": "a", "share": 1, "speed_mph": 300}]}})
    with pytest.raises(ConfigError, match=r"^flight\.step_s .*7\.79 s at 1000 mph"):
        scenario_from_dict({"flight": {"step_s": 10.0}, "fleet": {"classes": [
            {"name": "a", "share": 0.5, "speed_mph": 300},
            {"name": "b", "share": 0.5, "speed_mph": 900, "speed_spread_mph": 100}]}})


def test_max_density_at_origin_must_be_a_number_at_least_0():
    with pytest.raises(ConfigError, match=r"^holding\.max_density_at_origin: must be"):
        scenario_from_dict({"holding": {"max_density_at_origin": -0.1}})


def test_a_fleet_survives_the_resolved_config(tmp_path):
    from hexbridge.model.config import dump_toml

    sc = demo(**{"fleet.classes": MIXED})
    p = tmp_path / "sc.toml"
    p.write_text(dump_toml(sc.to_dict()))
    assert load_scenario(p) == sc


# -- runs ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory, hexbridge_cache):
    out = tmp_path_factory.mktemp("mixed")
    sc = demo(**{"fleet.classes": MIXED, "seed": 4})
    res, _ = run_scenario(sc, out / "hexbridge")
    res_sumo, _ = run_scenario(load_scenario(DEMO, {"end.max_time_s": 8000.0, "seed": 4,
                                                    "fleet.classes": MIXED,
                                                    "routing.router": "sumo"}),
                               out / "sumo")
    run_scenario(demo(seed=4), out / "plain")
    run_scenario(demo(seed=4, **{"fleet.classes": MIXED[:1] + [
        {**MIXED[1], "behaviour": "ownship", "speed_mph": 260.0}]}), out / "other-fleet")
    return sc, out, res, res_sumo


def test_a_seed_keeps_its_traffic_whatever_the_fleet(mixed_run):
    _sc, out, _res, _ = mixed_run
    keys = ["aircraft_id", "release_s", "origin_q", "origin_r", "origin_edge", "dest_q",
            "dest_r", "dest_edge"]
    plain = pd.read_parquet(out / "plain" / "aircraft.parquet")
    for other in ("hexbridge", "sumo", "other-fleet"):
        ac = pd.read_parquet(out / other / "aircraft.parquet")
        pd.testing.assert_frame_equal(ac[keys], plain[keys], check_exact=True)
    # the class draws are their own stream: the same classes under another fleet's speeds
    a = pd.read_parquet(out / "hexbridge" / "aircraft.parquet")
    b = pd.read_parquet(out / "other-fleet" / "aircraft.parquet")
    assert (a["class"] == b["class"]).all()
    assert set(plain["class"]) == {"ownship"}
    assert (plain["speed_mph"] == 250.0).all() and (plain["behaviour"] == "ownship").all()


def test_classes_and_speeds_are_drawn_as_configured(mixed_run):
    _sc, out, _res, _ = mixed_run
    ac = pd.read_parquet(out / "hexbridge" / "aircraft.parquet")
    assert set(ac["class"]) == {"jet", "prop"}
    jet, prop = ac[ac["class"] == "jet"], ac[ac["class"] == "prop"]
    assert (jet["speed_mph"] == 300.0).all() and (jet["behaviour"] == "ownship").all()
    assert prop["speed_mph"].between(110.0, 190.0).all()
    assert prop["speed_mph"].nunique() == len(prop)  # a uniform draw per aircraft
    assert (prop["behaviour"] == "direct").all()
    # reproducible for the seed
    again = pd.read_parquet(out / "sumo" / "aircraft.parquet")
    pd.testing.assert_series_equal(ac["speed_mph"], again["speed_mph"], check_exact=True)


def test_crossing_times_are_distance_over_the_aircraft_speed(mixed_run):
    _sc, out, _res, _ = mixed_run
    for mode in ("hexbridge", "sumo"):
        ac = pd.read_parquet(out / mode / "aircraft.parquet")
        free = ac[(ac["status"] == "arrived") & (ac["holds"] == 0)]
        assert len(free) > 10
        expected = free["path_miles"] / free["speed_mph"] * 3600.0
        assert np.allclose(free["travel_s"], expected, rtol=0, atol=1e-6)
        # SUMO agrees: each class is its own vehicle type, at its own speed
        trips = {t.get("id"): t for t in ET.parse(out / mode / "tripinfo.xml").getroot()}
        for aid, cls, travel in zip(free["aircraft_id"], free["class"], free["travel_s"],
                                    strict=True):
            # SUMO names a vehicle's own copy of its type "type@vehicle" (speed set)
            assert trips[aid].get("vType").split("@")[0] == f"hexbridge_aircraft_{cls}"
            # inserted at the origin midpoint, arriving at the destination's: SUMO's
            # duration is the travel time to within its step
            assert abs(float(trips[aid].get("duration")) - travel) <= 2.0
    types = {t.get("vType").split("@")[0]
             for t in ET.parse(out / "hexbridge" / "tripinfo.xml").getroot()}
    assert {"hexbridge_aircraft_jet", "hexbridge_aircraft_prop"} <= types


def test_direct_aircraft_decide_only_at_entry_and_hold_timeouts(mixed_run):
    _sc, out, res, res_sumo = mixed_run
    for r, mode in ((res, "hexbridge"), (res_sumo, "sumo")):
        t = load_tables(out / mode)
        ac, de, tv, kt = t["aircraft"], t["decisions"], t["traversals"], t["kt"]
        direct = set(ac.loc[ac["behaviour"] == "direct", "aircraft_id"])
        d = de[de["aircraft_id"].isin(direct)]
        entered = ac[ac["aircraft_id"].isin(direct) & ac["entry_s"].notna()]
        assert (d["k_t"] == 0.0).all()
        assert set(d["reason"]) <= {"enter", "hold_timeout"}
        assert (d["reason"] == "enter").sum() == len(entered)  # one plan at entry each
        # they are recorded in the pattern map and occupy cells like any aircraft
        assert tv["aircraft_id"].isin(direct).sum() == entered["cells"].sum() - (
            entered["status"] != "arrived").sum()
        assert not kt["aircraft_id"].isin(direct).any()
        own = ac.loc[ac["behaviour"] == "ownship", "aircraft_id"]
        assert de["aircraft_id"].isin(own).sum() > len(own)  # ownships replan per cell
        assert r.status == "complete"
    # somebody held and timed out, so the hold-timeout rule was exercised for both kinds
    assert (res.holds and any(h["aircraft_id"] in direct for h in res.holds))


def test_the_checker_catches_a_direct_aircraft_that_leaves_its_plan(mixed_run):
    sc, out, _res, _ = mixed_run
    t = load_tables(out / "hexbridge")
    check_tables(t, sc, sc.make_grid(), 1e-6)
    de = t["decisions"].copy()
    direct = set(t["aircraft"].loc[t["aircraft"]["behaviour"] == "direct", "aircraft_id"])
    k = next(i for i in range(len(de)) if de["aircraft_id"].iat[i] in direct
             and len(de["plan_exits"].iat[i]) > 2)
    plan = list(de["plan_exits"].iat[k])
    plan[1] = (plan[1] + 1) % 6
    de.at[k, "plan_exits"] = plan
    with pytest.raises(InvariantError, match="its plan says edge|plan does not reach|"
                                             "enters through edge"):
        check_tables({**t, "decisions": de}, sc, sc.make_grid(), 1e-6)
    # and a direct aircraft that decided like an ownship (k_t of the curve)
    de = t["decisions"].copy()
    de.loc[de["aircraft_id"].isin(direct), "k_t"] = 1.5
    with pytest.raises(InvariantError, match="k_t"):
        check_tables({**t, "decisions": de}, sc, sc.make_grid(), 1e-6)


def test_the_report_splits_by_class(mixed_run):
    from hexbridge.report.study.fleet import class_table

    _sc, out, _res, _ = mixed_run
    ac = pd.read_parquet(out / "hexbridge" / "aircraft.parquet")
    tab = class_table(ac.assign(config="c", seed=4))
    assert set(tab["class"]) == {"jet", "prop"}
    for _k, row in tab.iterrows():
        sub = ac[(ac["class"] == row["class"]) & (ac["status"] == "arrived")]
        assert math.isclose(row["mean_travel_s"], sub["travel_s"].mean())
        assert row["holds_per_aircraft"] == pytest.approx(
            ac.loc[ac["class"] == row["class"], "holds"].mean())


# -- density-limited entry -----------------------------------------------------------


def test_density_at_origin_limits_entry_on_the_whole_airspace(tmp_path, hexbridge_cache):
    # R_s = 50 mi covers the paper grid: the density is (aircraft in the airspace) /
    # 1786.78 sq mi at every origin, so 0.012 admits while fewer than 21.4 are inside
    sc = load_scenario(PAPER, {"holding.max_density_at_origin": 0.012,
                               "end.max_time_s": 6000.0})
    res, out = run_scenario(sc, tmp_path / "d")
    area = centre_area(sc.make_grid(), 50.0)
    ts = pd.read_parquet(out / "timeseries.parquet")
    cap = math.floor(0.012 * area - 1e-9) + 1
    assert ts["in_airspace"].max() == cap  # reached, never passed
    off, out_off = run_scenario(load_scenario(PAPER, {"end.max_time_s": 6000.0}),
                                tmp_path / "off")
    delay = pd.read_parquet(out / "aircraft.parquet")["entry_delay_s"].mean()
    delay_off = pd.read_parquet(out_off / "aircraft.parquet")["entry_delay_s"].mean()
    assert delay > delay_off
    # combined with max_in_airspace: the stricter rule binds
    sc2 = load_scenario(PAPER, {"holding.max_density_at_origin": 0.012,
                                "holding.max_in_airspace": 15, "end.max_time_s": 6000.0})
    _res2, out2 = run_scenario(sc2, tmp_path / "both")
    assert pd.read_parquet(out2 / "timeseries.parquet")["in_airspace"].max() == 15


def test_density_at_origin_counts_aircraft_within_range_of_the_origin(tmp_path,
                                                                     hexbridge_cache):
    # R_s = 5 mi on the demo grid: only aircraft near the origin count, from SUMO's
    # positions; SUMO stepping every second gives the same run as event stepping
    over = {"kt.range_miles": 5.0, "holding.max_density_at_origin": 0.02,
            "traffic.batch_sizes": [20, 20, 20]}
    sc = demo(**over)
    event, e_out = run_scenario(sc, tmp_path / "event", check_invariants=False)
    every, v_out = run_scenario(sc, tmp_path / "every", check_invariants=False,
                                stepping="every")
    for name in ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds"):
        pd.testing.assert_frame_equal(pd.read_parquet(e_out / f"{name}.parquet"),
                                      pd.read_parquet(v_out / f"{name}.parquet"),
                                      check_exact=True, obj=name)
    off, o_out = run_scenario(demo(**{k: v for k, v in over.items()
                                      if k != "holding.max_density_at_origin"}),
                              tmp_path / "off", check_invariants=False)
    d_on = pd.read_parquet(e_out / "aircraft.parquet")["entry_delay_s"]
    d_off = pd.read_parquet(o_out / "aircraft.parquet")["entry_delay_s"]
    assert not d_on.equals(d_off)  # the rule held aircraft back
    # the rule checked by hand at every entry: the aircraft within 5 mi of the origin
    # midpoint at the admitting step (from SUMO's fcd positions) stay below 0.02 x area
    sc_fcd = demo(**over, **{"output.fcd": True})
    _r, f_out = run_scenario(sc_fcd, tmp_path / "fcd", check_invariants=False)
    assert _density_violations(sc_fcd, f_out) == 0
    # the check has teeth: without the rule, aircraft enter next to others
    _r, f_off = run_scenario(demo(**{**over, "holding.max_density_at_origin": 0.0,
                                     "output.fcd": True}), tmp_path / "fcd-off",
                             check_invariants=False)
    assert _density_violations(sc_fcd, f_off) >= 3


def _density_violations(sc, out: Path) -> int:
    """The entries at which the aircraft surely in the airspace at the admitting step T
    (entered by T, not out by T + step) within R_s of the origin midpoint, at their fcd
    positions at T (a lower bound of what the controller counted), reach the limit."""
    from hexbridge.model.geometry import MILE_M
    from hexbridge.model.kt import _clipped_areas

    g, dt, r_s = sc.make_grid(), sc.flight.step_s, sc.kt.range_miles
    limit = sc.holding.max_density_at_origin
    ac = pd.read_parquet(out / "aircraft.parquet")
    pos: dict[float, dict[str, tuple[float, float]]] = {}
    for _ev, el in ET.iterparse(out / "fcd.xml"):
        if el.tag == "timestep":
            pos[float(el.get("time"))] = {
                v.get("id"): (float(v.get("x")) / MILE_M, float(v.get("y")) / MILE_M)
                for v in el.findall("vehicle")}
            el.clear()
    entry, exit_ = ac["entry_s"].to_numpy(), ac["exit_s"].fillna(math.inf).to_numpy()
    ids = ac["aircraft_id"].to_numpy()
    n_checked = bad = 0
    for a in ac[ac["entry_s"].notna()].itertuples():
        T = a.entry_s - dt
        c = g.index[(a.origin_q, a.origin_r)]
        x, y = g.midpoints[c, a.origin_edge]
        area = float(_clipped_areas(g, np.array([[x, y]]), r_s)[0])
        sure = ids[(entry <= T + 1e-6) & (exit_ > T + dt + 1e-6)]
        # SUMO's fcd labels the state after step t -> t + dt with t: the state at T is
        # labelled T - dt (an entrant added at T stands at its origin under label T)
        at = pos.get(T - dt, {})
        assert all(v in at for v in sure)
        n = sum(math.hypot(at[v][0] - x, at[v][1] - y) <= r_s - 1e-4 for v in sure)
        bad += n / area >= limit
        n_checked += 1
    assert n_checked >= 20
    return bad


def test_the_extensions_example_of_the_docs_is_a_valid_scenario():
    import re
    import tomllib

    text = (REPO / "docs" / "running.md").read_text(encoding="utf-8")  # "Scenarios"
    block = next(b for b in re.findall(r"```toml\n(.*?)```", text, re.S)
                 if "fleet.classes" in b)
    sc = scenario_from_dict(tomllib.loads(block))
    assert [c.behaviour for c in sc.fleet.classes] == ["ownship", "direct"]
    assert sc.holding.max_density_at_origin == 0.02 and sc.grid.origin_lonlat


TINY_FLEET_STUDY = """
name = "fleet-tiny"
seeds = 2

[base]
grid = { rings = 2 }
traffic = { kind = "batches", batch_sizes = [8, 8], batch_times_s = [0.0, 400.0] }
end = { max_time_s = 5000.0 }

[configs.mixed]
"fleet.classes" = [
    { name = "own", share = 0.5, speed_mph = 250.0, behaviour = "ownship" },
    { name = "dir", share = 0.5, speed_mph = 200.0, behaviour = "direct" },
]

[configs.plain]
"kt.mode" = "adaptive"
"""


def test_a_study_report_of_a_mixed_fleet_splits_by_class(tmp_path, hexbridge_cache):
    import hexbridge
    from hexbridge.report import write_report

    path = tmp_path / "tiny.toml"
    path.write_text(TINY_FLEET_STUDY)
    res = hexbridge.run_study(path, tmp_path / "study", workers=1)
    assert len(res.table) == 4
    rep = write_report([tmp_path / "study"], tmp_path / "rep")
    classes = pd.read_csv(tmp_path / "rep" / "classes.csv")
    assert set(zip(classes["config"], classes["class"], strict=True)) == {
        ("mixed", "own"), ("mixed", "dir"), ("plain", "ownship")}
    assert "By fleet class" in rep.html.read_text()
    ac = pd.concat([pd.read_parquet(p) for p in (tmp_path / "study" / "runs").glob(
        "mixed-s*/aircraft.parquet")])
    d = classes[classes["class"] == "dir"].iloc[0]
    assert d["aircraft"] == int((ac["class"] == "dir").sum())
    assert math.isclose(d["holds_per_aircraft"], ac.loc[ac["class"] == "dir", "holds"].mean())
