"""The macroscopic fundamental diagram (MFD) of a run, a study or a capacity study.

The MFD (Geroliminis and Daganzo) is the network's outflow against the vehicles in it:
it rises to a critical accumulation and falls towards gridlock. Here, from a run's
``timeseries`` (docs/tables.md):

* the **outflow** at sample time ``t`` is the aircraft that arrived in the trailing
  window ``(t - W, t]`` per hour, ``(arrived(t) - arrived(t - W)) * 3600 / W``
  (``W = 600 s`` by default; ``arrived(t - W)`` is the count at the last sample at or
  before ``t - W``); the first window of a run (``t < t_0 + W``) has no value;
* the **accumulation** is the time-average of ``in_airspace`` over the same window
  (``in_airspace`` held from each sample to the next);
* the samples are **binned** by accumulation (bins ``[k w, (k + 1) w)`` of width ``w``
  aircraft); per run and bin: the mean outflow, the mean accumulation and the time the
  run spent in the bin;
* per configuration and bin: the mean over its runs (seeds) of the per-run means, with
  the standard deviation, the minimum and maximum (the seeds' spread, drawn as the band)
  and the 95% t-interval;
* per run, the **critical accumulation** is the accumulation of the bin with the largest
  outflow among the bins the run spent at least ``W`` seconds in, and that outflow is
  its **maximum outflow**; per configuration both are given as a mean over seeds with
  its 95% t-interval.

The constant-volume runs of a capacity study give one point per run instead
(:func:`steady_point`: accumulation and outflow over the steady window); the same
per-configuration tables (:func:`config_curves`, :func:`critical_table`) are made from
them with the volume in place of the bin.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..outputs import atomic_write_text

DEFAULT_WINDOW_S = 600.0
PER_RUN_COLUMNS = ["config", "seed", "bin", "accumulation", "outflow_per_h", "time_s",
                   "samples"]


def default_bin_width(n_cells: int) -> float:
    """About 20 bins over the airspace's cells: 5 aircraft on 91 cells, 1 on 19."""
    return float(max(1, round(n_cells / 20)))


def _clean(ts: pd.DataFrame) -> pd.DataFrame:
    return ts.drop_duplicates("t_s", keep="last").sort_values("t_s").reset_index(drop=True)


def outflow_series(ts: pd.DataFrame, window_s: float = DEFAULT_WINDOW_S) -> pd.DataFrame:
    """Per sample time ``t_s`` at least one window after the first sample: the
    accumulation (mean ``in_airspace`` over the trailing window) and the outflow
    (arrivals per hour in it)."""
    if not window_s > 0:
        raise ValueError(f"window_s must be > 0, got {window_s!r}")
    cols = ["t_s", "accumulation", "outflow_per_h"]
    if not {"t_s", "in_airspace", "arrived"} <= set(ts.columns):  # a series without counts
        return pd.DataFrame(columns=cols)
    ts = _clean(ts)
    if len(ts) < 2:
        return pd.DataFrame(columns=cols)
    t = ts["t_s"].to_numpy(float)
    n = ts["in_airspace"].to_numpy(float)
    a = ts["arrived"].to_numpy(float)
    integral = np.concatenate([[0.0], np.cumsum(n[:-1] * np.diff(t))])
    keep = t >= t[0] + window_s - 1e-9
    tk = t[keep]
    lo = tk - window_s
    i_lo = np.interp(lo, t, integral)  # exact: in_airspace is constant between samples
    a_lo = a[np.searchsorted(t, lo + 1e-9, side="right") - 1]
    return pd.DataFrame({"t_s": tk, "accumulation": (integral[keep] - i_lo) / window_s,
                         "outflow_per_h": (a[keep] - a_lo) * 3600.0 / window_s})


def binned_run(ts: pd.DataFrame, window_s: float = DEFAULT_WINDOW_S,
               bin_width: float = 5.0) -> pd.DataFrame:
    """One run's MFD binned by accumulation: per bin (its lower edge), the mean
    accumulation and outflow of its samples, their number and the time they cover."""
    if not bin_width > 0:
        raise ValueError(f"bin_width must be > 0, got {bin_width!r}")
    s = outflow_series(ts, window_s)
    cols = ["bin", "accumulation", "outflow_per_h", "time_s", "samples"]
    if not len(s):
        return pd.DataFrame(columns=cols)
    t = _clean(ts)["t_s"].to_numpy(float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    s = s.assign(bin=np.floor(s["accumulation"] / bin_width + 1e-9) * bin_width)
    g = s.groupby("bin", sort=True)
    out = pd.DataFrame({"accumulation": g["accumulation"].mean(),
                        "outflow_per_h": g["outflow_per_h"].mean(),
                        "samples": g.size()}).reset_index()
    out["time_s"] = out["samples"] * dt
    return out[cols]


def per_run_table(timeseries: Mapping[tuple[str, int], pd.DataFrame],
                  window_s: float = DEFAULT_WINDOW_S, bin_width: float = 5.0) -> pd.DataFrame:
    """:func:`binned_run` of every run, keyed by (config, seed), in one tidy table."""
    parts = [binned_run(ts, window_s, bin_width).assign(config=str(c), seed=int(s))
             for (c, s), ts in timeseries.items()]
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame(columns=PER_RUN_COLUMNS)
    return pd.concat(parts, ignore_index=True)[PER_RUN_COLUMNS]


def steady_point(ts: pd.DataFrame, start_s: float, end_s: float) -> tuple[float, float]:
    """(accumulation, outflow per hour) over ``[start_s, end_s]``: the time-average of
    ``in_airspace`` and the arrivals per hour. A run that stopped before ``end_s``
    (gridlock) is taken as frozen from its last sample on: its aircraft stay, none
    arrives."""
    ts = _clean(ts)
    if not end_s > start_s or not len(ts):
        return math.nan, math.nan
    t = ts["t_s"].to_numpy(float)
    n = ts["in_airspace"].to_numpy(float)
    a = ts["arrived"].to_numpy(float)
    t = np.append(t, max(end_s, t[-1]))
    n = np.append(n, n[-1])
    a = np.append(a, a[-1])
    integral = np.concatenate([[0.0], np.cumsum(n[:-1] * np.diff(t))])
    i0, i1 = np.interp([start_s, end_s], t, integral)

    def count(x: float) -> float:
        return float(a[max(0, np.searchsorted(t, x + 1e-9, side="right") - 1)])

    return float((i1 - i0) / (end_s - start_s)), \
        (count(end_s) - count(start_s)) * 3600.0 / (end_s - start_s)


def _interval(x: Any) -> tuple[float, float, float, float]:
    from ..stats.inference import t_interval

    ci = t_interval(x)
    return ci.mean, ci.lo, ci.hi, ci.sd


def config_curves(per_run: pd.DataFrame) -> pd.DataFrame:
    """Per (config, bin): runs, mean accumulation, outflow mean, sd, min, max and 95%
    t-interval over the runs (seeds) that reached the bin."""
    rows = []
    for (cfg, b), g in per_run.groupby(["config", "bin"], sort=True):
        m, lo, hi, sd = _interval(g["outflow_per_h"])
        rows.append({"config": cfg, "bin": float(b), "runs": len(g),
                     "accumulation": float(g["accumulation"].mean()), "outflow_per_h": m,
                     "outflow_sd": sd, "outflow_min": float(g["outflow_per_h"].min()),
                     "outflow_max": float(g["outflow_per_h"].max()),
                     "outflow_ci_lo": lo, "outflow_ci_hi": hi})
    return pd.DataFrame(rows, columns=["config", "bin", "runs", "accumulation",
                                       "outflow_per_h", "outflow_sd", "outflow_min",
                                       "outflow_max", "outflow_ci_lo", "outflow_ci_hi"])


def run_critical(per_run: pd.DataFrame, min_time_s: float = 0.0) -> pd.DataFrame:
    """Per run: the critical accumulation and the maximum outflow (over the bins it
    spent at least ``min_time_s`` in; ties go to the smaller accumulation)."""
    rows = []
    for (cfg, seed), g in per_run.groupby(["config", "seed"], sort=True):
        g = g[g["time_s"] >= min_time_s - 1e-9]
        if not len(g):
            continue
        g = g.sort_values("accumulation", kind="stable")
        k = int(np.argmax(g["outflow_per_h"].to_numpy(float)))
        rows.append({"config": cfg, "seed": int(seed),
                     "critical_accumulation": float(g["accumulation"].iloc[k]),
                     "critical_bin": float(g["bin"].iloc[k]),
                     "max_outflow_per_h": float(g["outflow_per_h"].iloc[k])})
    return pd.DataFrame(rows, columns=["config", "seed", "critical_accumulation",
                                       "critical_bin", "max_outflow_per_h"])


def critical_table(per_run: pd.DataFrame, min_time_s: float = 0.0) -> pd.DataFrame:
    """Per config: the critical accumulation and the maximum outflow, means over its
    runs (seeds) with their 95% t-intervals."""
    crit = run_critical(per_run, min_time_s)
    rows = []
    for cfg, g in crit.groupby("config", sort=True):
        ca = _interval(g["critical_accumulation"])
        mo = _interval(g["max_outflow_per_h"])
        rows.append({"config": cfg, "runs": len(g), "critical_accumulation": ca[0],
                     "critical_ci_lo": ca[1], "critical_ci_hi": ca[2],
                     "max_outflow_per_h": mo[0], "max_outflow_ci_lo": mo[1],
                     "max_outflow_ci_hi": mo[2]})
    return pd.DataFrame(rows, columns=["config", "runs", "critical_accumulation",
                                       "critical_ci_lo", "critical_ci_hi",
                                       "max_outflow_per_h", "max_outflow_ci_lo",
                                       "max_outflow_ci_hi"])


def fig_mfd(curves: pd.DataFrame, critical: pd.DataFrame, path: Path, title: str,
            points: pd.DataFrame | None = None) -> Path:
    """The MFD of every configuration: mean outflow against accumulation, the band the
    seeds' minimum to maximum, the critical accumulation marked (with its interval);
    ``points`` (config, accumulation, outflow_per_h) drawn as dots, e.g. one per run."""
    from .figures import config_colours, new_figure, save_figure

    fig = new_figure(7.5, 4.6)
    ax = fig.subplots()
    colours = config_colours(list(dict.fromkeys(curves["config"])))
    for cfg, g in curves.groupby("config", sort=False):
        g = g.sort_values("accumulation")
        c = colours[cfg]
        ax.plot(g["accumulation"], g["outflow_per_h"], "-o", ms=3, lw=1.4, color=c, label=cfg)
        ax.fill_between(g["accumulation"], g["outflow_min"], g["outflow_max"], color=c,
                        alpha=0.15, lw=0)
        if points is not None and len(points):
            p = points[points["config"] == cfg]
            ax.plot(p["accumulation"], p["outflow_per_h"], ".", ms=3, color=c, alpha=0.5)
        cr = critical[critical["config"] == cfg]
        if len(cr):
            r = cr.iloc[0]
            xerr = None
            if np.isfinite(r["critical_ci_lo"]):
                xerr = [[r["critical_accumulation"] - r["critical_ci_lo"]],
                        [r["critical_ci_hi"] - r["critical_accumulation"]]]
            ax.errorbar([r["critical_accumulation"]], [r["max_outflow_per_h"]], xerr=xerr,
                        fmt="*", ms=12, color=c, mec="k", capsize=4)
    ax.set_xlabel("accumulation: aircraft in the airspace")
    ax.set_ylabel("outflow: arrivals per hour")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.set_ylim(bottom=0)
    ax.set_xlim(left=0)
    if len(curves):
        ax.legend(fontsize=8)
    return save_figure(fig, path)


CAPTION = ("Macroscopic fundamental diagram: outflow (arrivals per hour over a trailing "
           "window of {w:g} s) against accumulation (aircraft in the airspace, averaged over "
           "the same window), binned by {b:g} aircraft; the line is the mean over seeds of "
           "each run's bin means, the band the seeds' minimum to maximum; the star is the "
           "critical accumulation and maximum outflow (mean over seeds of each run's bin of "
           "largest outflow among the bins it spent at least one window in), its bar the 95% "
           "t-interval across seeds.")


@dataclass
class MfdResult:
    """The MFD tables (DataFrames and the CSV files written), the figure and the HTML."""

    per_run: pd.DataFrame
    curves: pd.DataFrame
    critical: pd.DataFrame
    figure: Path
    html: str
    files: dict[str, Path] = field(default_factory=dict)


def write_mfd(timeseries: Mapping[tuple[str, int], pd.DataFrame], outd: Path, figd: Path,
              title: str, *, prefix: str = "", window_s: float = DEFAULT_WINDOW_S,
              bin_width: float = 5.0) -> MfdResult:
    """The MFD of runs keyed by (config, seed): ``OUT/<prefix>mfd-runs.csv`` (per run and
    bin), ``mfd.csv`` (per config and bin), ``mfd-critical.csv`` (per config),
    ``figures/<prefix>mfd.png`` and an HTML fragment (heading, figure, caption, table)."""
    from .html import html_img, html_table

    per_run = per_run_table(timeseries, window_s, bin_width)
    curves = config_curves(per_run)
    crit = critical_table(per_run, window_s)
    files = {"mfd_runs": outd / f"{prefix}mfd-runs.csv", "mfd": outd / f"{prefix}mfd.csv",
             "mfd_critical": outd / f"{prefix}mfd-critical.csv"}
    for key, df in (("mfd_runs", per_run), ("mfd", curves), ("mfd_critical", crit)):
        atomic_write_text(files[key], df.to_csv(index=False))
    fig = fig_mfd(curves, crit, figd / f"{prefix}mfd.png", title)
    names = ", ".join(p.name for p in files.values())
    frag = "\n".join([
        "<h2>Macroscopic fundamental diagram</h2>",
        f"<figure>{html_img(fig, 'mfd')}<figcaption>"
        f"{html.escape(CAPTION.format(w=window_s, b=bin_width))} Tables: "
        f"{html.escape(names)}.</figcaption></figure>",
        html_table(crit) if len(crit) else "<p>No run lasted a whole window.</p>"])
    return MfdResult(per_run, curves, crit, fig, frag, files)


def study_mfd(datas: Any, outd: Path, figd: Path, window_s: float = DEFAULT_WINDOW_S
              ) -> tuple[str, list[Path], list[Path]]:
    """The MFD section of a study report: for each study (a
    :class:`~hexbridge.report.study.report.StudyData`), the MFD of its finished runs per
    configuration (:func:`write_mfd`, files prefixed by the study's label when there are
    two). Returns (HTML, CSV files, figures)."""
    from ..model.config import scenario_from_dict

    parts: list[str] = []
    tables: list[Path] = []
    figures: list[Path] = []
    for d in datas:
        n_cells = scenario_from_dict({**d.study.base, "seed": 1}).make_grid().n_cells
        res = write_mfd(d.timeseries, outd, figd, f"{d.label}: MFD per configuration",
                        prefix=f"{d.label}-" if len(datas) > 1 else "", window_s=window_s,
                        bin_width=default_bin_width(n_cells))
        parts.append(res.html.replace("</h2>", f": {html.escape(d.label)}</h2>", 1)
                     if len(datas) > 1 else res.html)
        tables += list(res.files.values())
        figures.append(res.figure)
    return "\n".join(parts), tables, figures
