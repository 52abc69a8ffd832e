"""The run report's animation: the aircraft on the hex grid over time, drawn from the
tables (inside a cell on the straight line between the midpoints of the edges it enters
and leaves by, at constant speed between the tables' times), written as a GIF with
matplotlib's Pillow writer."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ...errors import ReportError
from ..pattern import hex_axes
from .data import _Run

ANIMATION_FILE = "animation.gif"
MAX_FRAMES = 300  # the default frame interval keeps the animation at most this long
FPS = 10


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
