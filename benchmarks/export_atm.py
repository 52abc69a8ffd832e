"""Time and size of ``hexbridge export --bluesky`` (waypoints, ``--exact``) and
``--trajectories`` (from fcd.xml, rebuilt from the tables) on one run folder.

    python benchmarks/export_atm.py RUN_DIR [--origin-lonlat LON,LAT]

Writes into RUN_DIR (``bluesky/run.scn``, ``bluesky/exact.scn``,
``trajectories.parquet``, ``trajectories-tables.parquet``) and prints, per export, the
CPU and wall seconds and the file's size and rows.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hexbridge.export.bluesky import write_scenario
from hexbridge.export.trajectories import load_run, parse_origin, trajectories


def _timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c0, time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--origin-lonlat", default=None)
    a = ap.parse_args()
    origin = parse_origin(a.origin_lonlat) if a.origin_lonlat else None
    rg = load_run(Path(a.run_dir), origin)
    d = rg.run_dir
    jobs = [("bluesky waypoints", lambda: write_scenario(rg)),
            ("bluesky --exact", lambda: write_scenario(rg, d / "bluesky" / "exact.scn",
                                                       exact=True))]
    for name, fn in jobs:
        p, cpu, wall = _timed(fn)
        lines = sum(1 for _ in open(p, encoding="utf-8"))
        print(f"{name:24s} cpu {cpu:7.1f} s  wall {wall:7.1f} s  "
              f"{p.stat().st_size / 1e6:8.2f} MB  {lines} lines")
    sources = [("fcd", "trajectories.parquet")] if (d / "fcd.xml").is_file() else []
    sources.append(("tables", "trajectories-tables.parquet"))
    for src, fname in sources:
        df, cpu, wall = _timed(lambda src=src: trajectories(rg, source=src))
        p = d / fname
        df.to_parquet(p, index=False)
        print(f"trajectories ({src:6s})   cpu {cpu:7.1f} s  wall {wall:7.1f} s  "
              f"{p.stat().st_size / 1e6:8.2f} MB  {len(df)} rows")


if __name__ == "__main__":
    main()
