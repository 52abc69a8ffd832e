"""Pattern maps: the cumulative count of every used (cell, entry edge, exit edge)
pair of a run, drawn on the hexagonal grid."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ReportError
from ..model.config import ConfigError, load_toml, scenario_from_dict
from ..model.geometry import HexGrid
from ..outputs import RESOLVED_CONFIG
from .figures import new_figure, save_figure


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


PATTERN_CMAP = "inferno_r"  # light on a white page for few traversals, dark for many
PATTERN_CMAP_RANGE = (0.05, 0.92)  # neither white (invisible) nor black (the grid lines)
PATTERN_ALPHA = (0.15, 1.0)  # opacity of the least and of the most used pair


def pattern_colormap():
    """The colours of a pattern map: from a faint, pale line for a pair used once to an
    opaque, dark one for the most used pair, so that the main flows stand out on the
    white grid (alpha is part of the colour, so the colour bar shows it too)."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    x = np.linspace(0.0, 1.0, 256)
    rgba = colormaps[PATTERN_CMAP](PATTERN_CMAP_RANGE[0]
                                   + x * (PATTERN_CMAP_RANGE[1] - PATTERN_CMAP_RANGE[0]))
    rgba[:, 3] = PATTERN_ALPHA[0] + x * (PATTERN_ALPHA[1] - PATTERN_ALPHA[0])
    return ListedColormap(rgba, name="pattern")


def pattern_style(n: Sequence[float] | np.ndarray, nmax: float) -> tuple[np.ndarray, np.ndarray]:
    """Line widths (points) and RGBA colours of pairs used ``n`` times, the most used
    ``nmax``: both grow with the count (width with its square root)."""
    frac = np.clip(np.asarray(n, float) / float(nmax), 0.0, 1.0)
    return 0.4 + 5.0 * np.sqrt(frac), pattern_colormap()(frac)


def draw_pattern_lines(fig, ax, segs: Sequence[np.ndarray], counts: Sequence[float]) -> None:
    """The pattern map's lines (most used drawn last, on top) and its colour bar."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    if not len(segs):
        return
    order = np.argsort(np.asarray(counts, float), kind="stable")
    nmax = float(np.max(counts))
    widths, colours = pattern_style(np.asarray(counts, float)[order], nmax)
    ax.add_collection(LineCollection([segs[k] for k in order], linewidths=widths,
                                     colors=colours, capstyle="round", joinstyle="round"))
    fig.colorbar(ScalarMappable(norm=Normalize(vmin=0, vmax=nmax), cmap=pattern_colormap()),
                 ax=ax, shrink=0.7, label="traversals of the pair (whole run)")


def fig_pattern(grid: HexGrid, counts: pd.DataFrame, title: str, path: Path,
                closed: Sequence[tuple[int, int]] = ()) -> Path:
    """The pattern map of one run: each used pair drawn from its entry-edge midpoint to
    its exit-edge midpoint, width, darkness and opacity growing with its cumulative
    count (:func:`pattern_style`)."""
    from matplotlib.collections import PolyCollection

    fig = new_figure(7.0, 6.4)
    ax = fig.add_subplot()
    closed_set = {tuple(c) for c in closed}
    faces = ["0.8" if tuple(map(int, grid.cells[k])) in closed_set else "white"
             for k in range(grid.n_cells)]
    ax.add_collection(PolyCollection(list(grid.vertices), facecolors=faces, edgecolors="0.65",
                                     linewidths=0.6))
    segs, vals = [], []
    for row in counts.itertuples(index=False):
        c = grid.index.get((int(row.q), int(row.r)))
        if c is None:
            continue
        segs.append(_curve(grid, c, int(row.entry_edge), int(row.exit_edge)))
        vals.append(float(row.n))
    draw_pattern_lines(fig, ax, segs, vals)
    hex_axes(ax, grid)
    ax.set_title(title, fontsize=10)
    return save_figure(fig, path)


def _run_grid(run_dir: Path) -> tuple[HexGrid, tuple[tuple[int, int], ...]]:
    try:
        data = load_toml(run_dir / RESOLVED_CONFIG)
        data.pop("versions", None)
        data.pop("network", None)
        data.pop("policy", None)  # the policy's record (docs/policies.md)
        sc = scenario_from_dict(data)
    except ConfigError as exc:
        raise ReportError(f"{run_dir}: {exc}") from None
    return sc.make_grid(), sc.grid.closed
