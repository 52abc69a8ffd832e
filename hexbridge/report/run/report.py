"""The report of one run folder: figures (PNG) and one self-contained HTML page.

``hexbridge report RUN_DIR`` (and :func:`hexbridge.api.make_report`). Everything is read
from the run folder's own tables (``aircraft``, ``traversals``, ``timeseries``, ``kt``,
``holds``, ``decisions``), ``run.json`` and ``config.resolved.toml``; nothing reaches
into a simulation. The figures reuse the study report's helpers (:mod:`.figures`,
:mod:`.pattern`, :mod:`.html`); the PNGs are written into ``OUT/figures`` and embedded
in ``OUT/report.html``, which opens on its own. Which aircraft a figure includes is said
in its caption.

With ``animate=True`` the page also holds ``OUT/animation.gif``: the aircraft on the hex
grid over time with the clock, drawn from the tables. Inside a cell an aircraft is
drawn on the straight line from the midpoint of the edge it entered by to the midpoint
of the edge it leaves by, at constant speed between the times the tables give (cell
entry, hold start and end, cell exit); an aircraft still in the airspace at the end is
drawn flying to the exit its last decision chose and standing there. The GIF is
written with matplotlib's Pillow writer (no ffmpeg).

Screenshots: every PNG in ``RUN_DIR/screenshots/`` (e.g. from sumo-gui) is shown in a
section of its own.
"""

from __future__ import annotations

import html
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ... import __version__
from ...errors import ReportError
from ...model.geometry import HexGrid
from ...outputs import (
    RESOLVED_CONFIG,
    RUN_MARKER,
    atomic_write_text,
    load_tables,
    read_marker,
)
from ..figures import _hours, new_figure, save_figure
from ..html import CSS, _fmt, html_img, report_folders
from ..parameters import scenario_parameters
from ..pattern import _run_grid, fig_pattern, hex_axes, pattern_counts
from ..study.figures import ENTROPY_VARIANTS

SCREENSHOTS_DIR = "screenshots"
ANIMATION_FILE = "animation.gif"
MAX_FRAMES = 300  # the default frame interval keeps the animation at most this long
FPS = 10
KT_SIDE = "left"  # a sample at T comes before the settings made at T


def is_run_dir(path: str | Path) -> bool:
    """A run folder (``run.json`` and ``config.resolved.toml``, as
    :mod:`hexbridge.outputs` lays it out), not a study folder."""
    d = Path(path)
    return (d / RUN_MARKER).is_file() and (d / RESOLVED_CONFIG).is_file()


@dataclass
class RunReport:
    """What :func:`write_run_report` wrote: the page, its figures, the animation (None
    without ``animate``) and the screenshots shown (those of ``RUN_DIR/screenshots``)."""

    out: Path
    html: Path
    figures: dict[str, Path]
    animation: Path | None = None
    animation_s: float = math.nan  # wall seconds spent making the animation
    screenshots: list[Path] = field(default_factory=list)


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


# -- figures ----------------------------------------------------------------------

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

def _tracks(run: _Run) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """Per aircraft that entered: waypoint times and positions (x, y in miles), in time
    order (positions between waypoints are linear in time), and the time it left the
    airspace (the run end if it did not)."""
    g = run.grid
    ac, tr = run.tables["aircraft"], run.tables["traversals"]
    holds, dec = run.tables["holds"], run.tables["decisions"]
    speed_mps = run.speed_mph / 3600.0  # miles per second
    end = run.end_s
    # plain lists per aircraft: pandas filters per cell stay took 17 s on a paper run
    trav: dict[str, list[tuple]] = {}
    for x in tr[["aircraft_id", "q", "r", "entry_edge", "exit_edge", "enter_s",
                 "exit_s"]].itertuples(index=False):
        trav.setdefault(x[0], []).append((g.index[(int(x[1]), int(x[2]))], int(x[3]),
                                          float(x[5]), int(x[4]), float(x[6])))
    hold_by: dict[str, list[tuple[float, float, int]]] = {}
    for h in holds[["aircraft_id", "start_s", "end_s", "held_edge"]].itertuples(index=False):
        hold_by.setdefault(h[0], []).append((float(h[1]), float(h[2]), int(h[3])))
    stuck = set(ac.loc[ac["entry_s"].notna() & (ac["status"] != "arrived"), "aircraft_id"])
    dec_by: dict[str, list[tuple[float, int, int]]] = {}
    d = dec[dec["aircraft_id"].isin(stuck)]
    for x in d[["aircraft_id", "t_s", "q", "r", "exit_edge"]].itertuples(index=False):
        dec_by.setdefault(x[0], []).append((float(x[1]), g.index[(int(x[2]), int(x[3]))],
                                            int(x[4])))
    out = {}
    for row in ac[ac["entry_s"].notna()].itertuples(index=False):
        aid = row.aircraft_id
        # each aircraft at its own speed (fleet classes, docs/model.md, Extensions)
        speed_mps = float(getattr(row, "speed_mph", run.speed_mph)) / 3600.0
        hs = sorted(hold_by.get(aid, ()))
        stays = sorted(trav.get(aid, []), key=lambda x: x[4])
        if aid in stuck:  # the open stay at the end: its cell from the last crossing
            if stays:
                c, _e, _s, ex, t_ex = stays[-1]
                cell, entry = int(g.neighbours[c, ex]), (ex + 3) % 6
            else:
                cell = g.index[(int(row.origin_q), int(row.origin_r))]
                entry, t_ex = int(row.origin_edge), float(row.entry_s)
            # heading for the exit its last decision in that cell chose
            ds = [x for x in dec_by.get(aid, ()) if x[1] == cell and x[0] >= t_ex - 1e-9]
            nxt = max(ds)[2] if ds else None
            stays.append((cell, entry, t_ex, nxt, math.nan))
        pts: list[tuple[float, float, float]] = []
        for cell, entry, t_in, ex, t_out in stays:
            xy = g.midpoints[cell, entry]
            pts.append((t_in, float(xy[0]), float(xy[1])))
            t_last = t_out if np.isfinite(t_out) else end
            for h_start, h_end, h_edge in hs:
                if t_in - 1e-9 <= h_start <= t_last + 1e-9:
                    xy = g.midpoints[cell, h_edge]
                    pts.append((h_start, float(xy[0]), float(xy[1])))
                    pts.append((h_end, float(xy[0]), float(xy[1])))
            if np.isfinite(t_out):
                xy = g.midpoints[cell, ex]
                pts.append((t_out, float(xy[0]), float(xy[1])))
            elif ex is not None:
                xy = g.midpoints[cell, ex]
                t0, x0, y0 = pts[-1]
                pts.append((t0 + math.hypot(xy[0] - x0, xy[1] - y0) / speed_mps,
                            float(xy[0]), float(xy[1])))
        arr = np.array(sorted(pts, key=lambda p: p[0]), dtype=float)
        t_end = float(row.exit_s) if row.status == "arrived" else end
        out[aid] = (arr[:, 0], arr[:, 1], arr[:, 2], t_end)
    return out


def frame_times(end_s: float, frame_s: float | None = None) -> np.ndarray:
    """The animation's frame times: every ``frame_s`` (default: a multiple of 10 s that
    keeps the animation to MAX_FRAMES frames) from 0 to the run end."""
    if frame_s is None:
        frame_s = max(10.0, 10.0 * math.ceil(end_s / MAX_FRAMES / 10.0))
    if not frame_s > 0:
        raise ReportError(f"frame_s: must be > 0, got {frame_s!r}")
    t = np.arange(0.0, end_s + 1e-9, frame_s)
    return t if len(t) and t[-1] >= end_s - 1e-9 else np.append(t, end_s)


def frame_positions(run: _Run, times: np.ndarray) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The aircraft ids, their positions at ``times`` (frames x aircraft x 2, miles; NaN
    when not in the airspace) and whether each is holding (frames x aircraft)."""
    tracks = _tracks(run)
    holds = run.tables["holds"]
    ac = run.tables["aircraft"].set_index("aircraft_id")
    ids = list(tracks)
    pos = np.full((len(times), len(ids), 2), np.nan)
    for k, aid in enumerate(ids):
        tt, xs, ys, t_end = tracks[aid]
        # a sample at T is the state at the start of step T: an aircraft that arrived at T
        # is gone, one stuck to the end is there at the end
        alive = (times >= tt[0]) & ((times < t_end) if ac.at[aid, "status"] == "arrived"
                                    else (times <= t_end))
        pos[alive, k, 0] = np.interp(times[alive], tt, xs)
        pos[alive, k, 1] = np.interp(times[alive], tt, ys)
    holding = np.zeros((len(times), len(ids)), bool)
    col = {a: k for k, a in enumerate(ids)}
    for h in holds.itertuples(index=False):
        k = col.get(h.aircraft_id)
        if k is not None:
            # end_s is the start of the step in which the hold ended: holding at T = end_s
            holding[:, k] |= (times >= h.start_s) & (times <= h.end_s)
    n_ended = holds.groupby("aircraft_id").size() if len(holds) else pd.Series(dtype=int)
    for aid in ids:  # an open hold at the end: holding from its last waypoint on
        if ac.at[aid, "status"] != "arrived" and int(ac.at[aid, "holds"]) > int(
                n_ended.get(aid, 0)):
            holding[:, col[aid]] |= times >= tracks[aid][0][-1]
    holding &= np.isfinite(pos[:, :, 0])
    return ids, pos, holding


def write_animation(run: _Run, path: Path, frame_s: float | None = None,
                    progress: Callable[[int, int], None] | None = None) -> Path:
    """``animation.gif``: the aircraft on the grid at each frame time, holding ones in red,
    with the clock and the counts."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.collections import PolyCollection

    g = run.grid
    times = frame_times(run.end_s, frame_s)
    _ids, pos, holding = frame_positions(run, times)
    ac = run.tables["aircraft"]
    release = ac["release_s"].to_numpy(float)
    entry = ac["entry_s"].to_numpy(float)
    exit_ = ac["exit_s"].to_numpy(float)

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # a fixed layout: the study figures' constrained layout, redone at every frame, made
    # the animation several times slower
    fig = Figure(figsize=(6.4, 6.0), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.07, 0.88, 0.83))
    closed = set(run.closed)
    faces = ["0.8" if tuple(map(int, g.cells[k])) in closed else "white"
             for k in range(g.n_cells)]
    ax.add_collection(PolyCollection(list(g.vertices), facecolors=faces, edgecolors="0.7",
                                     linewidths=0.6))
    hex_axes(ax, g)
    fly = ax.scatter([], [], s=14, color="C0", zorder=3, label="flying")
    hold = ax.scatter([], [], s=18, color="C3", marker="s", zorder=4, label="holding")
    ax.legend(fontsize=7, loc="lower right")
    clock = ax.set_title("", fontsize=9, family="monospace")

    def draw(i: int):
        p = pos[i]
        ok = np.isfinite(p[:, 0])
        fly.set_offsets(p[ok & ~holding[i]].reshape(-1, 2))
        hold.set_offsets(p[ok & holding[i]].reshape(-1, 2))
        t = times[i]
        waiting = int(((release <= t) & ~(entry <= t)).sum())
        arrived = int((exit_ <= t).sum())
        h, rem = divmod(int(round(t)), 3600)
        clock.set_text(f"{run.label}  t = {h}:{rem // 60:02d}:{rem % 60:02d} ({t:,.0f} s)\n"
                       f"in airspace {int(ok.sum())}, holding {int((ok & holding[i]).sum())}, "
                       f"waiting {waiting}, arrived {arrived}")
        if progress is not None:
            progress(i + 1, len(times))
        return fly, hold, clock

    anim = FuncAnimation(fig, draw, frames=len(times), blit=False)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")  # Pillow goes by the suffix
    try:
        anim.save(str(tmp), writer=PillowWriter(fps=FPS), dpi=80)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# -- the page ---------------------------------------------------------------------

CAPTIONS = {
    "traffic": "Aircraft in the airspace (holders included), holding, and released but "
               "waiting to enter (timeseries.parquet; aircraft not yet released are not "
               "counted), and on the right axis the aircraft arrived so far.",
    "kt": "k_t of the aircraft in the airspace: the line is timeseries.mean_kt; the bands "
          "are the 10-90% range and the minimum-maximum of each aircraft's current k_t "
          "(its last setting in kt.parquet) at the sample times.",
    "entropy": "Airspace entropy at each sample (timeseries.parquet): of the cumulative "
               "pattern map, count-weighted, and of the windowed map (routing.window_s).",
    "histograms": "Travel time (exit - entry) of the arrived aircraft, and entry delay "
                  "(entry - release) of the aircraft that entered; aircraft never admitted "
                  "have no entry delay here (aircraft.entry_delay_s counts them to the run "
                  "end).",
    "holds": "Holds per cell from holds.parquet: ended holds only (a hold still open at "
             "the run end has no row); closed cells hatched.",
    "pattern": "The traffic pattern map of the run: every used (cell, entry edge, exit "
               "edge) pair, line width, darkness and opacity growing with its "
               "traversals (traversals.parquet), so that the most used pairs stand out; "
               "closed cells grey.",
    "pattern_lonlat": "The same pattern map over the real region (grid.origin_lonlat): "
                      "longitude and latitude, UTM zone of the origin.",
}
ORDER = ("traffic", "kt", "entropy", "histograms", "holds", "pattern")
GEO_FIGURES = ("pattern_lonlat",)  # only for a geo-referenced run (grid.origin_lonlat)


def _facts(run: _Run) -> list[tuple[str, Any]]:
    m, ac = run.marker, run.tables["aircraft"]
    arrived = ac[ac["status"] == "arrived"]
    entered = ac[ac["entry_s"].notna()]
    counts = ac["status"].value_counts().to_dict()
    return [
        ("status", f"{m.get('status', '?')}" + (f" ({m['message']})" if m.get("message")
                                                else "")),
        ("end_s (s)", float(m.get("end_s", math.nan))),
        ("aircraft", len(ac)),
        ("by status", ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))),
        ("mean travel, arrived (s)", float(arrived["travel_s"].mean()) if len(arrived)
         else math.nan),
        ("mean entry delay, entered (s)", float(entered["entry_delay_s"].mean())
         if len(entered) else math.nan),
        ("holds (ended / all)", f"{len(run.tables['holds'])} / {int(ac['holds'].sum())}"),
        ("final entropy (bits)", float(run.tables["timeseries"]["entropy"].iloc[-1])
         if len(run.tables["timeseries"]) else math.nan),
        ("wall_s (s, simulation loop)", float(m.get("wall_s", math.nan))),
    ]


def _scenario_html(run: _Run) -> list[str]:
    """The scenario's parameters (k_t, W, R_s, holds, limits...) in a short table."""
    rows = scenario_parameters(run.config)
    parts = ["<h2>The scenario</h2><p class='note'>From <code>config.resolved.toml</code> "
             "(docs/model.md says what each parameter does).</p>",
             "<table class='wrap'><thead><tr><th>parameter</th><th>value</th><th>keys</th>"
             "</tr></thead><tbody>"]
    for r in rows.itertuples(index=False):
        parts.append(f"<tr><td>{html.escape(r.parameter)}</td><td>{html.escape(r.value)}</td>"
                     f"<td><code>{html.escape(r.key)}</code></td></tr>")
    parts.append("</tbody></table>")
    return parts


def _page(run: _Run, figs: dict[str, Path], animation: Path | None,
          shots: Sequence[Path]) -> str:
    title = f"hexbridge run report: {run.label}"
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             f"</title><style>{CSS}</style></head><body>", f"<h1>{html.escape(title)}</h1>",
             f"<p class='note'>hexbridge {__version__}, written "
             f"{time.strftime('%Y-%m-%d %H:%M:%S')} from the tables of "
             f"<code>{html.escape(str(run.dir))}</code> (docs/tables.md says what every "
             f"column means).</p>", "<h2>The run</h2><table><tbody>"]
    for k, v in _facts(run):
        parts.append(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v, k)}</td></tr>")
    parts.append("</tbody></table>")
    parts += _scenario_html(run)
    parts.append("<h2>Figures</h2>")
    for key in (*ORDER, *GEO_FIGURES):
        if key in figs:
            parts.append(f"<figure>{html_img(figs[key], key)}<figcaption>"
                         f"{html.escape(CAPTIONS[key])}</figcaption></figure>")
    if animation is not None:
        import base64

        data = base64.b64encode(animation.read_bytes()).decode("ascii")
        parts.append("<h2>Animation</h2><figure><img alt='animation' "
                     f"src='data:image/gif;base64,{data}'><figcaption>The aircraft on the "
                     f"grid over time (blue flying, red holding), drawn from the tables: "
                     f"inside a cell on straight lines between edge midpoints at the "
                     f"tables' times; {html.escape(animation.name)} beside this page."
                     f"</figcaption></figure>")
    if shots:
        parts.append(f"<h2>Screenshots</h2><p class='note'>The PNGs of "
                     f"<code>{html.escape(str(run.dir / SCREENSHOTS_DIR))}</code>.</p>")
        for p in shots:
            parts.append(f"<figure>{html_img(p, p.name)}<figcaption>{html.escape(p.name)}"
                         f"</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_run_report(run_dir: str | Path, out: str | Path | None = None, *,
                     animate: bool = False, frame_s: float | None = None,
                     progress: Callable[[int, int], None] | None = None) -> RunReport:
    """Figures (PNG) and ``report.html`` of one run folder, by default in
    ``RUN_DIR/report``; with ``animate`` also ``animation.gif`` (``frame_s``: simulated
    seconds between frames; ``progress(frame, frames)`` after each frame drawn). Raises
    ReportError for a folder that holds no run or no tables."""
    d = Path(run_dir)
    run = _load(d)
    outd = Path(out) if out is not None else d / "report"
    figd = report_folders(outd)
    figs = {
        "traffic": fig_traffic(run, figd / "traffic.png"),
        "kt": fig_kt(run, figd / "kt.png"),
        "entropy": fig_entropy(run, figd / "entropy.png"),
        "histograms": fig_histograms(run, figd / "histograms.png"),
        "holds": fig_holds(run, figd / "holds.png"),
        "pattern": fig_pattern(run.grid, pattern_counts(run.tables["traversals"]),
                               f"{run.label}: traffic pattern map", figd / "pattern.png",
                               run.closed),
    }
    from .geo import geo_pattern_figure  # a geo-referenced run: its map in lon/lat too

    if (geo := geo_pattern_figure(d, figd / "pattern-lonlat.png")) is not None:
        figs["pattern_lonlat"] = geo
    anim, anim_s = None, math.nan
    if animate:
        t0 = time.perf_counter()
        anim = write_animation(run, outd / ANIMATION_FILE, frame_s, progress)
        anim_s = time.perf_counter() - t0
    shots_dir = d / SCREENSHOTS_DIR
    shots = sorted(p for p in shots_dir.glob("*.png") if p.is_file()) if shots_dir.is_dir() \
        else []
    from ..mfd import default_bin_width, write_mfd  # the run's MFD: figure, CSV, section

    key = (run.label, int(run.marker.get("seed", 0)))
    mfd = write_mfd({key: run.tables["timeseries"]}, outd, figd, f"{run.label}: MFD",
                    bin_width=default_bin_width(run.grid.n_cells))
    figs["mfd"] = mfd.figure
    page = outd / "report.html"
    atomic_write_text(page, _page(run, figs, anim, shots).replace(
        "</body></html>", mfd.html + "\n</body></html>"))
    return RunReport(outd, page, figs, anim, anim_s, shots)
