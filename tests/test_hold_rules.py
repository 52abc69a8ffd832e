"""The hold-timeout scope, the stall rule and the tie rules, on real SUMO (docs/model.md
sections 4 to 6).

Every run goes through ``run_scenario`` with the controller's run-time checks on and
its tables checked by ``check_tables``, which replays every routing decision under
the run's own ``holding.exclude_scope`` and ``routing.tie_break``.

* two aircraft, each in the other's destination cell, facing each other: under
  ``next-cell`` both get out (and the plan of the first timeout passes through the
  other's cell, occupied at decision time); under ``whole-plan`` neither can plan
  and the run ends ``gridlock`` (or ``stalled`` when ``end.stall_s`` comes first);
* the publication's profile under the old reading (``whole-plan``, lowest-edge ties)
  livelocks: aircraft keep changing cells, none gets out, and the stall rule ends
  the run ``stalled`` exactly ``end.stall_s`` after the last entry or exit;
* the demo and the paper scenario pass every invariant under both scopes;
* ties: the decisions record the tied exits, lowest-edge takes the lowest, random
  takes others too, and a seed keeps its origins, destinations and releases.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest
from test_cosim import TOL_S, pairs, run_checked  # the co-simulation tests' helpers

from hexbridge.errors import InvariantError
from hexbridge.model.config import load_scenario, load_toml, scenario_from_dict
from hexbridge.outputs import FINAL_STATUSES
from hexbridge.verify import check_tables

pytestmark = pytest.mark.sumo

REPO = Path(__file__).resolve().parents[1]

# each aircraft's destination cell is the other's origin cell, and they face each other
FACING = {
    "name": "facing", "grid": {"rings": 1}, "end": {"gridlock_s": 300.0},
    "traffic": {"kind": "pairs", "pairs": pairs((0, (1, 0, 1), (1, -1, 4)),
                                                (0, (1, -1, 4), (1, 0, 1)))},
}


def facing(**holding_end) -> dict:
    data = json.loads(json.dumps(FACING))
    for key, value in holding_end.items():
        sec, name = key.split("__")
        data.setdefault(sec, {})[name] = value
    return data


def test_each_in_the_others_destination_cell_next_cell_gets_both_out(tmp_path,
                                                                     hexbridge_cache):
    sc = scenario_from_dict(facing(holding__exclude_scope="next-cell"))
    res, _folder, t = run_checked(sc, tmp_path / "next-cell")
    ac, de = t["aircraft"], t["decisions"]
    assert res.status == "complete"
    assert list(ac["status"]) == ["arrived", "arrived"]
    grid = sc.make_grid()
    to = de[de["reason"] == "hold_timeout"]
    assert len(to) >= 1
    # the first timeout excludes the cell ahead, which is the aircraft's own destination
    # cell: excluded as the next cell only, so the plan still ends there, through a cell
    # that is occupied at decision time
    row = to.iloc[0]
    a = ac[ac["aircraft_id"] == row["aircraft_id"]].iloc[0]
    dest_cell = grid.index[(int(a["dest_q"]), int(a["dest_r"]))]
    assert dest_cell in list(row["excluded_cells"])
    assert row["path_cells"] >= 2 and math.isfinite(row["path_cost"])
    nb = int(grid.neighbours[grid.index[(int(row["q"]), int(row["r"]))], int(row["exit_edge"])])
    assert nb not in list(row["excluded_cells"])  # the next cell itself is free
    tv = t["traversals"]
    later = tv[(tv["aircraft_id"] == row["aircraft_id"]) & (tv["exit_s"] > row["t_s"])]
    assert dest_cell in {grid.index[(int(q), int(r))] for q, r in zip(later["q"], later["r"],
                                                                     strict=True)}


def test_each_in_the_others_destination_cell_whole_plan_stays(tmp_path, hexbridge_cache):
    sc = scenario_from_dict(facing(holding__exclude_scope="whole-plan"))
    res, folder, t = run_checked(sc, tmp_path / "whole-plan")
    assert res.status == "gridlock"
    assert res.end_s == 1.0 + sc.end.gridlock_s  # nothing changed cell after both entered
    assert list(t["aircraft"]["status"]) == ["gridlock", "gridlock"]
    assert list(t["decisions"]["reason"]) == ["enter", "enter"]  # no plan at the timeouts
    assert json.loads((folder / "run.json").read_text())["status"] == "gridlock"
    # with the stall rule first (stall_s < gridlock_s) the same standstill ends stalled
    sc2 = scenario_from_dict(facing(holding__exclude_scope="whole-plan", end__stall_s=200.0))
    res2, folder2, t2 = run_checked(sc2, tmp_path / "whole-plan-stall")
    assert res2.status == "stalled" and res2.end_s == 1.0 + 200.0
    assert "entered or left the airspace for 200 s" in res2.message
    assert list(t2["aircraft"]["status"]) == ["in_airspace", "in_airspace"]
    marker = json.loads((folder2 / "run.json").read_text())
    assert marker["complete"] is True and marker["status"] == "stalled"


def _last_entry_or_exit(ac: pd.DataFrame) -> float:
    return float(pd.concat([ac["entry_s"], ac["exit_s"]]).max())


@pytest.mark.slow
def test_livelock_ends_stalled_at_the_right_time(tmp_path, hexbridge_cache):
    """The publication's profile, seed 1, under the old reading of the hold timeout
    (whole-plan, lowest-edge ties): from about t = 24,500 s 60 aircraft keep changing
    cells and none gets out (it ran to max_time before the stall rule)."""
    sc = load_scenario(REPO / "scenarios" / "paper.toml",
                       {"holding.exclude_scope": "whole-plan",
                        "routing.tie_break": "lowest-edge"})
    res, folder, t = run_checked(sc, tmp_path / "livelock")
    ac, tv = t["aircraft"], t["traversals"]
    assert res.status == "stalled", res.message
    last = _last_entry_or_exit(ac)
    dt = sc.flight.step_s
    # stopped at the first step at least stall_s after the last entry or exit
    assert res.end_s == math.ceil((last + sc.end.stall_s) / dt - 1e-9) * dt
    assert f"since t={last:.1f} s" in res.message
    # a livelock, not a gridlock: aircraft kept changing cells until the end
    moving = tv[tv["exit_s"] > last]
    assert len(moving) >= 50 and moving["exit_s"].max() > res.end_s - sc.end.gridlock_s
    n_in = int((ac["status"] == "in_airspace").sum())
    assert n_in > 0 and f"with {n_in} in the airspace" in res.message
    assert (ac["status"] != "gridlock").all()
    assert json.loads((folder / "run.json").read_text())["status"] == "stalled"


def _demo(**sets) -> dict:
    data = load_toml(REPO / "scenarios" / "demo.toml")
    for key, value in sets.items():
        sec, name = key.split("__")
        data.setdefault(sec, {})[name] = value
    return data


@pytest.mark.parametrize("scope", ["next-cell", "whole-plan"])
def test_demo_under_both_scopes_passes_every_invariant(scope, tmp_path, hexbridge_cache):
    sc = scenario_from_dict(_demo(holding__exclude_scope=scope))
    res, _f, t = run_checked(sc, tmp_path / scope)
    assert res.status in FINAL_STATUSES
    assert len(t["decisions"]) > 100


@pytest.mark.slow
@pytest.mark.parametrize("scope", ["next-cell", "whole-plan"])
def test_paper_under_both_scopes_passes_every_invariant(scope, tmp_path, hexbridge_cache):
    sc = load_scenario(REPO / "scenarios" / "paper.toml", {"holding.exclude_scope": scope})
    res, _f, t = run_checked(sc, tmp_path / scope)
    assert res.status in FINAL_STATUSES
    de = t["decisions"]
    to = de[de["reason"] == "hold_timeout"]
    assert len(to) > 0 and (to["excluded_cells"].map(len) >= 1).all()
    if scope == "next-cell":  # a free neighbour always gives a plan: nobody is stuck
        grid = sc.make_grid()
        for row in to.itertuples(index=False):
            c = grid.index[(int(row.q), int(row.r))]
            assert int(grid.neighbours[c, int(row.exit_edge)]) not in set(row.excluded_cells)


# -- ties ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tie_runs(tmp_path_factory, hexbridge_cache):
    """The paper scenario's first 4,000 s (92 aircraft) with fixed k_t = 0 (every arc
    U + 1: the geometric ties of the hex grid) under both rules."""
    base = tmp_path_factory.mktemp("ties")
    out = {}
    for rule in ("random", "lowest-edge"):
        sc = load_scenario(REPO / "scenarios" / "paper.toml",
                           {"kt.mode": "fixed", "kt.value": 0.0, "end.max_time_s": 4000.0,
                            "routing.tie_break": rule})
        out[rule] = (sc, *run_checked(sc, base / rule))
    return out


def test_decisions_record_the_tied_exits(tie_runs):
    for rule, (_sc, _res, _f, t) in tie_runs.items():
        de = t["decisions"]
        tied = de["tied_exits"].map(lambda x: [int(e) for e in x])
        assert (de["n_tied"] == tied.map(len)).all()
        assert all(int(j) in ts for j, ts in zip(de["exit_edge"], tied, strict=True))
        assert (de["n_tied"] >= 2).sum() >= 30, rule  # ties are common (docs/model.md section 4)
        lowest = [int(j) == min(ts) for j, ts in zip(de["exit_edge"], tied, strict=True)]
        if rule == "lowest-edge":
            assert all(lowest)
        else:  # uniform draws: among real ties, the lowest is not always taken
            multi = [lw for lw, ts in zip(lowest, tied, strict=True) if len(ts) >= 2]
            assert 0.2 < sum(multi) / len(multi) < 0.9, sum(multi) / len(multi)


def test_a_seed_keeps_its_traffic_whatever_the_tie_rule(tie_runs):
    cols = ["aircraft_id", "origin_q", "origin_r", "origin_edge", "dest_q", "dest_r",
            "dest_edge", "release_s"]
    a = tie_runs["random"][3]["aircraft"][cols]
    b = tie_runs["lowest-edge"][3]["aircraft"][cols]
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # ... and the rule is not a no-op: the decisions differ
    da, db = (tie_runs[r][3]["decisions"] for r in ("random", "lowest-edge"))
    assert len(da) != len(db) or (da["exit_edge"].to_numpy() != db["exit_edge"].to_numpy()).any()


def test_random_ties_are_reproducible_for_a_seed(tie_runs, tmp_path):
    sc, _res, folder, _t = tie_runs["random"]
    _res2, folder2, _t2 = run_checked(sc, tmp_path / "again")
    for name in ("aircraft", "decisions", "traversals"):
        pd.testing.assert_frame_equal(pd.read_parquet(folder / f"{name}.parquet"),
                                      pd.read_parquet(folder2 / f"{name}.parquet"),
                                      check_exact=True)


def test_checker_catches_a_wrong_tie(tie_runs):
    sc, _res, _f, t = tie_runs["lowest-edge"]
    de = t["decisions"]
    k = int((de["n_tied"] >= 2).to_numpy().argmax())
    bad = {**t, "decisions": de.copy()}
    bad["decisions"].at[k, "tied_exits"] = [int(de["exit_edge"].iat[k])]
    with pytest.raises(InvariantError, match="tied exits recorded"):
        check_tables(bad, sc, sc.make_grid(), TOL_S)
    # under lowest-edge, a tied exit other than the lowest is a violation
    sc_r, _r, _f2, t_r = tie_runs["random"]
    de_r = t_r["decisions"]
    not_lowest = [k for k in range(len(de_r)) if int(de_r["exit_edge"].iat[k]) !=
                  min(int(e) for e in de_r["tied_exits"].iat[k])]
    assert not_lowest
    lowest_sc = scenario_from_dict({**sc_r.to_dict(),
                                    "routing": {**sc_r.to_dict()["routing"],
                                                "tie_break": "lowest-edge"}})
    with pytest.raises(InvariantError, match="lowest-edge rule"):
        check_tables(t_r, lowest_sc, lowest_sc.make_grid(), TOL_S)
