"""What a policy written in Python costs: the publication's curve as a plug-in file
against the built-in curve, per run in a study worker, same seeds, side by side.

    flock /work/.heavy.lock python benchmarks/policy_cost.py            # 6 seeds, limited
    flock /work/.heavy.lock python benchmarks/policy_cost.py --seeds 8 --unlimited

One ``hexbridge study`` process runs a study of two configurations on the paper
profile (W = 500 s, R_s = 50 mi; ``holding.max_in_airspace = 40`` unless
``--unlimited``): ``builtin`` (``kt.mode = "adaptive"``) and ``plugin``
(``kt.mode = "policy"``, ``examples/policies/curve.py:PaperCurve``, the same curve to
the bit), so the two share the machine's load run for run. Printed: the median of the
runs' ``run_scenario_cpu_s`` (CPU seconds of ``run_scenario`` in the worker, from each
``run.json``; SUMO started for every run unless ``--sumo-start reuse``, so that no
configuration gets the workers' first starts) per configuration, the ratio of the
medians (plugin / builtin; the goal is at most 1.10), the median of the per-seed
ratios, the k_t updates per run, and
whether the two configurations' tables are equal (they must be: the same law).

``--baseline OLD`` (a copy of the code before policies, its C kernels compiled in place
with ``--build-old``) also runs the built-in curve alone with OLD's code, the two trees'
studies alternated ``--repeats`` times: does going through the policy interface move
the built-in's per-run CPU?

    cp -r OLD_TREE /tmp/old && python benchmarks/policy_cost.py --baseline /tmp/old --build-old
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
TABLES = ("aircraft", "traversals", "decisions", "kt", "holds", "timeseries")

STUDY = """
name = "policy-cost"
base = "{base}"
seeds = {seeds}
reference = "builtin"

[base_overrides]
"routing.view" = "windowed"
"routing.window_s" = 500.0
"kt.range_miles" = 50.0
{limit}
[configs.builtin]
"kt.mode" = "adaptive"

{plugin}"""

PLUGIN = """
[configs.plugin]
"kt.mode" = "policy"
"kt.policy" = "{path}"
"""


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run_study(folder: Path, seeds: int, workers: int, limited: bool, start: str,
              tree: Path | None = None) -> Path:
    """The study in ``folder`` with this tree's code (built-in and plug-in), or with
    ``tree``'s (the built-in alone)."""
    folder.mkdir(parents=True, exist_ok=True)
    study = folder / "policy-cost.toml"
    plugin = f"{ROOT / 'examples' / 'policies' / 'curve.py'}:PaperCurve"
    study.write_text(STUDY.format(
        base=ROOT / "scenarios" / "paper.toml", seeds=seeds,
        limit='"holding.max_in_airspace" = 40\n' if limited else "",
        plugin="" if tree else PLUGIN.format(path=plugin)))
    out = folder / "out"
    cmd = [sys.executable, "-m", "hexbridge.cli", "study", str(study), "--workers",
           str(workers), "--out", str(out), "--no-progress", "--sumo-start", start]
    env = {**os.environ, "PYTHONPATH": str(tree)} if tree else None
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env,
                          cwd=tree if tree else None)
    if proc.returncode != 0:
        raise SystemExit(f"study failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return out


def cpu_and_updates(run_dir: Path) -> tuple[float, int]:
    info = json.loads((run_dir / "run.json").read_text())
    if info.get("status") == "error":
        raise SystemExit(f"{run_dir}: {info.get('error')}")
    n_kt = len(pd.read_parquet(run_dir / "kt.parquet"))
    return float(info["timings"]["run_scenario_cpu_s"]), n_kt


def same_tables(a: Path, b: Path) -> bool:
    for t in TABLES:
        try:
            pd.testing.assert_frame_equal(pd.read_parquet(a / f"{t}.parquet"),
                                          pd.read_parquet(b / f"{t}.parquet"),
                                          check_exact=True)
        except AssertionError:
            return False
    return True


def cpus(out: Path, config: str, seeds: int) -> list[float]:
    return [cpu_and_updates(out / "runs" / f"{config}-s{k}")[0] for k in range(1, seeds + 1)]


def baseline(args: argparse.Namespace, tmp: Path) -> None:
    """Built-in curve, this tree against OLD, studies alternated."""
    new_cpu: list[float] = []
    old_cpu: list[float] = []
    for r in range(args.repeats):
        for which in (("new", "old") if r % 2 == 0 else ("old", "new")):
            tree = args.baseline if which == "old" else None
            out = run_study(tmp / f"{which}{r}", args.seeds, args.workers,
                            not args.unlimited, args.sumo_start, tree)
            info = json.loads((out / "runs" / "builtin-s1" / "run.json").read_text())
            if ("policy" in info) != (which == "new"):  # the policies' record: new code only
                raise SystemExit(f"the {which} study did not run the {which} tree's code")
            (old_cpu if which == "old" else new_cpu).extend(cpus(out, "builtin", args.seeds))
    mn, mo = statistics.median(new_cpu), statistics.median(old_cpu)
    print(f"built-in curve, {len(new_cpu)} runs each: median run_scenario_cpu_s this tree "
          f"{mn:.3f} s, OLD {mo:.3f} s; ratio {mn / mo:.3f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--unlimited", action="store_true",
                    help="the paper profile as written (default: limited to 40)")
    ap.add_argument("--sumo-start", choices=("fresh", "reuse"), default="fresh",
                    help="fresh (default): every run starts its SUMO, so no configuration "
                         "gets the workers' first, dearer starts; reuse: the study default")
    ap.add_argument("--baseline", type=Path, help="also the built-in with this tree's code")
    ap.add_argument("--build-old", action="store_true",
                    help="compile the baseline's C kernels in place first")
    ap.add_argument("--repeats", type=int, default=2,
                    help="alternations of the two trees' studies with --baseline (default 2)")
    args = ap.parse_args()
    before = load()
    with tempfile.TemporaryDirectory(prefix="policy-cost-") as tmp:
        if args.baseline:
            if args.build_old:
                sys.path.insert(0, str(ROOT / "benchmarks"))
                from reference_runs import build

                build(args.baseline)
            baseline(args, Path(tmp))
            print(f"load {before} -> {load()}")
            return 0
        out = run_study(Path(tmp), args.seeds, args.workers, not args.unlimited,
                        args.sumo_start)
        rows = []
        for seed in range(1, args.seeds + 1):
            b = out / "runs" / f"builtin-s{seed}"
            p = out / "runs" / f"plugin-s{seed}"
            (cb, nb), (cp, _np) = cpu_and_updates(b), cpu_and_updates(p)
            rows.append((seed, cb, cp, nb, same_tables(b, p)))
    print(f"{'seed':>4} {'builtin_cpu_s':>13} {'plugin_cpu_s':>12} {'ratio':>6} "
          f"{'kt_updates':>10} same_tables")
    for seed, cb, cp, nb, same in rows:
        print(f"{seed:>4} {cb:>13.3f} {cp:>12.3f} {cp / cb:>6.3f} {nb:>10} {same}")
    mb = statistics.median(r[1] for r in rows)
    mp = statistics.median(r[2] for r in rows)
    per = statistics.median(r[2] / r[1] for r in rows)
    print(f"median run_scenario_cpu_s: builtin {mb:.3f} s, plugin {mp:.3f} s; ratio of "
          f"medians {mp / mb:.3f} (goal <= 1.10), median per-seed ratio {per:.3f}; "
          f"tables equal in {sum(r[4] for r in rows)} of {len(rows)} seeds; "
          f"load {before} -> {load()}")
    return 0 if all(r[4] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
