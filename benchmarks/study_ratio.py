"""Per run in a study worker against SUMO's own replay of the same run folder.

    python benchmarks/study_ratio.py            # fixed-vs-adaptive-limited, 4 seeds
    python benchmarks/study_ratio.py --study fixed-vs-adaptive --seeds 4
    python benchmarks/study_ratio.py --study fixed-vs-adaptive-limited --seeds 2 --repeats 2
    python benchmarks/study_ratio.py --sumo-start reuse    # the study's default only

Each repeat runs ``hexbridge study scenarios/studies/STUDY.toml --seeds S --workers W``
as a process into a new study folder, then, one after the other, the bare
``sumo -c run.sumocfg`` of every run folder of it (the eclipse-sumo wheel's binary,
SUMO_HOME set as the adapter sets it). A run folder without ``run.sumocfg`` (a lean
study run) is given one first by ``hexbridge replay RUN_DIR``, not timed. With
``--sumo-start both`` (the default) each repeat runs the study twice, alternated:
``--sumo-start reuse`` (the default of ``hexbridge study``: a worker keeps its SUMO
between runs) and ``--sumo-start fresh`` (SUMO started for every run), each replayed.

Printed per repeat and over all: the median of the runs' ``run_scenario_cpu_s`` (CPU
seconds of ``run_scenario`` in the worker, from each ``run.json``: the worker's
imports are paid once per worker, not per run), the median CPU seconds of the bare
replays (user + system of the child process), the ratio of the two medians (the
target of issue 27: at most 1.75) and the median of the per-run ratios; with the load
average before and after. CPU times, not wall times: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "studies"


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def child_cpu(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> float:
    """CPU seconds (user + system) of ``cmd`` run to its end in a child process."""
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr[-2000:]}")
    return (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)


def sumo_env() -> tuple[str, dict[str, str]]:
    from hexbridge.sumo.adapter import _ensure_sumo_home, sumo_binary

    binary = sumo_binary("sumo")
    _ensure_sumo_home()
    return binary, dict(os.environ)


def one_repeat(name: str, seeds: int, workers: int, out: Path, sumo_start: str
               ) -> list[tuple[str, float, float]]:
    """(run, run_scenario_cpu_s, bare replay CPU s) for every finished run of one study."""
    cmd = [sys.executable, "-m", "hexbridge.cli", "study", str(STUDIES / f"{name}.toml"),
           "--seeds", str(seeds), "--workers", str(workers), "--out", str(out), "--no-progress",
           "--sumo-start", sumo_start]
    t0 = time.perf_counter()
    study_cpu = child_cpu(cmd, ROOT)
    print(f"  hexbridge study {name} --seeds {seeds} --workers {workers} "
          f"--sumo-start {sumo_start}: "
          f"{time.perf_counter() - t0:.1f} s wall, {study_cpu:.1f} s CPU of the command and its "
          f"workers; load {load()}", flush=True)
    binary, env = sumo_env()
    rows = []
    for d in sorted((out / "runs").iterdir()):
        try:
            info = json.loads((d / "run.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        cpu = info.get("timings", {}).get("run_scenario_cpu_s")
        if not info.get("complete") or cpu is None:
            continue
        if not (d / "run.sumocfg").is_file():
            child_cpu([sys.executable, "-m", "hexbridge.cli", "replay", str(d)], ROOT)
        bare = child_cpu([binary, "-c", "run.sumocfg", "--no-step-log"], d, env)
        rows.append((d.name, float(cpu), bare))
    return rows


def summary(label: str, rows: list[tuple[str, float, float]]) -> None:
    run = statistics.median(r[1] for r in rows)
    bare = statistics.median(r[2] for r in rows)
    per = statistics.median(r[1] / r[2] for r in rows)
    print(f"{label}: {len(rows)} runs; median run_scenario_cpu_s {run:.2f} s, median bare "
          f"replay CPU {bare:.2f} s: ratio of the medians {run / bare:.2f}, median of the "
          f"per-run ratios {per:.2f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="fixed-vs-adaptive-limited")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--sumo-start", choices=("reuse", "fresh", "both"), default="both")
    args = ap.parse_args()
    modes = ("reuse", "fresh") if args.sumo_start == "both" else (args.sumo_start,)
    print(f"study runs vs bare replays, {time.strftime('%Y-%m-%d %H:%M')}, "
          f"{os.cpu_count()} cores, load {load()}", flush=True)
    every: dict[str, list] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory(prefix="hexratio-") as tmp:
        for k in range(args.repeats):
            for m in modes if k % 2 == 0 else modes[::-1]:
                rows = one_repeat(args.study, args.seeds, args.workers,
                                  Path(tmp) / f"{m}{k}", m)
                summary(f"repeat {k + 1}, --sumo-start {m}", rows)
                every[m] += rows
    if args.repeats > 1:
        for m in modes:
            summary(f"all repeats, --sumo-start {m}", every[m])
    print(f"load at the end {load()}")


if __name__ == "__main__":
    main()
