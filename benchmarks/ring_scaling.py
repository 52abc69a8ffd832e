"""Large grids: time to complete, replan time, peak memory and growth exponents.

    python benchmarks/ring_scaling.py                       # rings 5 10 15 20, the three series
    python benchmarks/ring_scaling.py --series scaled --rings 20   # scenarios/ring20.toml's case
    python benchmarks/ring_scaling.py --limit-per-cell 0 # self-limitation off (fills the grid)

The paper profile (``scenarios/paper.toml``: 24 batches every 500 s) on larger
grids, three series, each run in its own process (libsumo: one simulation per
process), one after the other:

* ``scaled``: rings 5, 10, 15, 20 with the batch sizes scaled by the cell count
  (91 cells = 1x; 20 rings = 1,261 cells, 3,865 aircraft) and ``max_in_airspace``
  scaled the same way from the paper's limited case (40 on 91 cells:
  ``--limit-per-cell 0.44``, 554 on 1,261 cells). Cells and aircraft grow together.
* ``cells``: the same rings with the paper's own 279 aircraft (and limit 40): the
  growth in the cell count alone.
* ``replan``: the CPU time of one decision (the cost array and the plan, as
  ``Planner.decide`` does) on a busy windowed map, per grid, outside SUMO.
* ``aircraft``: 10 rings (331 cells) with the scaled batch sizes times 0.5, 1 and 2
  (limit scaled too): the growth in the number of aircraft alone.

For each run: wall time of ``run_scenario`` (network generated or found in the cache
before the clock starts), its status, the replans and routing time per replan
(``run.json`` timings), SUMO's stepping and the controller's time, and the peak
resident memory of the process (``ru_maxrss``: Python, the model and SUMO with its
network). Growth exponents are least-squares slopes of log(time) and log(memory)
against log(cells) or log(aircraft).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"

CHILD = r"""
import json, resource, sys, time
from hexbridge.model.config import load_scenario
from hexbridge.sim.run import network_for, run_scenario
from hexbridge.sumo.adapter import SumoAdapter
sc = load_scenario(sys.argv[1])
network_for(sc)  # generated or found in the cache, outside the clock
SumoAdapter()
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0, c0 = time.perf_counter(), time.process_time()
res, out = run_scenario(sc, sys.argv[2])
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "status": res.status, "end_s": res.end_s,
                  "aircraft": len(res.aircraft), "loop_s": res.wall_s,
                  "arrived": sum(a["status"] == "arrived" for a in res.aircraft),
                  "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "rss_before_mb": rss0 / 1024, **res.timings}))
"""


def scenario(rings: int, factor: float, limit_per_cell: float, scaled: bool,
             tmp: Path) -> Path:
    """The paper profile on ``rings`` rings: batch sizes times ``factor`` (and the cell
    ratio if ``scaled``), max_in_airspace = limit_per_cell x cells (0 = off)."""
    from hexbridge.model.config import dump_toml, load_toml
    from hexbridge.model.config.traffic import PAPER_BATCH_SIZES
    from hexbridge.model.geometry import cell_count

    data = load_toml(PAPER)
    f = factor * (cell_count(rings) / cell_count(5) if scaled else 1.0)
    data["name"] = f"paper-r{rings}-x{f:.3g}"
    data["grid"]["rings"] = rings
    data["traffic"]["batch_sizes"] = [max(1, round(n * f)) for n in PAPER_BATCH_SIZES]
    lim = round(limit_per_cell * cell_count(rings) * (factor if scaled else 1.0)) \
        if scaled else round(limit_per_cell * cell_count(5))
    data["holding"]["max_in_airspace"] = lim
    path = tmp / f"{data['name']}.toml"
    path.write_text(dump_toml(data), encoding="utf-8")
    return path


def run(path: Path, out: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, str(path), str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"{path.name} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def slope(xs: list[float], ys: list[float]) -> float:
    lx, ly = [math.log(x) for x in xs], [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    sxx = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly, strict=True)) / sxx


def series(name: str, cases: list[tuple[int, float]], limit: float, scaled: bool,
           tmp: Path) -> list[dict]:
    from hexbridge.model.geometry import cell_count

    print(f"\nseries {name} (max_in_airspace {limit:g} per cell"
          + (", scaled" if scaled else ", the paper's 40") + "):", flush=True)
    print(f"  {'rings':>5} {'cells':>5} {'aircraft':>8} {'limit':>5} {'status':<9} "
          f"{'end s':>7} {'arrived':>7} {'run s':>7} {'CPU s':>7} {'SUMO s':>7} {'ctl s':>7} "
          f"{'replans':>7} {'ms/replan':>9} {'peak MB':>7}", flush=True)
    rows = []
    for rings, factor in cases:
        path = scenario(rings, factor, limit, scaled, tmp)
        from hexbridge.model.config import load_scenario

        lim = load_scenario(path).holding.max_in_airspace
        r = run(path, tmp / path.stem)
        r.update(rings=rings, cells=cell_count(rings), limit=lim)
        per = 1e3 * r["routing_s"] / max(1, r["replans"])
        r["ms_per_replan"] = per
        rows.append(r)
        print(f"  {rings:>5} {r['cells']:>5} {r['aircraft']:>8} {lim:>5} {r['status']:<9} "
              f"{r['end_s']:>7.0f} {r['arrived']:>7} {r['wall_s']:>7.1f} "
              f"{r.get('cpu_s', math.nan):>7.1f} {r['sumo_s']:>7.1f} "
              f"{r['controller_s']:>7.1f} {r['replans']:>7} {per:>9.3f} "
              f"{r['maxrss_mb']:>7.0f}", flush=True)
    return rows


REPLAN_CHILD = r"""
import json, sys, time
import numpy as np
from hexbridge.model import costs as costs_mod
from hexbridge.model.geometry import HexGrid
from hexbridge.model.patternmap import PatternMap
from hexbridge.model.router import Router
rings, n = int(sys.argv[1]), int(sys.argv[2])
g = HexGrid(rings, 2.5)
U, closed = costs_mod.cost_model(g)
router = Router(g)
rng = np.random.default_rng(1)
pm = PatternMap(g.n_cells)
for k in range(20 * g.n_cells):  # a busy map: 20 traversals per cell in the window
    c = int(rng.integers(g.n_cells))
    i, j = rng.choice(6, 2, replace=False)
    pm.record(c, int(i), int(j), float(k) * 500.0 / (20 * g.n_cells))
nb = g.neighbours
queries = []
while len(queries) < n:
    c, i = int(rng.integers(g.n_cells)), int(rng.integers(6))
    d = int(rng.integers(g.n_boundary))
    queries.append((c, i, d, float(rng.uniform(0, 6))))
view = pm.windowed(500.0, 500.0, copy=False)
c0, t0 = time.process_time(), time.perf_counter()
for c, i, d, kt in queries:  # what Planner.decide does per decision: costs, then the plan
    C = costs_mod.cell_costs(U, view, kt, 0.01, None, check=False)
    router.plan(C, c, i, d, check=False)
cpu, wall = time.process_time() - c0, time.perf_counter() - t0
c0 = time.process_time()
for c, i, d, kt in queries:
    router.plan(C, c, i, d, check=False)
plan_cpu = time.process_time() - c0
print(json.dumps({"cpu_ms": 1e3 * cpu / n, "wall_ms": 1e3 * wall / n,
                  "plan_cpu_ms": 1e3 * plan_cpu / n}))
"""


def replan_cpu(rings_list: list[int], n: int) -> None:
    """CPU time per decision (a cost array and a plan, as Planner.decide does, on a
    busy windowed map) on each grid: the replan figure that the machine's load does
    not inflate as much as the run's wall-clock routing_s / replans."""
    from hexbridge.model.geometry import cell_count

    print(f"\nreplan CPU time per decision ({n} random queries per grid, process CPU time):")
    rows = []
    for rings in rings_list:
        proc = subprocess.run([sys.executable, "-c", REPLAN_CHILD, str(rings), str(n)],
                              capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            raise SystemExit(f"replan child failed:\n{proc.stderr[-2000:]}")
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        r["cells"] = cell_count(rings)
        rows.append(r)
        print(f"  rings {rings:>2} ({r['cells']:>5} cells): {r['cpu_ms']:.3f} ms CPU per "
              f"decision (of which the plan {r['plan_cpu_ms']:.3f} ms; wall "
              f"{r['wall_ms']:.3f} ms)", flush=True)
    if len(rows) >= 2:
        print(f"  growth exponent of the decision's CPU time in cells: "
              f"{slope([r['cells'] for r in rows], [r['cpu_ms'] for r in rows]):.2f}")


def exponents(rows: list[dict], key: str) -> None:
    if len(rows) < 2:
        return
    xs = [r[key] for r in rows]
    for label, ys in (("run time", [r["wall_s"] for r in rows]),
                      ("run CPU time", [r.get("cpu_s", r["wall_s"]) for r in rows]),
                      ("time per replan", [r["ms_per_replan"] for r in rows]),
                      ("peak memory", [r["maxrss_mb"] for r in rows])):
        print(f"  growth exponent of {label} in {key}: {slope(xs, ys):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rings", type=int, nargs="+", default=[5, 10, 15, 20])
    ap.add_argument("--series", choices=("scaled", "cells", "aircraft", "replan"),
                    action="append")
    ap.add_argument("--queries", type=int, default=2000,
                    help="random decisions per grid of the replan series")
    ap.add_argument("--limit-per-cell", type=float, default=40 / 91,
                    help="max_in_airspace per cell (default 40/91, the paper's limited case)")
    ap.add_argument("--factors", type=float, nargs="+", default=[0.5, 1.0, 2.0],
                    help="traffic factors of the aircraft series (10 rings)")
    args = ap.parse_args()
    which = args.series or ["replan", "scaled", "cells", "aircraft"]
    print(f"ring scaling, {time.strftime('%Y-%m-%d %H:%M')}, load average "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()), flush=True)
    with tempfile.TemporaryDirectory(prefix="hexrings-") as d:
        tmp = Path(d)
        if "replan" in which:
            replan_cpu(args.rings, args.queries)
        if "scaled" in which:
            rows = series("scaled", [(r, 1.0) for r in args.rings], args.limit_per_cell,
                          True, tmp)
            exponents(rows, "cells")
            exponents(rows, "aircraft")
        if "cells" in which:
            rows = series("cells", [(r, 1.0) for r in args.rings], args.limit_per_cell,
                          False, tmp)
            exponents(rows, "cells")
        if "aircraft" in which:
            rows = series("aircraft", [(10, f) for f in args.factors], args.limit_per_cell,
                          True, tmp)
            exponents(rows, "aircraft")
    print("load average at the end " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
