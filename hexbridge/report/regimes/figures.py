"""The figure of a regime map, from its cell table: each row's effect on travel time
against the volume, with its interval at the row's level, the ±2% band of "no
difference" and 0; a filled marker where the cell is decided."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ...stats import regimes as R
from ..figures import config_colours, new_figure, save_figure

MARKERS = {R.PAYS: "v", R.COSTS: "^", R.NO_DIFFERENCE: "s", R.UNDECIDED: "o"}


def fig_effects(cells: pd.DataFrame, rows: list[str], path: Path,
                limit_pct: float = 100.0) -> Path:
    """Effect (row / baseline - 1, %) against the volume, one line per row; bounds
    beyond ±``limit_pct`` % are drawn at the edge."""
    fig = new_figure(6.4, 3.8)
    ax = fig.add_subplot(1, 1, 1)
    colours = config_colours(rows)
    vols = sorted(set(cells["volume"]))
    step = 0.12 * (min(np.diff(vols)) if len(vols) > 1 else 1.0)
    for k, r in enumerate(rows):
        c = cells[cells["row"] == r].sort_values("volume")
        x = c["volume"].to_numpy(float) + (k - (len(rows) - 1) / 2) * step
        y = np.clip(100 * c["effect"].to_numpy(float), -limit_pct, limit_pct)
        lo = np.clip(100 * c["lo"].to_numpy(float), -limit_pct, limit_pct)
        hi = np.clip(100 * c["hi"].to_numpy(float), -limit_pct, limit_pct)
        ax.plot(x, y, "-", color=colours[r], lw=1, label=r)
        for xx, yy, a, b, v in zip(x, y, lo, hi, c["verdict"], strict=True):
            if np.isfinite(a) and np.isfinite(b):
                ax.plot([xx, xx], [a, b], color=colours[r], lw=1.4)
            if np.isfinite(yy):
                ax.plot([xx], [yy], MARKERS.get(v, "o"), color=colours[r], ms=5,
                        mfc=colours[r] if v != R.UNDECIDED else "white")
    ax.axhline(0, color="0.3", lw=0.8)
    ax.axhspan(-100 * R.NO_EFFECT, 100 * R.NO_EFFECT, color="0.9", lw=0)
    ax.set_xlabel("aircraft kept in the airspace (volume N)")
    ax.set_ylabel("travel time, row / baseline - 1 (%)")
    ax.set_title("Effect on travel time against no traffic-following (below 0: faster)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False)
    return save_figure(fig, path)


SYMBOLS = {R.PAYS: "pays", R.COSTS: "costs", R.NO_DIFFERENCE: "=", R.UNDECIDED: "?"}


def fig_map(cells: pd.DataFrame, rows: list[str], volumes: list[int],
            densities: list[float], path: Path, limit: float) -> Path:
    """The map as an image: volumes across (with their densities per 1,000 sq mi), rows
    down, each cell coloured by its effect on a diverging scale centred on 0 (±``limit``
    at the ends, blue faster) and marked with its effect and verdict."""
    from matplotlib import colormaps
    from matplotlib.colors import TwoSlopeNorm

    z = np.full((len(rows), len(volumes)), np.nan)
    idx = cells.set_index(["row", "volume"])
    for i, r in enumerate(rows):
        for j, v in enumerate(volumes):
            z[i, j] = 100 * float(idx.loc[(r, v), "effect"])
    fig = new_figure(1.0 + 0.75 * len(volumes), 0.9 + 0.45 * len(rows))
    ax = fig.add_subplot(1, 1, 1)
    lim = 100 * limit
    im = ax.imshow(np.clip(z, -lim, lim), cmap=colormaps["RdBu_r"], aspect="auto",
                   norm=TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=lim))
    for i, r in enumerate(rows):
        for j, v in enumerate(volumes):
            verdict = idx.loc[(r, v), "verdict"]
            txt = f"{z[i, j]:+.0f}%\n{SYMBOLS[verdict]}" if np.isfinite(z[i, j]) else "?"
            ax.text(j, i, txt, ha="center", va="center", fontsize=6.5,
                    color="white" if np.isfinite(z[i, j]) and abs(z[i, j]) > 0.6 * lim
                    else "black")
    ax.set_xticks(range(len(volumes)))
    ax.set_xticklabels([f"{v}\n{1000 * d:.1f}" for v, d in zip(volumes, densities,
                                                                 strict=True)], fontsize=7)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels(rows, fontsize=7)
    ax.set_xlabel("aircraft N (density per 1,000 sq mi)", fontsize=8)
    cb = fig.colorbar(im, ax=ax, shrink=0.9)
    cb.set_label("travel time vs baseline (%)", fontsize=7)
    cb.ax.tick_params(labelsize=6)
    return save_figure(fig, path)
