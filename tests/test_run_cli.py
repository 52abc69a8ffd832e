"""``hexbridge run`` end to end, as a user runs it: a subprocess of
``python -m hexbridge.cli run ...``.

A good scenario gives exit status 0, a printed summary and a complete run
folder (resolved config with versions, SUMO's outputs, the sumo-gui files, the
Parquet tables, run.json with complete = true). Bad input gives one line on
stderr naming the offending key, a non-zero exit status and no run folder that
looks complete.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from importlib.metadata import version
from pathlib import Path

import pandas as pd
import pytest
import sumolib

import hexbridge
from hexbridge.model.config import SECTIONS, Scenario, load_scenario, scenario_from_dict
from hexbridge.outputs import TABLE_COLUMNS
from hexbridge.verify import check_tables, load_tables

pytestmark = pytest.mark.sumo

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"


def hexbridge_run(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("COLUMNS", None)
    return subprocess.run([sys.executable, "-m", "hexbridge.cli", "run", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory, hexbridge_cache):
    work = tmp_path_factory.mktemp("cli")
    out = work / "demo-out"
    proc = hexbridge_run(str(DEMO), "--out", str(out), "--no-progress", cwd=work)
    return proc, out


def test_run_exits_zero_and_prints_a_summary(demo_run):
    proc, out = demo_run
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    marker = json.loads((out / "run.json").read_text())
    status = marker["status"]
    assert status in ("complete", "gridlock")
    assert lines[0].startswith(f"run demo seed 1: {status}")
    text = proc.stdout
    for label in ("aircraft", "mean travel", "mean entry delay", "final entropy", "wall time",
                  "results"):
        assert f"  {label}" in text, label
    ac = pd.read_parquet(out / "aircraft.parquet")
    n_arr = int((ac["status"] == "arrived").sum())
    assert f"{n_arr}/{len(ac)} arrived" in text
    # both wall times, named: the command's and run.json's (the loop alone)
    assert f"{marker['wall_s']:.2f} s of it the simulation loop (run.json wall_s)" in text
    assert str(out) in lines[-1]
    assert "Traceback" not in proc.stderr


def test_run_folder_is_complete(demo_run):
    proc, out = demo_run
    assert proc.returncode == 0, proc.stderr
    for name in ("config.resolved.toml", "tripinfo.xml", "statistics.xml", "run.sumocfg",
                 "routes.rou.xml", "run.json", "hex.net.xml"):
        assert (out / name).is_file(), name
    marker = json.loads((out / "run.json").read_text())
    assert marker["complete"] is True
    assert marker["scenario"] == "demo" and marker["seed"] == 1
    assert not list(out.glob(".*")), "temporary files left behind"
    assert not (out / "summary.xml").exists(), "the per-step summary is opt-in"


def test_resolved_config_has_versions_and_every_section(demo_run):
    _proc, out = demo_run
    data = tomllib.loads((out / "config.resolved.toml").read_text(encoding="utf-8"))
    assert data["versions"]["hexbridge"] == hexbridge.__version__
    assert data["versions"]["sumo"] == version("libsumo")
    assert data["versions"]["sumo"].startswith("1.28")
    assert data["name"] == "demo" and data["seed"] == 1
    for sec, cls in SECTIONS.items():
        assert sec in data, sec
        assert set(data[sec]) == {f.name for f in dataclasses.fields(cls)}, sec
    assert Path(data["network"]["path"]).is_file()
    # the resolved file is a scenario again: it reproduces the run's settings
    plain = {k: v for k, v in data.items() if k not in ("versions", "network", "policy")}
    sc = scenario_from_dict(plain)
    assert isinstance(sc, Scenario)
    assert sc == load_scenario(DEMO)


def test_tables_have_the_required_columns(demo_run, hexbridge_cache):
    _proc, out = demo_run
    for name in ("aircraft", "traversals", "decisions", "timeseries"):
        cols = list(TABLE_COLUMNS[name])
        df = pd.read_parquet(out / f"{name}.parquet")
        assert list(df.columns[:len(cols)]) == cols, name
        assert len(df) > 0, name
    ac = pd.read_parquet(out / "aircraft.parquet")
    assert len(ac) == 30 and ac["aircraft_id"].is_unique
    sc = load_scenario(DEMO)
    check_tables(load_tables(out), sc, sc.make_grid(), 1e-6)


def test_sumo_outputs_and_gui_files_are_consistent(demo_run):
    _proc, out = demo_run
    ac = pd.read_parquet(out / "aircraft.parquet")
    entered = set(ac.loc[ac["status"] != "waiting", "aircraft_id"])
    trips = {t.id for t in sumolib.xml.parse_fast(str(out / "tripinfo.xml"), "tripinfo",
                                                   ["id"])}
    assert trips == entered
    stats = ET.parse(out / "statistics.xml").getroot()
    assert int(stats.find("vehicles").get("inserted")) == len(entered)
    assert int(stats.find("teleports").get("total")) == 0
    cfg = ET.parse(out / "run.sumocfg").getroot()
    net = cfg.find("input/net-file").get("value")
    routes = cfg.find("input/route-files").get("value")
    assert (out / net).is_file() and routes == "routes.rou.xml"
    vehicles = ET.parse(out / "routes.rou.xml").getroot().findall("vehicle")
    assert {v.get("id") for v in vehicles} == entered


def test_progress_bar_run_also_succeeds(tmp_path, hexbridge_cache):
    out = tmp_path / "bar"
    proc = hexbridge_run(str(DEMO), "--out", str(out), "--set", "end.max_time_s=700",
                         cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("run demo seed 1: max_time")
    assert json.loads((out / "run.json").read_text())["complete"] is True
    assert "Traceback" not in proc.stderr
    # the bar's last drawing: every aircraft released by then counted, at the last step
    final = proc.stderr.replace("\r", "\n").strip().splitlines()[-1]
    assert final.startswith("demo s1:") and final.endswith("t=700s]"), final


def test_summary_output_on_request_agrees_with_the_tables(tmp_path, hexbridge_cache):
    out = tmp_path / "with-summary"
    proc = hexbridge_run(str(DEMO), "--out", str(out), "--no-progress", "--set",
                         "end.max_time_s=1500", "--set", "output.summary=true", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    steps = list(sumolib.xml.parse_fast(str(out / "summary.xml"), "step", ["time", "arrived"]))
    ac = pd.read_parquet(out / "aircraft.parquet")
    assert float(steps[-1].time) >= 1499
    assert int(steps[-1].arrived) == int((ac["status"] == "arrived").sum())


# -- bad input --------------------------------------------------------------------

MALFORMED = 'name = "x"\n[grid\nrings = 2\n'
UNKNOWN_KEY = 'name = "x"\n[grid]\nrings = 2\ncolour = "red"\n'
BAD_TYPE = 'name = "x"\n[kt]\nrange_miles = "far"\n'


@pytest.mark.parametrize(
    ("files", "args", "needle"),
    [
        ({}, ["missing.toml"], "missing.toml"),
        ({"bad.toml": MALFORMED}, ["bad.toml"], "bad.toml"),
        ({"unk.toml": UNKNOWN_KEY}, ["unk.toml"], "grid.colour"),
        ({"type.toml": BAD_TYPE}, ["type.toml"], "kt.range_miles"),
        ({}, [str(DEMO), "--set", "kt.nosuch=1"], "kt.nosuch"),
        ({}, [str(DEMO), "--set", "nosection.key=1"], "nosection.key"),
        ({}, [str(DEMO), "--set", "kt.range_miles=far"], "kt.range_miles"),
        ({}, [str(DEMO), "--set", "kt.mode=sideways"], "kt.mode"),
        ({}, [str(DEMO), "--set", "kt.mode"], "kt.mode"),
        ({}, [str(DEMO), "--set", "grid.rings=0"], "grid.rings"),
        ({}, [str(DEMO), "--set", "routing.window_s=-5"], "routing.window_s"),
        ({}, [str(DEMO), "--set", "end.max_time_s=inf"], "end.max_time_s"),
        ({}, [str(DEMO), "--set", "flight.step_s=100"], "flight.step_s"),
        ({}, [str(DEMO), "--set", "holding.max_in_airspace=-1"], "holding.max_in_airspace"),
        ({}, [str(DEMO), "--seed", "-3"], "--seed"),
        ({}, [str(DEMO), "--set", "kt.mode", "fixed"], "--set takes KEY=VALUE"),
    ],
    ids=["missing-file", "malformed-toml", "unknown-key", "bad-type", "set-unknown-key",
         "set-unknown-section", "set-bad-value", "set-bad-choice", "set-no-equals",
         "out-of-range-rings", "out-of-range-window", "infinite-time", "step-too-long",
         "negative-limit", "negative-seed", "set-value-as-a-second-word"],
)
def test_bad_input_is_one_line_naming_the_key(tmp_path, hexbridge_cache, files, args, needle):
    for name, text in files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    proc = hexbridge_run(*args, "--out", str(out), cwd=tmp_path, timeout=120)
    assert proc.returncode != 0
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1, proc.stderr
    assert err[0].startswith("hexbridge run: error: ") and needle in err[0], err[0]
    assert "Traceback" not in proc.stderr
    marker = out / "run.json"
    assert not (marker.is_file() and json.loads(marker.read_text()).get("complete"))
    if out.exists():
        assert not list(out.glob("*.parquet")), "tables written for a rejected scenario"


def test_window_inf_is_no_discounting(tmp_path, hexbridge_cache):
    """The documented `--set routing.window_s=inf` ("no discounting"; docs/running.md) runs,
    and gives the tables of `--set routing.view=none` exactly (it used to crash in the cost
    cache)."""
    outs = {}
    for name, setting in (("inf", "routing.window_s=inf"), ("none", "routing.view=none")):
        out = tmp_path / name
        p = hexbridge_run(str(REPO / "scenarios" / "demo.toml"), "--set", setting, "--out",
                          str(out), "--no-progress", cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        outs[name] = out
    for table in ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds"):
        a = pd.read_parquet(outs["inf"] / f"{table}.parquet")
        b = pd.read_parquet(outs["none"] / f"{table}.parquet")
        if table == "timeseries":
            # the windowed entropy follows routing.window_s (500 s in the view = none
            # run); with W = inf it is the cumulative entropy
            assert (a["entropy_windowed"] == a["entropy"]).all()
            a, b = a.drop(columns="entropy_windowed"), b.drop(columns="entropy_windowed")
        pd.testing.assert_frame_equal(a, b, check_exact=True, obj=table)
    assert len(pd.read_parquet(outs["inf"] / "decisions.parquet")) > 100


def test_gui_without_a_display_is_one_line_at_once(tmp_path, hexbridge_cache):
    """No DISPLAY: one line saying so and what to do, before sumo-gui retries for a
    minute (it used to print about 60 s of FXApp::openDisplay retries)."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY",
                                                            "COLUMNS")}
    proc = subprocess.run([sys.executable, "-m", "hexbridge.cli", "run", str(DEMO), "--gui",
                           "--out", str(tmp_path / "out"), "--no-progress"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hexbridge run: error: --gui needs a display")
    assert "xvfb-run" in err[0]
    marker = tmp_path / "out" / "run.json"
    assert not (marker.is_file() and json.loads(marker.read_text()).get("complete"))


def test_out_replaces_a_run_and_refuses_other_folders(tmp_path, hexbridge_cache):
    """--out into an older run folder leaves none of its files (a summary.xml from a run
    with output.summary = true is gone after one without); a non-empty folder that holds
    no run is refused in one line, and written into with --force, its files kept."""
    out = tmp_path / "run"
    p1 = hexbridge_run(str(DEMO), "--set", "output.summary=true", "--out", str(out),
                       "--no-progress", cwd=tmp_path)
    assert p1.returncode == 0, p1.stderr
    assert (out / "summary.xml").is_file()
    p2 = hexbridge_run(str(DEMO), "--out", str(out), "--no-progress", cwd=tmp_path)
    assert p2.returncode == 0, p2.stderr
    assert not (out / "summary.xml").exists()
    assert json.loads((out / "run.json").read_text())["complete"] is True
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    p3 = hexbridge_run(str(DEMO), "--out", str(mine), "--no-progress", cwd=tmp_path)
    assert p3.returncode == 2
    err = p3.stderr.strip().splitlines()
    assert len(err) == 1 and "not empty" in err[0] and "--force" in err[0], p3.stderr
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    p4 = hexbridge_run(str(DEMO), "--out", str(mine), "--force", "--no-progress", cwd=tmp_path)
    assert p4.returncode == 0, p4.stderr
    assert (mine / "notes.txt").read_text() == "keep me" and (mine / "run.json").is_file()


def test_a_run_that_replaces_an_earlier_run_says_so(tmp_path, hexbridge_cache):
    """The README's --set comparison in the default folder: the second run replaces the
    first and says so, with what differed; the same settings again say that; a run into
    a new folder says nothing of it (issue 38, item 2)."""
    p1 = hexbridge_run(str(DEMO), "--no-progress", cwd=tmp_path)
    assert p1.returncode == 0, p1.stderr
    assert "replaced" not in p1.stdout
    p2 = hexbridge_run(str(DEMO), "--set", "kt.mode=fixed", "--no-progress", cwd=tmp_path)
    assert p2.returncode == 0, p2.stderr
    folder = Path("runs") / "demo-s1"
    assert p2.stdout.splitlines()[-1] == (
        f"  replaced        the earlier run in {folder} (kt.mode adaptive, now fixed); --out "
        f"DIR keeps a run beside another")
    p3 = hexbridge_run(str(DEMO), "--set", "kt.mode=fixed", "--no-progress", cwd=tmp_path)
    assert p3.stdout.splitlines()[-1].startswith(
        f"  replaced        the earlier run in {folder} (the same settings)")
    assert tomllib.loads((tmp_path / folder / "config.resolved.toml").read_text())["kt"][
        "mode"] == "fixed"


def test_calibration_fit_file_is_taken_by_run(tmp_path, hexbridge_cache):
    """The kt-fit.toml that hexbridge calibrate writes is taken as it is by
    `hexbridge run --overrides`, also by a scenario that has a [kt] table of its own,
    and --set still wins over it."""
    from hexbridge.report.calibration.report import Fit

    fit = tmp_path / "kt-fit.toml"
    fit.write_text(Fit(3.5, 0.002, 4.0, 0.1, 9).toml("fitted\nwarning: a test"))
    out = tmp_path / "out"
    p = hexbridge_run(str(DEMO), "--overrides", str(fit), "--set", "kt.intercept=5.0",
                      "--out", str(out), "--no-progress", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    kt = tomllib.loads((out / "config.resolved.toml").read_text())["kt"]
    assert (kt["k_max"], kt["slope"], kt["intercept"]) == (3.5, 0.002, 5.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[kt]\nk_maxx = 1.0\n")
    p2 = hexbridge_run(str(DEMO), "--overrides", str(bad), "--out", str(tmp_path / "o2"),
                       "--no-progress", cwd=tmp_path)
    assert p2.returncode == 2 and "kt.k_maxx" in p2.stderr


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")
            if p.is_file() and p.name != "hexbridge.lock"}


def _store_true_flags(command: str) -> list[str]:
    """The on/off options of one subcommand (export's: what it can write)."""
    import argparse

    from hexbridge.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return [a.option_strings[0] for a in sub.choices[command]._actions
            if isinstance(a, argparse._StoreTrueAction)]


def test_a_replacing_run_leaves_nothing_of_the_older_run(tmp_path, hexbridge_cache):
    """A geo-referenced run with its report, every export and sumo-gui pictures, then the
    demo run --out into the same folder: the folder holds exactly what the demo run
    writes into an empty folder (and the user's own file), nothing of the older run."""
    pytest.importorskip("pyproj")
    from hexbridge.cli import main

    old = tmp_path / "run"
    geo = ["--set", "grid.rings=1", "--set", "grid.origin_lonlat=[8.570556, 50.033333]",
           "--set", "end.max_time_s=900"]
    assert main(["run", str(DEMO), *geo, "--out", str(old), "--no-progress"]) == 0
    assert main(["report", str(old)]) == 0
    flags = _store_true_flags("export")
    assert main(["export", str(old), *flags]) == 0
    (old / "screenshots").mkdir()
    (old / "screenshots" / "t000300s.png").write_bytes(b"\x89PNG")
    (old / "bluesky").mkdir(exist_ok=True)  # the --bluesky export made it already
    (old / "bluesky" / "run.scn").write_text("00:00:00.00>CRE ...")
    (old / "trajectories.csv").write_text("t,id\n")
    (old / "notes.txt").write_text("mine")
    before = _files(old)
    assert {"geojson/cells.geojson", "report/report.html"} <= before
    fresh = tmp_path / "fresh"
    assert main(["run", str(DEMO), "--out", str(fresh), "--no-progress"]) == 0
    assert main(["run", str(DEMO), "--out", str(old), "--no-progress"]) == 0
    assert _files(old) == _files(fresh) | {"notes.txt"}
    assert sorted(p.name for p in old.iterdir() if p.is_dir()) == []


def test_check_invariants_says_what_passed(tmp_path, hexbridge_cache):
    """--check-invariants lists in the summary and in run.json which checks ran and that
    they passed; without it (and without the suite's HEXBRIDGE_CHECK_INVARIANTS) neither
    claims a check."""
    from hexbridge.verify.invariants import CHECKS

    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS",
                                                            "HEXBRIDGE_CHECK_INVARIANTS")}
    small = ["--set", "grid.rings=1", "--set", "end.max_time_s=900", "--no-progress"]
    runs = {}
    for name, extra in (("checked", ["--check-invariants"]), ("plain", [])):
        out = tmp_path / name
        runs[name] = subprocess.run(
            [sys.executable, "-m", "hexbridge.cli", "run", str(DEMO), *small, *extra, "--out",
             str(out)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert runs[name].returncode == 0, runs[name].stderr
    inv = json.loads((tmp_path / "checked" / "run.json").read_text())["invariants"]
    tables = [c.__name__.removeprefix("check_") for c in CHECKS]
    assert inv == {"passed": True, "sumo": ["no teleports"], "tables": tables,
                   "while_running": ["capacity", "conservation", "holds stand still",
                                     "k_t density"]}
    line = next(ln for ln in runs["checked"].stdout.splitlines() if "invariants" in ln)
    assert line == (f"  invariants      all {4 + 1 + len(tables)} passed: while running "
                    f"capacity, conservation, holds stand still, k_t density; SUMO no "
                    f"teleports; on the tables {', '.join(tables)}")
    assert "invariants" not in json.loads((tmp_path / "plain" / "run.json").read_text())
    assert "  invariants  " not in runs["plain"].stdout


@pytest.mark.parametrize(("preset", "threads"), [(None, "1"), ("2", "2")])
def test_the_cli_keeps_numpy_blas_to_one_thread_unless_the_user_set_it(preset, threads):
    # OpenBLAS starts a thread per core at numpy's import, spinning for about 0.1 s of
    # CPU; the CLI sets OPENBLAS_NUM_THREADS=1 before numpy is imported, a user's value
    # stays. The process's thread count shows which OpenBLAS started.
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    code = ("import os, hexbridge.cli, numpy\n"
            "status = open('/proc/self/status').read().split('Threads:')[1].split()[0]\n"
            "print(os.environ['OPENBLAS_NUM_THREADS'], status)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=REPO).stdout.split()
    assert out == [threads, threads]


@pytest.mark.parametrize("watched", [False, True])
def test_run_ends_at_once_unless_a_profiler_is_set(tmp_path, hexbridge_cache, watched):
    # the fast exit skips the interpreter's clean-up (atexit handlers included); with
    # a profiler set the normal exit runs, so that the profiler writes its results
    code = ("import atexit, sys\n"
            "atexit.register(lambda: print('clean-up ran'))\n"
            + ("sys.setprofile(lambda *a: None)\n" if watched else "")
            + f"sys.argv = ['hexbridge', 'run', {str(DEMO)!r}, '--out', 'out',"
              " '--no-progress', '--set', 'end.max_time_s=120']\n"
            "from hexbridge.cli import console\n"
            "console()\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "results" in proc.stdout
    assert ("clean-up ran" in proc.stdout) is watched


def test_cprofile_of_the_run_command_writes_its_profile(tmp_path, hexbridge_cache):
    import pstats

    prof = tmp_path / "run.prof"
    proc = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m",
                           "hexbridge.cli", "run", str(DEMO), "--out", "out", "--no-progress",
                           "--set", "end.max_time_s=120"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    names = {func for (_, _, func) in pstats.Stats(str(prof)).stats}
    assert {"run_scenario", "console"} <= names
