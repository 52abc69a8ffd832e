"""A run folder read for its report (:func:`_load`: the tables,
``run.json``, the grid and ``config.resolved.toml``), and the tidy tables the report's
figures draw (:func:`kt_spread`, :func:`holds_per_cell`)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ReportError
from ...model.geometry import HexGrid
from ...outputs import RESOLVED_CONFIG, RUN_MARKER, load_tables, read_marker
from ..pattern import _run_grid

SCREENSHOTS_DIR = "screenshots"
KT_SIDE = "left"  # a sample at T comes before the settings made at T


def is_run_dir(path: str | Path) -> bool:
    """A run folder (``run.json`` and ``config.resolved.toml``, as
    :mod:`hexbridge.outputs` lays it out), not a study folder."""
    d = Path(path)
    return (d / RUN_MARKER).is_file() and (d / RESOLVED_CONFIG).is_file()


@dataclass
class _Run:
    dir: Path
    marker: dict[str, Any]
    tables: dict[str, pd.DataFrame]
    grid: HexGrid
    closed: tuple[tuple[int, int], ...]
    speed_mph: float
    step_s: float
    config: dict[str, Any] = field(default_factory=dict)  # config.resolved.toml

    @property
    def end_s(self) -> float:
        ts = self.tables["timeseries"]
        default = float(ts["t_s"].max()) if len(ts) else 0.0
        return float(self.marker.get("end_s", default))

    @property
    def label(self) -> str:
        m = self.marker
        return f"{m.get('scenario', self.dir.name)} seed {m.get('seed', '?')}"


def _load(run_dir: Path) -> _Run:
    if not run_dir.is_dir():
        raise ReportError(f"{run_dir}: no such run folder")
    marker = read_marker(run_dir)
    if marker is None or not (run_dir / RESOLVED_CONFIG).is_file():
        raise ReportError(f"{run_dir}: not a run folder (no {RUN_MARKER} or {RESOLVED_CONFIG})")
    if not marker.get("tables_written") and not (run_dir / "aircraft.parquet").is_file():
        raise ReportError(f"{run_dir}: the run wrote no tables (status "
                          f"{marker.get('status', 'unknown')}); run it again")
    try:
        tables = load_tables(run_dir)
    except (FileNotFoundError, OSError, ValueError) as exc:
        raise ReportError(f"{run_dir}: {exc}") from None
    grid, closed = _run_grid(run_dir)
    from ...model.config import load_toml

    cfg = load_toml(run_dir / RESOLVED_CONFIG)
    flight = cfg.get("flight", {})
    return _Run(run_dir, marker, tables, grid, tuple(closed),
                float(flight.get("speed_mph", 250.0)), float(flight.get("step_s", 1.0)), cfg)


# -- tidy tables ------------------------------------------------------------------

def kt_spread(run: _Run, times: np.ndarray) -> pd.DataFrame:
    """At each of ``times``: mean, 10/50/90 percentiles, min and max of the k_t of the
    aircraft in the airspace (each aircraft's last k_t setting before the time: a sample
    at T is the state at the start of step T, before that step's settings; from entry to
    exit or to the run end), and their number."""
    kt, ac = run.tables["kt"], run.tables["aircraft"]
    cols = ["t_s", "n", "mean", "p10", "p50", "p90", "min", "max"]
    if not len(kt):
        return pd.DataFrame({"t_s": times, **{c: np.nan for c in cols[1:]}})[cols]
    # in the airspace until its exit (gone from the sample at the exit), or to the end
    exit_s = ac.set_index("aircraft_id")["exit_s"].astype(float).fillna(math.inf)
    mat = np.full((len(times), kt["aircraft_id"].nunique()), np.nan)
    for k, (aid, g) in enumerate(kt.sort_values(["aircraft_id", "t_s"]).groupby("aircraft_id")):
        ts, vals = g["t_s"].to_numpy(float), g["k_t"].to_numpy(float)
        idx = np.searchsorted(ts, times, side=KT_SIDE) - 1
        alive = (idx >= 0) & (times < float(exit_s.get(aid, math.inf)))
        mat[alive, k] = vals[idx[alive]]
    with warnings.catch_warnings():  # all-NaN rows (an empty airspace) give NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        out = pd.DataFrame({
            "t_s": times, "n": np.isfinite(mat).sum(axis=1),
            "mean": np.nanmean(mat, axis=1),
            "p10": np.nanpercentile(mat, 10, axis=1),
            "p50": np.nanpercentile(mat, 50, axis=1),
            "p90": np.nanpercentile(mat, 90, axis=1),
            "min": np.nanmin(mat, axis=1), "max": np.nanmax(mat, axis=1),
        })
    return out[cols]


def holds_per_cell(run: _Run) -> pd.DataFrame:
    """Per cell index: ended holds (rows of holds.parquet) and their total time."""
    h = run.tables["holds"]
    out = pd.DataFrame({"cell": np.arange(run.grid.n_cells), "holds": 0, "hold_s": 0.0})
    if len(h):
        cells = [run.grid.index[(int(q), int(r))] for q, r in zip(h["q"], h["r"], strict=True)]
        g = pd.DataFrame({"cell": cells, "d": (h["end_s"] - h["start_s"]).to_numpy(float)}
                         ).groupby("cell")["d"].agg(["size", "sum"])
        out.loc[g.index, "holds"] = g["size"].to_numpy()
        out.loc[g.index, "hold_s"] = g["sum"].to_numpy()
    return out
