"""The verdicts of a claims folder at one look: tidy tables (docs/claims.md).

:func:`evaluate` takes a :class:`~hexbridge.report.claims.data.ClaimsData` and a seed
count (a look: the study's first N seeds) and returns two DataFrames, which are also
the report's CSV files: ``comparisons`` (one row per comparison x form) and
``verdicts`` (one row per claim x form). :func:`evaluate_claims` does it for a folder,
and :func:`reached_look` says which look every run has reached. The statistics are
those of :mod:`hexbridge.stats.verdicts`; effects are fractions (b/a - 1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...stats import verdicts as V
from ...stats.inference import MIN_SEEDS
from ..looks import reached_look as _reached
from .data import ClaimsData, load_claims

MEASURE_UNITS = {"travel": "s", "congestion": "aircraft", "entropy": "bits"}


def reached_look(data: ClaimsData) -> tuple[int, bool]:
    """(seeds, planned): the look every run of the claims folder has reached
    (:func:`hexbridge.report.looks.reached_look`)."""
    return _reached(data.runs, data.seeds, data.looks)


def _per_seed(runs: pd.DataFrame, config: str, measure: str) -> tuple[dict[int, float],
                                                                       set[int]]:
    r = runs[runs["config"] == config]
    ok = r[r["finished"]]
    return ({int(s): float(v) for s, v in zip(ok["seed"], ok[measure], strict=True)},
            {int(s) for s in r.loc[r["failed"], "seed"]})


def _groups(data: ClaimsData, runs: pd.DataFrame, config: str, measure: str,
            seeds: set[int]) -> list[np.ndarray]:
    r = runs[(runs["config"] == config) & runs["finished"] & runs["seed"].isin(seeds)]
    if measure == "travel":
        return [data.travel.get((config, int(s)), np.array([], float)) for s in r["seed"]]
    return [np.array([v], float) for v in r[measure].to_numpy(float)]


def comparison_row(data: ClaimsData, runs: pd.DataFrame, form: str, claim: Mapping[str, Any],
                   comp: Mapping[str, Any], alpha: float) -> tuple[dict[str, Any],
                                                                   V.LogInterval]:
    """The statistics of one comparison of ``claim`` in ``form``, over ``runs`` (the
    runs of the look)."""
    m = claim["measure"]
    rb, ra = data.run_config(form, comp["b"]), data.run_config(form, comp["a"])
    b, fb = _per_seed(runs, rb, m)
    a, fa = _per_seed(runs, ra, m)
    logs, dropped = V.log_ratios(b, a, fb | fa)
    iv = V.log_interval(list(logs.values()), alpha)
    verdict, why = V.decide(iv.lo, iv.hi, comp["expected"], claim.get("figure"),
                            comp.get("tolerance"))
    pooled = V.pooled_test(_groups(data, runs, rb, m, set(logs)),
                           _groups(data, runs, ra, m, set(logs)))
    pair = runs[runs["config"].isin([ra, rb]) & runs["seed"].isin(set(logs))]
    row = {"claim": claim["id"], "form": form, "measure": m, "b": comp["b"], "a": comp["a"],
           "run_b": rb, "run_a": ra, "expected": comp["expected"],
           "tolerance": comp.get("tolerance"), "figure": claim.get("figure"),
           "alpha": alpha, "n": iv.n, "seeds_dropped": dropped,
           "effect": iv.effect, "lo": iv.lo, "hi": iv.hi, "mean_log": iv.mean_log,
           "sd_log": iv.sd_log, "verdict": verdict, "why": why,
           "magnitude": V.magnitude(iv.lo, iv.hi, claim.get("figure"))
           if verdict == V.HOLDS else "",
           "mean_b": float(np.mean(list(b[s] for s in logs))) if logs else math.nan,
           "mean_a": float(np.mean(list(a[s] for s in logs))) if logs else math.nan,
           **{f"pooled_{k}": v for k, v in pooled.items()},
           "figure_p": claim.get("figure_p"),
           "gridlocked": int((pair["status"] == "gridlock").sum()),
           "stalled": int((pair["status"] == "stalled").sum()), "runs": len(pair)}
    return row, iv


def _deciding(rows: list[dict[str, Any]], verdict: str) -> dict[str, Any]:
    """The comparison that a claim's interval columns show: the first that fails, the
    first undecided one, or, for a claim that holds, the one nearest to not holding."""
    for v in (V.FAILS, V.UNDECIDED):
        if verdict == v:
            return next(r for r in rows if r["verdict"] == v)

    def margin(r: dict[str, Any]) -> float:
        if r["expected"] == "within":
            return min(r["lo"] + r["tolerance"], r["tolerance"] - r["hi"])
        return -r["hi"] if r["expected"] in ("<0", "<=0") else r["lo"]
    return min(rows, key=margin)


def _seeds_text(n: int | None, intervals: list[V.LogInterval]) -> str:
    """The seeds an undecided claim would need; none projected from the spread of fewer
    than :data:`~hexbridge.stats.inference.MIN_SEEDS` per-seed values."""
    if any(iv.n < MIN_SEEDS for iv in intervals):
        return f"unknown (fewer than {MIN_SEEDS} seeds)"
    if n is not None:
        return str(n)
    return f"more than {V.SEEDS_CAP}"


def claim_rows(data: ClaimsData, runs: pd.DataFrame, form: str, claim: Mapping[str, Any],
               n_looks: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(the verdict row, the comparison rows) of one claim in one form."""
    base = {"claim": claim["id"], "form": form, "says": claim.get("says", ""),
            "measure": claim["measure"], "expected": claim["expected"],
            "figure": claim.get("figure"), "figure_p": claim.get("figure_p")}
    form_runs = runs[runs["form"] == form]
    if claim["expected"] == "never-decreases":
        ok = form_runs[form_runs["finished"]]
        nd = V.never_decreases(ok["entropy_drops"], ok["entropy_max_drop"])
        return {**base, "verdict": nd["verdict"], "magnitude": "", "comparisons": 0,
                "alpha": math.nan, "level": math.nan,
                "seeds_used": int(ok["seed"].nunique()),
                "seeds_dropped": int(form_runs.loc[form_runs["failed"], "seed"].nunique()),
                "seeds_needed": "", "deciding": "", "effect": math.nan, "lo": math.nan,
                "hi": math.nan, "runs": int(len(ok)),
                "gridlocked": int((ok["status"] == "gridlock").sum()),
                "stalled": int((ok["status"] == "stalled").sum()),
                "runs_decreasing": nd["runs_decreasing"],
                "decreasing_samples": nd["decreasing_samples"],
                "largest_drop_bits": nd["largest_drop_bits"],
                **V.weighted_check(ok["entropy_weighted_drops"])}, []
    alpha = V.claim_level(len(claim["comparisons"]), n_looks)
    got = [comparison_row(data, form_runs, form, claim, c, alpha)
           for c in claim["comparisons"]]
    rows, ivs = [g[0] for g in got], [g[1] for g in got]
    verdict = V.combine([r["verdict"] for r in rows])
    comps = [V.Comparison(c["expected"], claim.get("figure"), c.get("tolerance"))
             for c in claim["comparisons"]]
    needed = (_seeds_text(V.seeds_needed(ivs, comps, alpha), ivs)
              if verdict == V.UNDECIDED else "")
    d = _deciding(rows, verdict)
    used = form_runs[form_runs["config"].isin({r["run_b"] for r in rows}
                                              | {r["run_a"] for r in rows})]
    used_seeds = {int(s) for s in used["seed"]}
    dropped = {int(s) for s in used.loc[used["failed"], "seed"]}
    return {**base, "verdict": verdict,
            "magnitude": V.claim_magnitude([r["magnitude"] for r in rows])
            if verdict == V.HOLDS else "",
            "comparisons": len(rows), "alpha": alpha, "level": 1.0 - alpha,
            "seeds_used": len(used_seeds - dropped), "seeds_dropped": len(dropped),
            "seeds_needed": needed, "deciding": f"{d['b']} vs {d['a']}",
            "effect": d["effect"], "lo": d["lo"], "hi": d["hi"],
            "runs": int(used["finished"].sum()),
            "gridlocked": int((used["status"] == "gridlock").sum()),
            "stalled": int((used["status"] == "stalled").sum()),
            "runs_decreasing": math.nan, "decreasing_samples": math.nan,
            "largest_drop_bits": math.nan, "weighted_runs_decreasing": math.nan,
            "weighted_decreasing_samples": math.nan}, rows


def evaluate(data: ClaimsData, seeds: int, n_looks: int | None = None
             ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(verdicts, comparisons) of every claim in every form over the study's first
    ``seeds`` seeds; the level is split over ``n_looks`` planned looks (default: the
    plan's looks, 1 without any)."""
    if n_looks is None:
        n_looks = max(1, len(data.looks))
    keep = set(data.seeds[:seeds])
    runs = data.runs[data.runs["seed"].isin(keep)]
    vrows, crows = [], []
    for claim in data.plan["claims"]:
        for form in data.forms:
            v, cs = claim_rows(data, runs, form, claim, n_looks)
            vrows.append(v)
            crows += cs
    return pd.DataFrame(vrows), pd.DataFrame(crows)


def evaluate_claims(claims_dir: str | Path, seeds: int) -> pd.DataFrame:
    """The verdicts (one row per claim x form) of a claims folder over its first
    ``seeds`` seeds: what the until-decided loop reads after each look."""
    return evaluate(load_claims(claims_dir, seeds=seeds), seeds)[0]


def all_decided(verdicts: pd.DataFrame) -> bool:
    return bool(len(verdicts)) and bool((verdicts["verdict"] != V.UNDECIDED).all())
