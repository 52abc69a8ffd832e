"""A regime map's folder read back: its plan and one row of measures per run.

Reads ``regimes.json`` (the plan ``hexbridge study`` wrote for a regime file),
``study.json``, ``study.parquet`` and, for each finished run, its ``aircraft.parquet``.
Per run (times in seconds):

* ``travel``: the mean travel time of the aircraft that entered between ``warmup_s``
  and ``duration_s`` and arrived (the calibration's counted aircraft);
* ``throughput_per_h``: the aircraft that arrived between ``warmup_s`` and
  ``duration_s``, per hour of that window;
* ``counted``, ``counted_arrived``: the aircraft that entered in the window, and those
  of them that arrived.

A gridlocked, stalled or max_time run has finished and has its measures; a run that
failed has none (its seed drops out of the cells that need it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ReportError
from ...outputs import (
    FINAL_STATUSES,
    STUDY_INFO,
    STUDY_TABLE,
    read_marker,
    refused_run,
    run_name,
    study_run_dir,
)
from ..looks import NOT_REACHED

REGIMES_PLAN = "regimes.json"  # = hexbridge.study.regimes.REGIMES_PLAN
RUN_COLUMNS = ["run", "row", "volume", "seed", "status", "finished", "failed", "travel",
               "throughput_per_h", "counted", "counted_arrived"]


def is_regimes_dir(d: str | Path) -> bool:
    return (Path(d) / REGIMES_PLAN).is_file()


@dataclass
class RegimesData:
    """A regime folder's plan (``regimes.json``), study info and runs
    (:data:`RUN_COLUMNS`, one row per run); ``seeds``: the study's seeds in order."""

    dir: Path
    plan: dict[str, Any]
    info: dict[str, Any]
    runs: pd.DataFrame
    seeds: list[int]
    # finished runs whose files no longer match their run.json, one line each
    # ("fixed3+n05-s1: aircraft.parquet: missing"; hexbridge.outputs.refused_run)
    damaged: list[str] = field(default_factory=list)

    @property
    def looks(self) -> list[int]:
        return [int(x) for x in self.plan.get("looks", [])]

    @property
    def volumes(self) -> list[int]:
        return [int(v) for v in self.plan["volumes"]]

    @property
    def rows(self) -> list[str]:
        return list(self.plan["rows"])

    def density(self, volume: int) -> float:
        """Aircraft per square mile of the reference disc at ``volume``."""
        return float(self.plan["density"][str(int(volume))])


def _read_json(p: Path) -> dict[str, Any]:
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def run_values(ac: pd.DataFrame, warmup_s: float, duration_s: float) -> dict[str, float]:
    """The measures of one run (module docstring) from its aircraft table."""
    entry = ac["entry_s"].to_numpy(float)
    arrived = (ac["status"] == "arrived").to_numpy()
    counted = (entry >= warmup_s) & (entry <= duration_s)
    tt = ac["travel_s"].to_numpy(float)[counted & arrived]
    tt = tt[np.isfinite(tt)]
    exit_s = ac["exit_s"].to_numpy(float)
    out_n = int((arrived & (exit_s >= warmup_s) & (exit_s <= duration_s)).sum())
    hours = (duration_s - warmup_s) / 3600.0
    return {"travel": float(tt.mean()) if len(tt) else math.nan,
            "throughput_per_h": out_n / hours if hours > 0 else math.nan,
            "counted": float(counted.sum()), "counted_arrived": float(len(tt))}


def _runs(d: Path, plan: dict[str, Any], table: pd.DataFrame, read: bool,
          damaged: list[str]) -> pd.DataFrame:
    """One row per run; a finished run whose files no longer match its ``run.json`` is
    refused as the study report refuses it: status ``damaged``, counted as failed, its
    line appended to ``damaged``."""
    cell = {r["run"]: r for r in plan["runs"]}
    warm, dur = float(plan["warmup_s"]), float(plan["duration_s"])
    rows = []
    for r in table[table["config"].isin(list(cell))].to_dict("records"):
        cfg, seed, status = str(r["config"]), int(r["seed"]), str(r["status"])
        finished = status in FINAL_STATUSES
        vals = {"travel": math.nan, "throughput_per_h": math.nan, "counted": math.nan,
                "counted_arrived": math.nan}
        rd = study_run_dir(d, cfg, seed)
        line = refused_run(rd, read_marker(rd), run_name(cfg, seed)) \
            if finished and read else None
        if line:
            finished, status = False, "damaged"
            damaged.append(line)
        if finished and read:
            try:
                ac = pd.read_parquet(rd / "aircraft.parquet",
                                     columns=["status", "entry_s", "exit_s", "travel_s"])
                vals = run_values(ac, warm, dur)
            except (OSError, ValueError, KeyError):  # its tables are gone: it failed
                finished, status = False, "error"
        rows.append({"run": cfg, "row": cell[cfg]["row"], "volume": int(cell[cfg]["volume"]),
                     "seed": seed, "status": status, "finished": finished,
                     "failed": not finished and status not in NOT_REACHED, **vals})
    return pd.DataFrame(rows, columns=RUN_COLUMNS)


def load_regimes(regimes_dir: str | Path, seeds: int | None = None, read: bool = True
                 ) -> RegimesData:
    """Read a regime folder: the runs of its first ``seeds`` seeds (default all), their
    measures unless ``read`` is False (the statuses alone)."""
    d = Path(regimes_dir)
    if not is_regimes_dir(d):
        raise ReportError(f"{d}: not a regime folder (no {REGIMES_PLAN}); run hexbridge "
                          f"study on a regime file (kind = \"regimes\")")
    plan = _read_json(d / REGIMES_PLAN)
    for k in ("runs", "rows", "volumes", "density", "warmup_s", "duration_s"):
        if k not in plan:
            raise ReportError(f"{d / REGIMES_PLAN}: not a regime plan (no {k})")
    try:
        table = pd.read_parquet(d / STUDY_TABLE)
    except (OSError, ValueError) as exc:
        raise ReportError(f"{d}: cannot read {STUDY_TABLE} ({exc})") from None
    info = _read_json(d / STUDY_INFO)
    all_seeds = [int(s) for s in info.get("seeds", [])] or sorted(
        {int(s) for s in table["seed"]})
    if seeds is not None:
        table = table[table["seed"].isin(all_seeds[:seeds])]
    damaged: list[str] = []
    runs = _runs(d, plan, table, read, damaged)
    return RegimesData(d, plan, info, runs, all_seeds, damaged)
