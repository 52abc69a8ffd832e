"""Soak: memory of a study worker over many runs, and of the 20-ring limited run.

    python benchmarks/soak.py                 # 100 demo runs in one process + the 20-ring run
    python benchmarks/soak.py --runs 20       # fewer runs
    python benchmarks/soak.py --skip-ring20   # the demo soak only
    python benchmarks/soak.py --skip-soak     # the 20-ring limited run only

The soak runs ``scenarios/demo.toml`` (seeds 1, 2, ...) one after the other in this one
process, each through :func:`hexbridge.study.execute.run_task` (what a study worker
executes for each run: the scenario built and validated, libsumo started and closed,
tables, replay files, ``run.json`` with its file checksums). After runs 1, 10, 50 and
100 it prints the peak RSS of the process so far (``VmHWM``) and its RSS now
(``VmRSS``), from ``/proc/self/status``. Each run folder is removed once it has been
checked, so the disk does not fill.

The 20-ring limited run is the publication's profile scaled to 20 rings (1,261
cells): every batch size multiplied by 1261 / 91 (as ``run_benchmarks.py --scale``
does), ``holding.max_in_airspace`` scaled the same way from the limited studies' 40
(554), run in a child process of its own; its peak RSS is the child's ``VmHWM``.
Memory figures only: the machine is shared, times are noise.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scenarios" / "demo.toml"
PAPER = ROOT / "scenarios" / "paper.toml"
REPORT_AT = (1, 10, 50, 100, 200, 500, 1000)


def proc_status_kb(key: str) -> int:
    """A ``/proc/self/status`` figure in kB (VmHWM: peak RSS, VmRSS: RSS now)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(key)


def soak(runs: int, tmp: Path) -> list[dict]:
    from hexbridge.model.config import load_toml, scenario_from_dict
    from hexbridge.outputs import is_finished, read_marker
    from hexbridge.sim.run import network_for
    from hexbridge.study.execute import RunTask, run_task

    base = load_toml(DEMO)
    net = network_for(scenario_from_dict(base))
    marks = sorted({r for r in REPORT_AT if r <= runs} | {runs})
    rows = []
    t0 = time.perf_counter()
    for k in range(1, runs + 1):
        out = tmp / f"demo-s{k}"
        row = run_task(RunTask("soak", "demo", k, base, {}, str(out), str(net)))
        if row["status"] == "error" or not is_finished(read_marker(out)):
            raise SystemExit(f"run {k} failed: {row['error']}")
        shutil.rmtree(out)
        if k in marks:
            r = {"run": k, "peak_rss_mb": proc_status_kb("VmHWM") / 1024,
                 "rss_mb": proc_status_kb("VmRSS") / 1024,
                 "elapsed_s": time.perf_counter() - t0, "status": row["status"],
                 "aircraft": row["aircraft"]}
            rows.append(r)
            print(f"after run {k:>3}: peak RSS {r['peak_rss_mb']:7.1f} MB, RSS now "
                  f"{r['rss_mb']:7.1f} MB ({r['elapsed_s']:.0f} s so far; last run "
                  f"{row['status']}, {row['aircraft']} aircraft)", flush=True)
    return rows


CHILD_RING20 = r"""
import json, sys, time
from pathlib import Path
from hexbridge.model.config import load_scenario, parse_override
from hexbridge.sim.run import network_for, run_scenario
sc = load_scenario(sys.argv[1])
network_for(sc)   # generated (or found in the cache) before the run
def hwm():
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
before = hwm()
t0 = time.perf_counter()
res, out = run_scenario(sc, sys.argv[2], copy_net=False)
print(json.dumps({"status": res.status, "end_s": res.end_s, "aircraft": len(res.aircraft),
                  "arrived": sum(a["status"] == "arrived" for a in res.aircraft),
                  "peak_rss_mb": hwm(), "peak_rss_before_run_mb": before,
                  "wall_s": time.perf_counter() - t0}))
"""


def ring20_scenario(tmp: Path, limit: int | None) -> Path:
    from hexbridge.model.config import dump_toml, load_toml
    from hexbridge.model.config.traffic import PAPER_BATCH_SIZES
    from hexbridge.model.geometry import cell_count

    data = load_toml(PAPER)
    f = cell_count(20) / cell_count(5)
    data["name"] = "paper-r20-limited"
    data["grid"]["rings"] = 20
    data["traffic"]["batch_sizes"] = [max(1, round(n * f)) for n in PAPER_BATCH_SIZES]
    data["holding"]["max_in_airspace"] = limit if limit is not None else round(40 * f)
    path = tmp / "paper-r20-limited.toml"
    path.write_text(dump_toml(data), encoding="utf-8")
    return path


def ring20(tmp: Path, limit: int | None) -> dict:
    sc = ring20_scenario(tmp, limit)
    proc = subprocess.run([sys.executable, "-c", CHILD_RING20, str(sc), str(tmp / "r20")],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"20-ring run failed:\n{proc.stderr[-2000:]}")
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"20-ring limited run ({sc.name}): {r['status']} at t={r['end_s']:,.0f} s, "
          f"{r['arrived']}/{r['aircraft']} arrived; peak RSS {r['peak_rss_mb']:.1f} MB "
          f"({r['peak_rss_before_run_mb']:.1f} MB before the run: the imports); "
          f"{r['wall_s']:.0f} s", flush=True)
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--skip-soak", action="store_true")
    ap.add_argument("--skip-ring20", action="store_true")
    ap.add_argument("--ring20-limit", type=int, default=None,
                    help="holding.max_in_airspace of the 20-ring run (default 40 x 1261/91)")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    a = ap.parse_args()
    os.environ.setdefault("HEXBRIDGE_CHECK_INVARIANTS", "0")
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="hexbridge-soak-") as td:
        tmp = Path(td)
        if not a.skip_soak:
            out["soak"] = soak(a.runs, tmp)
        if not a.skip_ring20:
            out["ring20"] = ring20(tmp, a.ring20_limit)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
