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


def test_the_study_example_runs(tmp_path, hexbridge_cache):
    proc = subprocess.run([sys.executable, str(REPO / "examples" / "run_study_demo.py"),
                           str(tmp_path)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert sorted(lines[:4]) == ["adaptive seed 1: complete", "adaptive seed 2: complete",
                                 "fixed3 seed 1: complete", "fixed3 seed 2: complete"]
    assert lines[4].startswith("report: ") and Path(lines[4][8:]).is_file()


UNGUARDED = """import hexbridge
print("top level ran")
hexbridge.run_study({study!r}, {out!r}, workers=1)
"""


def test_run_study_without_the_main_guard_fails_at_once(tmp_path, hexbridge_cache):
    """A script calling run_study at its top level would be run again by every Dask
    worker (spawn imports it): it stops before any worker starts, with one line saying
    what to add, and writes nothing."""
    study = tmp_path / "tiny.toml"
    study.write_text(TINY_STUDY)
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED.format(study=str(study), out=str(tmp_path / "study")))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 1
    assert proc.stdout.splitlines() == ["top level ran"]  # once: no worker ran it again
    last = proc.stderr.strip().splitlines()[-1]
    assert last == (f"hexbridge.errors.StudyError: {script} (line 3) calls run_study outside "
                    f"'if __name__ == \"__main__\":': the study's worker processes import the "
                    f"script again and would run it again; put the script's calls under "
                    f"'if __name__ == \"__main__\":' (see examples/run_study_demo.py)")
    assert "Nanny" not in proc.stderr
    assert not (tmp_path / "study").exists()


def test_netgen_needs_out_and_keeps_other_folders(tmp_path, sumo_home):
    """As `hexbridge netgen --out`: no default folder (the committed sumo_net/ is never
    rewritten), a non-empty folder without a network is refused unless force."""
    from hexbridge.errors import NetgenError

    with pytest.raises(NetgenError, match="^out: required"):
        hexbridge.netgen(rings=1, edge_miles=2.5)
    other = tmp_path / "notes"
    other.mkdir()
    (other / "mine.txt").write_text("keep")
    with pytest.raises(NetgenError, match="^out: .* holds no hexbridge network"):
        hexbridge.netgen(1, 2.5, other)
    assert sorted(p.name for p in other.iterdir()) == ["mine.txt"]
    net = hexbridge.netgen(1, 2.5, other, force=True)
    assert net.is_file()
    assert hexbridge.netgen(1, 2.5, other).is_file()  # a network folder is replaced


def test_the_docs_netgen_line_does_not_touch_sumo_net():
    text = (REPO / "docs" / "getting-started.md").read_text()  # "From Python"
    snippet = text[text.index("```python\nimport hexbridge\n\nif __name__ == \"__main__\":"):]
    snippet = snippet[:snippet.index("```\n", 10)]
    line = next(ln for ln in snippet.splitlines() if "hexbridge.netgen(" in ln)
    assert "out=" in line and "sumo_net" not in line
