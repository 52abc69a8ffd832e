"""The example scripts under examples/ run as a user would run them, and the Python
API (hexbridge.run, load_run, run_study, netgen) does what docs/api.md says."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import hexbridge
from hexbridge.errors import ConfigError, RunError
from hexbridge.outputs import TABLES

pytestmark = pytest.mark.sumo

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"


def test_the_demo_example_runs(tmp_path, hexbridge_cache):
    proc = subprocess.run([sys.executable, str(REPO / "examples" / "run_demo.py"),
                           str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("adaptive k_t: complete") and "30/30 arrived" in lines[0]
    assert lines[1].startswith("fixed k_t = 3:")
    assert (tmp_path / "adaptive" / "run.json").is_file()


def test_run_returns_the_tables_of_its_folder(tmp_path, hexbridge_cache):
    data = {"name": "api", "grid": {"rings": 1}, "traffic": {"kind": "batches",
            "batch_sizes": [4], "batch_times_s": [0]}}
    res = hexbridge.run(data, seed=3, overrides={"kt.mode": "fixed"}, out=tmp_path / "r")
    assert res.status == "complete" and res.scenario.seed == 3
    assert res.scenario.kt.mode == "fixed"
    back = hexbridge.load_run(tmp_path / "r")
    for name in TABLES:
        assert isinstance(getattr(res, name), pd.DataFrame)
        pd.testing.assert_frame_equal(back.tables[name], res.tables[name])
    assert back.result is None and back.marker["status"] == "complete"


def test_api_errors_are_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"^kt\.mode"):
        hexbridge.scenario(DEMO, overrides={"kt.mode": "sometimes"})
    with pytest.raises(ConfigError, match="^seed"):
        hexbridge.scenario(DEMO, seed=-1)
    with pytest.raises(RunError, match="not a run folder"):
        hexbridge.load_run(tmp_path)


def test_netgen_writes_a_network(tmp_path, sumo_home):
    net = hexbridge.netgen(1, 2.5, tmp_path / "net")
    assert net.is_file() and (tmp_path / "net" / "edges.parquet").is_file()


TINY_STUDY = """
name = "api-tiny"
seeds = 3

[base]
grid = { rings = 1 }
traffic = { kind = "batches", batch_sizes = [3], batch_times_s = [0.0] }
end = { max_time_s = 2500.0, gridlock_s = 1200.0 }

[configs.windowed]
"routing.view" = "windowed"

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""


def test_run_study_runs_every_configuration_and_seed(tmp_path, hexbridge_cache):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_STUDY)
    res = hexbridge.run_study(path, tmp_path / "study", seeds=2, workers=1)
    assert len(res.table) == 4 and set(res.table["seed"]) == {1, 2}
    assert set(res.table["status"]) <= {"complete", "gridlock"}
    again = hexbridge.run_study(path, tmp_path / "study", seeds=2, workers=1)
    assert again.ran == 0 and again.reused == 4
