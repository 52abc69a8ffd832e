"""CPU time of ``hexbridge report`` on a study, at its own size and at more seeds, this
tree against an older one, and whether their CSV files are the same.

    python benchmarks/report_reading.py STUDY_DIR --seeds 20 --baseline ../old

A study folder of more runs is made from STUDY_DIR without running anything: seed k
of the larger study is the run folder of seed ``seeds[(k - 1) % len(seeds)]``
(a symbolic link), with its row of ``study.parquet``. The report of each folder is
made by each tree in turn (``python -m hexbridge.cli report`` in the tree's folder,
alternated, ``--repeats`` times); printed: the median CPU time (user + system) of
each, the CPU time per added run (the difference between the two sizes over the runs
added: what a larger study costs per run, the figures' fixed cost taken out), and
whether every CSV the two trees wrote is byte for byte the same.

    python benchmarks/report_reading.py STUDY_DIR --seeds 40 --baseline ../old --phases

measures instead, in one process per tree (alternated), the CPU time of the report's
reading and per-run work on the larger study, imports excluded: ``load_study_data``,
the summary and tests, and the mean series the figures draw.
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def replicate(src: Path, dst: Path, n_seeds: int) -> int:
    """A study folder at ``dst`` with seeds 1..n_seeds made of ``src``'s runs; its
    number of runs."""
    table = pd.read_parquet(src / "study.parquet")
    seeds = sorted({int(s) for s in table["seed"]})
    dst.mkdir(parents=True)
    (dst / "runs").mkdir()
    for name in ("net",):
        if (src / name).exists():
            (dst / name).symlink_to((src / name).resolve())
    rows = []
    for cfg in dict.fromkeys(table["config"]):
        for k in range(1, n_seeds + 1):
            s = seeds[(k - 1) % len(seeds)]
            row = table[(table["config"] == cfg) & (table["seed"] == s)].copy()
            rd = dst / "runs" / f"{cfg}-s{k}"
            rd.symlink_to((src / "runs" / f"{cfg}-s{s}").resolve())
            rows.append(row.assign(seed=k, run_dir=str(rd)))
    pd.concat(rows, ignore_index=True).to_parquet(dst / "study.parquet", index=False)
    toml = (src / "study.resolved.toml").read_text(encoding="utf-8")
    toml = re.sub(r"(?m)^seeds = .*$", f"seeds = {list(range(1, n_seeds + 1))}", toml, count=1)
    (dst / "study.resolved.toml").write_text(toml, encoding="utf-8")
    info = json.loads((src / "study.json").read_text(encoding="utf-8"))
    info["seeds"] = list(range(1, n_seeds + 1))
    (dst / "study.json").write_text(json.dumps(info), encoding="utf-8")
    return sum(len(r) for r in rows)


def timed_report(tree: Path, study: Path, out: Path) -> float:
    """CPU seconds (user + system) of one ``hexbridge report`` process run in ``tree``."""
    if out.exists():
        shutil.rmtree(out)
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-m", "hexbridge.cli", "report", str(study),
                           "--out", str(out)], cwd=tree, capture_output=True, text=True)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"report failed in {tree}: {proc.stderr[-2000:]}")
    return (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)


PHASES = """
import sys, time
import scipy.stats  # the imports are paid before the clock
import hexbridge.report.study.data as sd
from hexbridge.report.study.tables import comparison_table, mean_series, summary_table
kw = ({"aircraft_columns": sd.REPORT_AIRCRAFT_COLUMNS}
      if hasattr(sd, "REPORT_AIRCRAFT_COLUMNS") else {})
t0 = time.process_time()
d = sd.load_study_data(sys.argv[1], **kw)
t1 = time.process_time()
summary_table(d)
comparison_table(d, d.study.reference)
t2 = time.process_time()
for c in d.configs:
    for col, how in (("in_airspace", "traffic"), ("waiting", "traffic"), ("entropy", "hold"),
                     ("entropy_weighted", "hold"), ("entropy_windowed", "hold"),
                     ("in_airspace", "traffic"), ("mean_kt", "nan")):
        mean_series(d, c, col, how)
t3 = time.process_time()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def timed_phases(tree: Path, study: Path) -> list[float]:
    """CPU seconds of (reading, summary and tests, mean series) in one process in ``tree``."""
    proc = subprocess.run([sys.executable, "-c", PHASES, str(study)], cwd=tree,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"phases failed in {tree}: {proc.stderr[-2000:]}")
    return [float(x) for x in proc.stdout.split()]


def phases(trees: dict[str, Path], study: Path, n_runs: int, repeats: int) -> None:
    got: dict[str, list[list[float]]] = {n: [] for n in trees}
    for _ in range(repeats):
        for name, tree in trees.items():
            got[name].append(timed_phases(tree, study))
    for name, xs in got.items():
        tot = [sum(x) for x in xs]
        med = [statistics.median(x[k] for x in xs) for k in range(3)]
        print(f"  {name:8s} CPU median {statistics.median(tot):.2f} s ({n_runs} runs, "
              f"{statistics.median(tot) / n_runs * 1000:.1f} ms a run): reading {med[0]:.2f}, "
              f"summary and tests {med[1]:.2f}, mean series {med[2]:.2f}; all "
              f"{[round(t, 2) for t in tot]}")


def same_csvs(a: Path, b: Path) -> list[str]:
    """The CSV files that differ between two report folders (or exist in one only)."""
    names = sorted({p.name for p in a.glob("*.csv")} | {p.name for p in b.glob("*.csv")})
    return [n for n in names if not ((a / n).is_file() and (b / n).is_file()
                                     and (a / n).read_bytes() == (b / n).read_bytes())]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path, help="a finished study folder")
    ap.add_argument("--seeds", type=int, default=20, help="seeds of the larger study")
    ap.add_argument("--baseline", type=Path, default=None, metavar="TREE",
                    help="an older tree of the repository, reported alternately")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--phases", action="store_true",
                    help="the reading and per-run work in process, on the larger study")
    args = ap.parse_args()
    trees = {"this": ROOT}
    if args.baseline is not None:
        trees = {"baseline": args.baseline.resolve(), **trees}
    tmp = Path(tempfile.mkdtemp(prefix="report-reading-"))
    big = tmp / "study"
    n_big = replicate(args.study.resolve(), big, args.seeds)
    n_small = len(pd.read_parquet(args.study / "study.parquet"))
    if args.phases:
        print(f"{args.study}: the larger study {n_big} runs ({args.seeds} seeds), "
              f"{args.repeats} repeats alternated")
        phases(trees, big, n_big, args.repeats)
        shutil.rmtree(tmp)
        return
    cpu: dict[tuple[str, str], list[float]] = {}
    t0 = time.time()
    for _ in range(args.repeats):
        for size, folder in (("small", args.study.resolve()), ("big", big)):
            for name, tree in trees.items():
                cpu.setdefault((name, size), []).append(
                    timed_report(tree, folder, tmp / f"rep-{name}-{size}"))
    print(f"{args.study}: {n_small} runs; the larger study {n_big} runs "
          f"({args.seeds} seeds); {args.repeats} repeats alternated, "
          f"{time.time() - t0:.0f} s wall")
    for name in trees:
        s, b = (statistics.median(cpu[(name, k)]) for k in ("small", "big"))
        print(f"  {name:8s} CPU median {s:6.2f} s ({n_small} runs) {b:6.2f} s ({n_big} runs);"
              f" per added run {(b - s) / (n_big - n_small) * 1000:.1f} ms; all "
              f"{[round(x, 2) for x in cpu[(name, 'small')] + cpu[(name, 'big')]]}")
    if args.baseline is not None:
        for size in ("small", "big"):
            diff = same_csvs(tmp / f"rep-baseline-{size}", tmp / f"rep-this-{size}")
            print(f"  CSVs of the {size} study: " + ("identical" if not diff else
                                                       "DIFFER: " + ", ".join(diff)))
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
