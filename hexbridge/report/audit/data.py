"""An audit folder read back (:mod:`hexbridge.study.audit` wrote it): its plan and one
row per run, with the per-aircraft values the pooled effects need.

Reads ``audit.json`` (the plan), ``study.parquet`` (each run's final entropy is its
``entropy_final``, written by the study when the run finished) and each finished run's
``aircraft`` table (its ``timeseries`` too when the study table predates the measures).
Times in seconds, entropy in bits.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from ...errors import ReportError
from ...outputs import (
    FINAL_STATUSES,
    STUDY_INFO,
    STUDY_TABLE,
    is_finished,
    read_marker,
    study_run_dir,
)

AUDIT_PLAN = "audit.json"  # = hexbridge.study.audit.AUDIT_PLAN (no import of the runner)
# what the audit reads of a finished run's aircraft table (per aircraft, for the pooled
# effects); the final entropy comes from study.parquet
AIRCRAFT_COLUMNS = ("status", "entry_s", "travel_s", "time_in_airspace_s")


def is_audit_dir(d: str | Path) -> bool:
    return (Path(d) / AUDIT_PLAN).is_file()


@dataclass
class AuditData:
    dir: Path
    plan: dict[str, Any]
    info: dict[str, Any]
    runs: pd.DataFrame  # one row per run: config, seed, status, ok, variant, values
    travel: dict[tuple[str, int], np.ndarray]  # arrived aircraft's travel times
    airspace: dict[tuple[str, int], np.ndarray]  # entered aircraft's time in the airspace

    @property
    def variants(self) -> list[str]:
        return [v["name"] for v in self.plan["variants"]]

    def run_config(self, variant: str, study: str, config: str) -> str:
        return self.plan["runs"][variant][f"{study}:{config}"]


def load_audit(audit_dir: str | Path) -> AuditData:
    d = Path(audit_dir)
    if not is_audit_dir(d):
        raise ReportError(f"{d}: not an audit folder (no {AUDIT_PLAN}); run hexbridge study "
                          f"on an audit file")
    try:
        plan = json.loads((d / AUDIT_PLAN).read_text())
        runs = pd.read_parquet(d / STUDY_TABLE)
    except (OSError, ValueError) as exc:
        raise ReportError(f"{d}: cannot read the audit tables ({exc})") from None
    try:
        info = json.loads((d / STUDY_INFO).read_text())
    except (OSError, ValueError):
        info = {}
    variant_of = {rc: v for v, m in plan["runs"].items() for rc in m.values()}
    runs = runs[runs["config"].isin(variant_of)].copy()
    travel: dict[tuple[str, int], np.ndarray] = {}
    airspace: dict[tuple[str, int], np.ndarray] = {}
    rows = []
    for r in runs.itertuples(index=False):
        rd = study_run_dir(d, r.config, r.seed)
        m = read_marker(rd) or {}
        ok = is_finished(m) and r.status in FINAL_STATUSES
        vals = {"n_aircraft": 0, "n_arrived": 0, "travel_s": math.nan,
                "airspace_s": math.nan, "entropy": math.nan}
        got = _read_run(rd, r, float(m.get("end_s", r.end_s))) if ok else None
        if got is None:
            ok = False
        else:
            vals, key = got[0], (str(r.config), int(r.seed))
            travel[key], airspace[key] = got[1], got[2]
        rows.append({"variant": variant_of[r.config], "config": str(r.config),
                     "seed": int(r.seed), "status": str(r.status), "ok": ok, **vals,
                     "wall_s": float(r.wall_s), "error": str(r.error)})
    table = pd.DataFrame(rows, columns=["variant", "config", "seed", "status", "ok",
                                        "n_aircraft", "n_arrived", "travel_s", "airspace_s",
                                        "entropy", "wall_s", "error"])
    return AuditData(d, plan, info, table, travel, airspace)


def _read_run(rd: Path, r: Any, end_s: float
              ) -> tuple[dict[str, float], np.ndarray, np.ndarray] | None:
    """One finished run's values, its arrived aircraft's travel times and its entered
    aircraft's times in the airspace (per aircraft, from its aircraft table); the final
    entropy from its study-table row ``r`` (``entropy_final``, which the study wrote when
    the run finished), else from its timeseries. None if a table cannot be read."""
    p = rd / "aircraft.parquet"
    try:
        have = pq.read_schema(p).names
        ac = pd.read_parquet(p, columns=[c for c in have if c in AIRCRAFT_COLUMNS])
        entropy = _row_entropy(r)
        if entropy is None:
            ts = pd.read_parquet(rd / "timeseries.parquet", columns=["t_s", "entropy"])
            ts = ts.sort_values("t_s", kind="stable")
            entropy = float(ts["entropy"].iloc[-1]) if len(ts) else math.nan
    except (OSError, ValueError):
        return None
    arr = ac.loc[ac["status"] == "arrived", "travel_s"].to_numpy(float)
    entered = ac[np.isfinite(ac["entry_s"].astype(float))]
    if "time_in_airspace_s" in entered:
        tia = entered["time_in_airspace_s"].to_numpy(float)
    else:
        tia = np.where(entered["status"] == "arrived", entered["travel_s"],
                       end_s - entered["entry_s"]).astype(float)
    vals = {"n_aircraft": len(ac), "n_arrived": len(arr),
            "travel_s": float(arr.mean()) if len(arr) else math.nan,
            "airspace_s": float(tia.mean()) if len(tia) else math.nan, "entropy": entropy}
    return vals, arr, tia


def _row_entropy(r: Any) -> float | None:
    """A study-table row's ``entropy_final``; None if the row has no measures (a table
    written before they existed, or a run the study could not measure)."""
    try:
        if not math.isfinite(float(getattr(r, "period_end_s", math.nan))):
            return None
        return float(r.entropy_final)
    except (AttributeError, TypeError, ValueError):
        return None
