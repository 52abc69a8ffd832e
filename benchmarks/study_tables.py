"""Prints the Markdown tables of docs/studies.md from hexbridge report folders.

    hexbridge report runs/studies/discounting runs/studies/discounting-previous \\
        --out /tmp/rep-discounting
    python benchmarks/study_tables.py /tmp/rep-discounting

For one report folder (one study, or two side by side) it prints, from the report's
own CSV files (summary.csv, tests.csv, tests-across.csv), so that every number in the
docs is one the report computed:

* one row per (study, configuration): how the runs ended, aircraft arrived and never
  arrived, mean travel time of the arrived aircraft pooled and per seed with 95%
  intervals, mean time in the airspace of every aircraft that entered, mean entry delay
  of the entered aircraft, final entropy (cumulative map);
* the tests of each study (b against a: relative difference and Holm-adjusted p-values,
  Welch pooled, paired t and Wilcoxon per seed);
* with two folders, the tests across them (the same configuration and seeds).

    python benchmarks/study_tables.py --outcomes runs/studies/discounting \
        runs/studies/discounting-previous ...

prints instead, from each study folder's own study.parquet, one row per study: its
runs by how they ended and the aircraft that never arrived (docs/studies.md, "The
rule change in one table").
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd


def _s(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:,.0f} s"


def _ci(lo: float, hi: float) -> str:
    return "n/a" if not (math.isfinite(lo) and math.isfinite(hi)) else f"{lo:,.0f} to {hi:,.0f}"


def _p(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}".rstrip("0").rstrip(".") if p < 1 else "1"


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.1f}%"


def summary_rows(summary: pd.DataFrame) -> list[str]:
    out = ["| study | config | complete / gridlock / stalled / max_time (failed) | arrived "
           "(never arrived) of aircraft | travel, pooled (95% CI) | travel, per seed (95% CI) "
           "| time in airspace (entered) | entry delay (entered) | final entropy |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in summary.itertuples(index=False):
        never = int(r.never_arrived)
        out.append(
            f"| {r.study} | {r.config} | {int(r.complete)} / {int(r.gridlock)} / "
            f"{int(r.stalled)} / {int(r.max_time)}"
            + (f" ({int(r.failed)})" if int(r.failed) else "")
            + f" | {int(r.arrived):,} ({never:,}, {100 * never / max(1, int(r.aircraft)):.1f}%)"
              f" of {int(r.aircraft):,} | {_s(r.travel_mean_s)} "
              f"({_ci(r.travel_ci_lo_s, r.travel_ci_hi_s)})"
              f" | {_s(r.travel_seed_mean_s)} ({_ci(r.travel_seed_ci_lo_s, r.travel_seed_ci_hi_s)})"
              f" | {_s(r.time_in_airspace_mean_s)} | {_s(r.entry_delay_mean_s)} | "
              f"{r.entropy_final:.1f} |")
    return out


def test_rows(tests: pd.DataFrame, study_col: bool = True) -> list[str]:
    out = [("| study " if study_col else "") + "| b against a | b/a - 1 pooled | Welch p (Holm) | "
           "b/a - 1 per seed | paired t p (Holm) | Wilcoxon p | seeds |",
           ("|---" if study_col else "") + "|---|---|---|---|---|---|---|"]
    for r in tests.itertuples(index=False):
        lead = f"| {r.study} " if study_col else ""
        out.append(f"{lead}| {r.b} vs {r.a} | {_pct(r.rel_diff)} | {_p(r.welch_p_holm)} | "
                   f"{_pct(r.paired_rel_diff)} | {_p(r.paired_p_holm)} | {_p(r.wilcoxon_p)} | "
                   f"{int(r.n_paired)} |")
    return out


def outcome_rows(study_dirs: list[Path]) -> list[str]:
    out = ["| study | complete | gridlock | stalled | max_time | aircraft never arrived |",
           "|---|---|---|---|---|---|"]
    for d in study_dirs:
        t = pd.read_parquet(d / "study.parquet")
        c = t["status"].value_counts()
        n_ac, n_arr = int(t["aircraft"].sum()), int(t["arrived"].sum())
        out.append(f"| {d.name} | {c.get('complete', 0)} | {c.get('gridlock', 0)} | "
                   f"{c.get('stalled', 0)} | {c.get('max_time', 0)} | {n_ac - n_arr:,} of "
                   f"{n_ac:,} ({100 * (n_ac - n_arr) / max(1, n_ac):.1f}%) |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path,
                    help="report folders (or study folders with --outcomes)")
    ap.add_argument("--outcomes", action="store_true",
                    help="the run outcomes of study folders instead of a report's tables")
    args = ap.parse_args()
    if args.outcomes:
        print("\n".join(outcome_rows(args.dirs)))
        return
    for d in args.dirs:
        print(f"<!-- from {d} -->")
        print("\n".join(summary_rows(pd.read_csv(d / "summary.csv"))))
        print()
        tests = pd.read_csv(d / "tests.csv")
        if len(tests):
            print("\n".join(test_rows(tests)))
            print()
        across = d / "tests-across.csv"
        if across.is_file():
            t = pd.read_csv(across)
            if len(t):
                print("\n".join(test_rows(t, study_col=False)))
                print()


if __name__ == "__main__":
    main()
