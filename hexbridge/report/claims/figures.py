"""Forest plots of a claim's comparisons (one figure per claim), from the comparisons
table of :mod:`hexbridge.report.claims.evaluate`: each comparison in each form, its effect
(b/a - 1, %) with its interval at the claim's level, 0, the publication's figure and the
band of the rule (+-2% without a figure, +-X for "within X%")."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...stats import verdicts as V
from ..figures import new_figure, save_figure

VERDICT_COLOURS = {V.HOLDS: "#1a9850", V.FAILS: "#d73027", V.UNDECIDED: "#7f7f7f"}
FORM_MARKERS = ("o", "s", "D", "^", "v", "P", "X")


def short(config: str) -> str:
    """A configuration as a reader names it: ``fixed3`` for ``fixed-vs-adaptive:fixed3``."""
    return config.rpartition(":")[2]


def _clip(x: float, lim: float) -> float:
    return float(np.clip(x, -lim, lim))


def fig_claim(claim: Mapping[str, Any], comps: pd.DataFrame, forms: Sequence[str],
              path: Path, limit_pct: float = 100.0) -> Path:
    """One row per comparison x form; bounds beyond +-``limit_pct`` % are drawn to the
    edge with an arrow-head marker."""
    rows = [(c, f) for c in _pairs(comps) for f in forms]
    fig = new_figure(6.0, 0.26 * len(rows) + 1.2)
    ax = fig.add_subplot(1, 1, 1)
    y = np.arange(len(rows))[::-1]
    idx = comps.set_index(["b", "a", "form"])
    for yy, ((b, a), f) in zip(y, rows, strict=True):
        if (b, a, f) not in idx.index:
            continue
        r = idx.loc[(b, a, f)]
        colour = VERDICT_COLOURS.get(r["verdict"], "0.5")
        lo, hi, eff = (100 * r[k] for k in ("lo", "hi", "effect"))
        if np.isfinite(lo) and np.isfinite(hi):
            ax.plot([_clip(lo, limit_pct), _clip(hi, limit_pct)], [yy, yy], color=colour,
                    lw=1.6)
            for v, mk in ((lo, "<"), (hi, ">")):
                if abs(v) > limit_pct:
                    ax.plot([_clip(v, limit_pct)], [yy], mk, color=colour, ms=5)
        if np.isfinite(eff):
            ax.plot([_clip(eff, limit_pct)], [yy], FORM_MARKERS[forms.index(f) % 7],
                    color=colour, ms=5)
    ax.axvline(0, color="0.4", lw=0.8)
    _rule_marks(ax, claim, bool(comps["expected"].isin(["<0", ">0"]).any()))
    ax.set_yticks(y)
    ax.set_yticklabels([f"{short(b)} vs {short(a)} ({f})" for (b, a), f in rows], fontsize=7)
    ax.set_xlabel(f"b / a - 1 (%), {claim['measure']}; interval at "
                  f"{100 * (1 - float(comps['alpha'].iloc[0])):.2f}%", fontsize=8)
    ax.set_title(f"{claim['id']}: {claim.get('says', '')}", fontsize=8)
    ax.grid(axis="x", color="0.92")
    return save_figure(fig, path)


def _pairs(comps: pd.DataFrame) -> list[tuple[str, str]]:
    seen: list[tuple[str, str]] = []
    for b, a in zip(comps["b"], comps["a"], strict=True):
        if (b, a) not in seen:
            seen.append((b, a))
    return seen


def _rule_marks(ax, claim: Mapping[str, Any], strict: bool) -> None:
    """The figure, and the band of the rule: +-X for within, +-2% for a strict sign
    (< 0, > 0) without a figure; none for <= 0 and >= 0."""
    fig_val = claim.get("figure")
    if claim["expected"] == "within":
        x = 100 * float(claim["tolerance"])
        ax.axvspan(-x, x, color="#d9f0d3", alpha=0.6, lw=0, label=f"within +-{x:g}%")
    elif fig_val is None and strict:
        ax.axvspan(-100 * V.NO_EFFECT, 100 * V.NO_EFFECT, color="0.9", lw=0,
                   label="+-2% (no effect worth the name)")
    if fig_val is not None:
        ax.axvline(100 * fig_val, color="#762a83", ls="--", lw=1.2,
                   label=f"publication: {100 * fig_val:+g}%")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best", frameon=False)
