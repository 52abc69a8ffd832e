"""Studies: the speed-up of 2 workers over 1, per-run times, and the six publication studies.

    python benchmarks/study_workers.py                  # discounting, 4 seeds: 1 vs 2 workers
    python benchmarks/study_workers.py --study range --seeds 2 --repeats 2
    python benchmarks/study_workers.py --six --seeds 1   # per-run times, all 22 configurations
    python benchmarks/study_workers.py --six --seeds 15  # the 330 runs (quiet machine only)
    python benchmarks/study_workers.py --audit --seeds 1 # the audit (117 runs a seed), projected

``hexbridge study STUDY --seeds S --workers W`` as a process, for W = 1 and W = 2
alternated (``--repeats`` times each), each into a new study folder. Printed: the
wall time of each command (Dask's local cluster, the runs, the study table), the
speed-up wall(1) / wall(2), and from the study table (``study.parquet``, one row per
run with the task's wall time) the per-run times: their median, their sum (what one
worker must do) and the overhead the command adds to it. With those a user can
project N workers: wall(N) ~ overhead + sum / N, as long as N is well below the
number of runs and no run is longer than sum / N.

``--six`` runs the six publication studies (discounting, fixed-vs-adaptive, range
and their -limited variants) with 2 workers, one after the other, and projects the
15-seed total from the per-run times of each configuration (the runs of a
configuration differ only by seed).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "studies"
SIX = ("discounting", "fixed-vs-adaptive", "range", "discounting-limited",
       "fixed-vs-adaptive-limited", "range-limited")


def study(name: str, seeds: int, workers: int, out: Path) -> dict:
    cmd = [sys.executable, "-m", "hexbridge.cli", "study", str(STUDIES / f"{name}.toml"),
           "--seeds", str(seeds), "--workers", str(workers), "--out", str(out),
           "--no-progress"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    df = pd.read_parquet(out / "study.parquet")
    cpu = []  # each run's CPU seconds in run_scenario (run.json timings), where recorded
    for d in sorted((out / "runs").iterdir()):
        try:
            t = json.loads((d / "run.json").read_text(encoding="utf-8")).get("timings", {})
        except (OSError, ValueError):
            continue
        if "run_scenario_cpu_s" in t:
            cpu.append(float(t["run_scenario_cpu_s"]))
    return {"wall_s": wall, "runs": len(df), "per_run": df["wall_s"].tolist(), "cpu": cpu,
            "table": df, "statuses": df["status"].value_counts().to_dict()}


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def workers_1_vs_2(name: str, seeds: int, repeats: int, tmp: Path) -> None:
    res: dict[int, list[dict]] = {1: [], 2: []}
    for k in range(repeats):
        for w in (1, 2):
            r = study(name, seeds, w, tmp / f"{name}-w{w}-{k}")
            res[w].append(r)
            print(f"  {name} --seeds {seeds} --workers {w}: {r['wall_s']:.1f} s for "
                  f"{r['runs']} runs ({r['statuses']}); load {load()}", flush=True)
    w1 = statistics.median(r["wall_s"] for r in res[1])
    w2 = statistics.median(r["wall_s"] for r in res[2])
    speed = [a["wall_s"] / b["wall_s"] for a, b in zip(res[1], res[2], strict=True)]
    print(f"speed-up of 2 workers over 1: {statistics.median(speed):.2f} (all: "
          + ", ".join(f"{x:.2f}" for x in speed) + f"); medians {w1:.1f} s and {w2:.1f} s")
    for w in (1, 2):
        per = [x for r in res[w] for x in r["per_run"]]
        total = statistics.median(sum(r["per_run"]) for r in res[w])
        over = statistics.median(r["wall_s"] - sum(r["per_run"]) / w for r in res[w])
        print(f"  {w} worker{'s' if w > 1 else ''}: per run median {statistics.median(per):.2f} s "
              f"(min {min(per):.2f}, max {max(per):.2f}); sum of the runs {total:.1f} s; "
              f"command overhead over sum / workers {over:.1f} s")
        cpu = [x for r in res[w] for x in r["cpu"]]
        if cpu:
            print(f"    CPU per run (run.json run_scenario_cpu_s): median "
                  f"{statistics.median(cpu):.2f} s, sum {sum(cpu) / len(res[w]):.1f} s per "
                  f"study")
    per1 = [x for r in res[1] for x in r["per_run"]]
    over1 = statistics.median(r["wall_s"] - sum(r["per_run"]) for r in res[1])
    print(f"  projection from the 1-worker runs: wall(N) ~ {over1:.1f} s + "
          f"{sum(per1) / len(per1):.2f} s x runs / N")


def six(seeds: int, tmp: Path) -> None:
    total_wall, projected, configs = 0.0, 0.0, 0
    for name in SIX:
        r = study(name, seeds, 2, tmp / f"six-{name}")
        total_wall += r["wall_s"]
        df = r["table"]
        per_cfg = df.groupby("config")["wall_s"].mean()
        configs += len(per_cfg)
        proj = per_cfg.sum() * 15 / 2
        projected += proj
        print(f"  {name}: {r['wall_s']:.1f} s for {r['runs']} runs ({r['statuses']}); mean per "
              f"run {df['wall_s'].mean():.2f} s; 15 seeds on 2 workers ~ {proj / 60:.1f} min "
              f"of runs; load {load()}", flush=True)
    print(f"six studies, --seeds {seeds}, 2 workers: {total_wall / 60:.1f} min; projected for "
          f"15 seeds ({configs * 15} runs) from the per-run times: {projected / 60:.1f} min plus "
          f"each command's overhead")


def audit(seeds: int, tmp: Path) -> None:
    """The shipped audit (scenarios/studies/audit.toml) with 2 workers, projected to 15
    seeds from the per-run times of each run (its runs differ by seed only)."""
    r = study("audit", seeds, 2, tmp / "audit")
    df = r["table"]
    per_cfg = df.groupby("config")["wall_s"].mean()
    over = r["wall_s"] - df["wall_s"].sum() / 2
    print(f"  audit --seeds {seeds}: {r['wall_s']:.1f} s for {r['runs']} runs "
          f"({r['statuses']}); per run mean {df['wall_s'].mean():.2f} s, median "
          f"{df['wall_s'].median():.2f} s; command overhead over sum / 2 workers {over:.1f} s; "
          f"load {load()}")
    print(f"  projected for 15 seeds ({len(per_cfg) * 15} runs) on 2 workers: "
          f"{(per_cfg.sum() * 15 / 2 + over) / 60:.1f} min")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="discounting")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--six", action="store_true")
    ap.add_argument("--audit", action="store_true", help="time the shipped audit instead")
    args = ap.parse_args()
    print(f"studies, {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, load {load()}",
          flush=True)
    with tempfile.TemporaryDirectory(prefix="hexstudy-") as d:
        if args.six:
            six(args.seeds, Path(d))
        elif args.audit:
            audit(args.seeds, Path(d))
        else:
            workers_1_vs_2(args.study, args.seeds, args.repeats, Path(d))
    print(f"load at the end {load()}")


if __name__ == "__main__":
    main()
