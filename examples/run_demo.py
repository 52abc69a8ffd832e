"""Drive hexbridge from Python: run the demo scenario, look at its tables, read the
run folder back, and run it again with k_t fixed.

    python examples/run_demo.py [OUT_DIR]

(tests/test_examples.py runs it.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import hexbridge

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.toml"


def main(out: Path) -> int:
    adaptive = hexbridge.run(DEMO, seed=1, out=out / "adaptive")
    ac = adaptive.aircraft  # a DataFrame, like every table of the run
    arrived = ac[ac["status"] == "arrived"]
    print(f"adaptive k_t: {adaptive.status} at t={adaptive.end_s:.0f} s, "
          f"{len(arrived)}/{len(ac)} arrived, mean travel {arrived['travel_s'].mean():.1f} s")

    again = hexbridge.load_run(adaptive.dir)  # the same tables, read from the folder
    assert again.decisions.equals(adaptive.decisions)

    fixed = hexbridge.run(DEMO, seed=1, overrides={"kt.mode": "fixed", "kt.value": 3.0},
                          out=out / "fixed3")
    ac = fixed.aircraft
    arrived = ac[ac["status"] == "arrived"]
    print(f"fixed k_t = 3: {fixed.status} at t={fixed.end_s:.0f} s, "
          f"{len(arrived)}/{len(ac)} arrived, mean travel {arrived['travel_s'].mean():.1f} s")
    holds = fixed.holds.groupby("aircraft_id").size()
    print(f"holds: {int(holds.sum())} by {len(holds)} aircraft")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs") / "example"))
