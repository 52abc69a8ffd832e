"""Every report checks the runs it reads as the study report does
(:func:`hexbridge.outputs.refused_run`): a finished run whose table was truncated or
deleted is left out, named in one line ``refused DIR: run <run>: <file>: ...`` by the
command and in a note on the page. One small folder of each kind (claims, audit,
capacity, calibration, regimes) on the 7-cell airspace, real SUMO."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from hexbridge.study import load_study, run_study, study_from_dict

pytestmark = pytest.mark.sumo

BASE = """
[base]
grid = { rings = 1 }
traffic = { kind = "batches", batch_sizes = [4, 4], batch_times_s = [0.0, 200.0] }
end = { max_time_s = 2000.0, gridlock_s = 600.0 }
"""

KT = """
name = "kt"
seeds = 2
reference = "adaptive"
""" + BASE + """
[configs.adaptive]
"kt.mode" = "adaptive"

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""

CLAIMS = """
name = "tiny-claims"
kind = "claims"
studies = ["kt.toml"]
looks = [2]

[forms.published]

[[claims]]
id = "adaptive-faster"
measure = "travel"
expected = "< 0"
comparisons = [["adaptive", "fixed3"]]
"""

AUDIT = """
name = "tiny-audit"
kind = "audit"
seeds = 2
comparisons = ["kt.toml"]

[variants.baseline]
"""


def _capacity() -> dict:
    return {"name": "cap", "kind": "capacity", "seeds": 2, **tomllib.loads(BASE),
            "configs": {"adaptive": {"kt.mode": "adaptive"}},
            "capacity": {"limit": "max_in_airspace", "values": [3], "demands": {"d": {}}}}


def _calibration() -> dict:
    return {"kind": "calibration", "name": "cal", "seeds": 2, "base": {"grid": {"rings": 1}},
            "base_overrides": {"traffic.duration_s": 400.0, "traffic.warmup_s": 100.0,
                               "end.max_time_s": 1500.0, "end.gridlock_s": 600.0},
            "calibration": {"volumes": [2], "kt_values": [0]}}


def _regimes() -> dict:
    return {"kind": "regimes", "name": "map", "base": {"grid": {"rings": 1}},
            "volumes": [2], "looks": [2], "duration_s": 400.0, "warmup_s": 100.0,
            "base_overrides": {"end.max_time_s": 1500.0, "end.gridlock_s": 600.0},
            "rows": {"fixed3": {"mode": "fixed", "value": 3.0}}}


@pytest.fixture(scope="module")
def folders(tmp_path_factory, hexbridge_cache):
    d = tmp_path_factory.mktemp("refuses")
    (d / "kt.toml").write_text(KT)
    (d / "claims.toml").write_text(CLAIMS)
    (d / "audit.toml").write_text(AUDIT)
    out = {}
    for kind, st in (("claims", load_study(d / "claims.toml")),
                     ("audit", load_study(d / "audit.toml")),
                     ("capacity", study_from_dict(_capacity())),
                     ("calibration", study_from_dict(_calibration())),
                     ("regimes", study_from_dict(_regimes()))):
        out[kind] = d / kind
        run_study(st, out[kind], workers=1)
    return out


def _damage(folder: Path) -> tuple[str, str]:
    """Truncate the first run's aircraft table and delete the second's: the two lines
    a report must print (as tests/test_reliability.py's study report does)."""
    runs = sorted((folder / "runs").iterdir())
    pq = runs[0] / "aircraft.parquet"
    size = pq.stat().st_size
    with open(pq, "r+b") as fh:
        fh.truncate(size // 2)
    (runs[1] / "aircraft.parquet").unlink()
    return (f"refused {folder}: run {runs[0].name}: aircraft.parquet: {size // 2:,} bytes, "
            f"run.json recorded {size:,} (truncated?)",
            f"refused {folder}: run {runs[1].name}: aircraft.parquet: missing")


@pytest.mark.parametrize("kind", ["claims", "audit", "capacity", "calibration", "regimes"])
def test_a_report_refuses_damaged_runs_naming_them(folders, kind, capsys):
    from hexbridge.cli import main

    folder = folders[kind]
    lines = _damage(folder)
    argv = (["calibrate", str(folder), "--fit-only"] if kind == "calibration" else
            ["report", str(folder)])
    main(argv)  # a claims report may find no complete look any more: its error is its own
    out = capsys.readouterr()
    for line in lines:
        assert line in out.out, (out.out, out.err)
    page = folder / ("calibration" if kind == "calibration" else "report") / "report.html"
    text = page.read_text()
    assert "<b>Refused:</b> 2 finished runs" in text
    for line in lines:
        assert line.split(": run ", 1)[1].split(":")[0] in text
