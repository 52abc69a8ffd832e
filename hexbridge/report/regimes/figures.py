"""The figure of a regime map, from its cell table: each row's effect on travel time
against the volume, with its interval at the row's level, the ±2% band of "no
difference" and 0; a filled marker where the cell is decided."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import regime_stats as R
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
