"""The report of a capacity study (``kind = "capacity"``, :mod:`hexbridge.study.capacity`).

Per run of the sweep (one configuration, demand and limit value, one seed):

* **throughput**: the aircraft that arrived per hour of the **busy period**, the time
  during which at least one released aircraft had not arrived yet (``in_airspace +
  waiting > 0`` in the timeseries, each sample held to the next), up to the run end;
  the idle gaps between batches are left out, so a demand that always keeps a queue
  gives its service rate. A gridlocked or stalled run's frozen tail counts (it is busy,
  nobody arrives);
* **time in the system**: per arrived aircraft, entry delay plus travel (``exit_s -
  release_s``), the run's mean; ``time_in_system_all_s`` also counts every released
  aircraft that never arrived, up to the run end (a lower bound of what it would be);
* its status (complete, gridlock, stalled, max_time) and the aircraft that **never
  arrived** (every aircraft of the schedule that did not arrive by the run end).

Per cell (configuration, demand, limit value): the shares of complete, gridlocked and
stalled runs, the aircraft that never arrived (sum and mean per run), the throughput and
the time in the system as means over seeds with 95% t-intervals.

The **best limit** per (configuration, demand) is the value with the largest mean
throughput among the **admissible** values, those at which every aircraft of every run
got through (no run gridlocked or stalled, none ended at the time limit with aircraft
that never arrived); its interval is the 95%
t-interval over seeds of each seed's own best value (among the same admissible values),
and ``plateau_lo``/``plateau_hi`` are the smallest and largest admissible values whose
mean throughput lies inside the best value's throughput interval (values the seeds run
cannot tell from the best).

The **MFD** per configuration comes from its constant-volume runs (``[capacity.mfd]``):
each run's steady accumulation and outflow between ``warmup_s`` and ``duration_s``
(:func:`hexbridge.report.mfd.steady_point`); per volume the mean over seeds with the
seeds' spread; the critical accumulation (each seed's volume of largest outflow, its
accumulation) and the maximum outflow with their intervals across seeds. For the limit
``max_in_airspace`` the best limit **agrees** with the critical accumulation when their
intervals overlap (without intervals: when the best value is within one step of the
sweep of the critical accumulation).

The **paired comparisons** (:mod:`hexbridge.report.capacity.paired`): at every limit
value of every demand, each pair of configurations compared seed by seed (the seeds are
shared) by the per-seed log ratios of their throughput, with the interval at
familywise 95% per pair and demand.

Outputs in ``STUDY_DIR/report/``: ``capacity-runs.csv``, ``capacity.csv``,
``capacity-paired.csv``, ``best-limit.csv``, ``mfd-runs.csv``, ``mfd.csv``,
``mfd-critical.csv``, the figures and ``report.html``.
"""

from __future__ import annotations

import html
import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..._version import __version__
from ...errors import ReportError
from ...outputs import atomic_write_text
from .. import mfd
from .paired import fig_paired, paired_table

CAPACITY_PLAN = "capacity.json"  # = hexbridge.study.capacity.CAPACITY_PLAN
STATUSES = ("complete", "gridlock", "stalled", "max_time")


def is_capacity_dir(d: str | Path) -> bool:
    return (Path(d) / CAPACITY_PLAN).is_file()


def busy_hours(ts: pd.DataFrame) -> float:
    """Hours during which ``in_airspace + waiting > 0``, each sample held to the next."""
    ts = ts.drop_duplicates("t_s", keep="last").sort_values("t_s")
    if len(ts) < 2:
        return 0.0
    t = ts["t_s"].to_numpy(float)
    busy = (ts["in_airspace"].to_numpy(float) + ts["waiting"].to_numpy(float)) > 0
    return float(np.sum(np.diff(t)[busy[:-1]])) / 3600.0


def run_measures(ac: pd.DataFrame, ts: pd.DataFrame, end_s: float) -> dict[str, float]:
    """Throughput, time in the system and the aircraft never arrived of one run."""
    arr = ac[ac["status"] == "arrived"]
    rel = ac[ac["release_s"] <= end_s + 1e-6]
    hours = busy_hours(ts)
    in_sys = (arr["exit_s"] - arr["release_s"]).to_numpy(float)
    done = np.where(rel["status"] == "arrived", rel["exit_s"], end_s) - rel["release_s"]
    return {"aircraft": len(ac), "arrived": len(arr), "never_arrived": len(ac) - len(arr),
            "busy_h": hours, "throughput_per_h": len(arr) / hours if hours > 0 else math.nan,
            "time_in_system_s": float(in_sys.mean()) if len(in_sys) else math.nan,
            "time_in_system_all_s": float(np.mean(done)) if len(rel) else math.nan,
            "entry_delay_s": float(arr["entry_delay_s"].mean()) if len(arr) else math.nan,
            "travel_s": float(arr["travel_s"].mean()) if len(arr) else math.nan}


@dataclass
class CapacityData:
    dir: Path
    plan: dict[str, Any]
    runs: pd.DataFrame  # one row per run of the sweep and of the MFD
    timeseries: dict[tuple[str, int], pd.DataFrame]
    # finished runs refused (files no longer match their run.json), one line each
    damaged: list[str] = field(default_factory=list)


def load_capacity(study_dir: str | Path) -> CapacityData:
    """The plan and the per-run measures of a capacity study folder."""
    from ..study.data import load_study_data

    d = Path(study_dir)
    if not is_capacity_dir(d):
        raise ReportError(f"{d}: not a capacity study folder (no {CAPACITY_PLAN}); run "
                          f"hexbridge study on a capacity file")
    try:
        plan = json.loads((d / CAPACITY_PLAN).read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{d / CAPACITY_PLAN}: cannot read ({exc})") from None
    data = load_study_data(d)
    info = {r["run"]: r for r in plan["runs"]}
    mfd_cfg = plan.get("mfd") or {}
    rows = []
    for r in data.runs.itertuples(index=False):
        p = info.get(r.config)
        if p is None:
            continue
        row: dict[str, Any] = {"run": r.config, "config": p["config"], "demand": p["demand"],
                               "limit": p["limit"], "volume": p["volume"], "seed": int(r.seed),
                               "status": r.status, "ok": bool(r.ok), "end_s": r.end_s}
        key = (str(r.config), int(r.seed))
        if r.ok and key in data.timeseries:
            ts = data.timeseries[key]
            if p["volume"] is not None:
                acc, out = mfd.steady_point(ts, mfd_cfg["warmup_s"], mfd_cfg["duration_s"])
                row.update(accumulation=acc, outflow_per_h=out)
            else:
                ac = data.aircraft[(data.aircraft["config"] == r.config)
                                   & (data.aircraft["seed"] == r.seed)]
                row.update(run_measures(ac, ts, float(r.end_s)))
        rows.append(row)
    return CapacityData(d, plan, pd.DataFrame(rows), data.timeseries, list(data.damaged))


def _ci(x: Any) -> tuple[float, float, float]:
    from ...stats.inference import t_interval

    c = t_interval(x)
    return c.mean, c.lo, c.hi


def cell_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (configuration, demand, limit value) of the sweep: run outcomes, aircraft
    never arrived, throughput and time in the system with 95% intervals over seeds."""
    sweep = runs[runs["volume"].isna()] if "volume" in runs else runs.iloc[:0]
    rows = []
    for (cfg, dem, lim), g in sweep.groupby(["config", "demand", "limit"], sort=False):
        ok = g[g["ok"]]
        n = max(1, len(ok))
        row: dict[str, Any] = {"config": cfg, "demand": dem, "limit": float(lim),
                               "runs": len(g), "runs_ok": len(ok)}
        for s in STATUSES:
            row[f"share_{s}"] = float((ok["status"] == s).sum()) / n if len(ok) else math.nan
        row["gridlock"] = int((ok["status"] == "gridlock").sum())
        row["stalled"] = int((ok["status"] == "stalled").sum())
        row["never_arrived"] = int(ok["never_arrived"].sum()) if len(ok) else 0
        row["never_arrived_mean"] = float(ok["never_arrived"].mean()) if len(ok) else math.nan
        for col in ("throughput_per_h", "time_in_system_s", "time_in_system_all_s"):
            m, lo, hi = _ci(ok[col] if len(ok) else [])
            row.update({col: m, f"{col}_ci_lo": lo, f"{col}_ci_hi": hi})
        rows.append(row)
    return pd.DataFrame(rows)


def admissible(cells: pd.DataFrame) -> pd.Series:
    """Per cell of :func:`cell_table`: whether every aircraft of every one of its runs
    got through (at least one run finished, none gridlocked or stalled, none ended at the
    time limit with aircraft that never arrived)."""
    return ((cells["runs_ok"] > 0) & (cells["gridlock"] == 0) & (cells["stalled"] == 0)
            & (cells["never_arrived"] == 0))


def best_limits(runs: pd.DataFrame, cells: pd.DataFrame) -> pd.DataFrame:
    """Per (configuration, demand): the limit value of largest mean throughput with no
    gridlocked or stalled run, its per-seed interval and the plateau (module docstring)."""
    rows = []
    for (cfg, dem), g in cells.groupby(["config", "demand"], sort=False):
        adm = g[admissible(g) & np.isfinite(g["throughput_per_h"])].sort_values("limit")
        row: dict[str, Any] = {"config": cfg, "demand": dem, "admissible": len(adm),
                               "best_limit": math.nan, "best_ci_lo": math.nan,
                               "best_ci_hi": math.nan, "seeds": 0,
                               "throughput_per_h": math.nan, "throughput_ci_lo": math.nan,
                               "throughput_ci_hi": math.nan, "plateau_lo": math.nan,
                               "plateau_hi": math.nan}
        if len(adm):
            b = adm.iloc[int(np.argmax(adm["throughput_per_h"].to_numpy(float)))]
            lims = set(adm["limit"])
            r = runs[(runs["config"] == cfg) & (runs["demand"] == dem) & runs["ok"]
                     & runs["limit"].isin(lims)]
            per_seed = []
            for _s, gs in r.groupby("seed"):
                gs = gs[np.isfinite(gs["throughput_per_h"])].sort_values("limit")
                if len(gs):
                    per_seed.append(float(gs["limit"].iloc[
                        int(np.argmax(gs["throughput_per_h"].to_numpy(float)))]))
            m, lo, hi = _ci(per_seed)
            lo_t, hi_t = b["throughput_per_h_ci_lo"], b["throughput_per_h_ci_hi"]
            plat = adm[(adm["throughput_per_h"] >= lo_t) & (adm["throughput_per_h"] <= hi_t)] \
                if np.isfinite(lo_t) else adm[adm["limit"] == b["limit"]]
            row.update(best_limit=float(b["limit"]), best_ci_lo=lo, best_ci_hi=hi,
                       seeds=len(per_seed), best_seed_mean=m,
                       throughput_per_h=float(b["throughput_per_h"]),
                       throughput_ci_lo=lo_t, throughput_ci_hi=hi_t,
                       plateau_lo=float(plat["limit"].min()),
                       plateau_hi=float(plat["limit"].max()))
        rows.append(row)
    return pd.DataFrame(rows)


def mfd_tables(runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The constant runs as MFD tables: per run (the volume as its bin), per (config,
    volume), and per config the critical accumulation and maximum outflow."""
    c = runs[runs["volume"].notna() & runs["ok"]] if "volume" in runs else runs.iloc[:0]
    if "accumulation" not in c:
        c = c.assign(accumulation=np.nan, outflow_per_h=np.nan)
    per_run = pd.DataFrame({"config": c["config"], "seed": c["seed"],
                            "bin": c["volume"].astype(float), "accumulation": c["accumulation"],
                            "outflow_per_h": c["outflow_per_h"], "time_s": np.inf,
                            "samples": 1, "status": c["status"]})
    per_run = per_run[np.isfinite(per_run["outflow_per_h"].astype(float))]
    return per_run, mfd.config_curves(per_run), mfd.critical_table(per_run)


def agreement(best: pd.DataFrame, crit: pd.DataFrame, limit: str, step: float
              ) -> pd.DataFrame:
    """Per (configuration, demand): the best limit beside the MFD's critical accumulation
    and whether they agree (``max_in_airspace`` only; module docstring)."""
    rows = []
    cr = crit.set_index("config") if len(crit) else crit
    for b in best.itertuples(index=False):
        row = {"config": b.config, "demand": b.demand, "best_limit": b.best_limit,
               "best_ci_lo": b.best_ci_lo, "best_ci_hi": b.best_ci_hi,
               "critical_accumulation": math.nan, "critical_ci_lo": math.nan,
               "critical_ci_hi": math.nan, "agrees": "no MFD"}
        if len(cr) and b.config in cr.index:
            c = cr.loc[b.config]
            row.update(critical_accumulation=c["critical_accumulation"],
                       critical_ci_lo=c["critical_ci_lo"], critical_ci_hi=c["critical_ci_hi"])
            if limit != "max_in_airspace":
                row["agrees"] = "not comparable (a density limit)"
            elif not np.isfinite(b.best_limit):
                row["agrees"] = "no admissible limit"
            else:
                blo, bhi = (b.best_ci_lo, b.best_ci_hi) if np.isfinite(b.best_ci_lo) \
                    else (b.best_limit - step, b.best_limit + step)
                clo, chi = (c["critical_ci_lo"], c["critical_ci_hi"]) \
                    if np.isfinite(c["critical_ci_lo"]) else (c["critical_accumulation"],) * 2
                row["agrees"] = "yes" if blo <= chi and clo <= bhi else "no"
        rows.append(row)
    return pd.DataFrame(rows)


def fig_sweep(cells: pd.DataFrame, col: str, ylabel: str, title: str, path: Path,
              best: pd.DataFrame | None = None) -> Path:
    """``col`` against the limit value, one line per configuration, one panel per demand;
    the bars are 95% intervals over seeds, a red ring marks a cell that is not admissible
    (a run in which aircraft never arrived), a star each configuration's best limit
    (``best``)."""
    from ..figures import config_colours, new_figure, save_figure

    demands = list(dict.fromkeys(cells["demand"]))
    fig = new_figure(5.0 * max(1, len(demands)), 4.2)
    axes = np.atleast_1d(fig.subplots(1, max(1, len(demands)), squeeze=False,
                                      sharey=True)[0])
    colours = config_colours(list(dict.fromkeys(cells["config"])))
    for ax, dem in zip(axes, demands, strict=False):
        for cfg, g in cells[cells["demand"] == dem].groupby("config", sort=False):
            g = g.sort_values("limit")
            y = g[col].to_numpy(float)
            err = np.vstack([y - g[f"{col}_ci_lo"].to_numpy(float),
                             g[f"{col}_ci_hi"].to_numpy(float) - y])
            ax.errorbar(g["limit"], y, yerr=np.where(np.isfinite(err), err, 0), fmt="-o",
                        ms=3, lw=1.2, capsize=2, color=colours[cfg], label=cfg)
            bad = g[~admissible(g)]
            ax.plot(bad["limit"], bad[col], "o", ms=9, mfc="none", mec="red", mew=1.2)
            if best is not None:
                b = best[(best["config"] == cfg) & (best["demand"] == dem)]
                b = g[g["limit"].isin(b["best_limit"])]
                ax.plot(b["limit"], b[col], "*", ms=13, color=colours[cfg], mec="k")
        ax.set_title(f"demand {dem}", fontsize=9)
        ax.set_xlabel("entry limit")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(ylabel)
    axes[0].set_ylim(bottom=0)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


CAPTIONS = {
    "throughput": "Throughput (arrivals per hour of the busy period: the time during which a "
                  "released aircraft had not arrived yet) against the entry limit, one line "
                  "per configuration, 95% intervals over seeds; a red ring marks a limit at "
                  "which aircraft of a run never arrived (it gridlocked, stalled or ended at "
                  "the time limit), a star the best limit. Intervals "
                  "side by side are not a comparison: the configurations share their "
                  "seeds, and the paired comparisons above compare them seed by seed.",
    "time": "Mean time in the system of the arrived aircraft (entry delay plus travel) "
            "against the entry limit; 95% intervals over seeds; red rings as above.",
    "mfd": "The MFD of each configuration from its constant-volume runs: the steady "
           "accumulation (mean aircraft in the airspace) and outflow (arrivals per hour) "
           "between warmup_s and duration_s; dots are runs, the line the mean per volume, "
           "the band the seeds' minimum to maximum, the star the critical accumulation "
           "and maximum outflow with the 95% interval across seeds of each seed's volume "
           "of largest outflow.",
}


PAIRED_NOTE = (
    "The configurations share their seeds, so at every limit each pair is compared seed "
    "by seed: the effect is the geometric mean over seeds of the ratio of their throughput "
    "(b / a), minus 1, with its Student-t interval on the log ratios at familywise 95% per "
    "pair and demand (alpha 0.05 split over the limit values). higher: the interval lies "
    "above 0 (b keeps more throughput); lower: below 0; no difference: inside +-2%; "
    "otherwise undecided, with the seeds the observed spread would need. a vs b is the "
    "exact mirror. Every number is in capacity-paired.csv.")


def _pct(x: float) -> str:
    return f"{100 * x:+.1f}%" if math.isfinite(x) else "&ndash;"


def paired_html(paired: pd.DataFrame) -> str:
    """The paired comparisons, one row per demand, limit and pair."""
    rows = "".join(
        f"<tr><td>{html.escape(str(r['demand']))}</td><td>{r['limit']:g}</td>"
        f"<td>{html.escape(r['b'])} vs {html.escape(r['a'])}</td>"
        f"<td>{_pct(r['effect'])} [{_pct(r['lo'])}, {_pct(r['hi'])}]</td>"
        f"<td>{html.escape(r['verdict'])}</td><td>{html.escape(str(r['seeds_needed']))}</td>"
        f"<td>{int(r['seeds'])}</td></tr>" for r in paired.to_dict("records"))
    return ("<table class='wrap'><thead><tr><th>demand</th><th>limit</th><th>b vs a</th>"
            "<th>throughput b / a - 1 [interval]</th><th>verdict</th><th>seeds needed</th>"
            f"<th>seeds</th></tr></thead><tbody>{rows}</tbody></table>")


@dataclass
class CapacityReport:
    out: Path
    html: Path
    tables: dict[str, Path]
    figures: dict[str, Path]
    cells: pd.DataFrame
    best: pd.DataFrame
    critical: pd.DataFrame
    agreement: pd.DataFrame
    extra: dict[str, Any] = field(default_factory=dict)
    damaged: list[str] = field(default_factory=list)  # refused runs, one line each


def write_capacity_report(study_dir: str | Path, out: str | Path | None = None
                          ) -> CapacityReport:
    """Tables (CSV), figures (PNG) and ``report.html`` of a capacity study folder, by
    default in ``STUDY_DIR/report``."""
    from ..html import report_folders

    data = load_capacity(study_dir)
    outd = Path(out) if out is not None else data.dir / "report"
    figd = report_folders(outd)
    plan = data.plan
    cells = cell_table(data.runs)
    best = best_limits(data.runs, cells)
    per_run, curves, crit = mfd_tables(data.runs)
    vals = sorted(float(v) for v in plan["values"])
    step = float(np.min(np.diff(vals))) if len(vals) > 1 else 0.0
    agree = agreement(best, crit, plan["limit"], step)
    paired = paired_table(data.runs, list(plan["configs"]), vals)
    tables = {"capacity-runs": data.runs, "capacity": cells, "capacity-paired": paired,
              "best-limit": best,
              "mfd-runs": per_run, "mfd": curves, "mfd-critical": crit, "agreement": agree}
    paths = {}
    for name, df in tables.items():
        paths[name] = outd / f"{name}.csv"
        atomic_write_text(paths[name], df.drop(columns=["run_dir"], errors="ignore")
                          .to_csv(index=False))
    figs = {}
    if len(cells):
        figs["throughput"] = fig_sweep(cells, "throughput_per_h", "arrivals per hour",
                                       f"Throughput against holding.{plan['limit']}",
                                       figd / "throughput.png", best)
        figs["time"] = fig_sweep(cells, "time_in_system_s", "mean time in the system (s)",
                                 f"Time in the system against holding.{plan['limit']}",
                                 figd / "time-in-system.png")
    if len(paired):
        figs["paired"] = fig_paired(paired, figd / "throughput-paired.png")
    if len(curves):
        figs["mfd"] = mfd.fig_mfd(curves, crit, figd / "mfd.png",
                                  "MFD from constant-volume runs", points=per_run)
    page = outd / "report.html"
    atomic_write_text(page, _page(data, cells, best, crit, agree, figs, paths, paired))
    return CapacityReport(outd, page, paths, figs, cells, best, crit, agree,
                          {"paired": paired}, damaged=list(data.damaged))


LIST_SHOWN = 6  # a longer list of a setting is summarised on the page
LIST_NOUNS = {"releases_s": ("release", "releases"), "batch_times_s": ("batch", "batches"),
              "batch_sizes": ("batch", "batches")}


def setting_text(key: str, value: Any) -> str:
    """``key = value`` of a demand's override, a list longer than :data:`LIST_SHOWN`
    summarised: ``traffic.releases_s: 150 releases, one every 24 s from 0 to 3,576 s``."""
    if not isinstance(value, (list, tuple)) or len(value) <= LIST_SHOWN:
        return f"{key} = {value}"
    one, many = LIST_NOUNS.get(key.rsplit(".", 1)[-1], ("value", "values"))
    unit = " s" if key.endswith("_s") else ""
    try:
        x = np.asarray(value, float)
    except (TypeError, ValueError):
        return f"{key}: {len(value)} {many}, from {value[0]} to {value[-1]}"
    step = np.diff(x)
    if len(step) and np.allclose(step, step[0]) and step[0] > 0:
        return (f"{key}: {len(x)} {many}, one every {step[0]:,g}{unit} from {x[0]:,g} to "
                f"{x[-1]:,g}{unit}")
    if np.allclose(x, x[0]):
        return f"{key}: {len(x)} {many}, each {x[0]:,g}{unit}"
    return (f"{key}: {len(x)} {many}, from {x.min():,g} to {x.max():,g}{unit} (total "
            f"{x.sum():,g}{unit})" if not unit else
            f"{key}: {len(x)} {many}, from {x[0]:,g} to {x[-1]:,g}{unit}")


def _page(data: CapacityData, cells: pd.DataFrame, best: pd.DataFrame, crit: pd.DataFrame,
          agree: pd.DataFrame, figs: Mapping[str, Path], paths: Mapping[str, Path],
          paired: pd.DataFrame | None = None) -> str:
    from ..html import CSS, html_img, html_table, refused_note

    plan = data.plan
    st_runs = data.runs
    n_ok = int(st_runs["ok"].sum()) if len(st_runs) else 0
    seeds = sorted(set(st_runs["seed"])) if len(st_runs) else []
    title = f"hexbridge capacity report: {data.dir.name}"
    dem = "; ".join(f"{d['name']}: " + (", ".join(setting_text(k, v) for k, v in
                                                  d["overrides"].items()) or "the base's "
                                         "traffic") for d in plan["demands"])
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             f"</title><style>{CSS}</style></head><body>", f"<h1>{html.escape(title)}</h1>",
             refused_note(data.damaged),
             f"<p class='note'>hexbridge {__version__}, written "
             f"{time.strftime('%Y-%m-%d %H:%M:%S')}. Limit holding.{html.escape(plan['limit'])}"
             f" in {html.escape(', '.join(f'{v:g}' for v in plan['values']))}; "
             f"configurations {html.escape(', '.join(plan['configs']))}; demands "
             f"{html.escape(dem)}; seeds {html.escape(', '.join(map(str, seeds)))}; "
             f"{n_ok} of {len(st_runs)} runs finished. Definitions: "
             f"hexbridge/report/capacity/report.py and docs/capacity.md.</p>",
             "<h2>The limit to enforce</h2>",
             "<p class='note'>Per configuration and demand: the limit value of largest mean "
             "throughput among the admissible ones, those at which every aircraft of every "
             "run got through (no run gridlocked, stalled or ended at the time limit with "
             "aircraft that never arrived); best_ci: 95% "
             "interval over seeds of each seed's best value; plateau: the admissible values "
             "whose mean throughput lies in the best one's interval.</p>",
             html_table(best), "<h2>Does it agree with the macroscopic fundamental diagram "
             "(MFD)?</h2>", html_table(agree)]
    if paired is not None and len(paired):
        parts += ["<h2>Throughput, configuration against configuration</h2>",
                  f"<p class='note'>{html.escape(PAIRED_NOTE)}</p>"]
        if "paired" in figs:
            parts.append(f"<figure>{html_img(figs['paired'], 'paired')}</figure>")
        parts.append(paired_html(paired))
    for key in ("throughput", "time", "mfd"):
        if key in figs:
            parts.append(f"<figure>{html_img(figs[key], key)}<figcaption>"
                         f"{html.escape(CAPTIONS[key])}</figcaption></figure>")
    parts += ["<h2>MFD: critical accumulation per configuration</h2>", html_table(crit),
              "<h2>Every cell</h2>", html_table(cells),
              f"<p class='note'>Tables: {html.escape(', '.join(p.name for p in paths.values()))}"
              f".</p>", "</body></html>"]
    return "\n".join(parts)
