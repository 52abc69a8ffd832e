"""The CPU of a regime map's runs per volume, and the map's cost per look estimated
from them.

    python benchmarks/regime_cost.py                          # scenarios/regimes/paper.toml
    python benchmarks/regime_cost.py FILE --seeds 1 --workers 2 --out DIR

Runs ``hexbridge study FILE --seeds S --workers W --out DIR`` as a process (the
file's first S seeds: every row and the baseline at every volume; runs already
finished in DIR are kept, with the CPU measured when they ran), then reads each run
folder's ``run.json``: ``timings.run_scenario_cpu_s`` (CPU seconds of the run in the worker;
the worker's imports are paid once per worker, not per run), its status and aircraft.
Prints per volume the median CPU per run over its rows and seeds, the total, and the
estimated CPU and wall time (with W workers, CPU / W) of each planned look: the runs a
look adds (rows + baseline x volumes x the seeds it adds) times the measured CPU of
their volume. An estimate: gridlocks and the policies' own cost move it.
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

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "scenarios" / "regimes" / "paper.toml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", default=str(DEFAULT), help="regime file")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="study folder (default a new temporary one)")
    args = ap.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="regime-cost-")) / "study"
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hexbridge.cli", "study", args.file, "--seeds",
                    str(args.seeds), "--workers", str(args.workers), "--out", str(out),
                    "--no-progress"], check=True)
    wall = time.perf_counter() - t0
    plan = json.loads((out / "regimes.json").read_text())
    per_volume: dict[int, list[float]] = {}
    lines = []
    for r in plan["runs"]:
        for s in range(1, args.seeds + 1):
            info = json.loads((out / "runs" / f"{r['run']}-s{s}" / "run.json").read_text())
            cpu = float(info.get("timings", {}).get("run_scenario_cpu_s", "nan"))
            per_volume.setdefault(int(r["volume"]), []).append(cpu)
            lines.append(f"  {r['run']:<22} seed {s}: {info.get('status')}, "
                         f"{info.get('aircraft')} aircraft, {cpu:.1f} s CPU")
    print("\n".join(lines))
    print(f"study: {wall:.0f} s wall with {args.workers} workers, load "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f}")
    configs = len(plan["rows"]) + 1
    print("volume  runs  median CPU per run (s)  min  max")
    med = {}
    for v in sorted(per_volume):
        xs = per_volume[v]
        med[v] = statistics.median(xs)
        print(f"{v:>6}  {len(xs):>4}  {med[v]:>22.1f}  {min(xs):.1f}  {max(xs):.1f}")
    per_seed = configs * sum(med.values())
    print(f"one seed of the map ({configs} configurations x {len(med)} volumes): "
          f"{per_seed:.0f} s CPU")
    prev = 0
    for n in plan["looks"]:
        add = (n - prev) * per_seed
        print(f"look {n:>3} seeds: adds {n - prev} seeds, about {add / 60:.0f} min CPU, "
              f"{add / 60 / args.workers:.0f} min wall with {args.workers} workers; "
              f"{n * per_seed / 3600:.1f} h CPU in all")
        prev = n
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
