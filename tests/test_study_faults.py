"""Study fault drills (real processes, no mocks): the Dask worker process running a
simulation is SIGKILLed in the middle of the run, while ``hexbridge study`` is running
in its own process.

What must hold (docs/studies.md, "Resuming" and "Failures"):

* the study finishes; its exit status is 0 when every run finished, 1 when one failed;
* every run finished before the kill is untouched (same files, same bytes, same mtimes);
* the killed run is retried once (``WORKER_RETRIES``) and finishes, or, killed on both
  attempts, is recorded as failed in ``study.parquet`` and its ``run.json``;
* a second ``hexbridge study`` runs only what is left and keeps the finished runs.

Each drill prints a ``DRILL`` line with what it observed (``pytest -s`` shows them).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import psutil  # a test dependency (pyproject)
import pytest

from hexbridge.outputs import read_marker

ROOT = Path(__file__).resolve().parents[1]
FINAL = {"complete", "gridlock", "max_time"}

# 2 configurations x 3 seeds on a rings=2 (19-cell) airspace; two aircraft kept in the air
# for 30,000 s at a 0.25 s step: about 1 to 4 s per run in its worker (with the invariant
# checks the test suite turns on), long enough to catch one in flight.
STUDY_TOML = """
name = "faults"
seeds = 3

[base]
grid = { rings = 2 }
flight = { step_s = 0.25 }
traffic = { kind = "constant", volume = 2, duration_s = 30000.0, warmup_s = 100.0 }
end = { max_time_s = 45000.0, gridlock_s = 3000.0 }

[configs.fixed0]
"kt.mode" = "fixed"
"kt.value" = 0.0

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""
RUNS = [f"{c}-s{s}" for c in ("fixed0", "fixed3") for s in (1, 2, 3)]
MIN_IN_FLIGHT_S = 0.3  # a run is killed once it has been running this long
TIMEOUT_S = 90.0


def _start(study: Path, out: Path, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hexbridge.cli", "study", str(study), "--workers", "2",
         "--out", str(out), "--no-progress"],
        cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    try:
        stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"the study did not finish within {TIMEOUT_S:.0f} s:\n{stderr[-3000:]}")
    return proc.returncode, stdout, stderr


def _files(run_dir: Path) -> dict[str, tuple[int, str]]:
    """Every file of a run folder: mtime (ns) and SHA-256."""
    return {p.name: (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(run_dir.iterdir()) if p.is_file()}


def _snapshot(out: Path, names) -> dict[str, dict[str, tuple[int, str]]]:
    return {n: _files(out / "runs" / n) for n in names}


def _finished(out: Path) -> dict[str, float]:
    """Runs whose run.json says complete with a final status: name -> run.json mtime."""
    done = {}
    for n in RUNS:
        m = read_marker(out / "runs" / n)
        if m and m.get("complete") and m.get("status") in FINAL:
            done[n] = (out / "runs" / n / "run.json").stat().st_mtime
    return done


def _worker_runs(study_pid: int, out: Path) -> dict[str, int]:
    """Run name -> pid of the process (a Dask worker, child of the study process) that
    has files of that run folder open (SUMO's outputs, from libsumo in the worker)."""
    runs_dir = str((out / "runs").resolve()) + os.sep
    found: dict[str, int] = {}
    try:
        children = psutil.Process(study_pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return found
    for c in children:
        try:
            cmd = " ".join(c.cmdline())
            if "multiprocessing" not in cmd and "dask" not in cmd and "distributed" not in cmd:
                continue
            for f in c.open_files():
                if f.path.startswith(runs_dir):
                    found[f.path[len(runs_dir):].split(os.sep, 1)[0]] = c.pid
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return found


@dataclass
class Kill:
    run: str  # the run whose worker was killed
    pid: int  # the worker process
    at: float  # time.time() of the SIGKILL
    after_s: float  # seconds after the study was started
    in_flight_s: float  # how long the run had been running in that worker
    finished: dict[str, dict[str, tuple[int, str]]]  # finished runs, snapshot before the kill
    latest: str | None  # the run finished last before the kill (its worker was killed)


def _kill_in_flight(proc: subprocess.Popen, out: Path, t_start: float, *,
                    run: str | None = None, started_after: float = 0.0,
                    need_finished: bool = True) -> Kill:
    """Wait until a run is in flight (run.json complete=false, a worker holds its files)
    and SIGKILL its worker. With ``need_finished`` (the first kill), wait until a run has
    finished and kill the worker that finished the latest one while it runs its next run:
    the study's client may still hold that result, which then lives only in the dying
    worker (the worst case for "finished runs are kept"). ``run``/``started_after``: kill
    only that run, in an attempt started after that time (the retry)."""
    deadline = time.monotonic() + TIMEOUT_S
    seen_since: dict[tuple[str, int], float] = {}
    ran_by: dict[str, int] = {}
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the study ended (exit {proc.returncode}) before a run could be "
                        f"killed:\n{proc.stderr.read()[-3000:]}")
        now = time.monotonic()
        flying = _worker_runs(proc.pid, out)
        ran_by.update(flying)
        seen_since = {k: v for k, v in seen_since.items() if flying.get(k[0]) == k[1]}
        for r, pid in flying.items():
            seen_since.setdefault((r, pid), now)
        done = _finished(out)
        latest = max(done, key=done.get) if done else None
        for (r, pid), since in seen_since.items():
            if now - since < MIN_IN_FLIGHT_S or r in done:
                continue
            if run is not None and r != run:
                continue
            m = read_marker(out / "runs" / r)
            if not m or m.get("complete") is not False or "status" in m:
                continue  # not (or no longer) running
            if float(m.get("started", 0.0)) <= started_after:
                continue  # still the attempt seen before
            if need_finished and (latest is None or ran_by.get(latest) != pid):
                continue
            finished = _snapshot(out, done)
            if flying.get(r) != pid or _finished(out).keys() != done.keys():
                break  # something moved while taking the snapshot: look again
            os.kill(pid, signal.SIGKILL)
            t = time.time()
            return Kill(r, pid, t, t - t_start, now - since, finished,
                        latest if need_finished else None)
        time.sleep(0.02)
    pytest.fail(f"no run to kill was found in flight within {TIMEOUT_S:.0f} s")


def _summary(stdout: str) -> tuple[int, int]:
    """(runs run, runs kept) from the CLI's summary line."""
    m = re.search(r"study faults: (\d+) runs in [\d.]+ s, (\d+) kept from before", stdout)
    assert m, stdout
    return int(m.group(1)), int(m.group(2))


def _table(out: Path) -> pd.DataFrame:
    t = pd.read_parquet(out / "study.parquet")
    t["run"] = t["config"] + "-s" + t["seed"].astype(str)
    return t.set_index("run")


def _assert_untouched(before: dict, out: Path, what: str) -> None:
    for name, files in before.items():
        assert _files(out / "runs" / name) == files, f"{name} changed {what}"


def _study(tmp_path: Path) -> tuple[Path, Path]:
    p = tmp_path / "faults.toml"
    p.write_text(STUDY_TOML)
    return p, tmp_path / "study"


@pytest.mark.sumo
@pytest.mark.slow
def test_sigkilled_worker_is_retried_and_finished_runs_are_kept(tmp_path, sumo_home):
    study, out = _study(tmp_path)
    t0 = time.time()
    proc = _start(study, out, tmp_path)
    kill = _kill_in_flight(proc, out, t0)
    rc, stdout, stderr = _finish(proc)
    wall = time.time() - t0
    assert rc == 0, stdout + stderr  # the killed run was retried: nothing failed
    assert "Traceback" not in stderr, stderr
    assert _summary(stdout) == (6, 0)
    assert kill.finished, "no run had finished before the kill"
    # the runs finished before the kill: the same files, bytes and mtimes
    _assert_untouched(kill.finished, out, "by the kill")
    # the killed run: run again from the start, after the kill, to a final status
    m = read_marker(out / "runs" / kill.run)
    assert m["complete"] is True and m["status"] in FINAL, m
    assert m["started"] > kill.at, "the killed run was not run again"
    assert m["aircraft"] > 0
    t = _table(out)
    assert sorted(t.index) == sorted(RUNS)
    assert set(t["status"]) <= FINAL and (t["error"] == "").all(), t[["status", "error"]]
    assert not t["reused"].any()
    row = t.loc[kill.run]
    assert row["aircraft"] == m["aircraft"] and row["end_s"] == m["end_s"]
    info = json.loads((out / "study.json").read_text())
    assert info["complete"] and info["ran"] == 6 and info["counts"] == {
        k: int(v) for k, v in t["status"].value_counts().items()}
    print(f"\nDRILL retry: killed worker pid {kill.pid} running {kill.run} "
          f"{kill.in_flight_s:.2f} s into the run, {kill.after_s:.1f} s after the start "
          f"(finished before: {sorted(kill.finished)}, latest {kill.latest} on that worker); "
          f"exit {rc} after {wall:.1f} s; {kill.run} rerun from "
          f"{m['started'] - kill.at:+.2f} s: {m['status']}, {m['aircraft']} aircraft, "
          f"run wall {row['wall_s']:.2f} s; statuses {info['counts']}")

    # a second invocation: nothing left to run, every run kept as it is
    after = _snapshot(out, RUNS)
    t1 = time.time()
    rc2, stdout2, stderr2 = _finish(_start(study, out, tmp_path))
    assert rc2 == 0, stdout2 + stderr2
    assert _summary(stdout2) == (0, 6)
    _assert_untouched(after, out, "by the second invocation")
    t2 = _table(out)
    assert t2["reused"].all() and set(t2["status"]) <= FINAL
    print(f"DRILL retry, second invocation: 0 run, 6 kept, {time.time() - t1:.1f} s, "
          f"all 6 run folders unchanged")


@pytest.mark.sumo
@pytest.mark.slow
def test_worker_killed_on_both_attempts_is_recorded_and_resumed(tmp_path, sumo_home):
    study, out = _study(tmp_path)
    t0 = time.time()
    proc = _start(study, out, tmp_path)
    first = _kill_in_flight(proc, out, t0)
    # the retry of the same run, in another (or the restarted) worker: kill it too
    second = _kill_in_flight(proc, out, t0, run=first.run, started_after=first.at,
                             need_finished=False)
    rc, stdout, stderr = _finish(proc)
    wall = time.time() - t0
    assert rc == 1, stdout + stderr  # a run failed (docs/studies.md: exit status 1)
    assert "Traceback" not in stderr, stderr
    assert _summary(stdout) == (6, 0)
    assert f"failed: {first.run.rsplit('-s', 1)[0]} seed {first.run.rsplit('-s', 1)[1]}: " \
           f"the worker process died" in stdout, stdout
    _assert_untouched(first.finished, out, "by the first kill")
    _assert_untouched(second.finished, out, "by the second kill")
    t = _table(out)
    assert sorted(t.index) == sorted(RUNS)
    row = t.loc[first.run]
    assert row["status"] == "error"
    assert "the worker process died while running it" in row["error"]
    assert "2 attempts" in row["error"] and "KilledWorker" in row["error"]
    assert "\n" not in row["error"]
    others = t.drop(index=first.run)
    assert set(others["status"]) <= FINAL and (others["error"] == "").all()
    m = read_marker(out / "runs" / first.run)
    assert m["complete"] is False and m["status"] == "error"
    assert m["error"] == row["error"]
    print(f"\nDRILL twice: killed {first.run} in worker {first.pid} "
          f"({first.in_flight_s:.2f} s in, {first.after_s:.1f} s after the start), then its "
          f"retry in worker {second.pid} ({second.in_flight_s:.2f} s in, "
          f"{second.after_s:.1f} s); exit {rc} after {wall:.1f} s; recorded: {row['error']}")

    # a second invocation runs only the failed run and keeps the 5 others
    kept = _snapshot(out, [n for n in RUNS if n != first.run])
    t1 = time.time()
    rc2, stdout2, stderr2 = _finish(_start(study, out, tmp_path))
    assert rc2 == 0, stdout2 + stderr2
    assert _summary(stdout2) == (1, 5)
    _assert_untouched(kept, out, "by the second invocation")
    m2 = read_marker(out / "runs" / first.run)
    assert m2["complete"] is True and m2["status"] in FINAL
    t2 = _table(out)
    assert set(t2["status"]) <= FINAL and (t2["error"] == "").all()
    assert t2["reused"].sum() == 5 and not t2.loc[first.run, "reused"]
    print(f"DRILL twice, second invocation: ran {first.run} ({m2['status']}, "
          f"{m2['aircraft']} aircraft), kept 5 unchanged, {time.time() - t1:.1f} s")
