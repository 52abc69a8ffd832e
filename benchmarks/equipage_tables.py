"""Prints the Markdown tables of the equipage studies in docs/studies.md from the study
folders, with the report's own statistics (hexbridge.report):

    python benchmarks/equipage_tables.py runs/studies/equipage runs/studies/equipage-limited

For each study folder:

* one row per ownship share: how the runs ended (complete / gridlock / stalled /
  max_time), aircraft that never arrived, the mean travel time of the arrived ownships
  and of the arrived direct aircraft and of all arrived aircraft (mean over seeds of the
  per-seed means, with its 95% t-interval), mean entry delay of the entered aircraft,
  final entropy (cumulative map, mean over runs);
* the tests between neighbouring shares (b against a) of the travel time of all
  arrived aircraft, of the ownships and of the direct aircraft, of 100% against 0%
  ownships, and within each mixed share of its direct aircraft against its ownships:
  relative difference of the per-seed means, paired t-test p (per seed) and Welch p
  (pooled aircraft), both Holm-adjusted over the study's table.
"""

from __future__ import annotations

import argparse
import math

from hexbridge.report.study.report import (
    holm,
    load_study_data,
    paired_tests,
    summary_table,
    t_interval,
    welch_test,
)


def _seed_means(ac, cfg, cls=None):
    a = ac[(ac["config"] == cfg) & (ac["status"] == "arrived")]
    if cls is not None:
        a = a[a["behaviour"] == cls]
    return {int(s): float(g["travel_s"].mean()) for s, g in a.groupby("seed")}, \
        a["travel_s"].to_numpy(float)


def _ci(iv) -> str:
    if not math.isfinite(iv.mean):
        return "n/a"
    if not math.isfinite(iv.lo):
        return f"{iv.mean:,.0f} s"
    return f"{iv.mean:,.0f} s [{iv.lo:,.0f}, {iv.hi:,.0f}]"


def _p(p: float) -> str:
    return "n/a" if not math.isfinite(p) else (f"{p:.2g}" if p >= 1e-4 else f"{p:.1e}")


def study_tables(d: str) -> str:
    data = load_study_data(d)
    ac = data.aircraft
    summ = summary_table(data).set_index("config")
    lines = [f"#### {data.label} ({len(data.runs)} runs)", "",
             "| ownship share | runs: complete / gridlock / stalled / max_time | never "
             "arrived | travel, ownships | travel, direct | travel, all | entry delay | "
             "entropy (end) |", "|---|---|---|---|---|---|---|---|"]
    for cfg in data.configs:
        s = summ.loc[cfg]
        own = t_interval(list(_seed_means(ac, cfg, "ownship")[0].values()))
        dire = t_interval(list(_seed_means(ac, cfg, "direct")[0].values()))
        allv = t_interval(list(_seed_means(ac, cfg)[0].values()))
        lines.append(
            f"| {cfg.removeprefix('own')}% | {int(s.complete)} / {int(s.gridlock)} / "
            f"{int(s.stalled)} / {int(s.max_time)} | {int(s.never_arrived)} of "
            f"{int(s.aircraft)} | {_ci(own)} | {_ci(dire)} | {_ci(allv)} | "
            f"{s.entry_delay_mean_s:,.0f} s | {s.entropy_final:.1f} |")
    lines += ["", "| b vs a | aircraft | rel. diff (per seed) | paired p (Holm) | "
              "Welch p (Holm) |", "|---|---|---|---|---|"]
    rows = []
    cfgs = data.configs
    pairs = [(a, b, who, cls, cls) for a, b in zip(cfgs, cfgs[1:], strict=False)
             for who, cls in (("all", None), ("ownships", "ownship"), ("direct", "direct"))]
    pairs.append((cfgs[0], cfgs[-1], "all", None, None))  # no ownship against all of them
    # within one share: the direct aircraft against the ownships of the same runs
    pairs += [(c, c, "direct vs ownships", "ownship", "direct") for c in cfgs[1:-1]]
    for a, b, who, cls_a, cls_b in pairs:
        sa, xa = _seed_means(ac, a, cls_a)
        sb, xb = _seed_means(ac, b, cls_b)
        if not (sa and sb):
            continue
        pt = paired_tests(sa, sb)
        _t, pw = welch_test(xa, xb)
        rel = pt["mean_b"] / pt["mean_a"] - 1.0 if pt["mean_a"] else math.nan
        rows.append((f"{b} vs {a}" if a != b else a, who, rel, pt["p"], pw, int(pt["n"])))
    ph = holm([r[3] for r in rows])
    pwh = holm([r[4] for r in rows])
    for r, p1, p2 in zip(rows, ph, pwh, strict=True):
        lines.append(f"| {r[0]} | {r[1]} | {100 * r[2]:+.1f}% ({r[5]} seeds) | {_p(p1)} | "
                     f"{_p(p2)} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study_dirs", nargs="+")
    args = ap.parse_args()
    for d in args.study_dirs:
        print(study_tables(d))
        print()


if __name__ == "__main__":
    main()
