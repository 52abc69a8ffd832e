"""Fault drills (issue 7): SIGINT during a run, atomic writes, SUMO failures."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from hexbridge.model.config import load_scenario
from hexbridge.outputs import atomic_path, atomic_write_parquet, is_complete
from hexbridge.verify import check_tables, load_tables

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.sumo
def test_sigint_during_run_writes_what_was_recorded(tmp_path, hexbridge_cache):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexbridge.cli", "run", str(ROOT / "scenarios" / "paper.toml"),
         "--out", str(out), "--no-progress"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # wait until the controller is running (SUMO started, run.json written), then interrupt
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "tripinfo.xml").exists():
        time.sleep(0.05)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stdout
    marker = json.loads((out / "run.json").read_text())
    assert marker["status"] == "interrupted"
    assert marker["complete"] is False and marker["tables_written"] is True
    assert not is_complete(out)
    tables = load_tables(out)
    ac = tables["aircraft"]
    assert len(ac) == 279
    assert 0 < (ac["status"] == "arrived").sum() < 279
    # it stopped at a step boundary, so what was recorded is consistent
    sc = load_scenario(ROOT / "scenarios" / "paper.toml")
    check_tables(tables, sc, sc.make_grid(), 1e-6)


def test_atomic_write_leaves_nothing_half_written(tmp_path):
    target = tmp_path / "table.parquet"
    atomic_write_parquet(target, pd.DataFrame({"a": [1, 2]}))
    before = target.read_bytes()
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        Path(tmp).write_bytes(b"half a parq")
        raise RuntimeError("crash while writing")
    assert target.read_bytes() == before  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]  # no temp left
    assert oct(target.stat().st_mode & 0o777) != oct(0o600)


@pytest.mark.sumo
def test_corrupt_network_gives_sumo_own_message(tmp_path, hex_net):
    import shutil

    from hexbridge.model.config import scenario_from_dict
    from hexbridge.sim.run import run_scenario
    from hexbridge.sumo.adapter import SumoError

    net = tmp_path / "net"
    shutil.copytree(hex_net(1, 2.5), net)
    text = (net / "hex.net.xml").read_bytes()
    (net / "hex.net.xml").write_bytes(text[: len(text) // 3])
    sc = scenario_from_dict({"grid": {"rings": 1},
                             "traffic": {"batch_sizes": [2], "batch_times_s": [0]}})
    with pytest.raises(SumoError) as info:
        run_scenario(sc, tmp_path / "run", net_dir=net)
    msg = str(info.value)
    assert "\n" not in msg and "hex.net.xml" in msg and "Error" in msg
    assert not is_complete(tmp_path / "run")
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "error"


@pytest.mark.sumo
def test_cli_reports_a_network_for_another_grid(tmp_path, hex_net, hexbridge_cache):
    proc = subprocess.run(
        [sys.executable, "-m", "hexbridge.cli", "run", str(ROOT / "scenarios" / "demo.toml"),
         "--net", str(hex_net(1, 2.5)), "--out", str(tmp_path / "r"), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, env={**os.environ})
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "not generated for this grid" in lines[0]
