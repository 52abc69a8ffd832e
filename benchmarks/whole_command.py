"""The whole command against SUMO alone: `hexbridge run` as a process vs `sumo -c run.sumocfg`.

    python benchmarks/whole_command.py                    # 5 pairs, unlimited and limited
    python benchmarks/whole_command.py --pairs 3 --only limited
    python benchmarks/whole_command.py --baseline /tmp/old   # + the old tree's command in
                                                             # every pair (before/after)

What a user waits for is the whole command: the interpreter, the imports, the run
folder, SUMO's network load, the co-simulation, the tables and the replay files. For
each case (the paper scenario as shipped, and limited with
``--set holding.max_in_airspace=40``) it alternates N pairs of

1. ``python -m hexbridge.cli run scenarios/paper.toml --out DIR [--set ...]`` (the
   ``hexbridge`` console script does the same), a new process, progress bar on
   (to a pipe) as a user would see it, unless ``--no-progress``;
2. the bare ``sumo -c DIR/run.sumocfg`` of the same folder: SUMO alone replaying the
   run's realised routes with its holds as stops, the binary found as the project
   finds it (the eclipse-sumo wheel, :func:`hexbridge.sumo.adapter.sumo_binary`),
   SUMO_HOME set as the adapter sets it. ``-v --no-step-log`` is added: SUMO then
   prints its network-load and simulation times (a few lines more output, no other
   work; without ``-v`` SUMO prints no step log either);

after one untimed run of the command (bytecode cache written, network generated),
and prints medians of both, the median of the pairwise ratios, and a breakdown of
the difference from the run's ``run.json`` ``timings`` (docs/tables.md) and two
small processes per pair: ``python -c pass`` (the interpreter) and ``python -c
"import hexbridge.cli.run, hexbridge.sim.run"`` (what the command imports before it
starts the run; libsumo is imported inside the run, ``timings.sumo_import_s``).

Every process runs one after the other, so the figures of one invocation are side
by side on the same machine state. The machine is shared: read ratios, not single
figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.toml"
CASES = {"unlimited": [], "limited": ["holding.max_in_airspace=40"]}
# what the command imports before it starts the run (libsumo comes inside the run)
COMMAND_IMPORTS = "import hexbridge.cli.run, hexbridge.sim.run"


def timed(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> dict:
    """Run ``cmd``; its wall time, CPU time (user + system; the processes run one at a
    time, so the change in RUSAGE_CHILDREN is this one's) and output."""
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{err[-2000:]}")
    return {"wall_s": wall, "cpu_s": cpu, "stdout": out, "stderr": err}


def sumo_env() -> tuple[str, dict[str, str]]:
    """The sumo binary and environment as hexbridge's adapter finds and sets them."""
    from hexbridge.sumo.adapter import _ensure_sumo_home, sumo_binary

    binary = sumo_binary("sumo")
    _ensure_sumo_home()
    return binary, dict(os.environ)


def run_command(tree: Path, out: Path, sets: list[str], progress: bool) -> dict:
    cmd = [sys.executable, "-m", "hexbridge.cli", "run", str(tree / "scenarios" / "paper.toml"),
           "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    if not progress:
        cmd.append("--no-progress")
    r = timed(cmd, cwd=tree)
    info = json.loads((out / "run.json").read_text(encoding="utf-8"))
    r.update(status=info.get("status"), end_s=info.get("end_s"), loop_s=info.get("wall_s"),
             timings=info.get("timings", {}))
    return r


def warm_up(tree: Path, out: Path) -> None:
    """One untimed run of the tree's command first, with Python's bytecode cache on (as
    after a user's first run: an environment with PYTHONDONTWRITEBYTECODE would
    otherwise compile hexbridge's modules in every timed process) and the network
    generated if the cache has none."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cmd = [sys.executable, "-m", "hexbridge.cli", "run", str(tree / "scenarios" / "paper.toml"),
           "--out", str(out), "--no-progress", "--set", "end.max_time_s=600"]
    timed(cmd, cwd=tree, env=env)


def bare_sumo(binary: str, env: dict[str, str], folder: Path) -> dict:
    r = timed([binary, "-c", "run.sumocfg", "-v", "--no-step-log"], cwd=folder, env=env)
    text = r["stdout"] + r["stderr"]
    load = re.search(r"Loading net-file from .*? done \((\d+)ms\)", text)
    dur = re.search(r"Duration: ([0-9.]+)s", text)
    r["load_s"] = int(load.group(1)) / 1e3 if load else float("nan")
    r["step_s"] = float(dur.group(1)) if dur else float("nan")
    return r


def small(tree: Path) -> tuple[float, float]:
    """Wall seconds of ``python -c pass`` and of the command's imports (with the
    interpreter), each in a new process."""
    a = timed([sys.executable, "-c", "pass"], cwd=tree)["wall_s"]
    b = timed([sys.executable, "-c", COMMAND_IMPORTS], cwd=tree)["wall_s"]
    return a, b


def med(xs: list[float]) -> float:
    xs = [x for x in xs if x == x]
    return statistics.median(xs) if xs else float("nan")


def case(name: str, sets: list[str], pairs: int, tmp: Path, progress: bool,
         baseline: Path | None) -> dict:
    binary, env = sumo_env()
    runs, bares, olds, smalls = [], [], [], []
    for k in range(pairs):
        d = tmp / f"{name}{k}"
        runs.append(run_command(ROOT, d, sets, progress))
        bares.append(bare_sumo(binary, env, d))
        smalls.append(small(ROOT))
        if baseline is not None:
            olds.append(run_command(baseline, tmp / f"{name}-old{k}", sets, progress))
    r0 = runs[0]
    wr, wb = [r["wall_s"] for r in runs], [b["wall_s"] for b in bares]
    ratios = [a / b for a, b in zip(wr, wb, strict=True)]
    print(f"\n{name} ({', '.join(sets) or 'as shipped'}): status {r0['status']}, end "
          f"t={r0['end_s']:,.0f} s; {pairs} pairs, alternated")
    print(f"  hexbridge run (process)  median {med(wr):.2f} s  (all: "
          + ", ".join(f"{x:.2f}" for x in wr) + ")")
    print(f"  sumo -c run.sumocfg      median {med(wb):.2f} s  (all: "
          + ", ".join(f"{x:.2f}" for x in wb) + ")")
    print(f"  run / bare SUMO: median of the pairwise ratios {med(ratios):.2f} (all: "
          + ", ".join(f"{x:.2f}" for x in ratios) + f"); ratio of medians "
          f"{med(wr) / med(wb):.2f}; in CPU time "
          f"{med([a['cpu_s'] / b['cpu_s'] for a, b in zip(runs, bares, strict=True)]):.2f}")
    if olds:
        wo = [r["wall_s"] for r in olds]
        sp = [o / n for o, n in zip(wo, wr, strict=True)]
        print(f"  baseline {baseline}: median {med(wo):.2f} s; old / new median of pairs "
              f"{med(sp):.2f} (all: " + ", ".join(f"{x:.2f}" for x in sp) + "); old / bare "
              f"{med([o / b for o, b in zip(wo, wb, strict=True)]):.2f}; old / new in CPU time "
              f"{med([o['cpu_s'] / n['cpu_s'] for o, n in zip(olds, runs, strict=True)]):.2f}")

    def t(key: str) -> float:
        return med([r["timings"].get(key, float("nan")) for r in runs])

    interp = med([s[0] for s in smalls])
    imports = med([s[1] for s in smalls]) - interp
    loop = med([r["loop_s"] for r in runs])
    rs = t("run_scenario_s")
    rest = med([r["wall_s"] - r["timings"].get("run_scenario_s", float("nan")) for r in runs])
    ctl, routing = t("controller_s"), t("routing_s")
    bl, bs = med([b["load_s"] for b in bares]), med([b["step_s"] for b in bares])
    bo = med([b["wall_s"] - b["load_s"] - b["step_s"] for b in bares])
    rows = [
        ("interpreter (python -c pass)", interp, None),
        ("imports before the run (hexbridge.cli.run, sim.run)", imports, None),
        ("CLI outside run_scenario (interpreter, imports, scenario, exit)", rest, bo),
        ("run folder, network copy, config.resolved.toml", t("prepare_s"), None),
        ("libsumo import", t("sumo_import_s"), None),
        ("SUMO start and network load / bare: network load", t("sumo_start_s"), bl),
        ("controller set-up (model, vehicle type)", t("setup_s"), None),
        ("SUMO stepping / bare: stepping (Duration)", t("sumo_s"), bs),
        ("controller without routing", ctl - routing, None),
        ("routing", routing, None),
        ("drain (exit stubs after the last arrival)", t("drain_s"), None),
        ("SUMO close (unfinished outputs, statistics)", t("close_s"), None),
        ("tables (Parquet)", t("tables_s"), None),
        ("replay files (routes.rou.xml, run.sumocfg)", t("replay_files_s"), None),
    ]
    print(f"  {'breakdown (medians, s)':<68} run  bare SUMO")
    for label, a, b in rows:
        bb = f"{b:9.2f}" if b is not None else ""
        print(f"    {label:<64} {a:5.2f} {bb}")
    print(f"    {'(loop = SUMO stepping + controller, run.json wall_s)':<60} {loop:5.2f}")
    print(f"    {'run_scenario total':<60} {rs:5.2f}")
    n = r0["timings"].get("replans", 0)
    print(f"    replans {n}, SUMO steps {r0['timings'].get('sumo_steps')}, "
          f"{1e3 * routing / max(1, n):.3f} ms per replan")
    return {"runs": runs, "bares": bares, "ratio": med(ratios)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--only", choices=tuple(CASES), default=None)
    ap.add_argument("--no-progress", action="store_true",
                    help="run with --no-progress (default: the progress bar, as a user sees it)")
    ap.add_argument("--baseline", type=Path, default=None, metavar="TREE",
                    help="also run the command of the hexbridge in TREE in every pair")
    args = ap.parse_args()
    print(f"whole command on {platform.node()} ({os.cpu_count()} cores, Python "
          f"{platform.python_version()}), {time.strftime('%Y-%m-%d %H:%M')}, load average "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    with tempfile.TemporaryDirectory(prefix="hexwhole-") as d:
        trees = [ROOT, *([args.baseline.resolve()] if args.baseline else [])]
        for k, tree in enumerate(trees):
            warm_up(tree, Path(d) / f"warm{k}")
        for name, sets in CASES.items():
            if args.only and name != args.only:
                continue
            case(name, sets, args.pairs, Path(d), not args.no_progress,
                 args.baseline.resolve() if args.baseline else None)
    print("\nload average at the end " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
