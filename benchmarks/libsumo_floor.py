"""The floor of any controller that drives SUMO through libsumo from Python.

    python benchmarks/libsumo_floor.py                  # 5 rounds, unlimited and limited
    python benchmarks/libsumo_floor.py --pairs 9 --only limited

For each case of ``whole_command.py`` (the paper scenario as shipped, and limited with
``--set holding.max_in_airspace=40``) one run is made in this process with every call
it makes to libsumo after SUMO's start recorded in order (the vehicle type, every
insertion, route, stop, resume, read and step). Then N rounds of four processes are
alternated, each a new process:

1. ``python -m hexbridge.cli run`` of the scenario (the whole command, as
   ``whole_command.py`` times it);
2. the floor: ``python`` that imports libsumo, starts SUMO with the recorded run's
   command line (the same outputs), makes the recorded calls in order with no
   controller at all, and closes SUMO (numpy's OpenBLAS kept to one thread, as the
   CLI keeps it). Its SUMO outputs are checked to be those of the recorded run
   (tripinfo and vehroutes, but for the line with the date);
3. the bound: the floor's process with the command's imports first (hexbridge's
   CLI and run modules, numpy and pyarrow with them: what ``hexbridge run`` imports
   before its run) and nothing of hexbridge used; the recorded run's tables and
   replay files are added to its time (``timings.tables_s`` and ``replay_files_s`` of
   the round's run);
4. the bare ``sumo -c run.sumocfg`` of the recorded run's folder.

The floor is what a controller costs that decides nothing: the interpreter, libsumo's
import, SUMO's start, SUMO's stepping with the run's stops and route changes, and the
calls themselves. A controller in C behind the same libsumo calls could approach it,
never go below it. The bound is what the whole command would cost if its controller
(the Python of the loop, routing included) cost nothing and everything else stayed:
its imports, its tables and replay files. It prints the medians and the pairwise
ratios run / bare, floor / bare, bound / bare and run / floor.
"""

from __future__ import annotations

import argparse
import marshal
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from whole_command import (  # noqa: E402
    CASES,
    COMMAND_IMPORTS,
    PAPER,
    med,
    run_command,
    sumo_env,
    timed,
    warm_up,
)

ROOT = Path(__file__).resolve().parents[1]

# the libsumo domains whose calls are recorded and made again
DOMAINS = ("vehicle", "route", "vehicletype", "lane", "edge", "simulation")

# the floor process: libsumo, the recorded start, the recorded calls, close. It imports
# libsumo itself, not hexbridge: what it measures is libsumo without any controller
FLOOR = f"""
import marshal, os, sys
import libsumo
with open(sys.argv[1], "rb") as f:
    args, trace = marshal.load(f)
libsumo.start(args)
doms = {{d: getattr(libsumo, d) for d in {DOMAINS!r}}}
for dom, name, a, k in trace:
    getattr(doms[dom], name)(*a, **k)
libsumo.close()
sys.stdout.flush()
os._exit(0)
"""
# the bound's process: the command's imports, then the floor
BOUND = COMMAND_IMPORTS + "\n" + FLOOR


class _Recorded:
    """A libsumo domain whose calls are appended to ``trace``."""

    def __init__(self, name: str, real, trace: list):
        self._name, self._real, self._trace = name, real, trace

    def __getattr__(self, attr: str):
        f = getattr(self._real, attr)
        if not callable(f) or (self._name == "simulation"
                               and attr in ("start", "close", "saveState", "loadState")):
            return f
        name, trace = self._name, self._trace

        def call(*args, **kwargs):
            trace.append((name, attr, args, kwargs))
            return f(*args, **kwargs)

        return call


def record(sets: list[str], out: Path, trace_file: Path) -> int:
    """One run in this process with its libsumo calls recorded; returns their number."""
    from hexbridge.model.config import load_scenario, parse_override
    from hexbridge.sim.run import run_scenario
    from hexbridge.sumo.adapter import SumoAdapter

    libsumo = SumoAdapter().api  # the module hexbridge's adapter drives

    trace: list = []
    started: list[list[str]] = []
    saved = {d: getattr(libsumo, d) for d in DOMAINS}
    real_start = libsumo.start

    def start(args, *a, **k):
        started.append(list(args))
        return real_start(args, *a, **k)

    try:
        for d, real in saved.items():
            setattr(libsumo, d, _Recorded(d, real, trace))
        libsumo.start = start
        over = dict(parse_override(s) for s in sets)
        run_scenario(load_scenario(PAPER, over), out, force=True)
    finally:
        for d, real in saved.items():
            setattr(libsumo, d, real)
        libsumo.start = real_start
    with open(trace_file, "wb") as f:
        marshal.dump((started[0], trace), f)
    return len(trace)


def _outputs(folder: Path) -> dict[str, list[str]]:
    return {n: [ln for ln in (folder / n).read_text().splitlines() if "generated on" not in ln]
            for n in ("tripinfo.xml", "vehroutes.xml")}


def case(name: str, sets: list[str], pairs: int, tmp: Path) -> None:
    binary, env = sumo_env()
    floor_env = {**env, "OPENBLAS_NUM_THREADS": "1"}  # as hexbridge's CLI sets it
    folder, trace_file = tmp / f"{name}-recorded", tmp / f"{name}.trace"
    n_calls = record(sets, folder, trace_file)
    want = _outputs(folder)
    runs, floors, bounds, bares = [], [], [], []
    for k in range(pairs):
        runs.append(run_command(ROOT, tmp / f"{name}-run{k}", sets, progress=False))
        for label, script, into in (("floor", FLOOR, floors), ("bound", BOUND, bounds)):
            into.append(timed([sys.executable, "-c", script, str(trace_file)], cwd=folder,
                              env=floor_env))
            if _outputs(folder) != want:
                raise SystemExit(f"{name}: the {label}'s SUMO outputs differ from the "
                                 "recorded run's")
        bares.append(timed([binary, "-c", "run.sumocfg", "--no-step-log"], cwd=folder,
                           env=env))
    for b, r in zip(bounds, runs, strict=True):  # + what any controller writes
        written = r["timings"]["tables_s"] + r["timings"]["replay_files_s"]
        b["wall_s"] += written
        b["cpu_s"] += written
    procs = {"run": runs, "floor": floors, "bound": bounds, "bare": bares}
    w = {key: [r["wall_s"] for r in rs] for key, rs in procs.items()}
    print(f"\n{name} ({', '.join(sets) or 'as shipped'}): {n_calls:,} libsumo calls "
          f"recorded; {pairs} rounds, alternated (wall s)")
    for key, label in (("run", "hexbridge run (process)"), ("floor", "floor (calls alone)"),
                       ("bound", "bound (+ imports, tables)"), ("bare", "sumo -c run.sumocfg")):
        print(f"  {label:<26} median {med(w[key]):.2f} s  (all: "
              + ", ".join(f"{x:.2f}" for x in w[key]) + ")")
    for a, b in (("run", "bare"), ("floor", "bare"), ("bound", "bare"), ("run", "floor")):
        rs = [x / y for x, y in zip(w[a], w[b], strict=True)]
        cpu = med([x["cpu_s"] / y["cpu_s"] for x, y in zip(procs[a], procs[b], strict=True)])
        print(f"  {a} / {b}: median of the pairwise ratios {med(rs):.2f} (all: "
              + ", ".join(f"{x:.2f}" for x in rs) + f"); in CPU time {cpu:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5, help="alternated rounds per case")
    ap.add_argument("--only", choices=tuple(CASES), default=None)
    args = ap.parse_args()
    print(f"libsumo floor on {platform.node()} ({os.cpu_count()} cores, Python "
          f"{platform.python_version()}), {time.strftime('%Y-%m-%d %H:%M')}, load average "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    with tempfile.TemporaryDirectory(prefix="hexfloor-") as d:
        # one untimed command first (bytecode cache, network), as whole_command.py does
        warm_up(ROOT, Path(d) / "warm")
        for name, sets in CASES.items():
            if args.only and name != args.only:
                continue
            case(name, sets, args.pairs, Path(d))
    print("\nload average at the end " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
