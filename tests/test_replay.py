"""The replay files of a run folder (``run.sumocfg`` + ``routes.rou.xml``) replayed by
SUMO alone, on real SUMO: the replay's tripinfo is compared with the run's aircraft
table and the run's own tripinfo.

* every hold of ``holds.parquet`` is a stop, also those shorter than a step (SUMO's
  vehroute output leaves them out); a hold still going on at the end is a stop that
  never ends;
* the replay ends at the run's end (a complete run: when the last vehicle has arrived,
  within the run's drain);
* the same aircraft arrive; arrivals are the run's, except that each hold shorter than
  a step, which in the run slowed the vehicle without stopping it, is a stop of one
  step in the replay: the replay's arrival is up to one step later per such hold;
* aircraft stuck at the end of a gridlocked run are not arrived, and those holding
  are still stopped.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.api import load_run
from hexbridge.model.config import load_scenario
from hexbridge.outputs import read_marker
from hexbridge.sim.run import DRAIN_STEPS, run_scenario
from hexbridge.sumo.adapter import sumo_binary
from hexbridge.sumo.replay import ZERO_HOLD_S

ROOT = Path(__file__).resolve().parents[1]


def _replay(run_dir: Path, out: Path) -> dict[str, dict[str, str]]:
    """``sumo -c run.sumocfg`` with tripinfo, vehroute and statistics outputs into
    ``out``; returns the tripinfos by vehicle id."""
    out.mkdir(parents=True, exist_ok=True)
    subprocess.run([sumo_binary("sumo"), "-c", str(run_dir / "run.sumocfg"),
                    "--tripinfo-output", str(out / "tripinfo.xml"),
                    "--tripinfo-output.write-unfinished", "true",
                    "--vehroute-output", str(out / "vehroutes.xml"),
                    "--vehroute-output.write-unfinished", "true",
                    "--statistic-output", str(out / "statistics.xml"),
                    "--stop-output", str(out / "stops.xml"),
                    "--stop-output.write-unfinished", "true",
                    "--no-step-log", "true", "--no-warnings", "true"],
                   check=True, capture_output=True, text=True)
    return _tripinfo(out / "tripinfo.xml")


def _tripinfo(path: Path) -> dict[str, dict[str, str]]:
    return {t.get("id"): dict(t.attrib) for t in ET.parse(path).getroot().iter("tripinfo")}


def _short_holds(holds: pd.DataFrame, step: float) -> pd.Series:
    """Per aircraft, its holds that began and ended within one step (not zero-length)."""
    d = holds["end_s"] - holds["start_s"]
    short = (d > ZERO_HOLD_S) & (np.ceil(holds["start_s"] / step - 1e-9) * step
                                 >= holds["end_s"] - 1e-9)
    return holds[short].groupby("aircraft_id").size()


def _sumo_end(statistics: Path) -> float:
    return float(ET.parse(statistics).getroot().find("performance").get("end"))


def _stops(routes: Path) -> dict[str, list[dict[str, str]]]:
    return {v.get("id"): [dict(s.attrib) for s in v.findall("stop")]
            for v in ET.parse(routes).getroot().findall("vehicle")}


def _check_replay(run_dir: Path, tmp: Path) -> tuple[pd.DataFrame, dict, dict]:
    """The comparisons common to every run; returns the aircraft table, the replay's and
    the run's tripinfos."""
    sc = load_run(run_dir).scenario
    step = sc.flight.step_s
    ac = pd.read_parquet(run_dir / "aircraft.parquet").set_index("aircraft_id")
    holds = pd.read_parquet(run_dir / "holds.parquet")
    rep = _replay(run_dir, tmp / "replay")
    run = _tripinfo(run_dir / "tripinfo.xml")
    assert set(rep) == set(run) == set(ac.index[ac["entry_s"].notna()])
    # every hold is a stop: the ended ones until their end, the open ones for ever
    stops = _stops(run_dir / "routes.rou.xml")
    zero = holds[holds["end_s"] - holds["start_s"] <= ZERO_HOLD_S].groupby("aircraft_id").size()
    ended = holds.groupby("aircraft_id").size()
    for aid, row in ac.iterrows():
        st = stops.get(aid, [])
        n_open = int(row["holds"]) - int(ended.get(aid, 0))
        assert n_open in (0, 1)
        assert len(st) == int(row["holds"]) - int(zero.get(aid, 0)), aid
        assert sum("until" not in s for s in st) == n_open, aid
        if n_open:
            assert row["status"] != "arrived"
    short = _short_holds(holds, step)
    for aid, t in rep.items():
        arr, arr0 = float(t["arrival"]), float(run[aid]["arrival"])
        n = int(short.get(aid, 0))
        if ac.at[aid, "status"] == "arrived":
            exit_s = float(ac.at[aid, "exit_s"])
            assert arr0 <= arr <= arr0 + n * step, (aid, arr, arr0, n)
            assert exit_s - step - 1e-6 <= arr <= exit_s + n * step + 1e-6, (aid, arr, exit_s)
        else:
            assert arr < 0 and arr0 < 0, aid  # never arrived, in the replay either
        # stopTime in whole steps, as the run's tripinfo (docs/tables.md), plus a step per
        # short hold
        hold_s, nh = float(ac.at[aid, "hold_s"]), int(ac.at[aid, "holds"])
        assert hold_s - nh * step - 1e-6 <= float(t["stopTime"]) <= hold_s + n * step + 1e-6, aid
    return ac, rep, run


def test_replay_of_a_complete_run_has_every_hold(tmp_path, hex_net_r5, sumo_home):
    """Paper, seed 2, at most 40 aircraft in the airspace: complete, with holds shorter
    than a step that SUMO's vehroute output does not list."""
    sc = load_scenario(ROOT / "scenarios" / "paper.toml",
                       {"holding.max_in_airspace": 40}, seed=2)
    res, out = run_scenario(sc, tmp_path / "run", net_dir=hex_net_r5)
    assert res.status == "complete"
    holds = pd.read_parquet(out / "holds.parquet")
    assert len(_short_holds(holds, sc.flight.step_s)) > 0  # the case of the bug is there
    n_vehroute_stops = sum(len(v.findall("stop")) for v in
                           ET.parse(out / "vehroutes.xml").getroot().iter("vehicle"))
    assert n_vehroute_stops < len(holds)
    ac, rep, _run = _check_replay(out, tmp_path)
    assert (ac["status"] == "arrived").all()
    # the run's SUMO ended after its drain (at most DRAIN_STEPS), when the last vehicle had
    # arrived; the replay ends when its last vehicle has arrived
    sumo_end = read_marker(out)["sumo_end_s"]
    assert sumo_end == pytest.approx(_sumo_end(out / "statistics.xml"))
    assert res.end_s <= sumo_end <= res.end_s + DRAIN_STEPS * sc.flight.step_s
    last = max(float(t["arrival"]) for t in rep.values())
    end = _sumo_end(tmp_path / "replay" / "statistics.xml")
    assert last <= end <= last + sc.flight.step_s


def test_replay_of_a_gridlocked_run_ends_stuck(tmp_path, hex_net, sumo_home):
    """The demo with 40 aircraft a batch gridlocks its 19 cells: the replay ends at the
    run's end with the same aircraft arrived and the holders still stopped."""
    sc = load_scenario(ROOT / "scenarios" / "demo.toml",
                       {"traffic.batch_sizes": [40, 40, 40], "end.gridlock_s": 300.0}, seed=2)
    res, out = run_scenario(sc, tmp_path / "run", net_dir=hex_net(2, 2.5))
    assert res.status == "gridlock"
    ac, rep, run = _check_replay(out, tmp_path)
    stuck = ac.index[ac["status"] == "gridlock"]
    assert len(stuck) > 0
    assert _sumo_end(tmp_path / "replay" / "statistics.xml") == pytest.approx(res.end_s)
    assert _sumo_end(out / "statistics.xml") == pytest.approx(res.end_s)
    assert read_marker(out)["sumo_end_s"] == pytest.approx(res.end_s)
    # the holders at the end are standing at their (never-ending) stop in the replay
    holders = [a for a in stuck if ac.at[a, "holds"] >
               (pd.read_parquet(out / "holds.parquet")["aircraft_id"] == a).sum()]
    assert holders
    unfinished = {}
    for si in ET.parse(tmp_path / "replay" / "stops.xml").getroot().iter("stopinfo"):
        if float(si.get("ended", "-1")) < 0:
            unfinished[si.get("id")] = si.get("lane")
    stops = _stops(out / "routes.rou.xml")
    assert set(unfinished) == set(holders)
    for a in holders:  # at the lane of its open hold
        assert unfinished[a] == stops[a][-1]["lane"]
    for a in stuck:  # as long in the airspace as in the run
        assert float(rep[a]["duration"]) == pytest.approx(float(run[a]["duration"]))
