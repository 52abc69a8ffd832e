"""The controller's shortcuts change nothing: each is switched off and the run compared
table for table (real SUMO, the 19-cell demo airspace).

* k_t without positions when every range disc covers the whole airspace;
* a holder's position read once while it stands at its stop;
* setRoute only when the route from the next cell on changed;
* the last decision's cost array used again when the view and k_t are the same;
* SUMO advanced several steps at once to the next step the controller must act;
* the compiled kernels (Dijkstra and cost array) instead of scipy's search and
  numpy's costs (hold timeouts and exclusions included).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pandas as pd
import pytest

import hexbridge.model.costs as costs_mod
import hexbridge.model.router as router_mod
import hexbridge.sim.kt_schedule as kt_schedule_mod
from hexbridge.model.config import load_scenario
from hexbridge.model.geometry import HexGrid
from hexbridge.sim.controller import Controller
from hexbridge.sim.planner import Planner
from hexbridge.sim.run import run_scenario
from hexbridge.sim.vehicles import Vehicles

pytestmark = pytest.mark.sumo

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"
TABLES = ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds")


def demo(**over):
    return load_scenario(DEMO, {"end.max_time_s": 6000.0, **over})


def tables(folder: Path) -> dict[str, pd.DataFrame]:
    return {t: pd.read_parquet(folder / f"{t}.parquet") for t in TABLES}


def assert_same_run(a: Path, b: Path) -> None:
    ta, tb = tables(a), tables(b)
    for name in TABLES:
        pd.testing.assert_frame_equal(ta[name], tb[name], check_exact=True, obj=name)
    assert (a / "routes.rou.xml").read_text() == (b / "routes.rou.xml").read_text()


@pytest.mark.parametrize(("rings", "range_miles", "whole"), [
    # the cells reach 23.85 mi from the centre (+ 0.01 mi margin), the reference
    # disc has the same radius: the shortcut needs R_s >= 2 x 23.86 = 47.72 mi
    (5, 50.0, True),    # the paper
    (5, 48.0, True),
    (5, 47.5, False),   # two aircraft at opposite corners can be 47.7 mi apart
    (5, 35.0, False),
    (2, 25.0, True),    # 19 cells: reach 10.90 mi
    (2, 21.5, False),
])
def test_whole_airspace_density_is_used_only_where_every_disc_covers_it(
        rings, range_miles, whole):
    sc = load_scenario(DEMO, {"grid.rings": rings, "kt.range_miles": range_miles})
    ctl = Controller(sc, sumo=None, grid=HexGrid(rings, 2.5))
    assert ctl.kt.whole_airspace is whole


def test_whole_airspace_density_equals_the_one_from_positions(tmp_path, hexbridge_cache,
                                                               monkeypatch):
    sc = demo()  # 19 cells, R_s = 50 mi: the shortcut applies
    fast, _ = run_scenario(sc, tmp_path / "fast", check_invariants=False)
    monkeypatch.setattr(kt_schedule_mod, "POS_MARGIN_MI", 1.0e6)  # no shortcut: positions
    slow, _ = run_scenario(sc, tmp_path / "slow", check_invariants=False)
    assert len(fast.kt_history) > 50
    assert_same_run(tmp_path / "fast", tmp_path / "slow")


def test_holders_stand_still_and_their_cached_position_changes_nothing(
        tmp_path, hexbridge_cache, monkeypatch):
    # R_s = 5 mi: densities need positions; with check_invariants every cached holder
    # position is read again from SUMO and compared (an InvariantError if it moved)
    sc = demo(**{"kt.range_miles": 5.0})
    checked, _ = run_scenario(sc, tmp_path / "checked", check_invariants=True)
    assert len(checked.holds) > 5
    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)
    cached, _ = run_scenario(sc, tmp_path / "cached", check_invariants=False)
    assert_same_run(tmp_path / "checked", tmp_path / "cached")


def test_skipping_unchanged_routes_changes_nothing(tmp_path, hexbridge_cache, monkeypatch):
    sc = demo()
    original_start = Vehicles.start_segment
    fast, _ = run_scenario(sc, tmp_path / "fast", check_invariants=False)

    def always_set(self, a, edges_after, n_seg):  # forget what SUMO has: set every route
        original_start(self, a, edges_after, n_seg)
        a.route_after = None

    monkeypatch.setattr(Vehicles, "start_segment", always_set)
    slow, _ = run_scenario(sc, tmp_path / "slow", check_invariants=False)
    assert_same_run(tmp_path / "fast", tmp_path / "slow")
    assert fast.timings["routes_unchanged"] > 20
    assert slow.timings["routes_unchanged"] == 0


@pytest.mark.parametrize("over", [
    {},  # R_s covers the airspace: samples and k_t updates are controller-only steps
    {"kt.mode": "fixed", "kt.value": 3.0},  # the same
    {"kt.range_miles": 5.0, "holding.t_hold_s": 60.0},  # k_t needs SUMO's positions
    # entrants waiting while holders are about: the self-limitation rule (the airspace
    # full), and the density rule at the origins (an entrant looks again every step)
    {"holding.max_in_airspace": 6},
    {"holding.max_density_at_origin": 0.01, "kt.range_miles": 8.0},
    # hold timeouts in plenty, holders that wait for any neighbour to change (every
    # neighbour occupied at the timeout), and the other exclusion policy
    {"holding.t_hold_s": 20.0, "holding.max_in_airspace": 12},
    {"holding.policy": "exclude-waited", "holding.t_hold_s": 30.0,
     "holding.max_in_airspace": 10},
])
def test_event_stepping_equals_stepping_every_second(tmp_path, hexbridge_cache, over):
    # SUMO advanced to the next step the controller must act at (samples and k_t
    # updates that need no SUMO state done in between by the controller alone),
    # against SUMO advanced one step at a time with every aircraft looked at every step
    sc = demo(**over)
    event, _ = run_scenario(sc, tmp_path / "event", check_invariants=False)
    every, _ = run_scenario(sc, tmp_path / "every", check_invariants=False, stepping="every")
    assert len(event.holds) > 5
    assert_same_run(tmp_path / "event", tmp_path / "every")
    # an entrant held back by the origin density looks again at every step
    fewer = 0.7 if "holding.max_density_at_origin" in over else 0.5
    assert event.timings["sumo_steps"] < every.timings["sumo_steps"] * fewer


@pytest.mark.parametrize("over", [{}, {"kt.mode": "fixed", "kt.value": 3.0},
                                  {"routing.view": "none"}])
def test_reusing_the_last_cost_array_changes_nothing(tmp_path, hexbridge_cache, monkeypatch,
                                                     over):
    sc = demo(**over)
    fast, _ = run_scenario(sc, tmp_path / "fast", check_invariants=False)

    def always_compute(self, now, kt):
        view = self.routing_view(now)
        return view, self.cost_array(now, kt, view)

    monkeypatch.setattr(Planner, "view_and_costs", always_compute)
    slow, _ = run_scenario(sc, tmp_path / "slow", check_invariants=False)
    assert fast.timings["costs_reused"] > 0
    assert slow.timings["costs_reused"] == 0
    assert_same_run(tmp_path / "fast", tmp_path / "slow")


@pytest.mark.parametrize("over", [{}, {"holding.policy": "exclude-waited"},
                                  {"routing.view": "none", "kt.mode": "fixed", "kt.value": 4.0}])
def test_the_compiled_kernels_change_nothing(tmp_path, hexbridge_cache, monkeypatch, over):
    sc = demo(**{"holding.t_hold_s": 60.0, **over})  # many hold timeouts: first arcs, exclusions
    assert router_mod.DEFAULT_DIJKSTRA == "compiled"
    assert costs_mod._cell_costs_counts is not None
    assert costs_mod._hold_costs_counts is not None
    fast, _ = run_scenario(sc, tmp_path / "compiled", check_invariants=False)
    monkeypatch.setattr(router_mod, "DEFAULT_DIJKSTRA", "scipy")
    monkeypatch.setattr(costs_mod, "_cell_costs_counts", None)
    monkeypatch.setattr(costs_mod, "_hold_costs_counts", None)
    slow, _ = run_scenario(sc, tmp_path / "scipy", check_invariants=False)
    timeouts = [d for d in fast.decisions if d["reason"] == "hold_timeout"]
    assert len(timeouts) > 5
    assert sum(len(d["excluded_cells"]) for d in timeouts) > 0
    assert_same_run(tmp_path / "compiled", tmp_path / "scipy")
    used = {name: tomllib.loads((tmp_path / name / "config.resolved.toml").read_text())[
        "versions"] for name in ("compiled", "scipy")}
    assert (used["compiled"]["router_search"], used["compiled"]["cost_kernels"]) == (
        "compiled", "compiled")
    assert (used["scipy"]["router_search"], used["scipy"]["cost_kernels"]) == ("scipy", "numpy")


@pytest.mark.parametrize("on_before", [True, False])
def test_the_collector_is_off_in_the_loop_and_as_before_after_it(tmp_path, hexbridge_cache,
                                                                  on_before):
    import gc

    seen: set[bool] = set()
    was = gc.isenabled()
    try:
        if not on_before:
            gc.disable()
        run_scenario(demo(**{"end.max_time_s": 300.0}), tmp_path / "run",
                     progress=lambda t, n, total: seen.add(gc.isenabled()))
        after = gc.isenabled()
    finally:
        gc.enable() if was else gc.disable()
    assert seen == {False}
    assert after is on_before
