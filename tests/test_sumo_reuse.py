"""A SUMO kept between the runs of a process (``sumo_start="reuse"``, a study worker's
default; hexbridge/sumo/kept.py): real SUMO, every table compared with runs whose SUMO
was started for them.

The runs here check no invariants: a run that checks them asks SUMO for its
statistics output (the teleport count), which SUMO writes when it closes, and such a
run starts and closes its own SUMO (tests/test_cosim.py checks the invariants of
fresh runs).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from hexbridge.errors import RunError
from hexbridge.model.config import load_scenario
from hexbridge.outputs import TABLES, read_marker
from hexbridge.sim.run import run_scenario
from hexbridge.sumo import kept

REPO = Path(__file__).resolve().parents[1]


def test_the_key_of_a_kept_sumo_leaves_out_seed_and_error_log():
    a = ["-n", "net.xml", "--step-length", "1", "--seed", "1", "--error-log", "x/e.log"]
    b = ["-n", "net.xml", "--step-length", "1", "--seed", "7", "--error-log", "y/e.log"]
    assert kept.sumo_key(a) == kept.sumo_key(b) == ("-n", "net.xml", "--step-length", "1")
    assert kept.sumo_key(a) != kept.sumo_key(["-n", "net.xml", "--step-length", "0.5"])


def test_a_run_gets_what_the_kept_sumo_logged_during_it(tmp_path):
    (tmp_path / kept.LOG_FILE).write_bytes(b"Warning: of the run before\nError: of this run\n")
    dest = tmp_path / "run-errors.log"
    kept.copy_log(tmp_path, len(b"Warning: of the run before\n"), str(dest))
    assert dest.read_bytes() == b"Error: of this run\n"
    kept.copy_log(tmp_path / "gone", 0, str(dest))  # no log (yet): an empty one
    assert dest.read_bytes() == b""


def test_a_bad_sumo_start_is_named(tmp_path):
    sc = load_scenario(REPO / "scenarios" / "demo.toml")
    with pytest.raises(RunError, match=r"^sumo_start: must be one of fresh, reuse, got 'x'"):
        run_scenario(sc, tmp_path / "r", sumo_start="x")
    assert not (tmp_path / "r" / "run.json").exists()


def _demo(seed: int, **over):
    return load_scenario(REPO / "scenarios" / "demo.toml", {"seed": seed, **over})


# (seed, overrides, how the kept SUMO starts it): a run cut short by max_time leaves
# aircraft in SUMO for the next run's loadState to clear; a new step length is another
# command line (SUMO started again); closed cells change the network's lanes, so that
# run's SUMO is closed at its end and the one after starts again
SEQUENCE = [
    (1, {}, "start"),
    (2, {"end.max_time_s": 900.0}, "state"),
    (3, {}, "state"),
    (1, {"flight.step_s": 0.5}, "start"),
    (2, {"flight.step_s": 0.5, "grid.closed": [[1, 0]]}, "state"),
    (3, {"flight.step_s": 0.5}, "start"),
]


def _same_tables(a: Path, b: Path) -> None:
    for t in TABLES:
        pa, pb = a / f"{t}.parquet", b / f"{t}.parquet"
        assert pa.is_file() == pb.is_file(), t
        if pa.is_file():
            pd.testing.assert_frame_equal(pd.read_parquet(pa), pd.read_parquet(pb),
                                          check_exact=True, obj=f"{a.name} {t}")


@pytest.mark.sumo
def test_a_kept_sumo_gives_the_tables_of_fresh_runs(tmp_path, monkeypatch, hexbridge_cache):
    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)
    statuses = []
    try:
        for k, (seed, over, how) in enumerate(SEQUENCE):
            res, rd = run_scenario(_demo(seed, **over), tmp_path / f"kept{k}", outputs="lean",
                                   sumo_start="reuse")
            info = read_marker(rd)
            assert info["complete"] and info["sumo_start"] == how, (k, info.get("sumo_start"))
            assert (rd / "sumo-errors.log").read_bytes() == b""  # SUMO said nothing
            statuses.append(res.status)
            # the kept SUMO is open between runs, except after the closed cells' run
            assert (kept.current() is not None) == ("grid.closed" not in over)
        assert statuses[1] == "max_time" and "complete" in statuses
        folder = kept.current()
        assert folder is not None and Path(folder.state).is_file()
        for k, (seed, over, _how) in enumerate(SEQUENCE):  # each SUMO started for the run
            _res, rd = run_scenario(_demo(seed, **over), tmp_path / f"fresh{k}",
                                    outputs="lean", sumo_start="fresh")
            assert read_marker(rd)["sumo_start"] == "start"
            assert kept.current() is None  # a fresh start closed the kept SUMO first
            _same_tables(tmp_path / f"kept{k}", rd)
        assert not folder.folder.exists()  # its state and log went with it
    finally:
        kept.forget()


@pytest.mark.sumo
def test_a_run_with_sumo_outputs_starts_and_closes_its_own(tmp_path, monkeypatch,
                                                           hexbridge_cache):
    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)
    try:
        run_scenario(_demo(1), tmp_path / "lean", outputs="lean", sumo_start="reuse")
        assert kept.current() is not None
        _res, rd = run_scenario(_demo(2), tmp_path / "full", outputs="full",
                                sumo_start="reuse")
        assert read_marker(rd)["sumo_start"] == "start" and kept.current() is None
        assert (rd / "tripinfo.xml").read_text().rstrip().endswith("</tripinfos>")
    finally:
        kept.forget()


@pytest.mark.sumo
def test_a_failed_run_closes_the_kept_sumo(tmp_path, monkeypatch, hexbridge_cache):
    """A run that fails after its SUMO loaded the kept state leaves no SUMO behind: the
    next run starts one, and its tables are a fresh run's."""
    from hexbridge.sim import run as run_mod

    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)
    try:
        run_scenario(_demo(1), tmp_path / "first", outputs="lean", sumo_start="reuse")
        real_run = run_mod.Controller.run

        def fail(self):
            raise RuntimeError("the controller broke")

        monkeypatch.setattr(run_mod.Controller, "run", fail)
        with pytest.raises(RuntimeError, match="the controller broke"):
            run_scenario(_demo(2), tmp_path / "broken", outputs="lean", sumo_start="reuse")
        info = read_marker(tmp_path / "broken")
        assert info["status"] == "error" and not info["complete"]
        assert kept.current() is None
        monkeypatch.setattr(run_mod.Controller, "run", real_run)
        _res, rd = run_scenario(_demo(2), tmp_path / "after", outputs="lean",
                                sumo_start="reuse")
        assert read_marker(rd)["sumo_start"] == "start" and kept.current() is not None
        _res, fresh = run_scenario(_demo(2), tmp_path / "fresh", outputs="lean")
        _same_tables(rd, fresh)
    finally:
        kept.forget()


STUDY = """
name = "kept"
seeds = 2

[base]
grid = { rings = 1 }
traffic = { kind = "batches", batch_sizes = [3, 3], batch_times_s = [0.0, 150.0] }
end = { max_time_s = 2500.0, gridlock_s = 1200.0 }

[configs.adaptive]
"kt.mode" = "adaptive"

[configs.fixed3.kt]
mode = "fixed"
value = 3.0
"""


@pytest.mark.sumo
def test_a_study_worker_keeps_its_sumo(tmp_path, monkeypatch, sumo_home):
    """One worker, four runs: the first starts SUMO, the rest load its state; the tables
    are those of the same study with ``--sumo-start fresh``."""
    from hexbridge.cli import main

    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)  # the workers inherit it
    p = tmp_path / "kept.toml"
    p.write_text(STUDY)
    hows = {}
    for mode in ("reuse", "fresh"):
        out = tmp_path / mode
        args = ["study", str(p), "--workers", "1", "--out", str(out), "--no-progress"]
        assert main([*args, *(["--sumo-start", "fresh"] if mode == "fresh" else [])]) == 0
        assert json.loads((out / "study.json").read_text())["sumo_start"] == mode
        hows[mode] = sorted(read_marker(rd)["sumo_start"] for rd in (out / "runs").iterdir())
    assert hows == {"reuse": ["start", "state", "state", "state"], "fresh": ["start"] * 4}
    for rd in sorted((tmp_path / "reuse" / "runs").iterdir()):
        _same_tables(rd, tmp_path / "fresh" / "runs" / rd.name)


@pytest.mark.sumo
def test_a_state_that_does_not_load_gives_sumo_own_message(tmp_path, monkeypatch,
                                                           hexbridge_cache):
    """The kept state gone: the run fails in one line with SUMO's own words, and nothing
    of what the kept SUMO logged before this run (its error log is read from where the
    run began), and closes SUMO; the next run starts a new one."""
    from hexbridge.errors import SumoError

    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)
    try:
        run_scenario(_demo(1), tmp_path / "first", outputs="lean", sumo_start="reuse")
        folder = kept.current()
        assert folder is not None
        with open(folder.log, "ab") as fh:  # what an earlier run's SUMO said stays out
            fh.write(b"Error: said during an earlier run\n")
        Path(folder.state).unlink()
        with pytest.raises(SumoError) as info:
            run_scenario(_demo(2), tmp_path / "broken", outputs="lean", sumo_start="reuse")
        msg = str(info.value)
        assert msg.startswith("SUMO failed to load its saved state: ")
        assert "\n" not in msg and "earlier run" not in msg and kept.STATE_FILE in msg
        assert read_marker(tmp_path / "broken")["status"] == "error"
        assert kept.current() is None
        _res, rd = run_scenario(_demo(2), tmp_path / "after", outputs="lean",
                                sumo_start="reuse")
        assert read_marker(rd)["sumo_start"] == "start"
    finally:
        kept.forget()
