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
  step in the replay: the replay's arrival is one step later per such hold after the
  aircraft's last longer hold (which the replay's vehicle reaches before its ``until``,
  so it leaves it in step with the run);
* the replay files rebuilt from the tables (``hexbridge replay``, what a lean study run
  needs) are byte for byte the ones the run wrote from SUMO's vehroute output;
* aircraft stuck at the end of a gridlocked run are not arrived, and those holding
  are still stopped.
"""

from __future__ import annotations

import filecmp
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.api import load_run
from hexbridge.cli import main
from hexbridge.model.config import load_scenario
from hexbridge.outputs import read_marker
from hexbridge.sim.run import DRAIN_STEPS, run_scenario
from hexbridge.sumo.adapter import sumo_binary
from hexbridge.sumo.rebuild import rebuild_replay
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


def _steps_late(holds: pd.DataFrame, step: float) -> dict[str, int]:
    """Per aircraft, the steps its replay arrives after the run's: its holds shorter than
    a step after its last longer hold (a hold of 0 s is neither)."""
    h = holds.sort_values("start_s")
    d = h["end_s"] - h["start_s"]
    short = (d > ZERO_HOLD_S) & (np.ceil(h["start_s"] / step - 1e-9) * step
                                 >= h["end_s"] - 1e-9)
    late: dict[str, int] = {}
    for aid, is_short, dur in zip(h["aircraft_id"], short, d, strict=True):
        if is_short:
            late[aid] = late.get(aid, 0) + 1
        elif dur > ZERO_HOLD_S:
            late[aid] = 0
    return late


def _rebuilt_is_the_same(run_dir: Path, tmp: Path) -> None:
    """The replay files rebuilt from the tables are the run's, byte for byte."""
    keep = tmp / "written"
    keep.mkdir()
    for f in ("routes.rou.xml", "run.sumocfg"):
        shutil.copy(run_dir / f, keep / f)
        (run_dir / f).unlink()
    rebuild_replay(run_dir)
    for f in ("routes.rou.xml", "run.sumocfg"):
        assert filecmp.cmp(keep / f, run_dir / f, shallow=False), f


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
    late = _steps_late(holds, step)
    for aid, t in rep.items():
        arr, arr0 = float(t["arrival"]), float(run[aid]["arrival"])
        n = int(short.get(aid, 0))
        if ac.at[aid, "status"] == "arrived":
            exit_s = float(ac.at[aid, "exit_s"])
            assert arr == pytest.approx(arr0 + late.get(aid, 0) * step), (aid, arr, arr0, n)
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
    ac, rep, run = _check_replay(out, tmp_path)
    assert (ac["status"] == "arrived").all()
    # the cases of the bound: aircraft one and several steps late, and one whose short
    # hold a later hold made up for
    late = _steps_late(holds, sc.flight.step_s)
    assert 1 in late.values() and max(late.values()) >= 2
    assert any(rep[a]["arrival"] == run[a]["arrival"] for a in _short_holds(
        holds, sc.flight.step_s).index)
    _rebuilt_is_the_same(out, tmp_path)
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
    _rebuilt_is_the_same(out, tmp_path)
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


def test_a_lean_run_is_replayed_from_its_tables(tmp_path, hex_net, sumo_home, capsys):
    """``outputs="lean"`` (a study's default): the same tables, none of SUMO's XML
    outputs or the replay files; ``hexbridge replay`` writes the full run's replay files
    and, with ``--sumo``, replays it in SUMO alone."""
    sc = load_scenario(ROOT / "scenarios" / "demo.toml",
                       {"traffic.batch_sizes": [40, 40, 40], "end.gridlock_s": 300.0}, seed=2)
    net = hex_net(2, 2.5)
    _res, full = run_scenario(sc, tmp_path / "full", net_dir=net)
    res, lean = run_scenario(sc, tmp_path / "lean", net_dir=net, outputs="lean")
    assert res.status == "gridlock"
    for t in ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds"):
        pd.testing.assert_frame_equal(pd.read_parquet(lean / f"{t}.parquet"),
                                      pd.read_parquet(full / f"{t}.parquet"), check_exact=True)
    for f in ("tripinfo.xml", "vehroutes.xml", "routes.rou.xml", "run.sumocfg"):
        assert not (lean / f).exists(), f
    m = read_marker(lean)
    assert m["outputs"] == "lean" and "tripinfo.xml" not in m["files"]
    assert m["replay"]["routes"]  # the gridlocked aircraft's routes, not in the tables
    assert main(["replay", str(lean), "--sumo"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 2 and "arrived (the same as in the run)" in out[1], out
    for f in ("routes.rou.xml", "run.sumocfg"):
        assert filecmp.cmp(lean / f, full / f, shallow=False), f
    assert (lean / "replay-tripinfo.xml").is_file()


def test_replay_errors_are_one_line(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nope")]) == 2
    assert capsys.readouterr().err.strip() == \
        f"hexbridge replay: error: {tmp_path / 'nope'}: no such run folder (hexbridge replay " \
        f"takes a run folder, written by hexbridge run)"
    assert main(["replay", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a run folder" in err[0]
