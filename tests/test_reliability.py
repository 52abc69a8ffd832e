"""Reliability drills, second round (issue 19), with real processes and real SUMO.

* One writer per folder: a second ``hexbridge run`` or ``hexbridge study`` on a folder
  in use fails at once with one line naming the folder and the holder, writing nothing;
  a holder killed with SIGKILL never blocks the next one; ``hexbridge report`` reads a
  study that is still running. The first invocation is held in the middle of a real
  run by the test-only gate of ``tests/drill_gate/`` (no clock decides anything).
* Damaged results: a truncated Parquet table and a deleted SUMO output of finished
  runs are refused by the report (naming run and file) and run again on resume.
* Full disks: ``RLIMIT_FSIZE`` in the child process (SIGXFSZ ignored, as Python does)
  makes a write fail with EFBIG: one line naming the file and the errno, the run folder
  marked incomplete, the finished runs of the study untouched. A folder that cannot be
  written is a one-line error before SUMO starts.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hexbridge.outputs import LOCK_FILE, damaged_files, file_record, is_finished, read_marker

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parents[1]
GATE_CODE = Path(__file__).resolve().parent / "drill_gate"
DEMO = ROOT / "scenarios" / "demo.toml"
TIMEOUT_S = 300.0  # a guard against a hung drill only

STUDY_TOML = """
name = "lockdrill"
seeds = 2

[base]
grid = { rings = 2 }
traffic = { kind = "batches", batch_sizes = [4, 4], batch_times_s = [0.0, 300.0] }
end = { max_time_s = 8000.0, gridlock_s = 3000.0 }

[configs.fixed0]
"kt.mode" = "fixed"
"kt.value" = 0.0

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""


def _env(gate: Path | None) -> dict[str, str]:
    env = dict(os.environ)
    if gate is not None:
        env["HEXBRIDGE_DRILL_GATE"] = str(gate)
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (str(GATE_CODE), env.get("PYTHONPATH", "")) if p)
    return env


def _start(args: list[str], cwd: Path, gate: Path | None = None,
           fsize: int | None = None) -> subprocess.Popen:
    def limit() -> None:  # in the child: a file size limit, SIGXFSZ ignored (EFBIG)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.Popen([sys.executable, "-m", "hexbridge.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(gate), preexec_fn=limit if fsize is not None else None)


def _finish(p: subprocess.Popen) -> tuple[int, str, str]:
    try:
        out, err = p.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        pytest.fail(f"hung: {err[-2000:]}")
    return p.returncode, out, err


def _cli(args: list[str], cwd: Path, **kw) -> tuple[int, str, str]:
    return _finish(_start(args, cwd, **kw))


def _snapshot(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, tuple[int, str]]:
    """Every file under ``folder``: mtime (ns) and SHA-256."""
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns,
                                         hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(folder.rglob("*"))
            if p.is_file() and not str(p.relative_to(folder)).startswith(skip)}


def _wait_held(gate: Path, proc: subprocess.Popen, n: int = 1) -> list[dict]:
    """Wait until ``n`` runs have arrived at the gate (the drill lets them go)."""
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        held = sorted(gate.glob("*.inflight"), key=lambda p: p.stat().st_mtime_ns)
        if len(held) >= n:
            return [json.loads(p.read_text()) for p in held]
        if proc.poll() is not None:
            pytest.fail(f"ended (exit {proc.returncode}) before {n} runs were held:\n"
                        f"{proc.stderr.read()[-3000:]}")
        time.sleep(0.02)
    pytest.fail(f"hung: waited for {n} held runs")


def _release(gate: Path, held: dict) -> None:
    (gate / f"{held['tag']}.go").write_text("")


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# -- one writer per folder ------------------------------------------------------------

def test_second_run_on_a_folder_in_use_fails_at_once(tmp_path, hexbridge_cache):
    gate = tmp_path / "gate"
    gate.mkdir()
    out = tmp_path / "run"
    first = _start(["run", str(DEMO), "--out", str(out), "--no-progress"], tmp_path, gate)
    try:
        (held,) = _wait_held(gate, first)
        assert held["pid"] == first.pid
        before = _snapshot(out)
        rc, _, err = _cli(["run", str(DEMO), "--out", str(out), "--no-progress"], tmp_path)
        line = _one_line(err)
        assert rc == 2 and line.startswith("hexbridge run: error: "), err
        assert str(out) in line and f"pid {first.pid} " in line and "hexbridge run" in line
        assert "nothing was written" in line
        assert _snapshot(out) == before  # nothing written, not even the lock file
        _release(gate, held)
        rc, _, err = _finish(first)
    finally:
        if first.poll() is None:
            first.kill()
    assert rc == 0, err
    assert is_finished(read_marker(out))
    assert not damaged_files(out, read_marker(out))


def test_a_killed_holder_never_blocks(tmp_path, hexbridge_cache):
    gate = tmp_path / "gate"
    gate.mkdir()
    out = tmp_path / "run"
    first = _start(["run", str(DEMO), "--out", str(out), "--no-progress"], tmp_path, gate)
    _wait_held(gate, first)
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    # the lock file still names the dead holder: its content decides nothing
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == first.pid
    assert read_marker(out)["complete"] is False
    rc, stdout, err = _cli(["run", str(DEMO), "--out", str(out), "--no-progress"], tmp_path)
    assert rc == 0, err
    assert is_finished(read_marker(out))
    assert json.loads((out / LOCK_FILE).read_text())["pid"] != first.pid


def test_study_in_use_refuses_a_second_writer_and_report_reads_it(tmp_path,
                                                                  hexbridge_cache):
    study = tmp_path / "lockdrill.toml"
    study.write_text(STUDY_TOML)
    out = tmp_path / "study"
    gate = tmp_path / "gate"
    gate.mkdir()
    args = ["study", str(study), "--workers", "1", "--out", str(out), "--no-progress"]
    first = _start(args, tmp_path, gate)
    try:
        # seed-major order, one worker: fixed0-s1, fixed3-s1 finish; fixed0-s2 is held
        for n in (1, 2):
            _release(gate, _wait_held(gate, first, n)[-1])
        held = _wait_held(gate, first, 3)[-1]
        assert held["run"] == "fixed0-s2"
        before = _snapshot(out)

        rc, _, err = _cli(args, tmp_path)  # a second study on the same folder
        line = _one_line(err)
        assert rc == 2 and line.startswith("hexbridge study: error: "), err
        assert str(out) in line and f"pid {first.pid} " in line and "hexbridge study" in line

        run_dir = out / "runs" / "fixed0-s2"  # the run folder the worker writes in
        rc, _, err = _cli(["run", str(DEMO), "--out", str(run_dir), "--no-progress",
                           "--force"], tmp_path)
        line = _one_line(err)
        assert rc == 2 and str(run_dir) in line and f"pid {held['pid']} " in line, err
        assert _snapshot(out) == before

        rc, stdout, err = _cli(["report", str(out)], tmp_path)  # reads, takes no lock
        assert rc == 0, err
        assert "still running" in stdout and "2 runs not finished yet (1 running now)" \
            in stdout, stdout
        assert _snapshot(out, skip=("report",)) == before
        runs = (out / "report" / "runs.csv").read_text()
        assert runs.count("still running") == 2, runs

        deadline = time.monotonic() + TIMEOUT_S
        while first.poll() is None and time.monotonic() < deadline:  # let every run go
            for p in gate.glob("*.inflight"):
                if not (gate / f"{p.stem}.go").exists():
                    _release(gate, json.loads(p.read_text()))
            time.sleep(0.02)
        rc, stdout, err = _finish(first)
    finally:
        if first.poll() is None:
            first.kill()
    assert rc == 0, err
    assert all(is_finished(read_marker(d)) for d in (out / "runs").iterdir())


# -- damaged results ------------------------------------------------------------------

def test_damaged_runs_are_refused_by_the_report_and_rerun(tmp_path, hexbridge_cache):
    study = tmp_path / "lockdrill.toml"
    study.write_text(STUDY_TOML)
    out = tmp_path / "study"
    args = ["study", str(study), "--workers", "1", "--out", str(out), "--no-progress"]
    rc, _, err = _cli(args, tmp_path)
    assert rc == 0, err
    runs = out / "runs"
    pq = runs / "fixed0-s1" / "aircraft.parquet"
    size = pq.stat().st_size
    with open(pq, "r+b") as fh:
        fh.truncate(size // 2)
    # an optional table (a run without holds reads as empty) that the record still names;
    # the study's runs are lean: no SUMO XML outputs to damage
    (runs / "fixed3-s2" / "holds.parquet").unlink()
    kept = _snapshot(runs / "fixed3-s1") | {"": _snapshot(runs / "fixed0-s2")}

    rc, stdout, err = _cli(["report", str(out)], tmp_path)
    assert rc == 0, err
    assert f"run fixed0-s1: aircraft.parquet: {size // 2:,} bytes, run.json recorded " \
           f"{size:,} (truncated?)" in stdout, stdout
    assert "run fixed3-s2: holds.parquet: missing" in stdout, stdout
    assert (out / "report" / "runs.csv").read_text().count("damaged: ") == 2

    rc, stdout, err = _cli(args, tmp_path)  # resume: the two damaged runs are run again
    assert rc == 0, err
    assert "damaged, running it again: fixed0-s1: aircraft.parquet:" in err, err
    assert "damaged, running it again: fixed3-s2: holds.parquet: missing" in err, err
    assert "2 runs in" in stdout and "2 kept from before" in stdout, stdout
    assert (_snapshot(runs / "fixed3-s1") | {"": _snapshot(runs / "fixed0-s2")}) == kept
    for d in runs.iterdir():
        assert is_finished(read_marker(d)) and not damaged_files(d, read_marker(d))
    rc, stdout, err = _cli(["report", str(out)], tmp_path)
    assert rc == 0 and "  refused " not in stdout, stdout


def test_edited_file_of_the_same_size_is_found(tmp_path):
    d = tmp_path
    (d / "a.parquet").write_bytes(b"x" * 100)
    (d / "tripinfo.xml").write_bytes(b"<tripinfos/>")
    marker = {"files": {n: file_record(d / n) for n in ("a.parquet", "tripinfo.xml")}}
    assert damaged_files(d, marker) == []
    (d / "a.parquet").write_bytes(b"x" * 99 + b"y")
    assert damaged_files(d, marker) == [
        "a.parquet: contents changed (its sha256 differs from run.json's)"]
    assert damaged_files(d, {"complete": True}) == []  # no record: taken as it is


# -- full disks and folders that cannot be written ------------------------------------

# a file size limit above the 2-ring network's copy in the run folder (1.3 MB) and below
# the demo run's fcd.xml (2.3 MB): SUMO's write of fcd.xml fails with EFBIG
FCD_LIMIT = 1_800_000


def test_full_disk_in_a_run_is_one_line_and_marks_the_folder_incomplete(tmp_path,
                                                                        hexbridge_cache):
    out = tmp_path / "run"
    rc, _, err = _cli(["run", str(DEMO), "--set", "output.fcd=true", "--out", str(out),
                       "--no-progress"], tmp_path, fsize=FCD_LIMIT)
    line = _one_line(err)
    assert rc == 2, err
    assert line == (f"hexbridge run: error: cannot write fcd.xml in {out}: "
                    f"[Errno 27] File too large (EFBIG)"), line
    m = read_marker(out)
    assert m["complete"] is False and m["status"] == "error" and "fcd.xml" in m["error"]
    assert not is_finished(m)


def test_full_disk_in_a_study_keeps_the_finished_runs(tmp_path, hexbridge_cache):
    study = tmp_path / "full.toml"
    study.write_text(STUDY_TOML.replace('name = "lockdrill"', 'name = "full"')
                     .replace("[base]", "[base]\noutput = { fcd = true }")
                     .replace("\n[configs.fixed3]\n\"kt.mode\" = \"fixed\"\n"
                              "\"kt.value\" = 3.0\n", "\n"))
    out = tmp_path / "study"
    args = ["study", str(study), "--workers", "1", "--out", str(out), "--no-progress"]
    rc, _, err = _cli([*args, "--seeds", "1"], tmp_path)  # fixed0-s1 finishes normally
    assert rc == 0, err
    s1 = out / "runs" / "fixed0-s1"
    before = _snapshot(s1)

    # fixed0-s2 on a "full disk": its fcd.xml (8 aircraft, 320 kB) outgrows 100 kB, the
    # study's own files (study.parquet, ...) stay far below
    rc, stdout, err = _cli(args, tmp_path, fsize=100_000)
    assert rc == 1, err
    s2 = out / "runs" / "fixed0-s2"
    failed = [x for x in stdout.splitlines() if x.strip().startswith("failed:")]
    assert failed == [f"  failed: fixed0 seed 2: cannot write fcd.xml in "
                      f"{s2}: [Errno 27] File too large (EFBIG)"], stdout
    m = read_marker(s2)
    assert m["complete"] is False and m["status"] == "error"
    assert _snapshot(s1) == before  # untouched
    assert is_finished(read_marker(s1)) and not damaged_files(s1, read_marker(s1))


def test_folder_that_cannot_be_written_fails_before_sumo_starts(tmp_path, hexbridge_cache):
    # 1. a path under a regular file (ENOTDIR: root cannot create it either)
    f = tmp_path / "a-file"
    f.write_text("x")
    rc, _, err = _cli(["run", str(DEMO), "--out", str(f / "run"), "--no-progress"],
                      tmp_path)
    line = _one_line(err)
    assert rc == 2 and "cannot create the run folder" in line and "ENOTDIR" in line, err
    # 2. a folder that exists, where creating files works but no byte can be written
    #    (RLIMIT_FSIZE = 0: every write fails with EFBIG, for root as for anybody): the
    #    write probe catches it; os.access alone would say the folder is writable
    out = tmp_path / "run"
    out.mkdir()
    rc, _, err = _cli(["run", str(DEMO), "--out", str(out), "--no-progress"], tmp_path,
                      fsize=0)
    line = _one_line(err)
    assert rc == 2 and line == (f"hexbridge run: error: --out {out}: cannot write in the "
                                f"run folder ([Errno 27] File too large (EFBIG))"), err
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]  # SUMO never started
    rc, _, err = _cli(["study", str(ROOT / "scenarios" / "studies" / "discounting.toml"),
                       "--seeds", "1", "--workers", "1", "--out", str(tmp_path / "st"),
                       "--no-progress"], tmp_path, fsize=0)
    header, line = err.strip().splitlines()  # the study's header, then the error
    assert header.startswith("study discounting: "), err
    assert rc == 2 and line == (f"hexbridge study: error: --out {tmp_path / 'st'}: cannot "
                                f"write in the study folder ([Errno 27] File too large "
                                f"(EFBIG))"), err
    assert not (tmp_path / "st" / "runs").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a read-only folder anyway")
def test_read_only_folder_is_one_line(tmp_path, hexbridge_cache):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        rc, _, err = _cli(["run", str(DEMO), "--out", str(out), "--no-progress"], tmp_path)
    finally:
        out.chmod(0o755)
    line = _one_line(err)
    assert rc == 2 and str(out) in line and "EACCES" in line, err
    assert not list(out.iterdir())
