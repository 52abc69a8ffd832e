"""The regime map as tidy tables: one row per cell, per row's answer, per volume's best
fixed k_t (docs/regimes.md). The statistics are those of
:mod:`hexbridge.stats.regimes` and :mod:`hexbridge.stats.verdicts`; effects are
fractions (row / baseline - 1).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ...stats import regimes as R
from ...stats import verdicts as V
from ..looks import reached_look as _reached
from .data import RegimesData

BASELINE = "baseline"
CELL_COLUMNS = ["row", "volume", "density", "seeds", "seeds_dropped", "alpha", "level",
                "effect", "lo", "hi", "verdict", "seeds_needed", "travel_s",
                "travel_baseline_s", "throughput_effect", "throughput_lo", "throughput_hi",
                "throughput_per_h", "throughput_baseline_per_h", "mean_log", "sd_log",
                "runs", "gridlocked", "stalled"]


def reached_look(data: RegimesData) -> tuple[int, bool]:
    """(seeds, planned): the look every run of the regime folder has reached
    (:func:`hexbridge.report.looks.reached_look`)."""
    return _reached(data.runs, data.seeds, data.looks)


def _per_seed(runs: pd.DataFrame, row: str, volume: int, col: str
              ) -> tuple[dict[int, float], set[int]]:
    r = runs[(runs["row"] == row) & (runs["volume"] == volume)]
    ok = r[r["finished"]]
    return ({int(s): float(v) for s, v in zip(ok["seed"], ok[col], strict=True)},
            {int(s) for s in r.loc[r["failed"], "seed"]})


def _effect(runs: pd.DataFrame, row: str, volume: int, col: str, alpha: float
            ) -> tuple[V.LogInterval, int, dict[int, float], dict[int, float]]:
    b, fb = _per_seed(runs, row, volume, col)
    a, fa = _per_seed(runs, BASELINE, volume, col)
    logs, dropped = V.log_ratios(b, a, fb | fa)
    return V.log_interval(list(logs.values()), alpha), dropped, b, a


def _mean(x: dict[int, float], seeds: Any) -> float:
    v = [x[s] for s in seeds if s in x]
    return float(np.mean(v)) if v else math.nan


def cell_row(data: RegimesData, runs: pd.DataFrame, row: str, volume: int, alpha: float
             ) -> dict[str, Any]:
    """The statistics of one cell over ``runs`` (the runs of the look)."""
    iv, dropped, b, a = _effect(runs, row, volume, "travel", alpha)
    tv, _d, tb, ta = _effect(runs, row, volume, "throughput_per_h", alpha)
    verdict = R.decide_cell(iv.lo, iv.hi)
    needed: Any = ""
    if verdict == R.UNDECIDED:
        n = R.cell_seeds_needed(iv, alpha)
        needed = str(n) if n is not None else (
            "unknown (fewer than 2 seeds)" if iv.n < 2 else f"more than {V.SEEDS_CAP}")
    seeds = set(b) & set(a)
    pair = runs[(runs["volume"] == volume) & runs["row"].isin([row, BASELINE])
                & runs["finished"]]
    return {"row": row, "volume": volume, "density": data.density(volume), "seeds": iv.n,
            "seeds_dropped": dropped, "alpha": alpha, "level": 1.0 - alpha,
            "effect": iv.effect, "lo": iv.lo, "hi": iv.hi, "verdict": verdict,
            "seeds_needed": needed, "travel_s": _mean(b, seeds),
            "travel_baseline_s": _mean(a, seeds), "throughput_effect": tv.effect,
            "throughput_lo": tv.lo, "throughput_hi": tv.hi,
            "throughput_per_h": _mean(tb, seeds), "throughput_baseline_per_h":
            _mean(ta, seeds), "mean_log": iv.mean_log, "sd_log": iv.sd_log,
            "runs": len(pair), "gridlocked": int((pair["status"] == "gridlock").sum()),
            "stalled": int((pair["status"] == "stalled").sum())}


def cell_table(data: RegimesData, seeds: int, n_looks: int | None = None) -> pd.DataFrame:
    """One row per (policy row, volume) over the study's first ``seeds`` seeds; the
    level is split over the row's volumes and ``n_looks`` planned looks (default the
    plan's)."""
    if n_looks is None:
        n_looks = max(1, len(data.looks))
    alpha = R.cell_level(len(data.volumes), n_looks)
    runs = data.runs[data.runs["seed"].isin(set(data.seeds[:seeds]))]
    rows = [cell_row(data, runs, r, v, alpha) for r in data.rows for v in data.volumes]
    return pd.DataFrame(rows, columns=CELL_COLUMNS)


def answers(cells: pd.DataFrame, rows: list[str]) -> pd.DataFrame:
    """Per policy row: its answer in one sentence and its cells counted by verdict."""
    out = []
    for r in rows:
        c = cells[cells["row"] == r].sort_values("volume")
        counts = c["verdict"].value_counts()
        out.append({"row": r, "answer": R.row_answer(
            r, c["volume"].tolist(), c["verdict"].tolist(), c["effect"].tolist(),
            c["density"].tolist()),
            **{v: int(counts.get(v, 0)) for v in R.CELL_VERDICTS}})
    return pd.DataFrame(out, columns=["row", "answer", *R.CELL_VERDICTS])


def fixed_rows(data: RegimesData) -> dict[str, float]:
    """The rows (and the baseline) that are a fixed k_t: name -> k_t."""
    out = {}
    tables = {BASELINE: data.plan.get("baseline", {}), **data.plan.get("row_kt", {})}
    for name, kt in tables.items():
        if kt.get("mode") == "fixed":
            out[name] = float(kt.get("value", 0.0))
    return out


def best_fixed(data: RegimesData, seeds: int) -> pd.DataFrame:
    """Per volume: the fixed k_t of the map (its fixed rows and a fixed baseline) with the
    least mean travel time over the seeds where all of them finished, with its bootstrap
    interval (:func:`hexbridge.stats.regimes.best_option_bootstrap`)."""
    fixed = fixed_rows(data)
    cols = ["volume", "density", "best_kt", "best_kt_lo", "best_kt_hi", "best_kt_share",
            "seeds", "travel_s", "kt_values"]
    if len(set(fixed.values())) < 2:
        return pd.DataFrame([], columns=cols)
    names = sorted(fixed, key=lambda n: fixed[n])
    runs = data.runs[data.runs["seed"].isin(set(data.seeds[:seeds])) & data.runs["finished"]]
    out = []
    for v in data.volumes:
        wide = runs[runs["volume"] == v].pivot_table(index="seed", columns="row",
                                                      values="travel", aggfunc="first")
        wide = wide.reindex(columns=names).dropna()
        vals = wide.to_numpy(float)
        best, lo, hi, share = R.best_option_bootstrap(vals, [fixed[n] for n in names])
        k = [fixed[n] for n in names].index(best) if math.isfinite(best) else None
        out.append({"volume": v, "density": data.density(v), "best_kt": best,
                    "best_kt_lo": lo, "best_kt_hi": hi, "best_kt_share": share,
                    "seeds": len(wide), "travel_s": float(vals[:, k].mean())
                    if k is not None else math.nan,
                    "kt_values": ", ".join(f"{fixed[n]:g}" for n in names)})
    return pd.DataFrame(out, columns=cols)


def all_decided(cells: pd.DataFrame) -> bool:
    return bool(len(cells)) and bool((cells["verdict"] != R.UNDECIDED).all())
