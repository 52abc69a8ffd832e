"""Run a tiny study from Python: the demo scenario with adaptive against fixed k_t,
2 seeds on 2 local Dask workers, then its report.

    python examples/run_study_demo.py [OUT_DIR]

A script that calls ``hexbridge.run_study`` needs the ``if __name__ == "__main__":``
guard below: the study's worker processes import the script again, and without it
they would run it again (hexbridge then stops at once, saying so).
(tests/test_examples.py runs it.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import hexbridge
from hexbridge.study import study_from_dict

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.toml"


def main(out: Path) -> int:
    study = study_from_dict({"name": "demo-study", "base": str(DEMO), "seeds": 2,
                             "reference": "adaptive",
                             "configs": {"adaptive": {},
                                         "fixed3": {"kt.mode": "fixed", "kt.value": 3.0}}})
    res = hexbridge.run_study(study, out / "demo-study", workers=2)
    for row in res.table.itertuples():
        print(f"{row.config} seed {row.seed}: {row.status}")
    print(f"report: {hexbridge.make_report(res.study_dir).html}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs") / "example"))
