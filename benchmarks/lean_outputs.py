"""Lean against full study runs: the CPU seconds of ``run_scenario`` per run.

    python benchmarks/lean_outputs.py                 # 5 pairs of each scenario
    python benchmarks/lean_outputs.py --pairs 3 --seed 2

A study run writes ``outputs = "full"`` (SUMO's tripinfo, vehroute and statistics
outputs, the replay files ``routes.rou.xml`` + ``run.sumocfg`` and their checksums) or
``"lean"`` (the tables, ``config.resolved.toml`` and ``run.json``). In one process, as
in a study worker (libsumo and the imports loaded once, the network not copied), the
paper run limited to 40 aircraft in the airspace and the unlimited one run alternately
lean and full; the figure is ``run.json``'s ``run_scenario_cpu_s`` (the process's CPU
time inside ``run_scenario``). It prints each pair, the medians and lean / full, and,
for the last lean folder of each scenario, the CPU time of ``hexbridge replay`` (the
replay files rebuilt from the tables) and of the bare ``sumo -c run.sumocfg``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from hexbridge.model.config import load_scenario
from hexbridge.outputs import read_marker
from hexbridge.sim.run import network_for, run_scenario
from hexbridge.sumo.rebuild import rebuild_replay, run_replay

ROOT = Path(__file__).resolve().parents[1]
CASES = {"paper-limited": {"holding.max_in_airspace": 40}, "paper-unlimited": {}}


def one(case: str, mode: str, seed: int, tmp: Path, k: int) -> float:
    sc = load_scenario(ROOT / "scenarios" / "paper.toml", CASES[case], seed=seed)
    out = tmp / f"{case}-{mode}-{k}"
    run_scenario(sc, out, net_dir=network_for(sc), copy_net=False, outputs=mode)
    return float(read_marker(out)["timings"]["run_scenario_cpu_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5, help="lean/full pairs per scenario")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="hexbridge-lean-") as td:
        tmp = Path(td)
        one("paper-limited", "lean", args.seed, tmp, -1)  # warm-up: imports, caches
        for case in CASES:
            cpu: dict[str, list[float]] = {"lean": [], "full": []}
            for k in range(args.pairs):
                order = ("lean", "full") if k % 2 == 0 else ("full", "lean")
                for mode in order:
                    cpu[mode].append(one(case, mode, args.seed, tmp, k))
                print(f"{case} pair {k + 1}: lean {cpu['lean'][-1]:.2f} s, "
                      f"full {cpu['full'][-1]:.2f} s", flush=True)
            lean, full = statistics.median(cpu["lean"]), statistics.median(cpu["full"])
            print(f"{case}: median run_scenario_cpu_s lean {lean:.2f} s, full {full:.2f} s, "
                  f"lean / full {lean / full:.3f} ({args.pairs} alternated pairs, seed "
                  f"{args.seed})", flush=True)
            last = tmp / f"{case}-lean-{args.pairs - 1}"
            c0 = time.process_time()
            cfg, n = rebuild_replay(last)
            rebuild = time.process_time() - c0
            bare = run_replay(cfg)
            print(f"{case}: hexbridge replay (rebuild, {n} vehicles) {rebuild:.2f} s CPU; "
                  f"bare sumo -c run.sumocfg {bare:.2f} s CPU", flush=True)


if __name__ == "__main__":
    main()
