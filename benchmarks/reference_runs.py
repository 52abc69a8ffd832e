"""The reference runs, with two code trees side by side: are their tables equal?

    git worktree add /tmp/old <commit>          # the code to compare against
    python benchmarks/reference_runs.py --old /tmp/old
    python benchmarks/reference_runs.py --old /tmp/old --new-set holding.exclude_scope=whole-plan

Each reference run (paper seeds 1 and 2, fixed k_t, the decayed view, exclude-waited,
the sumo router, demo, stress, R_s = 25 and 35 mi, limited
to 40 in the airspace on 5 and on 10 rings) runs once with this tree's code and
once with the old tree's, each in its own process (libsumo: one simulation per
process). ``--new-set`` overrides apply to this tree's runs only: a new option set to
its old behaviour shows whether the rest of the change leaves results alone. For every
run it prints whether every table is equal (``pandas.testing.assert_frame_equal``,
``check_exact=True``, on the columns both trees write; columns only one tree writes
are named) and whether SUMO's outputs (tripinfo.xml, vehroutes.xml, routes.rou.xml)
are byte-identical after SUMO's header comment (which holds the date and the output
paths). Exit status 1 when any run differs.

``--new-outputs lean`` runs this tree's runs as a lean study run does (no SUMO XML
outputs, no replay files); their replay files are then rebuilt from the tables
(``hexbridge replay``) and ``routes.rou.xml`` is compared with the old tree's, while
tripinfo.xml and vehroutes.xml, which a lean run does not write, are not compared.

The old tree needs its compiled kernels: ``--build-old`` compiles its
``hexbridge/model/_speedups.c`` (``hexbridge/_speedups.c`` in older trees) in place
with the flags of setup.py.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import sysconfig
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
TABLES = ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds")
SUMO_FILES = ("tripinfo.xml", "vehroutes.xml", "routes.rou.xml")

# (name, scenario file, --set overrides)
REFERENCE_RUNS = [
    ("paper-s1", "paper.toml", ["seed=1"]),
    ("paper-s2", "paper.toml", ["seed=2"]),
    ("paper-fixed3", "paper.toml", ["kt.mode=fixed", "kt.value=3.0"]),
    ("paper-decayed", "paper.toml", ["routing.view=decayed", "routing.tau_s=500.0"]),
    ("paper-exclude-waited", "paper.toml", ["holding.policy=exclude-waited"]),
    ("paper-sumo-router", "paper.toml", ["routing.router=sumo"]),
    ("demo", "demo.toml", []),
    ("stress", "stress.toml", []),
    ("paper-rs25", "paper.toml", ["kt.range_miles=25.0"]),
    ("paper-rs35", "paper.toml", ["kt.range_miles=35.0"]),
    # self-limitation (the -limited studies), and a grid whose range discs do not cover it
    ("paper-limited", "paper.toml", ["holding.max_in_airspace=40"]),
    ("ring10-limited", "paper.toml", ["grid.rings=10", "holding.max_in_airspace=40",
                                      "end.max_time_s=8000.0"]),
]

CHILD = r"""
import json, sys, time
try:
    from hexbridge.model.config import load_scenario, parse_override
    from hexbridge.sim.run import run_scenario
except ImportError:  # a tree from before the layered layout
    from hexbridge.config import load_scenario, parse_override
    from hexbridge.simulation import run_scenario
sc = load_scenario(sys.argv[1], dict(parse_override(s) for s in json.loads(sys.argv[3])))
t0 = time.perf_counter()
if len(sys.argv) > 4 and sys.argv[4] == "lean":
    from hexbridge.sumo.rebuild import rebuild_replay
    res, out = run_scenario(sc, sys.argv[2], outputs="lean")
    rebuild_replay(out)
else:
    res, out = run_scenario(sc, sys.argv[2])
print(json.dumps({"status": res.status, "end_s": res.end_s, "wall_s": time.perf_counter() - t0}))
"""


def build(tree: Path) -> None:
    """Compile ``tree``'s C kernels in place (setup.py's flags): ``hexbridge/model/``
    holds them, or ``hexbridge/`` in a tree from before the layered layout."""
    src = next(p for p in (tree / "hexbridge" / "model" / "_speedups.c",
                           tree / "hexbridge" / "_speedups.c") if p.is_file())
    ext = sysconfig.get_config_var("EXT_SUFFIX")
    cmd = ["gcc", "-O2", "-ffp-contract=off", "-shared", "-fPIC",
           f"-I{sysconfig.get_paths()['include']}", str(src), "-o",
           str(src.parent / f"_speedups{ext}")]
    subprocess.run(cmd, check=True)


def run(tree: Path, scenario: Path, out: Path, sets: list[str], outputs: str = "full") -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, str(scenario), str(out),
                           json.dumps(sets), *(["lean"] if outputs == "lean" else [])],
                          capture_output=True, text=True, cwd=tree)
    if proc.returncode != 0:
        raise SystemExit(f"run {out.name} in {tree} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(a: Path, b: Path) -> list[str]:
    """What differs between run folders ``a`` (new) and ``b`` (old)."""
    notes = []
    for t in TABLES:
        x, y = pd.read_parquet(a / f"{t}.parquet"), pd.read_parquet(b / f"{t}.parquet")
        only_new = [c for c in x.columns if c not in y.columns]
        only_old = [c for c in y.columns if c not in x.columns]
        if only_new or only_old:
            notes.append(f"{t}: columns only new {only_new}, only old {only_old}")
        common = [c for c in x.columns if c in y.columns]
        try:
            pd.testing.assert_frame_equal(x[common], y[common], check_exact=True)
        except AssertionError as exc:
            notes.append(f"{t} DIFFERS: {' '.join(str(exc).split())[:160]}")
    for f in SUMO_FILES:
        if not (a / f).is_file():
            notes.append(f"{f}: not written by the new run (lean outputs), not compared")
            continue
        if sumo_body(a / f) != sumo_body(b / f):
            notes.append(f"{f} DIFFERS")
    return notes


def sumo_body(path: Path) -> bytes:
    """A SUMO output without its leading header comment (date, options, output paths)."""
    data = path.read_bytes()
    start = data.find(b"<!--")
    head = data[:max(start, 0)].strip()
    if start >= 0 and (not head or (head.startswith(b"<?xml") and head.endswith(b"?>"))):
        end = data.find(b"-->", start)
        if end != -1:
            return data[:start] + data[end + 3:]
    return data


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", type=Path, required=True, help="the other code tree")
    ap.add_argument("--out", type=Path, default=Path("/tmp/hexbridge-reference-runs"))
    ap.add_argument("--new-set", action="append", default=[], metavar="KEY=VALUE",
                    help="override for this tree's runs only (repeatable)")
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="run only these reference runs (repeatable)")
    ap.add_argument("--new-outputs", choices=("full", "lean"), default="full",
                    help="this tree's runs as full or lean study runs (lean: replay files "
                         "rebuilt from the tables)")
    ap.add_argument("--build-old", action="store_true",
                    help="compile the old tree's C kernels first")
    args = ap.parse_args()
    old = args.old.resolve()
    if args.build_old:
        build(old)
    differ = False
    for name, scen, sets in REFERENCE_RUNS:
        if args.only and name not in args.only:
            continue
        a = run(ROOT, SCEN / scen, args.out / "new" / name, [*sets, *args.new_set],
                args.new_outputs)
        b = run(old, old / "scenarios" / scen, args.out / "old" / name, sets)
        notes = compare(args.out / "new" / name, args.out / "old" / name)
        bad = any("DIFFERS" in n for n in notes)
        differ |= bad
        print(f"{name:<22} new {a['status']:<9} t={a['end_s']:>8.0f} s  old "
              f"{b['status']:<9} t={b['end_s']:>8.0f} s  "
              f"{'DIFFERENT' if bad else 'identical'}", flush=True)
        for n in notes:
            print(f"    {n}", flush=True)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
