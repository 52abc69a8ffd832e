"""Study fault drills (real processes, real SUMO, no mocks): the Dask worker process
running a simulation is SIGKILLed in the middle of the run, while ``hexbridge study`` is
running in its own process.

What must hold (docs/running.md, "Resuming" and "Failures"):

* the study finishes; its exit status is 0 when every run finished, 1 when one failed;
* every run finished before the kill is untouched (same files, same bytes, same mtimes);
* the killed run is retried once (``WORKER_RETRIES``) and finishes, or, killed on both
  attempts, is recorded as failed in ``study.parquet`` and its ``run.json``;
* a second ``hexbridge study`` runs only what is left and keeps the finished runs.

The drills are deterministic: no clock decides what happens. The study runs with the
test-only gate of ``tests/drill_gate/sitecustomize.py``, which holds every run of a
worker in flight (SUMO started, its outputs open, ``run.json`` saying incomplete) until
the drill lets it go. The drill lets runs go one by one and kills a worker while it
holds a known run: the same sequence of events on every machine. (Before the gate, the
drill raced the runs with a clock and failed on fresh machines when a retry finished
before it could be seen.)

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
GATE_CODE = Path(__file__).resolve().parent / "drill_gate"
FINAL = {"complete", "gridlock", "stalled", "max_time"}

# 2 configurations x 3 seeds on a rings=2 (19-cell) airspace, two aircraft in the air
# at a time for 3,000 s: about a second per run. The gate, not the run length, keeps a
# run in flight while the drill kills its worker.
STUDY_TOML = """
name = "faults"
seeds = 3

[base]
grid = { rings = 2 }
flight = { step_s = 0.25 }
traffic = { kind = "constant", volume = 2, duration_s = 3000.0, warmup_s = 100.0 }
end = { max_time_s = 6000.0, gridlock_s = 3000.0 }

[configs.fixed0]
"kt.mode" = "fixed"
"kt.value" = 0.0

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""
RUNS = [f"{c}-s{s}" for c in ("fixed0", "fixed3") for s in (1, 2, 3)]
# a guard against a hung drill only: nothing waits on a clock to decide what to do
TIMEOUT_S = 300.0


def _start(study: Path, out: Path, cwd: Path, gate: Path | None = None,
           sigint_ignored: bool = False, close_gate: bool = False) -> subprocess.Popen:
    env = dict(os.environ)
    if close_gate:
        env["HEXBRIDGE_DRILL_GATE_CLOSE"] = "1"
    if gate is not None:
        env["HEXBRIDGE_DRILL_GATE"] = str(gate)
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (str(GATE_CODE), env.get("PYTHONPATH", "")) if p)
    return subprocess.Popen(
        [sys.executable, "-m", "hexbridge.cli", "study", str(study), "--workers", "2",
         "--out", str(out), "--no-progress"],
        cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        # as a background job of a shell script starts it: SIGINT ignored, inherited
        preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored
        else None)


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


def _finished(out: Path) -> set[str]:
    """Runs whose run.json says complete with a final status."""
    done = set()
    for n in RUNS:
        m = read_marker(out / "runs" / n)
        if m and m.get("complete") and m.get("status") in FINAL:
            done.add(n)
    return done


@dataclass(frozen=True)
class Held:
    """A run held in flight by the gate: its run folder name, worker pid and tag."""

    run: str
    pid: int
    tag: str


class Gate:
    """The drill's side of tests/drill_gate/sitecustomize.py."""

    def __init__(self, path: Path, proc: subprocess.Popen | None = None):
        path.mkdir()
        self.path = path
        self.proc = proc
        self.released: set[str] = set()  # tags let go, or killed

    def held(self) -> list[Held]:
        """Runs in flight now, waiting to be let go (in the order they arrived)."""
        found = []
        for p in sorted(self.path.glob("*.inflight"), key=lambda p: p.stat().st_mtime_ns):
            m = json.loads(p.read_text())
            if m["tag"] not in self.released:
                found.append(Held(m["run"], int(m["pid"]), m["tag"]))
        return found

    def release(self, h: Held) -> None:
        (self.path / f"{h.tag}.go").write_text("")
        self.released.add(h.tag)

    def wait(self, what: str, pred):
        """Poll until ``pred()`` gives something true; fail if the study ends first."""
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            got = pred()
            if got:
                return got
            if self.proc.poll() is not None:
                pytest.fail(f"the study ended (exit {self.proc.returncode}) while the drill "
                            f"waited for {what}:\n{self.proc.stderr.read()[-3000:]}")
            time.sleep(0.02)
        pytest.fail(f"hung: waited {TIMEOUT_S:.0f} s for {what}")

    def release_all(self) -> None:
        """Let every run go, those held now and those still to come, until the study ends."""
        while self.proc.poll() is None:
            for h in self.held():
                self.release(h)
            time.sleep(0.02)


@dataclass
class Kill:
    run: str  # the run whose worker was killed
    pid: int  # the worker process
    at: float  # time.time() of the SIGKILL
    finished: dict[str, dict[str, tuple[int, str]]]  # finished runs, snapshot before the kill
    latest: str | None  # the run that worker had finished just before


def _kill(gate: Gate, h: Held, out: Path, latest: str | None) -> Kill:
    """SIGKILL the worker holding ``h`` (a child of the study process, checked first)."""
    children = {c.pid for c in psutil.Process(gate.proc.pid).children(recursive=True)}
    assert h.pid in children, f"pid {h.pid} is not a process of the study"
    m = read_marker(out / "runs" / h.run)
    assert m and m.get("complete") is False and "status" not in m, m  # really in flight
    finished = _snapshot(out, _finished(out))
    os.kill(h.pid, signal.SIGKILL)
    gate.released.add(h.tag)  # gone with its worker: never held again
    return Kill(h.run, h.pid, time.time(), finished, latest)


def _kill_after_a_finished_run(gate: Gate, out: Path) -> Kill:
    """Both workers hold a run; let one go and, once it has finished and that worker holds
    its next run, kill that worker: the study's client may still hold the finished result,
    which then lives only in the dying worker (the worst case for "finished runs are
    kept")."""
    first = gate.wait("both workers to hold a run",
                      lambda: (h := gate.held()) and len({x.pid for x in h}) >= 2 and h)
    a = first[0]
    gate.release(a)
    nxt = gate.wait(f"{a.run} to finish and its worker to hold its next run",
                    lambda: a.run in _finished(out)
                    and [h for h in gate.held() if h.pid == a.pid])
    return _kill(gate, nxt[0], out, latest=a.run)


def _summary(stdout: str) -> tuple[int, int]:
    """(runs run, runs kept) from the CLI's summary line."""
    m = re.search(r"study faults: (\d+) runs? in [\d.]+ s, (\d+) kept from before", stdout)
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
    gate = Gate(tmp_path / "gate")
    proc = gate.proc = _start(study, out, tmp_path, gate.path)
    kill = _kill_after_a_finished_run(gate, out)
    gate.release_all()  # the retry of the killed run, and the other runs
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
    print(f"\nDRILL retry: killed worker pid {kill.pid} holding {kill.run} in flight "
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
    gate = Gate(tmp_path / "gate")
    proc = gate.proc = _start(study, out, tmp_path, gate.path)
    first = _kill_after_a_finished_run(gate, out)
    # the retry of the same run, in another (or the restarted) worker: kill it too
    retry = gate.wait(f"the retry of {first.run}",
                      lambda: [h for h in gate.held() if h.run == first.run])
    second = _kill(gate, retry[0], out, latest=None)
    gate.release_all()
    rc, stdout, stderr = _finish(proc)
    wall = time.time() - t0
    assert rc == 1, stdout + stderr  # a run failed (docs/running.md: exit status 1)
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
    print(f"\nDRILL twice: killed {first.run} in worker {first.pid} (after {first.latest} "
          f"finished there), then its retry in worker {second.pid}; exit {rc} after "
          f"{wall:.1f} s; recorded: {row['error']}")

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


@pytest.mark.sumo
@pytest.mark.slow
def test_sigint_stops_a_study_started_with_sigint_ignored(tmp_path, sumo_home):
    """A study started in the background of a script inherits SIGINT ignored; SIGINT
    still stops it (exit 130), the table lists the finished run as finished and the runs
    in flight as not_run, and the next invocation runs only those."""
    study, out = _study(tmp_path)
    gate = Gate(tmp_path / "gate")
    proc = gate.proc = _start(study, out, tmp_path, gate.path, sigint_ignored=True)
    held = gate.wait("both workers to hold a run",
                     lambda: (h := gate.held()) and len({x.pid for x in h}) >= 2 and h)
    a = held[0]
    gate.release(a)
    gate.wait(f"{a.run} to finish and be collected", lambda: a.run in _finished(out) and (
        out / "study.parquet").is_file() and (_table(out).loc[a.run, "status"] in FINAL))
    gate.wait("the next runs to be held", lambda: len(gate.held()) >= 2)
    proc.send_signal(signal.SIGINT)
    rc, stdout, stderr = _finish(proc)
    assert rc == 130, stdout + stderr
    assert "interrupted" in stderr
    t = _table(out)
    assert t.loc[a.run, "status"] in FINAL
    stopped = t[t["status"] == "not_run"]
    assert len(stopped) == len(RUNS) - len(_finished(out)) >= 2
    assert set(stopped.index).isdisjoint(_finished(out))
    # the next invocation (no gate) runs exactly the runs that did not finish
    rc2, stdout2, _ = _finish(_start(study, out, tmp_path))
    assert rc2 == 0
    assert _summary(stdout2) == (len(stopped), len(RUNS) - len(stopped))


@pytest.mark.sumo
@pytest.mark.slow
def test_a_run_that_finishes_during_ctrl_c_is_kept_as_finished(tmp_path, sumo_home):
    """Ctrl-C while two runs are in flight, and one of them finishes while the study stops
    (its process held where it closes its cluster): study.parquet lists that run as
    finished, with its code fingerprint, not as not_run. The one line says how many runs
    are kept and the command that goes on; that command, run as printed, runs only the
    other runs and keeps the finished one with its fingerprint."""
    import shlex

    study, out = _study(tmp_path)
    gate = Gate(tmp_path / "gate")
    proc = gate.proc = _start(study, out, tmp_path, gate.path, close_gate=True)
    held = gate.wait("both workers to hold a run",
                     lambda: (h := gate.held()) and len({x.pid for x in h}) >= 2 and h)
    a, b = held[0], held[1]
    proc.send_signal(signal.SIGINT)
    gate.wait("the study to stop at the closing of its cluster",
              lambda: (gate.path / "study-close.waiting").is_file())
    gate.release(a)  # it finishes during the interrupt
    gate.wait(f"{a.run} to finish", lambda: a.run in _finished(out))
    (gate.path / "study-close.go").write_text("")
    rc, _stdout, stderr = _finish(proc)
    assert rc == 130, stderr
    t = _table(out)
    assert t.loc[a.run, "status"] in FINAL and t.loc[a.run, "code"], t.loc[a.run].to_dict()
    assert t.loc[b.run, "status"] == "not_run"
    assert (t["status"] == "not_run").sum() == len(RUNS) - 1
    again = (f"hexbridge study {study} --workers 2 --out {out} --no-progress")
    assert stderr.strip().splitlines()[-1] == (
        f"hexbridge study: interrupted: 1 of {len(RUNS)} runs finished and are kept in "
        f"{out}; the same command runs the other {len(RUNS) - 1}: {again}"), stderr
    argv = shlex.split(again)
    assert argv[0] == "hexbridge"
    proc2 = subprocess.run([sys.executable, "-m", "hexbridge.cli", *argv[1:]], cwd=tmp_path,
                           capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc2.returncode == 0, proc2.stderr
    assert _summary(proc2.stdout) == (len(RUNS) - 1, 1)
    t2 = _table(out)
    assert t2.loc[a.run, "code"] == t.loc[a.run, "code"] and bool(t2.loc[a.run, "reused"])
    assert set(t2["status"]) <= FINAL
