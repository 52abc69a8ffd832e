"""hexbridge benchmarks: prints speed figures measured on this machine.

    python benchmarks/run_benchmarks.py                 # paper run x5, replay, router modes
    python benchmarks/run_benchmarks.py --scale 5 10    # + grid scaling (20 rings is long)
    python benchmarks/run_benchmarks.py --studies       # + the three studies, 2 workers
    python benchmarks/run_benchmarks.py --skip-paper --baseline /tmp/old --repeats 3
        # before/after: the paper run with this tree and with an older checkout
        # (git worktree add /tmp/old <commit>), alternated

Every measurement runs in its own process (libsumo allows one simulation per
process), one after the other, so the figures of one invocation are side by
side on the same machine state. Medians are quoted; these machines are shared.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"

# Both children import libsumo before their clock starts (an adapter made and dropped
# imports it): the replay does, and the run's adapter would otherwise import it inside
# run_scenario (0.3 to 0.5 s that the run/replay ratio charged to the controller until
# 2026-12-13).
CHILD_RUN = r"""
import json, sys, time
try:
    from hexbridge.model.config import load_scenario, parse_override
    from hexbridge.sim.run import run_scenario
    from hexbridge.sumo.adapter import SumoAdapter
except ImportError:  # a baseline tree from before the layered layout
    from hexbridge.config import load_scenario, parse_override
    from hexbridge.simulation import run_scenario
    from hexbridge.sumo_adapter import SumoAdapter
SumoAdapter()
sc = load_scenario(sys.argv[1], dict(parse_override(s) for s in json.loads(sys.argv[3])))
t0, c0 = time.perf_counter(), time.process_time()
res, out = run_scenario(sc, sys.argv[2], stepping=sys.argv[4])
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
n_ac = len(res.aircraft)
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "loop_s": res.wall_s, "status": res.status,
                  "end_s": res.end_s, "aircraft": n_ac,
                  "arrived": sum(a["status"] == "arrived" for a in res.aircraft),
                  **res.timings}))
"""

# The replay: SUMO alone on the run's realised routes and holds. With a third
# argument "outputs" it also writes what the run asks SUMO to write (tripinfo,
# vehroute with exit times, statistics: the run's own options), so that the two
# SUMOs do the same work and the ratio is the controller's share alone.
CHILD_REPLAY = r"""
import json, os, sys, time
from hexbridge.sumo.adapter import SumoAdapter, sumo_options
sumo = SumoAdapter()
run_dir, end_s = sys.argv[1], float(sys.argv[2])
opts = ["--no-step-log", "true", "--duration-log.disable", "true"]
if sys.argv[3:] == ["outputs"]:  # the run's options (they include the two above)
    out = os.path.join(run_dir, "replay-outputs")
    os.makedirs(out, exist_ok=True)
    opts = sumo_options(os.path.join(run_dir, "hex.net.xml"), 1.0, {
        "tripinfo-output": os.path.join(out, "tripinfo.xml"),
        "statistic-output": os.path.join(out, "statistics.xml"),
        "vehroute-output": os.path.join(out, "vehroutes.xml")}, seed=1)
t0, c0 = time.perf_counter(), time.process_time()
sumo.start(["-c", os.path.join(run_dir, "run.sumocfg"), "--no-warnings", "true", *opts])
t1 = time.perf_counter()
sumo.step_to(end_s)
t2 = time.perf_counter()
sumo.close()
print(json.dumps({"load_s": t1 - t0, "step_s": t2 - t1, "wall_s": time.perf_counter() - t0,
                  "cpu_s": time.process_time() - c0}))
"""


def child(code: str, *args: str, tree: Path = ROOT) -> dict:
    """Run ``code`` in a new process that imports hexbridge from ``tree``."""
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=tree)
    if proc.returncode != 0:
        raise SystemExit(f"benchmark child failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_once(scenario: Path, out: Path, sets: list[str], stepping: str = "event",
             tree: Path = ROOT) -> dict:
    return child(CHILD_RUN, str(scenario), str(out), json.dumps(sets), stepping, tree=tree)


def baseline(tree: Path, repeats: int, tmp: Path, sets: list[str]) -> None:
    """The paper run with this tree's code and with ``tree`` (e.g. a git worktree of an
    older commit), alternated, so before/after figures are side by side."""
    old, new = [], []
    for k in range(repeats):
        new.append(run_once(PAPER, tmp / f"new{k}", sets))
        old.append(run_once(PAPER, tmp / f"old{k}", sets, tree=tree))
    o, n = med([r["wall_s"] for r in old]), med([r["wall_s"] for r in new])
    print(f"paper run, this tree vs {tree} (alternated, median of {repeats} each): "
          f"{n:.2f} s vs {o:.2f} s, {o / n:.2f}x faster")
    for key in ("sumo_s", "controller_s", "routing_s"):
        print(f"    {key:<13} {med([r[key] for r in new]):.2f} s vs "
              f"{med([r[key] for r in old]):.2f} s")


def med(xs: list[float]) -> float:
    return statistics.median(xs)


def pairs(label: str, top: list[dict], top_key: str, bottom: list[dict], bottom_key: str,
          tail: str = "") -> None:
    """Print the median and every one of the pairwise ratios top[k] / bottom[k]."""
    xs = [a[top_key] / b[bottom_key] for a, b in zip(top, bottom, strict=True)]
    print(f"{label} {med(xs):.2f} (all: " + ", ".join(f"{x:.2f}" for x in xs) + f"){tail}")


def paper(repeats: int, tmp: Path, sets: list[str]) -> dict:
    """The paper run and its bare-SUMO replays, alternated: run 1, replay 1, replay 1
    with outputs, run 2, ... so that every ratio compares measurements taken one
    after the other."""
    runs, reps, reps_out = [], [], []
    for k in range(repeats):
        r = run_once(PAPER, tmp / f"paper{k}", sets)
        end_s = r["end_s"] + 60.0 if math.isfinite(r["end_s"]) else 40000.0
        runs.append(r)
        reps.append(child(CHILD_REPLAY, str(tmp / f"paper{k}"), str(end_s)))
        reps_out.append(child(CHILD_REPLAY, str(tmp / f"paper{k}"), str(end_s), "outputs"))
    r0 = runs[0]
    print(f"paper run ({', '.join(sets) or 'as shipped'}): status {r0['status']}, "
          f"end t={r0['end_s']:,.0f} s, {r0['arrived']}/{r0['aircraft']} arrived")
    walls = [r["wall_s"] for r in runs]
    print(f"  wall time, median of {repeats}: {med(walls):.2f} s  (all: "
          + ", ".join(f"{w:.2f}" for w in walls) + ")")
    for key in ("sumo_s", "controller_s", "routing_s"):
        print(f"    {key:<13} {med([r[key] for r in runs]):.2f} s")
    replans = r0["replans"]
    per = 1e3 * med([r["routing_s"] for r in runs]) / max(1, replans)
    print(f"    replans       {replans}  ({per:.3f} ms each)")
    print(f"    SUMO steps    {r0.get('sumo_steps', 'n/a')} calls of simulation.step "
          f"for {r0['end_s']:,.0f} simulated seconds")
    rw = med([r["wall_s"] for r in reps])
    print(f"bare-SUMO replay of each run (realised routes, holds as stops, no controller): "
          f"median of {repeats} {rw:.2f} s (load {med([r['load_s'] for r in reps]):.2f} s, "
          f"stepping {med([r['step_s'] for r in reps]):.2f} s)")
    pairs(f"  run / replay: median of the {repeats} pairwise ratios", runs, "wall_s", reps,
          "wall_s", f"; ratio of medians {med(walls) / rw:.2f}")
    pairs("  the same in CPU time of the process (less sensitive to other load): median",
          runs, "cpu_s", reps, "cpu_s")
    pairs("  controller time / the replay's SUMO stepping (the target's 'the controller "
          "costs no more than SUMO itself'): median", runs, "controller_s", reps, "step_s")
    ro = med([r["wall_s"] for r in reps_out])
    print(f"replay writing the run's SUMO outputs (tripinfo, vehroute, statistics): median "
          f"of {repeats} {ro:.2f} s (stepping {med([r['step_s'] for r in reps_out]):.2f} s)")
    pairs(f"  run / that replay: median of the {repeats} pairwise ratios", runs, "wall_s",
          reps_out, "wall_s")
    return {"runs": runs, "median_wall_s": med(walls)}


def modes(tmp: Path, repeats: int, sets: list[str]) -> None:
    res: dict[str, list[dict]] = {"hexbridge": [], "sumo": []}
    for k in range(repeats):  # alternated, so both modes see the same machine state
        for m in ("hexbridge", "sumo"):
            res[m].append(run_once(PAPER, tmp / f"mode_{m}{k}", [*sets, f"routing.router={m}"]))
    h = med([r["wall_s"] for r in res["hexbridge"]])
    s = med([r["wall_s"] for r in res["sumo"]])
    print(f"router modes on the paper run ({', '.join(sets) or 'as shipped'}), median of "
          f"{repeats} each: hexbridge {h:.2f} s, sumo {s:.2f} s, sumo/hexbridge = {s / h:.2f}")


def scaled_scenario(rings: int, tmp: Path) -> Path:
    """The paper profile with batch sizes scaled by the cell count (91 cells = 1x)."""
    from hexbridge.model.config import dump_toml, load_toml
    from hexbridge.model.config.traffic import PAPER_BATCH_SIZES
    from hexbridge.model.geometry import cell_count

    data = load_toml(PAPER)
    f = cell_count(rings) / cell_count(5)
    data["name"] = f"paper-r{rings}"
    data["grid"]["rings"] = rings
    data["traffic"]["batch_sizes"] = [max(1, round(n * f)) for n in PAPER_BATCH_SIZES]
    path = tmp / f"paper-r{rings}.toml"
    path.write_text(dump_toml(data), encoding="utf-8")
    return path


def scale(rings_list: list[int], tmp: Path) -> None:
    rows = []
    for rings in rings_list:
        sc = scaled_scenario(rings, tmp)
        # the network is generated (or found in the cache) outside the timing
        child("import sys\nfrom hexbridge.model.config import load_scenario\n"
              "from hexbridge.sim.run import network_for\n"
              "network_for(load_scenario(sys.argv[1]))\nprint('{}')", str(sc))
        t0 = time.perf_counter()
        r = run_once(sc, tmp / f"scale{rings}", [])
        r["total_s"] = time.perf_counter() - t0
        per_replan = r["routing_s"] / max(1, r["replans"])
        from hexbridge.model.geometry import cell_count

        rows.append((rings, cell_count(rings), r, per_replan))
        print(f"  rings {rings:>2} ({cell_count(rings):>5} cells, {r['aircraft']} aircraft): "
              f"run {r['wall_s']:.1f} s, status {r['status']}, {r['arrived']} arrived, "
              f"{r['replans']} replans at {1e3 * per_replan:.3f} ms each")
    if len(rows) >= 2:
        import numpy as np

        cells = np.log([x[1] for x in rows])
        for name, vals in (("time per run", [x[2]["wall_s"] for x in rows]),
                           ("time per replan", [x[3] for x in rows])):
            slope = np.polyfit(cells, np.log(vals), 1)[0]
            print(f"  growth exponent of {name} in the cell count: {slope:.2f}")


def studies(tmp: Path) -> None:
    for name in ("discounting", "fixed-vs-adaptive", "range"):
        study = ROOT / "scenarios" / "studies" / f"{name}.toml"
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "hexbridge.cli", "study", str(study),
                               "--workers", "2", "--out", str(tmp / f"study-{name}")],
                              capture_output=True, text=True, cwd=ROOT)
        dt = time.perf_counter() - t0
        print(f"  study {name}: {dt / 60:.1f} min (exit {proc.returncode})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--mode-repeats", type=int, default=3)
    ap.add_argument("--set", action="append", default=[],
                    help="override for the paper runs, e.g. end.max_time_s=12000")
    ap.add_argument("--scale", type=int, nargs="*", default=None, metavar="RINGS")
    ap.add_argument("--studies", action="store_true")
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--baseline", type=Path, default=None, metavar="TREE",
                    help="also time the paper run with the hexbridge in TREE (a checkout of "
                         "an older commit), alternated with this one")
    args = ap.parse_args()
    print(f"hexbridge benchmarks on {platform.node()} ({platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}), "
          f"{time.strftime('%Y-%m-%d %H:%M')}")
    with tempfile.TemporaryDirectory(prefix="hexbench-") as d:
        tmp = Path(d)
        if not args.skip_paper:
            paper(args.repeats, tmp, args.set)
            modes(tmp, args.mode_repeats, args.set)
        if args.baseline is not None:
            baseline(args.baseline.resolve(), args.repeats, tmp, args.set)
        if args.scale:
            print("scale (paper profile, batch sizes scaled by the cell count):")
            scale(args.scale, tmp)
        if args.studies:
            print("publication studies (15 seeds, 2 workers):")
            studies(tmp)


if __name__ == "__main__":
    main()
