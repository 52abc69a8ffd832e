"""A claims folder read back: its plan and one row of measures per run (docs/claims.md).

Reads ``claims.json`` (the plan :mod:`hexbridge.study.claims` wrote), ``study.json``,
``study.parquet`` and, for each finished run, what the measures need: the study table's
measure columns when its row has them for the plan's release period, else the run's
``aircraft`` and ``timeseries`` tables
(:func:`hexbridge.results.measures.run_measures`). The arrived aircraft's travel times of
every finished run are kept for the publication's pooled test. Nothing is computed here
but the measures; times in seconds, entropy in bits.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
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
from ...results.measures import entropy_decreases, run_measures
from ..looks import NOT_REACHED

CLAIMS_PLAN = "claims.json"  # = hexbridge.study.claims.CLAIMS_PLAN
MEASURE_COLUMNS = ("travel", "congestion", "entropy", "entropy_final", "entropy_drops",
                   "entropy_max_drop", "entropy_weighted_drops")
# a study table written before this column has the others: its measures stand, and
# this one is read from the run's timeseries ("not recorded" if it has no such column)
OPTIONAL_COLUMNS = ("entropy_weighted_drops",)
RUN_COLUMNS = ["form", "config", "seed", "status", "finished", "failed", *MEASURE_COLUMNS]


def is_claims_dir(d: str | Path) -> bool:
    return (Path(d) / CLAIMS_PLAN).is_file()


@dataclass
class ClaimsData:
    """A claims (or audit) folder's plan and runs. ``runs``: one row per run
    (:data:`RUN_COLUMNS`); ``travel``: (run configuration, seed) -> the arrived
    aircraft's travel times (s); ``seeds``: the study's seeds in order; ``forms``: the
    columns of the verdict table (a claims file's forms, an audit's variants)."""

    dir: Path
    plan: dict[str, Any]
    info: dict[str, Any]
    runs: pd.DataFrame
    travel: dict[tuple[str, int], np.ndarray]
    seeds: list[int]
    forms: list[str]
    # finished runs refused (files no longer match their run.json), one line each:
    # "fixed0-s1: aircraft.parquet: missing" (hexbridge.outputs.refused_run)
    damaged: list[str] = field(default_factory=list)

    @property
    def looks(self) -> list[int]:
        return [int(x) for x in self.plan.get("looks", [])]

    def run_config(self, form: str, config: str) -> str:
        """The run configuration serving ``config`` (``study:config``) in ``form``."""
        return self.plan["runs"][form][config]


def _read_json(p: Path) -> dict[str, Any]:
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def _from_files(run_dir: Path, period_end_s: float
                ) -> tuple[dict[str, float], np.ndarray] | None:
    """The measures of one finished run from its tables, and its arrived travel times."""
    try:
        ac = pd.read_parquet(run_dir / "aircraft.parquet", columns=["status", "travel_s"])
        ts = pd.read_parquet(run_dir / "timeseries.parquet")
        ts = ts[[c for c in ("t_s", "in_airspace", "entropy", "entropy_weighted") if c in ts]]
    except (OSError, ValueError):
        return None
    vals = run_measures(ac, ts, period_end_s)
    drops, big = entropy_decreases(ts)
    w_drops, _w = entropy_decreases(ts, column="entropy_weighted")
    vals.update({"entropy_drops": float(drops), "entropy_max_drop": big,
                 "entropy_weighted_drops": float(w_drops)})
    return vals, _arrived(ac)


def _arrived(ac: pd.DataFrame) -> np.ndarray:
    tt = ac.loc[ac["status"] == "arrived", "travel_s"].to_numpy(float)
    return tt[np.isfinite(tt)]


def _travel_times(run_dir: Path) -> np.ndarray | None:
    try:
        return _arrived(pd.read_parquet(run_dir / "aircraft.parquet",
                                        columns=["status", "travel_s"]))
    except (OSError, ValueError):
        return None


def _weighted_drops(run_dir: Path) -> float:
    """The count-weighted entropy's decreasing samples of one run, from its timeseries
    (nan when it has none)."""
    try:
        ts = pd.read_parquet(run_dir / "timeseries.parquet", columns=["t_s", "entropy_weighted"])
    except (OSError, ValueError, KeyError):
        return math.nan
    return float(entropy_decreases(ts, column="entropy_weighted")[0])


def _number(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):  # missing (None, pandas' NA)
        return math.nan


def _same_period(row: Mapping[str, Any], period_end_s: float) -> bool:
    """Whether a study-table row's measures were made over this release period (a row
    the study could not measure has NaN ``period_end_s``: its run's tables are read)."""
    try:
        return float(row.get("period_end_s", period_end_s)) == float(period_end_s)
    except (TypeError, ValueError):
        return False


def load_runs(d: Path, table: pd.DataFrame, form_of: Mapping[str, str],
              period_end_s: float, read: bool = True, damaged: list[str] | None = None
              ) -> tuple[pd.DataFrame, dict[tuple[str, int], np.ndarray]]:
    """One row per run of ``table`` (a study table) whose configuration is in
    ``form_of``: its status, whether it finished or failed, and its measures (NaN when it
    did not finish, or when ``read`` is False: the statuses alone, no file is read); and
    the arrived travel times of the finished runs. A finished run whose files no longer
    match its ``run.json`` is refused as the study report refuses it
    (:func:`hexbridge.outputs.refused_run`): status ``damaged``, counted as failed, its
    line appended to ``damaged``."""
    has = all(c in table.columns for c in MEASURE_COLUMNS if c not in OPTIONAL_COLUMNS)
    rows, travel = [], {}
    for r in table[table["config"].isin(list(form_of))].to_dict("records"):
        cfg, seed, status = str(r["config"]), int(r["seed"]), str(r["status"])
        finished = status in FINAL_STATUSES
        vals = {c: math.nan for c in MEASURE_COLUMNS}
        rd = study_run_dir(d, cfg, seed)
        line = refused_run(rd, read_marker(rd), run_name(cfg, seed)) \
            if finished and read else None
        if line:
            finished, status = False, "damaged"
            if damaged is not None:
                damaged.append(line)
        if finished and read:
            if has and _same_period(r, period_end_s):
                vals = {c: _number(r.get(c)) for c in MEASURE_COLUMNS}
                if not math.isfinite(vals["entropy_weighted_drops"]):
                    vals["entropy_weighted_drops"] = _weighted_drops(rd)
                tt = _travel_times(rd)
            else:
                got = _from_files(rd, period_end_s)
                vals, tt = got if got is not None else (vals, None)
            if tt is None:  # the run's tables cannot be read: it counts as failed
                finished, status = False, "error"
            else:
                travel[(cfg, seed)] = tt
        rows.append({"form": form_of[cfg], "config": cfg, "seed": seed, "status": status,
                     "finished": finished, "failed": not finished and status not in
                     NOT_REACHED, **vals})
    return pd.DataFrame(rows, columns=RUN_COLUMNS), travel


def load_claims(claims_dir: str | Path, seeds: int | None = None, read: bool = True
                ) -> ClaimsData:
    """Read a claims folder (written by ``hexbridge study`` on a claims file): the runs of
    its first ``seeds`` seeds (default all), their measures unless ``read`` is False."""
    d = Path(claims_dir)
    if not is_claims_dir(d):
        raise ReportError(f"{d}: not a claims folder (no {CLAIMS_PLAN}); run hexbridge "
                          f"study on a claims file")
    plan = _read_json(d / CLAIMS_PLAN)
    if "claims" not in plan or "runs" not in plan:
        raise ReportError(f"{d / CLAIMS_PLAN}: not a claims plan (no claims or runs)")
    try:
        table = pd.read_parquet(d / STUDY_TABLE)
    except (OSError, ValueError) as exc:
        raise ReportError(f"{d}: cannot read {STUDY_TABLE} ({exc})") from None
    info = _read_json(d / STUDY_INFO)
    forms = list(plan.get("forms") or plan["runs"])
    return from_plan(d, plan, info, table, forms, seeds, read)


def from_plan(d: Path, plan: dict[str, Any], info: dict[str, Any], table: pd.DataFrame,
              forms: list[str], n_seeds: int | None = None, read: bool = True) -> ClaimsData:
    """The ClaimsData of a folder whose plan maps each of ``forms`` to its run
    configurations (``plan["runs"]``) and holds ``claims`` (a claims folder, or an audit
    that names a claims file); ``n_seeds``, ``read``: as :func:`load_claims`."""
    form_of = {rc: f for f in forms for rc in plan["runs"][f].values()}
    seeds = [int(s) for s in info.get("seeds", [])] or sorted({int(s) for s in table["seed"]})
    if n_seeds is not None:
        table = table[table["seed"].isin(seeds[:n_seeds])]
    damaged: list[str] = []
    runs, travel = load_runs(d, table, form_of, float(plan.get("period_end_s", 12_000.0)),
                             read, damaged)
    return ClaimsData(d, plan, info, runs, travel, seeds, forms, damaged)
