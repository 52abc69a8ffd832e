"""Reading a study folder: its study table, each finished run's aircraft and
timeseries tables (:class:`StudyData`), and the per-seed values the tables and tests
are made of. Runs that failed, are still running or whose files were changed are
counted and left out."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ReportError
from ..model.config import ConfigError
from ..outputs import (
    FINAL_STATUSES,
    STUDY_TABLE,
    damaged_files,
    is_finished,
    read_marker,
    study_run_dir,
)
from ..study.spec import Study, read_study_dir


@dataclass
class StudyData:
    """The tables of one study folder (finished runs only in ``aircraft``/``timeseries``)."""

    label: str
    dir: Path
    study: Study
    runs: pd.DataFrame  # study.parquet, plus ok (bool) and note
    aircraft: pd.DataFrame  # every aircraft of the ok runs, with config and seed
    timeseries: dict[tuple[str, int], pd.DataFrame] = field(default_factory=dict)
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


def load_study_data(study_dir: str | Path, label: str | None = None) -> StudyData:
    """Read a study folder written by :func:`hexbridge.study.run_study`."""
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
    from ..outputs import is_locked

    runs = runs.copy()
    oks, notes, ac_parts = [], [], []
    ts: dict[tuple[str, int], pd.DataFrame] = {}
    # a study still running: its table lists the runs not collected yet as "pending";
    # nothing here takes a lock (a reader never makes a writer fail)
    study_running = is_locked(d)
    n_running = n_pending = 0
    damaged: list[str] = []
    for row in runs.itertuples(index=False):
        rd = study_run_dir(d, row.config, row.seed)
        m = read_marker(rd) or {}
        ok = is_finished(m) and row.status in FINAL_STATUSES
        note = ""
        if row.status == "pending":
            n_pending += 1
            n_running += bool(is_locked(rd))
            note = "still running" if study_running else "not finished"
        if ok:
            bad = damaged_files(rd, m)
            if bad:  # refused: its files are not what the run wrote
                ok, note = False, "damaged: " + "; ".join(bad)
                damaged.append(f"{row.config}-s{row.seed}: " + "; ".join(bad))
        if ok:
            try:
                ac = pd.read_parquet(rd / "aircraft.parquet")
                tsr = pd.read_parquet(rd / "timeseries.parquet")
            except (OSError, ValueError) as exc:
                ok, note = False, f"tables unreadable: {exc}"
            else:
                ac = ac.copy()
                end_s = float(m.get("end_s", row.end_s))
                if "time_in_airspace_s" not in ac:
                    ac["time_in_airspace_s"] = np.where(
                        ac["status"] == "arrived", ac["travel_s"], end_s - ac["entry_s"])
                ac.insert(0, "seed", int(row.seed))
                ac.insert(0, "config", str(row.config))
                ac_parts.append(ac)
                ts[(str(row.config), int(row.seed))] = (
                    tsr.drop_duplicates("t_s", keep="last").sort_values("t_s")
                    .reset_index(drop=True))
        oks.append(ok)
        notes.append(note)
    runs["ok"] = oks
    runs["note"] = notes
    aircraft = (pd.concat(ac_parts, ignore_index=True) if ac_parts else
                pd.DataFrame(columns=["config", "seed", "status", "entry_s", "travel_s",
                                      "entry_delay_s", "time_in_airspace_s"]))
    return StudyData(label or st.name, d, st, runs, aircraft, ts,
                     study_running=study_running, running=n_running,
                     pending=n_pending if study_running is not False else 0, damaged=damaged)


def code_versions(data: StudyData) -> list[str]:
    """The distinct source fingerprints recorded for the study's runs (empty: unknown)."""
    if "code" not in data.runs:
        return []
    return sorted({str(c) for c in data.runs["code"] if isinstance(c, str) and c})


def per_seed_means(data: StudyData, config: str, column: str = "travel_s") -> dict[int, float]:
    """Per-seed mean of ``column`` over the arrived aircraft of one configuration."""
    ac = data.aircraft
    a = ac[(ac["config"] == config) & (ac["status"] == "arrived")]
    out = {int(s): float(g[column].mean()) for s, g in a.groupby("seed")}
    for s in data.ok_runs(config)["seed"]:
        out.setdefault(int(s), math.nan)  # a finished run in which nobody arrived
    return out
