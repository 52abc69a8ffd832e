"""Can a long-lived worker skip SUMO's network load? ``simulation.loadState`` measured.

    python benchmarks/sumo_reuse.py                  # seeds 1 2 3 of the limited paper run
    python benchmarks/sumo_reuse.py --seeds 1 2 3 4 --set kt.mode=fixed --set kt.value=3.0

In a study worker every run starts SUMO again (``libsumo.start``), and SUMO loads
the network again: about 0.6 s of CPU for the paper grid, as long as SUMO's own
stepping of a limited run. libsumo's ``simulation.loadState(FILE)`` loads a saved
state into the running simulation and keeps the network (SUMO's documentation:
faster than ``simulation.load``, "the network and additional objects are
retained"). This script runs the given seeds of one scenario (the limited study's
base: windowed view, at most 40 in the airspace, adaptive k_t) one after the other
in ONE process: the first starts SUMO and saves its state at t = 0 (no vehicle, no
vehicle type yet); every later run, instead of starting SUMO, loads that state and
keeps SUMO open at its end. Then it runs every seed again the usual way, each in a
process of its own, and compares the tables (``check_exact``).

It prints, per seed, the CPU seconds of the start (``libsumo.start`` or
``loadState``) and of ``run_scenario``, and whether the tables are identical. It
changes nothing in hexbridge: the adapter's start and close are replaced in this
process only. Lean outputs (a study's default): a run with SUMO outputs writes them
when SUMO closes, which a reused SUMO does not. What the state does not reset is
listed in BENCHMARKS.md (lane permissions of closed cells, global efforts of the
``sumo`` router, SUMO's error log).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE = ["holding.max_in_airspace=40", "routing.view=windowed", "routing.window_s=500.0",
        "kt.mode=adaptive", "kt.range_miles=50.0"]
TABLES = ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds")

FRESH = r"""
import json, sys
from hexbridge.model.config import load_scenario, parse_override
from hexbridge.sim.run import network_for, run_scenario
sc = load_scenario(sys.argv[1], dict(parse_override(s) for s in json.loads(sys.argv[3])))
res, _ = run_scenario(sc, sys.argv[2], net_dir=network_for(sc), copy_net=False, outputs="lean")
print(json.dumps({"cpu": res.timings["run_scenario_cpu_s"]}))
"""


def reused_runs(sets: list[list[str]], out: Path) -> list[tuple[float, float]]:
    """Run each override list in this process, SUMO started once; (start CPU s,
    run_scenario CPU s) per run."""
    import libsumo

    from hexbridge.model.config import load_scenario, parse_override
    from hexbridge.sim.run import network_for, run_scenario
    from hexbridge.sumo import adapter as ad

    state0 = str(out / "state0.xml")
    started = {"yes": False}
    starts: list[float] = []
    orig_start = ad.SumoAdapter.start

    def start(self, args, error_log=None, gui_args=()):
        c0 = time.process_time()
        if not started["yes"]:
            orig_start(self, args, error_log=error_log, gui_args=gui_args)
            libsumo.simulation.saveState(state0)
            started["yes"] = True
        else:
            self.api.simulation.loadState(state0)
            self.started = True
            self.simulation, self.vehicle = self.api.simulation, self.api.vehicle
            self.road = self.vehicle.getRoadID
            self.lane_position = self.vehicle.getLanePosition
            self.position = self.vehicle.getPosition
        starts.append(time.process_time() - c0)

    def close(self):
        self.started = False  # SUMO stays open for the next run

    ad.SumoAdapter.start, ad.SumoAdapter.close = start, close
    rows = []
    for k, s in enumerate(sets):
        sc = load_scenario(ROOT / "scenarios" / "paper.toml", dict(parse_override(x) for x in s))
        res, _ = run_scenario(sc, out / f"reused{k}", net_dir=network_for(sc), copy_net=False,
                              outputs="lean")
        rows.append((starts[-1], res.timings["run_scenario_cpu_s"]))
    libsumo.close()
    return rows


def identical(a: Path, b: Path) -> bool:
    import pandas as pd

    for t in TABLES:
        x, y = pd.read_parquet(a / f"{t}.parquet"), pd.read_parquet(b / f"{t}.parquet")
        try:
            pd.testing.assert_frame_equal(x, y, check_exact=True)
        except AssertionError:
            return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an override on top of the limited study's base (repeatable)")
    args = ap.parse_args()
    sets = [[*BASE, *args.set, f"seed={s}"] for s in args.seeds]
    with tempfile.TemporaryDirectory(prefix="hexreuse-") as tmp:
        out = Path(tmp)
        reused = reused_runs(sets, out)
        print(f"SUMO reused through loadState, {time.strftime('%Y-%m-%d %H:%M')}:")
        for k, (seed, (start_cpu, run_cpu)) in enumerate(zip(args.seeds, reused, strict=True)):
            proc = subprocess.run([sys.executable, "-c", FRESH,
                                   str(ROOT / "scenarios" / "paper.toml"), str(out / f"fresh{k}"),
                                   json.dumps(sets[k])], capture_output=True, text=True, cwd=ROOT)
            if proc.returncode != 0:
                raise SystemExit(proc.stderr[-2000:])
            fresh_cpu = json.loads(proc.stdout.strip().splitlines()[-1])["cpu"]
            how = "libsumo.start + saveState" if k == 0 else "loadState"
            same = identical(out / f"reused{k}", out / f"fresh{k}")
            print(f"  seed {seed}: start ({how}) {start_cpu:.3f} s CPU; run_scenario "
                  f"{run_cpu:.2f} s CPU (fresh process: {fresh_cpu:.2f} s); tables "
                  f"{'identical' if same else 'DIFFERENT'} to the fresh run's", flush=True)


if __name__ == "__main__":
    main()
