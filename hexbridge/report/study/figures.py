"""The figures of a study report, drawn from its tables: mean travel time with
intervals, how the runs ended, traffic, entropy and k_t over time (means over seeds)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..figures import _hours, new_figure, save_figure
from .data import StudyData
from .tables import mean_series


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
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # runs are counted: 0, 1, 2...
    ax.set_title("How the runs ended", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return save_figure(fig, path)


ENTROPY_VARIANTS = (("entropy", "cumulative map"), ("entropy_weighted", "count-weighted"),
                    ("entropy_windowed", "windowed map"))
# the unit of each variant's axis: the count-weighted entropy sums bits over traversals
ENTROPY_UNITS = {"entropy": "airspace entropy (bits)",
                 "entropy_weighted": "weighted entropy (bits x traversals)",
                 "entropy_windowed": "windowed entropy (bits)"}


def fig_entropy(data: StudyData, colours: Mapping[str, Any], path: Path) -> Path:
    """Airspace entropy over time (three variants, SPEC section 8), mean over seeds."""
    fig = new_figure(11.0, 3.6)
    axes = fig.subplots(1, 3)
    for ax, (col, name) in zip(axes, ENTROPY_VARIANTS, strict=True):
        for cfg in data.configs:
            s = mean_series(data, cfg, col, "hold")
            if len(s):
                ax.plot(_hours(s.index), s.to_numpy(), color=colours[cfg], lw=1.3, label=cfg)
        ax.set_title(f"{name}", fontsize=9)
        ax.set_xlabel("time (h)")
        ax.set_ylabel(ENTROPY_UNITS[col], fontsize=8)
        ax.grid(alpha=0.3)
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
