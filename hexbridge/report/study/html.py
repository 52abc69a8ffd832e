"""The study report page: it lays out the tables and figures it is given (what was
run, the summary, the tests, the figures, the runs) and computes nothing."""

from __future__ import annotations

import html
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ..._version import __version__
from ..html import CSS, _ci, _fmt, html_img, html_table, plural, refused_note
from .data import StudyData, code_versions
from .tables import MIN_SEEDS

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


def _html(datas: Sequence[StudyData], summary: pd.DataFrame, tests: pd.DataFrame,
          cross: pd.DataFrame | None, runs: pd.DataFrame, travel_png: Path,
          figs: Sequence[Mapping[str, Any]]) -> str:
    """The report page: what was run, the summary, the tests, the figures, the runs."""
    n = len(datas)
    parts = [*_html_head(datas), *_html_few_seeds(tests, cross),
             *_html_summary(summary, n, travel_png),
             *_html_tests(datas, tests, cross), *_html_figures(datas, figs),
             *_html_runs(runs, n), "</body></html>"]
    return "\n".join(parts)


FEW_SEEDS_MARK = "&dagger;"


def _few_seeds(t: pd.DataFrame | None) -> pd.DataFrame:
    if t is None or "few_seeds" not in t:
        return pd.DataFrame()
    return t[t["few_seeds"].astype(bool)]


def _html_few_seeds(tests: pd.DataFrame, cross: pd.DataFrame | None) -> list[str]:
    """At the top of the page: the comparisons made on fewer than 3 seeds, and what their
    one test is worth."""
    few = pd.concat([_few_seeds(tests), _few_seeds(cross)], ignore_index=True)
    if not len(few):
        return []
    n_all = len(tests) + (len(cross) if cross is not None else 0)
    seeds = sorted({int(s) for s in few["n_paired"]})
    runs = " or ".join({0: "no run", 1: "one run", 2: "two runs"}[s] for s in seeds)
    return [f"<p class='note'><b>Fewer than {MIN_SEEDS} seeds:</b> {len(few)} of "
            f"{n_all} {'comparison rests' if len(few) == 1 else 'comparisons rest'} on "
            f"{' or '.join(map(str, seeds))} {'seed' if seeds == [1] else 'seeds'} that both "
            f"configurations finished. Their per-seed tests (paired t, Wilcoxon) are not "
            f"made (&ndash;). Their Welch p ({FEW_SEEDS_MARK}) pools the aircraft of "
            f"{runs} per configuration as if "
            f"each aircraft were an independent sample; the aircraft of one run share its "
            f"traffic, so that p is far too small and says nothing about the configurations "
            f"beyond these runs. Run at least {MIN_SEEDS} seeds to test them.</p>"]


def _marked(t: pd.DataFrame) -> pd.DataFrame:
    """The Welch p-values of comparisons on too few seeds, marked."""
    t = t.copy()
    few = t["few_seeds"].astype(bool) if "few_seeds" in t else pd.Series(False, t.index)
    for col in ("welch_p", "welch_p_holm"):
        t[col] = [f"<span>{_fmt(v, col)}&nbsp;{FEW_SEEDS_MARK}</span>" if f else v
                  for v, f in zip(t[col], few, strict=True)]
    return t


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
                     f"&mdash; {len(st.configs)} configurations x {plural(len(st.seeds), 'seed')} "
                     f"({html.escape(seeds)}); {ok} of {len(d.runs)} runs finished.</p>")
        if d.study_running and d.pending:
            parts.append(f"<p class='note'><b>Still running:</b> the study was running when "
                         f"this report was written; {d.pending} runs were not finished yet "
                         f"({d.running} of them running) and are left out.</p>")
        if d.damaged:
            parts.append(refused_note(d.damaged))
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
        return html_table(_marked(t), welch, theads) + html_table(t, paired, theads)

    theads = {"mean_a_s": "mean a (s)", "mean_b_s": "mean b (s)", "diff_s": "b - a (s)",
              "rel_diff": "b/a - 1", "welch_p_holm": "welch_p (Holm)", "n_paired": "seeds",
              "paired_rel_diff": "per-seed b/a - 1", "paired_p_holm": "paired_p (Holm)"}
    parts.append("<h2>Significance tests (travel time of arrived aircraft)</h2>")
    parts.append("<p class='note'>b against a. Welch's t-test (unequal variances) on the "
                 "pooled travel times of the arrived aircraft; paired t-test and Wilcoxon "
                 "signed-rank test on per-seed mean travel times over the seeds both "
                 "configurations finished (the same seed gives the same origin/destination "
                 f"draws; not made with fewer than {MIN_SEEDS} such seeds). Holm adjusts "
                 "for the comparisons within each table.</p>")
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
                 "line width, darkness and opacity grow with the pair's cumulative count)</h3>")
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
