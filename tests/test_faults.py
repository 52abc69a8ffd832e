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
GATE_CODE = ROOT / "tests" / "drill_gate"


@pytest.mark.sumo
def test_sigint_during_run_writes_what_was_recorded(tmp_path, hexbridge_cache):
    """SIGINT in the middle of the traffic: the run is held at a gate (tests/drill_gate)
    at the first step with an arrival, interrupted there, then let go, so it stops at
    the next step boundary on every machine, however fast (no clock decides)."""
    out = tmp_path / "run"
    gate = tmp_path / "gate"
    gate.mkdir()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(GATE_CODE), *filter(None, [os.environ.get("PYTHONPATH")])]),
        "HEXBRIDGE_DRILL_GATE": str(gate), "HEXBRIDGE_DRILL_GATE_ARRIVED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "hexbridge.cli", "run", str(ROOT / "scenarios" / "paper.toml"),
         "--out", str(out), "--no-progress"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        held = _wait_for_gate(gate, proc)
        proc.send_signal(signal.SIGINT)  # pending before the gate can see its go file
        (gate / f"{held}.go").write_text("")
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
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


def _wait_for_gate(gate: Path, proc: subprocess.Popen) -> str:
    """The tag of the run held at ``gate`` (its ``.inflight`` file), once it is there; a
    run that ends first fails the test with its output (the timeout stops a hang only)."""
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        found = sorted(gate.glob("*.inflight"))
        if found:
            return found[0].stem
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the run ended before its gate (exit {proc.returncode}): {err[-2000:]}")
        time.sleep(0.02)
    pytest.fail("the run never reached its gate")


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
