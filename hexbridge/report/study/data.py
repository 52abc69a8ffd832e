"""Reading a study folder: its study table, each finished run's aircraft and
timeseries tables (:class:`StudyData`), and the per-seed values the tables and tests
are made of. Runs that failed, are still running or whose files were changed are
counted and left out.

The per-run measures the report tabulates (:data:`RUN_MEASURES`) are read from the run's
row of ``study.parquet``, where the study wrote them when the run finished; a row
without them (a table written before they existed, a run whose measures could not be
made) gets them from the run's tables, by the same function the study uses
(:func:`hexbridge.results.row_measures.table_measures`), so both give the same numbers.
The runs' own tables are then read for what is per aircraft (pooled travel times,
delays, classes) and per time (the figures and the MFD)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from ...errors import ReportError
from ...model.config import ConfigError
from ...outputs import (
    FINAL_STATUSES,
    STUDY_TABLE,
    damaged_files,
    is_finished,
    read_marker,
    study_run_dir,
)
from ...results.row_measures import table_measures
from ...results.spec import Study, read_study_dir

# the per-run measures of study.parquet the report tabulates: the per-seed mean travel
# time (per_seed_means) and the last entropy samples (the summary's *_final columns)
RUN_MEASURES = ("travel_seed_mean_s", "entropy_final", "entropy_weighted_final",
                "entropy_windowed_final")
# what the study report reads of a finished run's aircraft table: summary, tests, classes
REPORT_AIRCRAFT_COLUMNS = ("status", "entry_s", "travel_s", "entry_delay_s",
                           "time_in_airspace_s", "class", "behaviour", "holds", "hold_s")


@dataclass
class StudyData:
    """The tables of one study folder (finished runs only in ``aircraft``/``timeseries``)."""

    label: str
    dir: Path
    study: Study
    runs: pd.DataFrame  # study.parquet, plus ok (bool) and note
    aircraft: pd.DataFrame  # every aircraft of the ok runs, with config and seed
    timeseries: dict[tuple[str, int], pd.DataFrame] = field(default_factory=dict)
    # (config, seed) of each ok run -> its RUN_MEASURES (study.parquet's, or its tables')
    measures: dict[tuple[str, int], dict[str, float]] = field(default_factory=dict)
    # the study still running (its folder locked by a writer): True, False, None = unknown
    study_running: bool | None = False
    running: int = 0  # runs being run now (their folders locked)
    pending: int = 0  # runs not finished yet of a study still running (running included)
    damaged: list[str] = field(default_factory=list)  # "run: file: what is wrong"

    @property
    def configs(self) -> list[str]:
        return self.study.config_names

    def ok_runs(self, config: str | None = None) -> pd.DataFrame:
        r = self.runs[self.runs["ok"]]
        return r if config is None else r[r["config"] == config]


def load_study_data(study_dir: str | Path, label: str | None = None, *,
                    aircraft_columns: Sequence[str] | None = None) -> StudyData:
    """Read a study folder written by :func:`hexbridge.study.run_study`. ``aircraft``
    holds the columns ``aircraft_columns`` of the runs' aircraft tables (those a table
    has; default every column)."""
    d = Path(study_dir)
    if not d.is_dir():
        raise ReportError(f"{d}: no such study folder")
    if not (d / STUDY_TABLE).is_file():
        raise ReportError(f"{d}: not a study folder (no {STUDY_TABLE}) nor a run folder (no "
                          f"run.json); run hexbridge study or hexbridge run")
    try:
        st = read_study_dir(d)
    except ConfigError as exc:
        raise ReportError(str(exc)) from None
    try:
        runs = pd.read_parquet(d / STUDY_TABLE)
    except (OSError, ValueError) as exc:
        raise ReportError(f"{d / STUDY_TABLE}: cannot read ({exc})") from None
    from ...outputs import is_locked

    runs = runs.copy()
    oks, notes, ac_parts = [], [], []
    ts: dict[tuple[str, int], pd.DataFrame] = {}
    measures: dict[tuple[str, int], dict[str, float]] = {}
    # a study still running: its table lists the runs not collected yet as "pending";
    # nothing here takes a lock (a reader never makes a writer fail)
    study_running = is_locked(d)
    n_running = n_pending = 0
    damaged: list[str] = []
    for row in runs.to_dict("records"):
        rd = study_run_dir(d, row["config"], row["seed"])
        m = read_marker(rd) or {}
        ok = is_finished(m) and row["status"] in FINAL_STATUSES
        note = ""
        if row["status"] == "pending":
            n_pending += 1
            n_running += bool(is_locked(rd))
            note = "still running" if study_running else "not finished"
        if ok:
            bad = damaged_files(rd, m)
            if bad:  # refused: its files are not what the run wrote
                ok, note = False, "damaged: " + "; ".join(bad)
                damaged.append(f"{row['config']}-s{row['seed']}: " + "; ".join(bad))
        if ok:
            try:
                ac, tsr, meas = _read_run(rd, row, float(m.get("end_s", row["end_s"])),
                                          aircraft_columns)
            except (OSError, ValueError) as exc:
                ok, note = False, f"tables unreadable: {exc}"
            else:
                key = (str(row["config"]), int(row["seed"]))
                ac_parts.append(ac)
                ts[key], measures[key] = tsr, meas
        oks.append(ok)
        notes.append(note)
    runs["ok"] = oks
    runs["note"] = notes
    aircraft = (pd.concat(ac_parts, ignore_index=True) if ac_parts else
                pd.DataFrame(columns=["config", "seed", "status", "entry_s", "travel_s",
                                      "entry_delay_s", "time_in_airspace_s"]))
    return StudyData(label or st.name, d, st, runs, aircraft, ts, measures,
                     study_running=study_running, running=n_running,
                     pending=n_pending if study_running is not False else 0, damaged=damaged)


def _read_run(rd: Path, row: Mapping[str, Any], end_s: float,
              aircraft_columns: Sequence[str] | None
              ) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, float]]:
    """One finished run's aircraft (with config, seed and ``time_in_airspace_s``; the
    columns ``aircraft_columns`` of those its table has), its timeseries (one sample per
    time, in time order) and its :data:`RUN_MEASURES`. Raises OSError or ValueError if a
    table cannot be read."""
    cols = None
    if aircraft_columns is not None:
        have = pq.read_schema(rd / "aircraft.parquet").names
        cols = [c for c in have if c in aircraft_columns]
    ac = pd.read_parquet(rd / "aircraft.parquet", columns=cols)
    tsr = pd.read_parquet(rd / "timeseries.parquet")
    meas = _row_measures(row)
    if meas is None:  # the study table does not have them: the run's tables do
        meas = {c: float(v) for c, v in table_measures(ac, tsr).items() if c in RUN_MEASURES}
    ac = ac.copy()
    if "time_in_airspace_s" not in ac:
        ac["time_in_airspace_s"] = np.where(
            ac["status"] == "arrived", ac["travel_s"], end_s - ac["entry_s"])
    ac.insert(0, "seed", int(row["seed"]))
    ac.insert(0, "config", str(row["config"]))
    tsr = tsr.drop_duplicates("t_s", keep="last").sort_values("t_s").reset_index(drop=True)
    return ac, tsr, meas


def _row_measures(row: Mapping[str, Any]) -> dict[str, float] | None:
    """The :data:`RUN_MEASURES` of a study-table row, None if it has none (columns
    missing, or no ``period_end_s``: the study could not make them)."""
    if not all(c in row for c in RUN_MEASURES):
        return None
    try:
        if not math.isfinite(float(row.get("period_end_s"))):
            return None
        return {c: float(row[c]) for c in RUN_MEASURES}
    except (TypeError, ValueError):
        return None


def code_versions(data: StudyData) -> list[str]:
    """The distinct source fingerprints recorded for the study's runs (empty: unknown)."""
    if "code" not in data.runs:
        return []
    return sorted({str(c) for c in data.runs["code"] if isinstance(c, str) and c})


def per_seed_means(data: StudyData, config: str, column: str = "travel_s") -> dict[int, float]:
    """Per-seed mean of ``column`` over the arrived aircraft of one configuration, in
    seed order (NaN for a finished run in which nobody arrived). For ``travel_s``, the
    runs' ``travel_seed_mean_s`` (:data:`RUN_MEASURES`); else from the aircraft."""
    if column == "travel_s":
        seeds = sorted(int(s) for s in data.ok_runs(config)["seed"])
        return {s: data.measures[(config, s)]["travel_seed_mean_s"] for s in seeds
                if (config, s) in data.measures}
    ac = data.aircraft
    a = ac[(ac["config"] == config) & (ac["status"] == "arrived")]
    out = {int(s): float(g[column].mean()) for s, g in a.groupby("seed")}
    for s in data.ok_runs(config)["seed"]:
        out.setdefault(int(s), math.nan)  # a finished run in which nobody arrived
    return out


def pattern_run(data: StudyData, config: str) -> int | None:
    """The seed whose pattern map is drawn: the lowest seed with a finished run."""
    seeds = sorted(int(s) for s in data.ok_runs(config)["seed"])
    return seeds[0] if seeds else None
