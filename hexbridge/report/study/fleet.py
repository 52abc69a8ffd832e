"""The study report split by fleet class (docs/model.md, Extensions): travel time and holds of
each class of each configuration, when a fleet has more than one class. Kept apart
from :mod:`.report`, which calls :func:`class_table` and :func:`class_html`."""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np
import pandas as pd

from ...stats.inference import t_interval

CLASS_COLUMNS = ("config", "class", "behaviour", "runs", "aircraft", "arrived",
                 "mean_travel_s", "travel_ci_lo", "travel_ci_hi", "seed_travel_s",
                 "seed_travel_ci_lo", "seed_travel_ci_hi", "holds_per_aircraft",
                 "hold_s_per_aircraft", "mean_entry_delay_s")


def has_classes(aircraft: pd.DataFrame) -> bool:
    """More than one fleet class among the aircraft (the split is worth a table)."""
    return "class" in aircraft.columns and aircraft["class"].nunique() > 1


def class_table(aircraft: pd.DataFrame) -> pd.DataFrame:
    """One row per (configuration, class) of the aircraft of finished runs (columns
    config, seed and the aircraft table's): arrived aircraft's mean travel time with its
    95% t-interval, pooled and over per-seed means, holds and hold time per aircraft,
    mean entry delay of those that entered."""
    rows: list[dict[str, Any]] = []
    if "class" not in aircraft.columns:
        return pd.DataFrame(columns=list(CLASS_COLUMNS))
    for (cfg, cls), sub in aircraft.groupby(["config", "class"], sort=False):
        arr = sub[sub["status"] == "arrived"]
        pooled = t_interval(arr["travel_s"])
        seed_means = arr.groupby("seed")["travel_s"].mean()
        per_seed = t_interval(seed_means.to_numpy())
        beh = sorted(set(sub["behaviour"])) if "behaviour" in sub.columns else []
        entered = sub["entry_s"].notna()
        rows.append({
            "config": cfg, "class": cls, "behaviour": "/".join(beh),
            "runs": int(sub["seed"].nunique()), "aircraft": int(len(sub)),
            "arrived": int(len(arr)), "mean_travel_s": pooled.mean,
            "travel_ci_lo": pooled.lo, "travel_ci_hi": pooled.hi,
            "seed_travel_s": per_seed.mean, "seed_travel_ci_lo": per_seed.lo,
            "seed_travel_ci_hi": per_seed.hi,
            "holds_per_aircraft": float(sub["holds"].mean()),
            "hold_s_per_aircraft": float(sub["hold_s"].mean()),
            "mean_entry_delay_s": (float(sub.loc[entered, "entry_delay_s"].mean())
                                   if entered.any() else math.nan),
        })
    return pd.DataFrame(rows, columns=list(CLASS_COLUMNS))


def _cell(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return "&ndash;" if not np.isfinite(v) else f"{v:,.1f}" if abs(v) >= 10 else f"{v:.3g}"
    return html.escape(str(v))


def class_html(tab: pd.DataFrame) -> str:
    """The class table as an HTML section of the report page."""
    cols = ["config", "class", "behaviour", "runs", "aircraft", "arrived", "mean_travel_s",
            "seed_travel_s", "holds_per_aircraft", "hold_s_per_aircraft",
            "mean_entry_delay_s"]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_cell(r[c])}</td>" for c in cols) + "</tr>"
                   for _k, r in tab.iterrows())
    return ("<h2>By fleet class</h2><p class='note'>travel: mean travel time of the "
            "arrived aircraft of the class (pooled; seed: mean of per-seed means); holds "
            "and hold time per aircraft of the class; entry delay of those that entered. "
            "classes.csv has the 95% intervals.</p>"
            f"<table><tr>{head}</tr>{body}</table>")
