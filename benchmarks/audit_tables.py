"""Prints the Markdown tables of docs/audit.md from an audit folder and its report.

    hexbridge report runs/studies/audit
    python benchmarks/audit_tables.py runs/studies/audit [--report DIR] [--workers N ...]

Every number comes from the report's own CSV files (audit-travel.csv,
audit-airspace.csv, audit-entropy.csv, audit-outcomes.csv, audit-robustness-*.csv) or
the folder's study.parquet (task wall times): the main table per measure (variants
down, comparisons across), the run outcomes per variant, which comparisons keep their
direction and per-seed significance under every variant, and the run times with the
projection ``sum of task times / N`` for N workers.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.1f}%"


def _p(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:.2g}" if x >= 1e-4 else f"{x:.0e}"


def cell(r) -> str:
    if not math.isfinite(r.effect):
        return "no result"
    eff = f"**{_pct(r.effect)}**" if r.significant else _pct(r.effect)
    mark = " †" if isinstance(r.notes, str) and r.notes else ""
    return (f"{eff}{mark} ({_pct(r.effect_ci_lo)} to {_pct(r.effect_ci_hi)}; "
            f"t {_p(r.paired_p_holm)}, W {_p(r.wilcoxon_p_holm)}; "
            f"pooled {_pct(r.pooled_effect)}, {_p(r.welch_p_holm)})")


def main_table(df: pd.DataFrame) -> str:
    comps = list(dict.fromkeys(df["comparison"]))
    labels = {c: c.split(":", 1)[1].replace("-vs-", " vs ") for c in comps}
    variants = list(dict.fromkeys(df["variant"]))
    rows = {(r.variant, r.comparison): r for r in df.itertuples(index=False)}
    lines = ["| variant | " + " | ".join(labels[c] for c in comps) + " |",
             "|---|" + "---|" * len(comps)]
    for v in variants:
        lines.append(f"| {v} | " + " | ".join(cell(rows[(v, c)]) for c in comps) + " |")
    return "\n".join(lines)


def outcomes(oc: pd.DataFrame) -> str:
    lines = ["| variant | runs | complete | gridlock | stalled | max_time | failed | aircraft "
             "never arrived |", "|---|---|---|---|---|---|---|---|"]
    for r in oc.itertuples(index=False):
        sh = [f"{getattr(r, s)} ({100 * getattr(r, s + '_share'):.0f}%)"
              for s in ("complete", "gridlock", "stalled", "max_time")]
        na = (f"{r.never_arrived:,} of {r.aircraft:,} ({100 * r.never_arrived_share:.1f}%)"
              if math.isfinite(r.never_arrived_share) else "n/a")
        lines.append(f"| {r.variant} | {r.runs} | " + " | ".join(sh) + f" | {r.failed} | {na} |")
    return "\n".join(lines)


def robustness(rb: pd.DataFrame) -> str:
    lines = ["| comparison | baseline | same under every variant | direction turns under | "
             "per-seed significance changes under |", "|---|---|---|---|---|"]
    for r in rb.itertuples(index=False):
        sig = "significant" if r.baseline_significant else "n.s."
        d = r.direction_changes_under if isinstance(r.direction_changes_under, str) else ""
        s = r.significance_changes_under if isinstance(r.significance_changes_under, str) \
            else ""
        lines.append(f"| {r.comparison} | {_pct(r.baseline_effect)} ({sig}) | "
                     f"{'yes' if r.robust else 'no'} | {d or '-'} | {s or '-'} |")
    return "\n".join(lines)


def timing(audit_dir: Path, workers: list[int]) -> str:
    t = pd.read_parquet(audit_dir / "study.parquet")
    done = t[t["status"].isin(["complete", "gridlock", "stalled", "max_time"])]
    w = done["wall_s"].dropna()
    total = float(w.sum())
    lines = [f"finished runs: {len(done)} of {len(t)}; seeds: "
             f"{', '.join(map(str, sorted(set(done['seed']))))}",
             f"task time per run: mean {w.mean():.1f} s, median {w.median():.1f} s, "
             f"max {w.max():.1f} s; sum {total:,.0f} s",
             "projected wall time = sum of task times / N workers, for these runs and for "
             "15 seeds (scaled by 15 / seeds run):"]
    scale = 15 / max(1, done["seed"].nunique())
    for n in workers:
        lines.append(f"  N = {n}: {total / n / 60:,.1f} min; 15 seeds "
                     f"{total * scale / n / 60:,.1f} min")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("audit_dir", type=Path)
    ap.add_argument("--report", type=Path, default=None, help="default AUDIT_DIR/report")
    ap.add_argument("--workers", type=int, nargs="*", default=[2, 8, 32, 128])
    a = ap.parse_args()
    rep = a.report or a.audit_dir / "report"
    for m, title in (("travel", "Mean travel time"), ("airspace", "Time in the airspace"),
                     ("entropy", "Final entropy")):
        print(f"### {title}\n")
        print(main_table(pd.read_csv(rep / f"audit-{m}.csv")))
        print()
        print(robustness(pd.read_csv(rep / f"audit-robustness-{m}.csv")))
        print()
    print("### Outcomes\n")
    print(outcomes(pd.read_csv(rep / "audit-outcomes.csv")))
    print()
    print(timing(a.audit_dir, a.workers))


if __name__ == "__main__":
    main()
