"""How much slower a run is in sumo-gui (under a virtual display) than in libsumo.

    python benchmarks/gui_vs_libsumo.py                    # the demo, 5 rounds
    python benchmarks/gui_vs_libsumo.py --scenario scenarios/paper.toml --repeats 3

Each round runs ``hexbridge run SCENARIO`` three times, one after the other, each in
its own process: libsumo, ``--gui``, and ``--gui --screenshot --every 300``. The gui
runs use $DISPLAY, or a private Xvfb started here (``Xvfb -displayfd``). Medians of
the whole command's wall time and of the simulation loop (``run.json`` ``wall_s``)
are printed, with the ratios to libsumo. The runs' tables are compared too: a gui run
that differs from the libsumo run is reported.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
MODES = {"libsumo": [], "gui": ["--gui"],
         "gui+screenshots": ["--gui", "--screenshot", "--every", "300"]}


def start_xvfb() -> tuple[subprocess.Popen, str]:
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        sys.exit("no DISPLAY and no Xvfb: apt-get install xvfb")
    r, w = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1280x1024x24",
                             "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    os.close(w)
    number = b""
    while not number.endswith(b"\n"):
        ready, _, _ = select.select([r], [], [], 60.0)
        chunk = os.read(r, 16) if ready else b""
        if not chunk:
            sys.exit("Xvfb did not start")
        number += chunk
    os.close(r)
    return proc, f":{number.strip().decode()}"


def one(scenario: Path, mode: str, out: Path, env: dict) -> tuple[float, float]:
    cmd = [sys.executable, "-m", "hexbridge.cli", "run", str(scenario), "--out", str(out),
           "--no-progress", *MODES[mode]]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"{mode}: {proc.stderr.strip()[-500:]}")
    return wall, json.loads((out / "run.json").read_text())["wall_s"]


def same_tables(a: Path, b: Path) -> bool:
    for t in ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds"):
        if (a / f"{t}.parquet").is_file() != (b / f"{t}.parquet").is_file():
            return False
        if (a / f"{t}.parquet").is_file() and not pd.read_parquet(a / f"{t}.parquet").equals(
                pd.read_parquet(b / f"{t}.parquet")):
            return False
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "demo.toml"))
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    scenario = Path(args.scenario).resolve()
    env = dict(os.environ)
    xvfb = None
    if not env.get("DISPLAY"):
        xvfb, env["DISPLAY"] = start_xvfb()
    walls: dict[str, list[float]] = {m: [] for m in MODES}
    loops: dict[str, list[float]] = {m: [] for m in MODES}
    differ = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            one(scenario, "libsumo", Path(tmp) / "warm", env)  # the network cache, warm
            for k in range(args.repeats):
                for mode in MODES:
                    w, loop = one(scenario, mode, Path(tmp) / mode, env)
                    walls[mode].append(w)
                    loops[mode].append(loop)
                for mode in ("gui", "gui+screenshots"):
                    if not same_tables(Path(tmp) / "libsumo", Path(tmp) / mode):
                        differ.append((k, mode))
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()
    print(f"{scenario.name}, {args.repeats} rounds (display {env['DISPLAY']}); medians:")
    base_w, base_l = statistics.median(walls["libsumo"]), statistics.median(loops["libsumo"])
    for mode in MODES:
        w, loop = statistics.median(walls[mode]), statistics.median(loops[mode])
        print(f"  {mode:16s} command {w:6.2f} s ({w / base_w:4.1f}x)   "
              f"simulation loop {loop:6.2f} s ({loop / base_l:5.1f}x)")
    print("  tables identical to libsumo in every round" if not differ
          else f"  TABLES DIFFER: {differ}")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
