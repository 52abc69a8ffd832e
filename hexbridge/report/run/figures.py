"""The figures of the run report, each drawn from the run's tables
(:mod:`.data`) into one PNG."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..figures import _hours, new_figure, save_figure
from ..pattern import hex_axes
from ..study.figures import ENTROPY_VARIANTS
from .data import _Run, holds_per_cell, kt_spread


def fig_traffic(run: _Run, path: Path) -> Path:
    """Aircraft in the airspace, holding and waiting to enter, and arrived so far."""
    ts = run.tables["timeseries"].drop_duplicates("t_s", keep="last").sort_values("t_s")
    fig = new_figure(8.0, 4.0)
    ax = fig.add_subplot()
    t = _hours(ts["t_s"])
    ax.plot(t, ts["in_airspace"], color="C0", lw=1.4, label="in the airspace")
    if "holding" in ts:
        ax.plot(t, ts["holding"], color="C3", lw=0.9, label="holding (in the airspace)")
    ax.plot(t, ts["waiting"], color="C1", lw=1.2, ls="--", label="waiting to enter (released)")
    ax.set_xlabel("time (h)")
    ax.set_ylabel("aircraft")
    ax.grid(alpha=0.3)
    if "arrived" in ts:
        ax2 = ax.twinx()
        ax2.plot(t, ts["arrived"], color="0.5", lw=0.9, ls=":", label="arrived (cumulative)")
        ax2.set_ylabel("arrived (cumulative)", color="0.4")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper left")
    else:
        ax.legend(fontsize=7)
    ax.set_title(f"{run.label}: aircraft over time", fontsize=10)
    return save_figure(fig, path)


def fig_kt(run: _Run, path: Path) -> Path:
    """k_t of the aircraft in the airspace over time: mean, 10-90% band, min-max band."""
    ts = run.tables["timeseries"].drop_duplicates("t_s", keep="last").sort_values("t_s")
    sp = kt_spread(run, ts["t_s"].to_numpy(float))
    fig = new_figure(8.0, 4.0)
    ax = fig.add_subplot()
    t = _hours(sp["t_s"])
    ax.fill_between(t, sp["min"], sp["max"], color="C2", alpha=0.15, lw=0, label="min - max")
    ax.fill_between(t, sp["p10"], sp["p90"], color="C2", alpha=0.35, lw=0,
                    label="10% - 90% of the aircraft")
    ax.plot(t, ts["mean_kt"], color="C2", lw=1.4, label="mean (timeseries.mean_kt)")
    vals = sp[["min", "max"]].to_numpy(float)
    hi = max(float(np.nanmax(vals)) if np.isfinite(vals).any() else 0.0, 0.5)
    ax.set_ylim(-0.06 * hi, 1.08 * hi)  # a k_t of 0 is a visible line, not the axis
    ax.set_xlabel("time (h)")
    ax.set_ylabel("k_t")
    ax.grid(alpha=0.3)
    # beside the axes: inside, it covered the k_t of the first hour (the paper run's rise)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"{run.label}: k_t of the aircraft in the airspace", fontsize=10)
    return save_figure(fig, path)


def fig_entropy(run: _Run, path: Path) -> Path:
    ts = run.tables["timeseries"].drop_duplicates("t_s", keep="last").sort_values("t_s")
    fig = new_figure(11.0, 3.4)
    axes = fig.subplots(1, 3)
    for ax, (col, name), unit in zip(axes, ENTROPY_VARIANTS,
                                     ("bits", "bits x traversals", "bits"), strict=True):
        if col in ts:
            ax.plot(_hours(ts["t_s"]), ts[col], color="C4", lw=1.3)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("time (h)")
        ax.set_ylabel(unit, fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{run.label}: airspace entropy over time", fontsize=10)
    return save_figure(fig, path)


def fig_histograms(run: _Run, path: Path) -> Path:
    ac = run.tables["aircraft"]
    travel = ac.loc[ac["status"] == "arrived", "travel_s"].astype(float).dropna()
    delay = ac.loc[ac["entry_s"].notna(), "entry_delay_s"].astype(float).dropna()
    fig = new_figure(10.0, 3.6)
    axes = fig.subplots(1, 2)
    for ax, x, name in ((axes[0], travel, "travel time (s), arrived aircraft"),
                        (axes[1], delay, "entry delay (s), aircraft that entered")):
        if len(x):
            ax.hist(x, bins=min(40, max(5, int(math.sqrt(len(x))) + 1)), color="C0",
                    alpha=0.8)
            ax.axvline(float(x.mean()), color="k", lw=1, ls="--",
                       label=f"mean {x.mean():,.1f} s (n = {len(x)})")
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no aircraft", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel("aircraft", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{run.label}: travel time and entry delay", fontsize=10)
    return save_figure(fig, path)


def fig_holds(run: _Run, path: Path) -> Path:
    """Hex heat maps of the holds per cell (count and time)."""
    from matplotlib import colormaps
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Polygon

    per = holds_per_cell(run)
    fig = new_figure(11.0, 5.0)
    axes = fig.subplots(1, 2)
    closed = set(run.closed)
    for ax, col, name in ((axes[0], "holds", "holds (ended) per cell"),
                          (axes[1], "hold_s", "hold time per cell (s)")):
        vals = per[col].to_numpy(float)
        pc = PolyCollection(list(run.grid.vertices), array=vals, cmap=colormaps["magma_r"],
                            edgecolors="0.6", linewidths=0.5)
        pc.set_clim(0, max(1.0, float(vals.max())))
        ax.add_collection(pc)
        for k in range(run.grid.n_cells):
            if tuple(map(int, run.grid.cells[k])) in closed:
                ax.add_patch(Polygon(run.grid.vertices[k], closed=True, facecolor="0.8",
                                     edgecolor="0.6", hatch="//"))
        fig.colorbar(pc, ax=ax, shrink=0.75, label=name)
        hex_axes(ax, run.grid)
        ax.set_title(name, fontsize=9)
    fig.suptitle(f"{run.label}: where the aircraft held ({int(per['holds'].sum())} ended "
                 f"holds; a hold open at the end is not counted)", fontsize=10)
    return save_figure(fig, path)


# -- the animation ----------------------------------------------------------------
