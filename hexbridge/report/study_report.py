"""Study reports: summary tables, significance tests, figures and one HTML file.

Everything here reads the tables that the runs wrote (``study.parquet``, each run's
``run.json`` and ``aircraft``/``timeseries``/``traversals`` Parquet tables); nothing
reaches into a simulation. Which aircraft a figure includes is said where it is shown:

* travel time: aircraft that arrived, in runs that finished (complete, gridlock,
  stalled or max_time); aircraft still in the airspace or still waiting at the end of a run
  have no travel time, and are counted as ``never_arrived``;
* time in the airspace: every aircraft that entered, the ones that did not arrive
  counted up to the end of their run;
* entry delay: aircraft that entered (``entry_delay_all``: also the ones never
  admitted, counted up to the end of their run).

Runs that failed (error, interrupted, not run) are counted and left out of every
statistic. Times in seconds, entropy in bits.
"""

from __future__ import annotations

import base64
import html
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import __version__
from ..errors import ReportError
from ..model.config import ConfigError, load_toml, scenario_from_dict
from ..model.geometry import HexGrid
from ..outputs import (
    FINAL_STATUSES,
    RESOLVED_CONFIG,
    STUDY_TABLE,
    atomic_write_bytes,
    atomic_write_text,
    damaged_files,
    is_finished,
    read_marker,
    study_run_dir,
)
from ..study.spec import Study, read_study_dir

CI_LEVEL = 0.95



# -- statistics -------------------------------------------------------------------

@dataclass(frozen=True)
class Interval:
    """A mean with its two-sided t confidence interval (nan bounds when n < 2)."""

    mean: float
    lo: float
    hi: float
    n: int
    sd: float


def _finite(x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return a[np.isfinite(a)]


def t_interval(x: Any, level: float = CI_LEVEL) -> Interval:
    """Mean of the finite values of ``x`` and its Student-t interval at ``level``:
    ``mean +- t_{(1+level)/2, n-1} * sd / sqrt(n)`` (sd with ddof = 1)."""
    from scipy import stats

    a = _finite(x)
    n = len(a)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, math.nan)
    m = float(a.mean())
    if n < 2:
        return Interval(m, math.nan, math.nan, 1, math.nan)
    sd = float(a.std(ddof=1))
    h = float(stats.t.ppf(0.5 + level / 2.0, n - 1)) * sd / math.sqrt(n)
    return Interval(m, m - h, m + h, n, sd)


def welch_test(a: Any, b: Any) -> tuple[float, float]:
    """Welch's t-test of ``b`` against ``a`` (unequal variances): (t, two-sided p).
    nan when either sample has fewer than two values or both are constant."""
    from scipy import stats

    x, y = _finite(a), _finite(b)
    if len(x) < 2 or len(y) < 2:
        return math.nan, math.nan
    if x.std() == 0 and y.std() == 0:
        return math.nan, math.nan
    r = stats.ttest_ind(y, x, equal_var=False)
    return float(r.statistic), float(r.pvalue)


def paired_tests(a: Mapping[int, float], b: Mapping[int, float]) -> dict[str, float]:
    """Paired tests of per-seed values ``b`` against ``a`` over their common seeds (finite
    in both): paired t-test and Wilcoxon signed-rank test. Keys: n, mean_a, mean_b, t, p,
    wilcoxon_p (nan where a test is undefined)."""
    from scipy import stats

    seeds = sorted(s for s in set(a) & set(b)
                   if np.isfinite(a[s]) and np.isfinite(b[s]))
    x = np.array([a[s] for s in seeds], dtype=float)
    y = np.array([b[s] for s in seeds], dtype=float)
    out = {"n": float(len(seeds)), "mean_a": float(x.mean()) if len(x) else math.nan,
           "mean_b": float(y.mean()) if len(y) else math.nan, "t": math.nan, "p": math.nan,
           "wilcoxon_p": math.nan}
    d = y - x
    if len(seeds) >= 2 and np.any(d != d[0]):
        r = stats.ttest_rel(y, x)
        out["t"], out["p"] = float(r.statistic), float(r.pvalue)
    if len(seeds) >= 1 and np.any(d != 0):
        try:
            out["wilcoxon_p"] = float(stats.wilcoxon(y, x).pvalue)
        except ValueError:
            pass
    return out


def holm(p: Sequence[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (nan entries stay nan and are not counted)."""
    arr = np.asarray(p, dtype=float)
    idx = [k for k in np.argsort(arr, kind="stable") if np.isfinite(arr[k])]
    m = len(idx)
    out = np.full(len(arr), math.nan)
    run = 0.0
    for rank, k in enumerate(idx):
        run = max(run, min(1.0, (m - rank) * arr[k]))
        out[k] = run
    return out.tolist()


# -- reading a study folder -------------------------------------------------------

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


# -- tables -----------------------------------------------------------------------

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


def _last(ts: pd.DataFrame, col: str) -> float:
    if col not in ts or not len(ts):
        return math.nan
    return float(ts[col].iloc[-1])


def summary_table(data: StudyData) -> pd.DataFrame:
    """One row per configuration; see the module docstring for the aircraft included."""
    rows = []
    for cfg in data.configs:
        runs = data.runs[data.runs["config"] == cfg]
        ok = runs[runs["ok"]]
        ac = data.aircraft[data.aircraft["config"] == cfg]
        arrived = ac[ac["status"] == "arrived"]
        entered = ac[np.isfinite(ac["entry_s"].astype(float))]
        pooled = t_interval(arrived["travel_s"])
        seeds = t_interval(list(per_seed_means(data, cfg).values()))
        final = [data.timeseries[(cfg, int(s))] for s in ok["seed"]
                 if (cfg, int(s)) in data.timeseries]
        rows.append({
            "config": cfg, "runs": len(runs), "runs_ok": len(ok),
            "complete": int((ok["status"] == "complete").sum()),
            "gridlock": int((ok["status"] == "gridlock").sum()),
            "stalled": int((ok["status"] == "stalled").sum()),
            "max_time": int((ok["status"] == "max_time").sum()),
            "failed": int((~runs["ok"]).sum()),
            "aircraft": len(ac), "arrived": len(arrived),
            "never_arrived": len(ac) - len(arrived),
            "never_entered": len(ac) - len(entered),
            "travel_mean_s": pooled.mean, "travel_ci_lo_s": pooled.lo,
            "travel_ci_hi_s": pooled.hi,
            "travel_seed_mean_s": seeds.mean, "travel_seed_ci_lo_s": seeds.lo,
            "travel_seed_ci_hi_s": seeds.hi, "n_seeds": seeds.n,
            "entry_delay_mean_s": _mean(entered["entry_delay_s"]),
            "entry_delay_all_mean_s": _mean(ac["entry_delay_s"]),
            "time_in_airspace_mean_s": _mean(entered["time_in_airspace_s"]),
            "entropy_final": _mean([_last(t, "entropy") for t in final]),
            "entropy_weighted_final": _mean([_last(t, "entropy_weighted") for t in final]),
            "entropy_windowed_final": _mean([_last(t, "entropy_windowed") for t in final]),
            "end_mean_s": _mean(ok["end_s"]),
            "wall_mean_s": _mean(runs["wall_s"]),
        })
    return pd.DataFrame(rows)


def _mean(x: Any) -> float:
    a = _finite(x)
    return float(a.mean()) if len(a) else math.nan


def _test_row(a_name: str, b_name: str, a_tt: Any, b_tt: Any, a_seed: Mapping[int, float],
              b_seed: Mapping[int, float]) -> dict[str, Any]:
    xa, xb = _finite(a_tt), _finite(b_tt)
    ma = float(xa.mean()) if len(xa) else math.nan
    mb = float(xb.mean()) if len(xb) else math.nan
    t, p = welch_test(xa, xb)
    pt = paired_tests(a_seed, b_seed)
    return {
        "a": a_name, "b": b_name, "n_a": len(xa), "n_b": len(xb),
        "mean_a_s": ma, "mean_b_s": mb, "diff_s": mb - ma,
        "rel_diff": (mb / ma - 1.0) if ma else math.nan,
        "welch_t": t, "welch_p": p,
        "n_paired": int(pt["n"]), "paired_mean_a_s": pt["mean_a"],
        "paired_mean_b_s": pt["mean_b"],
        "paired_rel_diff": (pt["mean_b"] / pt["mean_a"] - 1.0) if pt["mean_a"] else math.nan,
        "paired_t": pt["t"], "paired_p": pt["p"], "wilcoxon_p": pt["wilcoxon_p"],
    }


def _arrived_travel(data: StudyData, cfg: str) -> np.ndarray:
    ac = data.aircraft
    return ac.loc[(ac["config"] == cfg) & (ac["status"] == "arrived"), "travel_s"].to_numpy(float)


def _with_holm(df: pd.DataFrame) -> pd.DataFrame:
    if len(df):
        df.insert(df.columns.get_loc("welch_p") + 1, "welch_p_holm", holm(df["welch_p"]))
        df.insert(df.columns.get_loc("paired_p") + 1, "paired_p_holm", holm(df["paired_p"]))
    return df


TEST_COLUMNS = ["a", "b", "n_a", "n_b", "mean_a_s", "mean_b_s", "diff_s", "rel_diff", "welch_t",
                "welch_p", "welch_p_holm", "n_paired", "paired_mean_a_s", "paired_mean_b_s",
                "paired_rel_diff", "paired_t", "paired_p", "paired_p_holm", "wilcoxon_p"]


def comparison_table(data: StudyData, reference: str | None = None) -> pd.DataFrame:
    """Travel time of arrived aircraft, configuration ``b`` against ``a``: every pair (in
    study order), or every configuration against ``reference``. Welch on the pooled
    aircraft; paired t and Wilcoxon on per-seed means over the common seeds; Holm-adjusted
    p-values over the table."""
    cfgs = data.configs
    if reference is not None and reference not in cfgs:
        raise ReportError(f"--reference {reference!r}: not a configuration of {data.label} "
                          f"({', '.join(cfgs)})")
    if reference is not None:
        pairs = [(reference, c) for c in cfgs if c != reference]
    else:
        pairs = [(a, b) for k, a in enumerate(cfgs) for b in cfgs[k + 1:]]
    rows = [_test_row(a, b, _arrived_travel(data, a), _arrived_travel(data, b),
                      per_seed_means(data, a), per_seed_means(data, b)) for a, b in pairs]
    df = _with_holm(pd.DataFrame(rows, columns=[c for c in TEST_COLUMNS if "holm" not in c]))
    return df.reindex(columns=TEST_COLUMNS)


def cross_comparison_table(a: StudyData, b: StudyData) -> pd.DataFrame:
    """The configurations that two studies share, study ``b`` against study ``a`` (same
    seeds give the same origin/destination draws, so per-seed means pair up)."""
    rows = [_test_row(f"{a.label}:{c}", f"{b.label}:{c}", _arrived_travel(a, c),
                      _arrived_travel(b, c), per_seed_means(a, c), per_seed_means(b, c))
            for c in a.configs if c in b.configs]
    df = _with_holm(pd.DataFrame(rows, columns=[c for c in TEST_COLUMNS if "holm" not in c]))
    return df.reindex(columns=TEST_COLUMNS)


# -- time series ------------------------------------------------------------------

def mean_series(data: StudyData, config: str, column: str,
                after_end: str = "hold") -> pd.Series:
    """Mean over the finished runs of ``config`` of a timeseries column, on a regular grid
    of the runs' sample interval. At each grid time a run has its last sample at or before
    it; after the run's end its value is held (``hold``), or for traffic counts 0 if the
    run completed and held otherwise (``traffic``), or missing (``nan``); the mean is over
    the runs that have a value."""
    series = []
    for s in data.ok_runs(config)["seed"]:
        t = data.timeseries.get((config, int(s)))
        if t is None or column not in t or not len(t):
            continue
        status = data.runs.loc[(data.runs["config"] == config) & (data.runs["seed"] == s),
                               "status"].iloc[0]
        series.append((t.set_index("t_s")[column].astype(float), status))
    if not series:
        return pd.Series(dtype=float)
    steps = np.concatenate([np.diff(x.index.to_numpy(float)) for x, _ in series])
    steps = steps[steps > 0]
    dt = float(np.median(steps)) if len(steps) else 1.0
    t_end = max(float(x.index.max()) for x, _ in series)
    grid = np.arange(0.0, t_end + dt * 0.5, dt)
    cols = []
    for x, status in series:
        y = x.reindex(grid, method="ffill")
        after = grid > float(x.index.max())
        if after_end == "hold" or (after_end == "traffic" and status != "complete"):
            y[after] = float(x.iloc[-1])
        elif after_end == "traffic":
            y[after] = 0.0
        else:
            y[after] = math.nan
        cols.append(y.to_numpy(float))
    frame = pd.DataFrame(np.column_stack(cols), index=grid)
    return frame.mean(axis=1, skipna=True)


# -- figures ----------------------------------------------------------------------

def new_figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: Path) -> Path:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())
    return path


def config_colours(names: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {n: cmap(k % 10) for k, n in enumerate(names)}


def _hours(t: np.ndarray) -> np.ndarray:
    return np.asarray(t, float) / 3600.0


def fig_traffic(data: StudyData, colours: Mapping[str, Any], path: Path) -> Path:
    """Aircraft in the airspace (solid) and waiting to enter (dashed) over time."""
    fig = new_figure(7.5, 4.2)
    ax = fig.add_subplot()
    for cfg in data.configs:
        n = len(data.ok_runs(cfg))
        s = mean_series(data, cfg, "in_airspace", "traffic")
        if not len(s):
            continue
        ax.plot(_hours(s.index), s.to_numpy(), color=colours[cfg], lw=1.4,
                label=f"{cfg} in airspace (n={n})")
        w = mean_series(data, cfg, "waiting", "traffic")
        if len(w):
            ax.plot(_hours(w.index), w.to_numpy(), color=colours[cfg], lw=0.9, ls="--",
                    label=f"{cfg} waiting to enter")
    ax.set_xlabel("time (h)")
    ax.set_ylabel("aircraft (mean over seeds)")
    ax.set_title(f"{data.label}: aircraft in the airspace over time", fontsize=10)
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=7, ncol=2)
    return save_figure(fig, path)


def fig_travel(summaries: Sequence[tuple[str, pd.DataFrame]], colours: Mapping[str, Any],
               path: Path) -> Path:
    """Mean travel time of arrived aircraft per configuration with 95% CIs (pooled over
    aircraft, and over per-seed means)."""
    fig = new_figure(max(5.0, 1.1 * sum(len(s) for _, s in summaries) + 2.0), 4.2)
    ax = fig.add_subplot()
    x = 0.0
    ticks, labels = [], []
    for label, summ in summaries:
        for row in summ.itertuples(index=False):
            c = colours.get(row.config, "k")
            for off, m, lo, hi, mk in (
                    (-0.12, row.travel_mean_s, row.travel_ci_lo_s, row.travel_ci_hi_s, "o"),
                    (0.12, row.travel_seed_mean_s, row.travel_seed_ci_lo_s,
                     row.travel_seed_ci_hi_s, "s")):
                if not np.isfinite(m):
                    continue
                err = np.array([[m - lo], [hi - m]]) if np.isfinite(lo) else None
                ax.errorbar([x + off], [m], yerr=err, fmt=mk, color=c, capsize=4, ms=6,
                            mfc=c if mk == "o" else "white")
            ticks.append(x)
            name = row.config if len(summaries) == 1 else f"{label}\n{row.config}"
            labels.append(f"{name}\n({row.arrived}/{row.aircraft} arrived)")
            x += 1.0
        x += 0.5
    ax.set_xticks(ticks, labels, fontsize=7)
    ax.set_ylabel("mean travel time (s)")
    ax.set_title("Mean travel time of arrived aircraft, 95% t-intervals\n"
                 "(circles: pooled over aircraft; squares: over per-seed means)", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    if ticks:
        from matplotlib.lines import Line2D

        proxies = [Line2D([], [], color="0.3", marker="o", ls="", label="pooled aircraft"),
                   Line2D([], [], color="0.3", marker="s", mfc="white", ls="",
                          label="per-seed means")]
        # beside the axes: inside, it covered the error bars of the last configuration
        ax.legend(handles=proxies, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return save_figure(fig, path)


RUN_OUTCOMES = (("complete", "#4c9a2a"), ("gridlock", "#c0392b"), ("stalled", "#e67e22"),
                ("max_time", "#8e44ad"), ("failed", "#7f8c8d"))


def fig_statuses(data: StudyData, path: Path) -> Path:
    """How the runs of each configuration ended: complete, gridlock, stalled, max_time
    (finished runs) and failed (error, interrupted, not run), stacked per configuration."""
    cfgs = data.configs
    fig = new_figure(7.0, 1.2 + 0.45 * max(1, len(cfgs)))
    ax = fig.add_subplot()
    runs = data.runs
    left = np.zeros(len(cfgs))
    for name, colour in RUN_OUTCOMES:
        counts = []
        for cfg in cfgs:
            r = runs[runs["config"] == cfg]
            counts.append(int((~r["ok"]).sum()) if name == "failed"
                          else int((r["ok"] & (r["status"] == name)).sum()))
        counts_a = np.array(counts, dtype=float)
        ax.barh(range(len(cfgs)), counts_a, left=left, color=colour, label=name, height=0.6)
        for y, (x0, w) in enumerate(zip(left, counts_a, strict=True)):
            if w:
                ax.text(x0 + w / 2, y, str(int(w)), ha="center", va="center", fontsize=7,
                        color="white")
        left += counts_a
    ax.set_yticks(range(len(cfgs)), cfgs, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("runs")
    ax.set_title("How the runs ended", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return save_figure(fig, path)


ENTROPY_VARIANTS = (("entropy", "cumulative map"), ("entropy_weighted", "count-weighted"),
                    ("entropy_windowed", "windowed map"))


def fig_entropy(data: StudyData, colours: Mapping[str, Any], path: Path) -> Path:
    """Airspace entropy over time (three variants, docs/model.md section 9), mean over seeds."""
    fig = new_figure(11.0, 3.6)
    axes = fig.subplots(1, 3)
    for ax, (col, name) in zip(axes, ENTROPY_VARIANTS, strict=True):
        for cfg in data.configs:
            s = mean_series(data, cfg, col, "hold")
            if len(s):
                ax.plot(_hours(s.index), s.to_numpy(), color=colours[cfg], lw=1.3, label=cfg)
        ax.set_title(f"{name}", fontsize=9)
        ax.set_xlabel("time (h)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("airspace entropy (bits)")
    if axes[0].lines:
        axes[0].legend(fontsize=7)
    fig.suptitle(f"{data.label}: airspace entropy over time (mean over seeds; a finished "
                 f"run holds its last value)", fontsize=10)
    return save_figure(fig, path)


def fig_kt(data: StudyData, colours: Mapping[str, Any], path: Path) -> Path:
    """Per configuration: aircraft in the airspace (left axis) and mean k_t of the
    aircraft in the airspace (right axis), means over seeds."""
    cfgs = data.configs
    ncol = min(3, len(cfgs))
    nrow = math.ceil(len(cfgs) / ncol)
    fig = new_figure(4.0 * ncol, 3.0 * nrow)
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, cfg in zip(axes, cfgs, strict=False):
        tr = mean_series(data, cfg, "in_airspace", "traffic")
        kt = mean_series(data, cfg, "mean_kt", "nan")
        if len(tr):
            ax.fill_between(_hours(tr.index), tr.to_numpy(), color="0.85", lw=0)
            ax.plot(_hours(tr.index), tr.to_numpy(), color="0.5", lw=0.8)
        ax.set_ylabel("aircraft in airspace", fontsize=8)
        ax.set_xlabel("time (h)", fontsize=8)
        ax2 = ax.twinx()
        if len(kt):
            ax2.plot(_hours(kt.index), kt.to_numpy(), color=colours[cfg], lw=1.3)
        ax2.set_ylabel("mean k_t", fontsize=8, color=colours[cfg])
        # a margin below 0, so that a k_t of 0 (fixed k_t = 0) is a visible line, not the
        # axis itself; at least 0 to 0.5, so that a constant is not blown up to the axis
        vals = kt.to_numpy(float) if len(kt) else np.array([])
        hi = max(float(np.nanmax(vals)) if np.isfinite(vals).any() else 0.0, 0.5)
        ax2.set_ylim(-0.06 * hi, 1.08 * hi)
        ax.set_title(cfg, fontsize=9)
        ax.tick_params(labelsize=7)
        ax2.tick_params(labelsize=7)
    for ax in axes[len(cfgs):]:
        ax.set_visible(False)
    fig.suptitle(f"{data.label}: k_t over time beside the traffic (means over seeds)",
                 fontsize=10)
    return save_figure(fig, path)


def pattern_counts(traversals: pd.DataFrame) -> pd.DataFrame:
    """Cumulative count of every used (cell, entry edge, exit edge) pair."""
    if not len(traversals):
        return pd.DataFrame(columns=["q", "r", "entry_edge", "exit_edge", "n"])
    return (traversals.groupby(["q", "r", "entry_edge", "exit_edge"]).size()
            .rename("n").reset_index())


def _curve(grid: HexGrid, c: int, i: int, j: int, m: int = 24) -> np.ndarray:
    """Points of the drawn path of pair (i, j) of cell c: a quadratic Bezier from the
    entry-edge midpoint to the exit-edge midpoint pulled towards the centre; a U-turn is
    a loop into the cell and back."""
    t = np.linspace(0.0, 1.0, m)[:, None]
    p0 = grid.midpoints[c, i]
    p2 = grid.midpoints[c, j]
    ctr = grid.centres[c]
    if i != j:
        return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * ctr + t**2 * p2
    v = (ctr - p0) * 1.2
    rot = np.radians(35.0)
    rm = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    c1, c2 = p0 + rm @ v, p0 + rm.T @ v
    return ((1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c1 + 3 * (1 - t) * t**2 * c2
            + t**3 * p0)


def hex_axes(ax, grid: HexGrid) -> None:
    """Axes that frame the whole grid, in miles, at equal scale."""
    v = grid.vertices.reshape(-1, 2)
    pad = grid.edge_miles * 0.5
    ax.set_xlim(v[:, 0].min() - pad, v[:, 0].max() + pad)
    ax.set_ylim(v[:, 1].min() - pad, v[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mi)")
    ax.set_ylabel("y (mi)")


def fig_pattern(grid: HexGrid, counts: pd.DataFrame, title: str, path: Path,
                closed: Sequence[tuple[int, int]] = ()) -> Path:
    """The pattern map of one run: each used pair drawn from its entry-edge midpoint to
    its exit-edge midpoint, width (and colour) growing with its cumulative count."""
    from matplotlib import colormaps
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.colors import Normalize

    fig = new_figure(7.0, 6.4)
    ax = fig.add_subplot()
    closed_set = {tuple(c) for c in closed}
    faces = ["0.8" if tuple(map(int, grid.cells[k])) in closed_set else "white"
             for k in range(grid.n_cells)]
    ax.add_collection(PolyCollection(list(grid.vertices), facecolors=faces, edgecolors="0.65",
                                     linewidths=0.6))
    if len(counts):
        cnt = counts.sort_values("n")
        nmax = float(cnt["n"].max())
        segs, widths, vals = [], [], []
        for row in cnt.itertuples(index=False):
            c = grid.index.get((int(row.q), int(row.r)))
            if c is None:
                continue
            segs.append(_curve(grid, c, int(row.entry_edge), int(row.exit_edge)))
            widths.append(0.4 + 5.0 * math.sqrt(row.n / nmax))
            vals.append(row.n)
        cmap = colormaps["viridis_r"]
        norm = Normalize(vmin=0, vmax=nmax)
        lc = LineCollection(segs, linewidths=widths, colors=cmap(norm(np.array(vals, float))),
                            capstyle="round", joinstyle="round", alpha=0.85)
        ax.add_collection(lc)
        from matplotlib.cm import ScalarMappable

        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.7,
                     label="traversals of the pair (whole run)")
    hex_axes(ax, grid)
    ax.set_title(title, fontsize=10)
    return save_figure(fig, path)


def _run_grid(run_dir: Path) -> tuple[HexGrid, tuple[tuple[int, int], ...]]:
    try:
        data = load_toml(run_dir / RESOLVED_CONFIG)
        data.pop("versions", None)
        data.pop("network", None)
        sc = scenario_from_dict(data)
    except ConfigError as exc:
        raise ReportError(f"{run_dir}: {exc}") from None
    return sc.make_grid(), sc.grid.closed


def pattern_run(data: StudyData, config: str) -> int | None:
    """The seed whose pattern map is drawn: the lowest seed with a finished run."""
    seeds = sorted(int(s) for s in data.ok_runs(config)["seed"])
    return seeds[0] if seeds else None


# -- the report -------------------------------------------------------------------

@dataclass
class Report:
    out: Path
    html: Path
    tables: list[Path]
    figures: list[Path]
    summary: pd.DataFrame
    tests: pd.DataFrame
    cross_tests: pd.DataFrame | None
    studies: list[StudyData] = field(default_factory=list)



def _study_figures(d: StudyData, colours: Mapping[str, Any], figd: Path) -> dict[str, Any]:
    """One study's figures: statuses, traffic, entropy, k_t and each configuration's
    pattern map (of its lowest seed with a finished run)."""
    f: dict[str, Any] = {
        "statuses": fig_statuses(d, figd / f"{d.label}-statuses.png"),
        "traffic": fig_traffic(d, colours, figd / f"{d.label}-traffic.png"),
        "entropy": fig_entropy(d, colours, figd / f"{d.label}-entropy.png"),
        "kt": fig_kt(d, colours, figd / f"{d.label}-kt.png"),
        "pattern": {},
    }
    for cfg in d.configs:
        seed = pattern_run(d, cfg)
        if seed is None:
            continue
        rd = study_run_dir(d.dir, cfg, seed)
        try:
            trav = pd.read_parquet(rd / "traversals.parquet")
        except (OSError, ValueError):
            continue
        grid, closed = _run_grid(rd)
        f["pattern"][cfg] = fig_pattern(
            grid, pattern_counts(trav),
            f"{d.label} / {cfg}, seed {seed}: traffic pattern map",
            figd / f"{d.label}-pattern-{cfg}.png", closed)
    return f


def write_report(study_dirs: Sequence[str | Path], out: str | Path | None = None, *,
                 reference: str | None = None) -> Report:
    """Tables (CSV), figures (PNG) and ``report.html`` for one study folder, or two side by
    side (e.g. a study and its limited twin). Default folder: ``STUDY_DIR/report``."""
    dirs = [Path(d) for d in study_dirs]
    if not 1 <= len(dirs) <= 2:
        raise ReportError(f"give one or two study folders, got {len(dirs)}")
    datas = [load_study_data(d) for d in dirs]
    if len(datas) == 2 and datas[0].label == datas[1].label:
        datas[0].label += "-1"
        datas[1].label += "-2"
    for d in datas:
        if d.study.kind == "calibration":
            raise ReportError(f"{d.dir}: a calibration study; use hexbridge calibrate "
                              f"{d.dir} --fit-only")
    outd = Path(out) if out is not None else dirs[0] / "report"
    figd = report_folders(outd)
    names: list[str] = []
    for d in datas:
        names += [c for c in d.configs if c not in names]
    colours = config_colours(names)
    summaries, tests, figures = [], [], []
    per_study_figs: list[dict[str, Any]] = []
    for d in datas:
        ref = reference if reference is not None else d.study.reference
        if reference is not None and reference not in d.configs:
            raise ReportError(f"--reference {reference!r}: not a configuration of {d.label} "
                              f"({', '.join(d.configs)})")
        summ = summary_table(d)
        summ.insert(0, "study", d.label)
        summaries.append(summ)
        tt = comparison_table(d, ref)
        tt.insert(0, "study", d.label)
        tests.append(tt)
        f = _study_figures(d, colours, figd)
        figures += [f["statuses"], f["traffic"], f["entropy"], f["kt"],
                    *f["pattern"].values()]
        per_study_figs.append(f)
    travel_png = fig_travel([(d.label, s) for d, s in zip(datas, summaries, strict=True)],
                            colours, figd / "travel.png")
    figures.insert(0, travel_png)
    summary = pd.concat(summaries, ignore_index=True)
    tests_df = pd.concat(tests, ignore_index=True)
    cross = cross_comparison_table(datas[0], datas[1]) if len(datas) == 2 else None
    runs = pd.concat([d.runs.assign(study=d.label) for d in datas], ignore_index=True)
    runs = runs[["study", *[c for c in runs.columns if c != "study"]]]
    tables = [outd / "summary.csv", outd / "tests.csv", outd / "runs.csv"]
    atomic_write_text(tables[0], summary.to_csv(index=False))
    atomic_write_text(tables[1], tests_df.to_csv(index=False))
    atomic_write_text(tables[2], runs.drop(columns=["run_dir"], errors="ignore")
                      .to_csv(index=False))
    if cross is not None:
        tables.append(outd / "tests-across.csv")
        atomic_write_text(tables[-1], cross.to_csv(index=False))
    page = _html(datas, summary, tests_df, cross, runs, travel_png, per_study_figs)
    page = _with_classes(datas, outd, tables, page)
    from .mfd import study_mfd  # the MFD per configuration: figure, CSVs, a section

    mfd_html, mfd_tables, mfd_figs = study_mfd(datas, outd, figd)
    tables += mfd_tables
    figures += mfd_figs
    page = page.replace("</body></html>", mfd_html + "\n</body></html>")
    html_path = outd / "report.html"
    atomic_write_text(html_path, page)
    return Report(outd, html_path, tables, figures, summary, tests_df, cross, datas)


def _with_classes(datas: Sequence[StudyData], outd: Path, tables: list[Path],
                  page: str) -> str:
    """A fleet of several classes (docs/model.md, Extensions): ``classes.csv`` and a section of the
    page with travel time and holds by class (:mod:`.fleet`)."""
    from .fleet import class_html, class_table, has_classes

    ac = pd.concat([d.aircraft.assign(study=d.label) for d in datas], ignore_index=True)
    if not has_classes(ac):
        return page
    tab = pd.concat([class_table(d.aircraft).assign(study=d.label) for d in datas],
                    ignore_index=True)
    tab = tab[["study", *[c for c in tab.columns if c != "study"]]]
    tables.append(outd / "classes.csv")
    atomic_write_text(tables[-1], tab.to_csv(index=False))
    return page.replace("</body></html>", class_html(tab) + "\n</body></html>")


# -- HTML -------------------------------------------------------------------------

SUMMARY_LEGEND = [
    ("runs", "runs scheduled; runs_ok finished (complete, gridlock, stalled or max_time); "
             "complete, gridlock, stalled and max_time count the finished runs that stopped "
             "that way (gridlock: no aircraft changed cell for end.gridlock_s; stalled: none "
             "entered or left the airspace for end.stall_s); failed = error, interrupted or "
             "not run (left out of every statistic)"),
    ("aircraft", "aircraft of the finished runs; never_arrived: still in the airspace or "
                 "waiting at the run end; never_entered: still waiting at the run end"),
    ("travel (pooled)", "mean travel time (exit - entry) of the arrived aircraft, 95% "
                        "t-interval over those aircraft"),
    ("travel (per seed)", "mean over seeds of each run's mean travel time of arrived "
                          "aircraft, 95% t-interval over n_seeds runs"),
    ("entry delay", "mean entry - release of the aircraft that entered; 'all' also counts "
                    "aircraft never admitted, up to the run end"),
    ("time in airspace", "mean time in the airspace of every aircraft that entered, the "
                         "non-arrived ones counted up to the run end"),
    ("entropy", "airspace entropy in bits at the last sample of each run (cumulative, "
                "count-weighted, windowed map), mean over runs"),
]


def _fmt(v: Any, col: str) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "&ndash;"
        if col.endswith("_p") or "_p_" in col:
            return f"{v:.3g}" if v >= 1e-4 else f"{v:.1e}"
        if "rel_diff" in col:
            return f"{100 * v:+.1f}%"
        if col.endswith("_t"):
            return f"{v:.2f}"
        return f"{v:,.1f}"
    return html.escape(str(v))


def html_table(df: pd.DataFrame, cols: Sequence[str] | None = None,
           headers: Mapping[str, str] | None = None) -> str:
    cols = list(cols or df.columns)
    headers = dict(headers or {})
    # a header may wrap at its spaces and after its underscores (narrow windows)
    head = "".join(f"<th>{html.escape(headers.get(c, c)).replace('_', '_<wbr>')}</th>"
                   for c in cols)
    body = []
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if isinstance(v, str) and v.startswith("<span"):
                cells.append(f"<td>{v}</td>")
            else:
                cells.append(f"<td>{_fmt(v, c)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")


def _ci(lo: float, hi: float) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "<span>&ndash;</span>"
    return f"<span>{lo:,.1f} &ndash; {hi:,.1f}</span>"


def html_img(path: Path, alt: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def report_folders(outd: Path) -> Path:
    """Create a report folder and its ``figures/`` folder (returned); one line if that
    cannot be done. Every report (study, audit, run) starts here."""
    figd = outd / "figures"
    try:
        figd.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"--out {outd}: cannot create the report folder ({exc.strerror})") \
            from None
    return figd


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:1.5em;
color:#222;max-width:1500px}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ccc}
h3{font-size:1em}
table{border-collapse:collapse;font-size:.8em;margin:.5em 0}
th,td{border:1px solid #ccc;padding:2px 4px;text-align:right;white-space:nowrap}
th{background:#f0f0f0;white-space:normal;vertical-align:bottom}
td:first-child,td:nth-child(2){text-align:left}
code{overflow-wrap:anywhere}
@media (max-width:900px){body{margin:.8em}}
.cols{display:grid;grid-template-columns:repeat(var(--n),minmax(0,1fr));gap:1em}
img{max-width:100%;height:auto;border:1px solid #eee}
figure{margin:0}figcaption{font-size:.8em;color:#555}
.note{font-size:.85em;color:#444}dt{font-weight:600;font-size:.85em}dd{font-size:.85em}
"""


def _html(datas: Sequence[StudyData], summary: pd.DataFrame, tests: pd.DataFrame,
          cross: pd.DataFrame | None, runs: pd.DataFrame, travel_png: Path,
          figs: Sequence[Mapping[str, Any]]) -> str:
    """The report page: what was run, the summary, the tests, the figures, the runs."""
    n = len(datas)
    parts = [*_html_head(datas), *_html_summary(summary, n, travel_png),
             *_html_tests(datas, tests, cross), *_html_figures(datas, figs),
             *_html_runs(runs, n), "</body></html>"]
    return "\n".join(parts)


def _html_head(datas: Sequence[StudyData]) -> list[str]:
    title = " | ".join(d.label for d in datas)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>hexbridge report: "
             f"{html.escape(title)}</title><style>{CSS}</style></head><body>",
             f"<h1>hexbridge report: {html.escape(title)}</h1>",
             f"<p class='note'>hexbridge {__version__}, written "
             f"{time.strftime('%Y-%m-%d %H:%M:%S')} from the run tables of "
             + ", ".join(f"<code>{html.escape(str(d.dir))}</code>" for d in datas) + ".</p>"]
    for d in datas:
        st = d.study
        seeds = ", ".join(map(str, st.seeds))
        ok = int(d.runs["ok"].sum())
        parts.append(f"<p><b>{html.escape(d.label)}</b>: {html.escape(st.description)} "
                     f"&mdash; {len(st.configs)} configurations x {len(st.seeds)} seeds "
                     f"({html.escape(seeds)}); {ok} of {len(d.runs)} runs finished.</p>")
        if d.study_running and d.pending:
            parts.append(f"<p class='note'><b>Still running:</b> the study was running when "
                         f"this report was written; {d.pending} runs were not finished yet "
                         f"({d.running} of them running) and are left out.</p>")
        if d.damaged:
            parts.append(f"<p class='note'><b>Refused:</b> {len(d.damaged)} finished runs whose "
                         f"files no longer match their run.json (left out; the next "
                         f"<code>hexbridge study</code> runs them again): "
                         + "; ".join(html.escape(x) for x in d.damaged) + "</p>")
        codes = code_versions(d)
        if len(codes) > 1:
            parts.append(f"<p class='note'><b>Warning:</b> the runs of {html.escape(d.label)} "
                         f"were made by {len(codes)} different versions of the hexbridge "
                         f"sources ({html.escape(', '.join(codes))}; column <code>code</code> "
                         f"of the runs table). Rerun the study in a fresh folder to compare "
                         f"like with like.</p>")
    if len(datas) == 2:
        a, b = (code_versions(d) for d in datas)
        if a and b and set(a) != set(b):
            parts.append(f"<p class='note'><b>Note:</b> the two studies were run by different "
                         f"versions of the hexbridge simulation sources ({', '.join(a)} and "
                         f"{', '.join(b)}).</p>")
    return parts


def _html_summary(summary: pd.DataFrame, n: int, travel_png: Path) -> list[str]:
    parts: list[str] = []
    s = summary.copy()
    s["travel_ci"] = [_ci(lo, hi) for lo, hi in zip(s["travel_ci_lo_s"], s["travel_ci_hi_s"],
                                                     strict=True)]
    s["travel_seed_ci"] = [_ci(lo, hi) for lo, hi in zip(s["travel_seed_ci_lo_s"],
                                                          s["travel_seed_ci_hi_s"], strict=True)]
    # three narrow tables rather than one of 23 columns: each fits an 800 px window
    groups = [
        ("Runs and aircraft", ["runs", "runs_ok", "complete", "gridlock", "stalled",
                               "max_time", "failed", "aircraft", "never_arrived",
                               "never_entered"]),
        ("Travel time of the arrived aircraft", ["travel_mean_s", "travel_ci",
                                                 "travel_seed_mean_s", "travel_seed_ci",
                                                 "n_seeds"]),
        ("Delays and order", ["entry_delay_mean_s", "entry_delay_all_mean_s",
                              "time_in_airspace_mean_s", "entropy_final",
                              "entropy_weighted_final", "entropy_windowed_final"]),
    ]
    keys = ["config"] if n == 1 else ["study", "config"]
    heads = {"travel_mean_s": "travel mean (pooled, s)", "travel_ci": "95% CI (pooled)",
             "travel_seed_mean_s": "travel mean (per seed, s)",
             "travel_seed_ci": "95% CI (per seed)", "entry_delay_mean_s": "entry delay (s)",
             "entry_delay_all_mean_s": "entry delay all (s)",
             "time_in_airspace_mean_s": "time in airspace (s)",
             "entropy_final": "entropy (bits)", "entropy_weighted_final": "weighted entropy",
             "entropy_windowed_final": "windowed entropy"}
    parts.append("<h2>Summary per configuration</h2>")
    for title, cols in groups:
        parts += [f"<h3>{html.escape(title)}</h3>", html_table(s, keys + cols, heads)]
    parts.append("<dl>")
    parts += [f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in SUMMARY_LEGEND]
    parts.append("</dl>")
    parts.append(f"<figure>{html_img(travel_png, 'mean travel time')}<figcaption>Mean travel time "
                 f"of the arrived aircraft of the finished runs with 95% t-intervals; the "
                 f"labels give arrived/all aircraft (never-arrived aircraft have no travel "
                 f"time).</figcaption></figure>")
    return parts


def _html_tests(datas: Sequence[StudyData], tests: pd.DataFrame,
                cross: pd.DataFrame | None) -> list[str]:
    parts: list[str] = []
    # two narrow tables per comparison (pooled: Welch; per seed: paired, Wilcoxon)
    welch = ["a", "b", "n_a", "n_b", "mean_a_s", "mean_b_s", "diff_s", "rel_diff", "welch_t",
             "welch_p", "welch_p_holm"]
    paired = ["a", "b", "n_paired", "paired_rel_diff", "paired_t", "paired_p",
              "paired_p_holm", "wilcoxon_p"]

    def both(t: pd.DataFrame) -> str:
        return html_table(t, welch, theads) + html_table(t, paired, theads)

    theads = {"mean_a_s": "mean a (s)", "mean_b_s": "mean b (s)", "diff_s": "b - a (s)",
              "rel_diff": "b/a - 1", "welch_p_holm": "welch_p (Holm)", "n_paired": "seeds",
              "paired_rel_diff": "per-seed b/a - 1", "paired_p_holm": "paired_p (Holm)"}
    parts.append("<h2>Significance tests (travel time of arrived aircraft)</h2>")
    parts.append("<p class='note'>b against a. Welch's t-test (unequal variances) on the "
                 "pooled travel times of the arrived aircraft; paired t-test and Wilcoxon "
                 "signed-rank test on per-seed mean travel times over the seeds both "
                 "configurations finished (the same seed gives the same origin/destination "
                 "draws). Holm adjusts for the comparisons within each table.</p>")
    for d in datas:
        t = tests[tests["study"] == d.label]
        ref = d.study.reference
        parts.append(f"<h3>{html.escape(d.label)}"
                     + (f" (against {html.escape(ref)})" if ref and len(t)
                        and (t["a"] == ref).all() else " (every pair)") + "</h3>")
        parts.append(both(t) if len(t) else "<p>no pair to test</p>")
    if cross is not None and len(cross):
        parts.append(f"<h3>{html.escape(datas[1].label)} against {html.escape(datas[0].label)}"
                     f" (same configuration, same seeds)</h3>")
        parts.append(both(cross))
    return parts


def _html_figures(datas: Sequence[StudyData], figs: Sequence[Mapping[str, Any]]) -> list[str]:
    n = len(datas)
    parts: list[str] = []
    parts.append("<h2>Figures</h2>")

    def row(key: str, caption: str) -> None:
        parts.append(f"<h3>{html.escape(caption)}</h3><div class='cols' style='--n:{n}'>")
        for d, f in zip(datas, figs, strict=True):
            parts.append(f"<figure>{html_img(f[key], key)}<figcaption>{html.escape(d.label)}"
                         f"</figcaption></figure>")
        parts.append("</div>")

    row("statuses", "How the runs ended (complete, gridlock, stalled, max_time; failed runs "
                    "are left out of every statistic)")
    row("traffic", "Aircraft in the airspace over time (mean over the finished runs; after a "
                   "complete run ends it counts 0, a gridlocked, stalled or timed-out run keeps "
                   "its last value); dashed: aircraft waiting to enter")
    row("entropy", "Airspace entropy over time")
    row("kt", "Mean k_t of the aircraft in the airspace beside the traffic")
    parts.append("<h3>Pattern maps (one run per configuration: its lowest finished seed; "
                 "line width and colour grow with the pair's cumulative count)</h3>")
    names: list[str] = []
    for d in datas:
        names += [c for c in d.configs if c not in names]
    for cfg in names:
        parts.append(f"<div class='cols' style='--n:{n}'>")
        for d, f in zip(datas, figs, strict=True):
            p = f["pattern"].get(cfg)
            parts.append(f"<figure>{html_img(p, cfg)}<figcaption>{html.escape(d.label)} / "
                         f"{html.escape(cfg)}</figcaption></figure>" if p is not None
                         else "<figure><figcaption>no finished run</figcaption></figure>")
        parts.append("</div>")
    return parts


def _html_runs(runs: pd.DataFrame, n: int) -> list[str]:
    parts: list[str] = []
    rcols = ["study", "config", "seed", "status", "aircraft", "arrived", "end_s", "wall_s",
             "code", "error"]
    if n == 1:
        rcols.remove("study")
    rcols = [c for c in rcols if c in runs]
    parts.append("<h2>Runs</h2><details><summary>every run of the study table "
                 f"({len(runs)})</summary>{html_table(runs, rcols)}</details>")
    return parts
