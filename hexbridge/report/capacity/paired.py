"""Paired comparisons of a capacity study's throughput (docs/capacity.md).

The configurations of a capacity study share their seeds, so at every limit value of
every demand each pair of configurations is compared seed by seed, as the claims are:
the per-seed log ratios ``l_s = ln(thr_b(s) / thr_a(s))`` of the throughput over the
seeds where both runs finished, the effect ``exp(mean l) - 1`` and the Student-t
interval of ``mean l`` carried through ``exp``
(:mod:`hexbridge.stats.verdicts`). Level: familywise 95% per pair and demand, alpha
``0.05 / (limit values)`` split over the sweep's values (Bonferroni). Each pair is
given once, the later configuration of the file as ``b`` (``a`` vs ``b`` is the exact
mirror). Verdict: ``higher`` if the interval lies above 0, ``lower`` if below,
``no difference`` if inside [-2%, +2%], otherwise ``undecided`` with the seeds the
observed spread would need.
"""

from __future__ import annotations

from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...stats import regimes as R
from ...stats import verdicts as V

HIGHER, LOWER = "higher", "lower"
PAIRED_COLUMNS = ["demand", "limit", "b", "a", "alpha", "level", "seeds", "seeds_dropped",
                  "effect", "lo", "hi", "verdict", "seeds_needed", "mean_b_per_h",
                  "mean_a_per_h", "mean_log", "sd_log"]
_NAMES = {R.PAYS: LOWER, R.COSTS: HIGHER, R.NO_DIFFERENCE: R.NO_DIFFERENCE,
          R.UNDECIDED: R.UNDECIDED}


def _per_seed(g: pd.DataFrame, config: str) -> tuple[dict[int, float], set[int]]:
    r = g[g["config"] == config]
    ok = r[r["ok"]]
    vals = ok["throughput_per_h"].to_numpy(float) if "throughput_per_h" in ok else []
    return ({int(s): float(v) for s, v in zip(ok["seed"], vals, strict=True)},
            {int(s) for s in r.loc[~r["ok"], "seed"]})


def paired_table(runs: pd.DataFrame, configs: list[str], values: list[float]
                 ) -> pd.DataFrame:
    """One row per (demand, limit value, pair of configurations) of the sweep's runs
    (``runs``: the capacity report's per-run table)."""
    sweep = runs[runs["volume"].isna()] if "volume" in runs else runs.iloc[:0]
    alpha = V.FAMILY_ALPHA / max(1, len(values))
    rows: list[dict[str, Any]] = []
    for (dem, lim), g in sweep.groupby(["demand", "limit"], sort=False):
        for a, b in combinations(configs, 2):
            xb, fb = _per_seed(g, b)
            xa, fa = _per_seed(g, a)
            logs, dropped = V.log_ratios(xb, xa, fb | fa)
            iv = V.log_interval(list(logs.values()), alpha)
            verdict = R.decide_cell(iv.lo, iv.hi)
            need: Any = ""
            if verdict == R.UNDECIDED:
                n = R.cell_seeds_needed(iv, alpha)
                need = str(n) if n is not None else ("unknown (fewer than 2 seeds)"
                                                     if iv.n < 2 else
                                                     f"more than {V.SEEDS_CAP}")
            rows.append({"demand": dem, "limit": float(lim), "b": b, "a": a,
                         "alpha": alpha, "level": 1.0 - alpha, "seeds": iv.n,
                         "seeds_dropped": dropped, "effect": iv.effect, "lo": iv.lo,
                         "hi": iv.hi, "verdict": _NAMES[verdict], "seeds_needed": need,
                         "mean_b_per_h": float(np.mean([xb[s] for s in logs]))
                         if logs else np.nan,
                         "mean_a_per_h": float(np.mean([xa[s] for s in logs]))
                         if logs else np.nan,
                         "mean_log": iv.mean_log, "sd_log": iv.sd_log})
    return pd.DataFrame(rows, columns=PAIRED_COLUMNS)


def fig_paired(paired: pd.DataFrame, path: Path, limit_pct: float = 100.0) -> Path:
    """The throughput effect of each pair (b / a - 1, %) against the limit, one panel
    per demand, with its interval at the pair's level; filled where decided."""
    from ..figures import config_colours, new_figure, save_figure

    demands = list(dict.fromkeys(paired["demand"]))
    fig = new_figure(5.0 * max(1, len(demands)), 3.8)
    axes = np.atleast_1d(fig.subplots(1, max(1, len(demands)), squeeze=False,
                                      sharey=True)[0])
    pairs = list(dict.fromkeys(zip(paired["b"], paired["a"], strict=True)))
    colours = config_colours([f"{b} vs {a}" for b, a in pairs])
    for ax, dem in zip(axes, demands, strict=False):
        d = paired[paired["demand"] == dem]
        for k, (b, a) in enumerate(pairs):
            g = d[(d["b"] == b) & (d["a"] == a)].sort_values("limit")
            x = g["limit"].to_numpy(float) + (k - (len(pairs) - 1) / 2) * 0.8
            y, lo, hi = (np.clip(100 * g[c].to_numpy(float), -limit_pct, limit_pct)
                         for c in ("effect", "lo", "hi"))
            c = colours[f"{b} vs {a}"]
            ax.plot(x, y, "-", color=c, lw=1, label=f"{b} vs {a}")
            for xx, yy, l0, h0, v in zip(x, y, lo, hi, g["verdict"], strict=True):
                if np.isfinite(l0) and np.isfinite(h0):
                    ax.plot([xx, xx], [l0, h0], color=c, lw=1.3)
                if np.isfinite(yy):
                    ax.plot([xx], [yy], "o", ms=4, color=c,
                            mfc=c if v != R.UNDECIDED else "white")
        ax.axhline(0, color="0.3", lw=0.8)
        ax.axhspan(-100 * V.NO_EFFECT, 100 * V.NO_EFFECT, color="0.9", lw=0)
        ax.set_title(f"demand {dem}", fontsize=9)
        ax.set_xlabel("entry limit")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("throughput, b / a - 1 (%)")
    axes[0].legend(fontsize=7, frameon=False)
    return save_figure(fig, path)
