"""What run.json's checksums cost: hashing a run folder's files against the run itself.

    python benchmarks/hash_cost.py            # demo and paper runs, 5 repeats each

For each scenario, one run (in this process, as ``hexbridge run`` makes it: the network
copied into the folder when small) and then, ``--repeats`` times each: the record
written at the end of a run (``record_files``: size and SHA-256 of every table and SUMO
output) and the check a resumed study or the report makes (``damaged_files``). The
files are in the page cache (just written), as they are at the end of a run; a check
on a resume days later reads them from disk. Medians; the ratio to the run's own time
is what matters (the machine is shared).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("scenarios", nargs="*", default=["demo", "paper"])
    a = ap.parse_args()
    from hexbridge.model.config import load_scenario
    from hexbridge.outputs import damaged_files, read_marker, record_files
    from hexbridge.sim.run import CHECKED_OUTPUTS, run_scenario

    with tempfile.TemporaryDirectory(prefix="hexbridge-hash-") as td:
        for name in a.scenarios:
            sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
            out = Path(td) / name
            t0 = time.perf_counter()
            run_scenario(sc, out)
            run_s = time.perf_counter() - t0
            m = read_marker(out)
            size = sum(v["size"] for v in m["files"].values())
            rec, chk = [], []
            for _ in range(a.repeats):
                t = time.perf_counter()
                record_files(out, list(CHECKED_OUTPUTS))
                rec.append(time.perf_counter() - t)
                t = time.perf_counter()
                assert damaged_files(out, m) == []
                chk.append(time.perf_counter() - t)
            r, c = statistics.median(rec), statistics.median(chk)
            print(f"{name}: run {run_s:.2f} s; {len(m['files'])} files, {size / 2**20:.1f} MB "
                  f"(network copy {m['files'].get('hex.net.xml', {}).get('size', 0) / 2**20:.1f}"
                  f" MB); record {1e3 * r:.1f} ms ({100 * r / run_s:.1f}% of the run), "
                  f"check {1e3 * c:.1f} ms (median of {a.repeats})")


if __name__ == "__main__":
    main()
