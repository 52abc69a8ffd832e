"""A SUMO kept between runs (``sumo_start="reuse"``): the tables against fresh runs.

    python benchmarks/sumo_reuse.py                          # the paper run, seeds 1 2 3 4
    python benchmarks/sumo_reuse.py --seeds 1 2 3 --set holding.max_in_airspace=40
    python benchmarks/sumo_reuse.py --scenario scenarios/stress.toml --seeds 1 2

A study worker keeps its SUMO open between runs that write no SUMO output, and every
run after the first loads the t = 0 state saved at the first start instead of
starting SUMO and loading the network again (:mod:`hexbridge.sumo.kept`). This script
runs the given seeds one after the other in ONE process, as a worker does (lean
outputs, ``sumo_start="reuse"``), then every seed again in a process of its own with
``sumo_start="fresh"``, and compares the tables (``check_exact``).

It prints, per seed: how the run's SUMO started (``start`` or ``state``), the wall
seconds of that start, the run's CPU seconds (``run_scenario_cpu_s``) in the reusing
process and in the fresh one, the reusing process's resident memory after the run
(``/proc/self/statm``: a kept SUMO that leaked would grow it run after run), and
whether the tables are identical. It exits 1 if any table differs.
"""

from __future__ import annotations

import argparse
import gc
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TABLES = ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds")

RUN = r"""
import json, sys
from hexbridge.model.config import load_scenario, parse_override
from hexbridge.sim.run import network_for, run_scenario
sc = load_scenario(sys.argv[1], dict(parse_override(s) for s in json.loads(sys.argv[3])))
res, _ = run_scenario(sc, sys.argv[2], net_dir=network_for(sc), copy_net=False,
                      outputs="lean", sumo_start="fresh")
print(json.dumps({"cpu": res.timings["run_scenario_cpu_s"]}))
"""


def reused_runs(scenario: Path, sets: list[list[str]], out: Path) -> list[dict]:
    """Run each override list in this process with ``sumo_start="reuse"``."""
    from hexbridge.model.config import load_scenario, parse_override
    from hexbridge.outputs import read_marker
    from hexbridge.sim.run import network_for, run_scenario

    rows = []
    for k, s in enumerate(sets):
        sc = load_scenario(scenario, dict(parse_override(x) for x in s))
        res, run_dir = run_scenario(sc, out / f"reused{k}", net_dir=network_for(sc),
                                    copy_net=False, outputs="lean", sumo_start="reuse")
        info = read_marker(run_dir) or {}
        gc.collect()
        rows.append({"how": info.get("sumo_start"), "status": res.status,
                     "start_s": res.timings["sumo_start_s"],
                     "cpu": res.timings["run_scenario_cpu_s"],
                     "rss_mib": resident_mib()})
    return rows


def resident_mib() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096 / 2**20


def identical(a: Path, b: Path) -> bool:
    import pandas as pd

    for t in TABLES:
        pa, pb = a / f"{t}.parquet", b / f"{t}.parquet"
        if pa.is_file() != pb.is_file():
            return False
        if not pa.is_file():
            continue
        try:
            pd.testing.assert_frame_equal(pd.read_parquet(pa), pd.read_parquet(pb),
                                          check_exact=True)
        except AssertionError:
            return False
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper.toml")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an override of the scenario (repeatable)")
    args = ap.parse_args()
    sets = [[*args.set, f"seed={s}"] for s in args.seeds]
    bad = 0
    with tempfile.TemporaryDirectory(prefix="hexreuse-") as tmp:
        out = Path(tmp)
        reused = reused_runs(args.scenario, sets, out)
        print(f"{args.scenario.name} {' '.join(args.set)}: SUMO kept between runs, "
              f"{time.strftime('%Y-%m-%d %H:%M')}")
        for k, (seed, r) in enumerate(zip(args.seeds, reused, strict=True)):
            proc = subprocess.run([sys.executable, "-c", RUN, str(args.scenario),
                                   str(out / f"fresh{k}"), json.dumps(sets[k])],
                                  capture_output=True, text=True, cwd=ROOT)
            if proc.returncode != 0:
                raise SystemExit(proc.stderr[-2000:])
            fresh_cpu = json.loads(proc.stdout.strip().splitlines()[-1])["cpu"]
            same = identical(out / f"reused{k}", out / f"fresh{k}")
            bad += not same
            print(f"  seed {seed} ({r['status']}): SUMO {r['how']} in {r['start_s']:.3f} s; "
                  f"run_scenario {r['cpu']:.2f} s CPU (fresh process: {fresh_cpu:.2f} s); "
                  f"resident {r['rss_mib']:.0f} MiB; tables "
                  f"{'identical' if same else 'DIFFERENT'} to the fresh run's", flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
