"""The report of a sensitivity audit (:mod:`hexbridge.study.audit`): one HTML page.

Reads the audit folder only (:mod:`.data`): ``audit.json`` (the plan),
``study.parquet`` (each run's final entropy is its ``entropy_final``) and each finished
run's ``aircraft`` table (its ``timeseries`` too when the study table predates the
measures). For every variant and every comparison (configuration ``b`` of a study
against its reference ``a``) and three measures, a cell:

* per-seed effect: the mean over seeds of ``m_b(s) / m_a(s)``, where ``m(s)`` is the
  run's value (mean travel time of its arrived aircraft; mean time in the airspace of
  every aircraft that entered, non-arrived ones up to the run end; the final airspace
  entropy of the cumulative map), over the seeds both runs finished; its 95% t-interval
  over the seeds; the paired t-test (``ttest_rel(m_b, m_a)``) and the Wilcoxon
  signed-rank test on the same pairs, Holm-adjusted over the cells of the table;
* pooled effect: ``mean(b) / mean(a)`` over every aircraft of the finished runs (one value
  per run for entropy), Welch's t-test, Holm-adjusted over the table.

"Significant" means Holm-adjusted paired t p < 0.05. Effects are printed as
``ratio - 1``; a positive travel-time effect means ``b`` is slower than the reference.
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..._version import __version__
from ...outputs import STUDY_TABLE, atomic_write_text
from ..claims.report import GRIDLOCK_NOTE, VERDICT_CSS, verdict_tables
from ..claims.report import LEGEND as CLAIMS_LEGEND
from ..html import plural, refused_note
from ..study.report import (
    CSS,
    holm,
    html_img,
    new_figure,
    paired_tests,
    report_folders,
    save_figure,
    t_interval,
    welch_test,
)

# the folder's reading is audit_data's; its names stay importable from here
from .data import AUDIT_PLAN, AuditData, is_audit_dir, load_audit  # noqa: F401

ALPHA = 0.05
METRICS = {
    "travel": ("mean travel time of the arrived aircraft", "travel_s"),
    "airspace": ("mean time in the airspace of every aircraft that entered", "airspace_s"),
    "entropy": ("final airspace entropy (cumulative map)", "entropy"),
}
STATUSES = ("complete", "gridlock", "stalled", "max_time")


# -- tables -----------------------------------------------------------------------

def _per_seed(data: AuditData, run_config: str, col: str) -> dict[int, float]:
    r = data.runs[(data.runs["config"] == run_config) & data.runs["ok"]]
    return {int(s): float(v) for s, v in zip(r["seed"], r[col], strict=True)}


def _pooled(data: AuditData, run_config: str, metric: str) -> np.ndarray:
    r = data.runs[(data.runs["config"] == run_config) & data.runs["ok"]]
    if metric == "entropy":
        return r["entropy"].to_numpy(float)
    src = data.travel if metric == "travel" else data.airspace
    parts = [src[(run_config, int(s))] for s in r["seed"] if (run_config, int(s)) in src]
    return np.concatenate(parts) if parts else np.array([], dtype=float)


def cell(data: AuditData, variant: str, comp: Mapping[str, str], metric: str
         ) -> dict[str, Any]:
    """The statistics of one cell (before Holm): see the module docstring."""
    col = METRICS[metric][1]
    ra = data.run_config(variant, comp["study"], comp["a"])
    rb = data.run_config(variant, comp["study"], comp["b"])
    a, b = _per_seed(data, ra, col), _per_seed(data, rb, col)
    seeds = sorted(s for s in set(a) & set(b) if np.isfinite(a[s]) and np.isfinite(b[s])
                   and a[s] != 0)
    ratios = [b[s] / a[s] for s in seeds]
    iv = t_interval(ratios)
    pt = paired_tests({s: a[s] for s in seeds}, {s: b[s] for s in seeds})
    pa, pb = _pooled(data, ra, metric), _pooled(data, rb, metric)
    pa, pb = pa[np.isfinite(pa)], pb[np.isfinite(pb)]
    _t, wp = welch_test(pa, pb)
    ma = float(pa.mean()) if len(pa) else math.nan
    mb = float(pb.mean()) if len(pb) else math.nan
    return {"metric": metric, "variant": variant, "comparison": comp["key"],
            "study": comp["study"], "a": comp["a"], "b": comp["b"],
            "run_a": ra, "run_b": rb, "n_seeds": len(seeds),
            "effect": iv.mean - 1.0, "effect_ci_lo": iv.lo - 1.0, "effect_ci_hi": iv.hi - 1.0,
            "paired_t": pt["t"], "paired_p": pt["p"], "wilcoxon_p": pt["wilcoxon_p"],
            "pooled_mean_a": ma, "pooled_mean_b": mb,
            "pooled_effect": (mb / ma - 1.0) if ma else math.nan,
            "n_pooled_a": len(pa), "n_pooled_b": len(pb), "welch_p": wp}


def effect_table(data: AuditData, metric: str) -> pd.DataFrame:
    """Every cell of one measure's table, Holm-adjusted over the table; long form."""
    rows = [cell(data, v, c, metric) for v in data.variants for c in data.plan["comparisons"]]
    df = pd.DataFrame(rows)
    for p in ("paired_p", "wilcoxon_p", "welch_p"):
        df.insert(df.columns.get_loc(p) + 1, f"{p}_holm", holm(df[p]))
    df["significant"] = df["paired_p_holm"] < ALPHA
    df["direction"] = np.where(~np.isfinite(df["effect"]), "", np.where(
        df["effect"] > 0, "b higher", np.where(df["effect"] < 0, "b lower", "equal")))
    notes = cell_notes(data)
    df["notes"] = [notes.get((v, c), "") for v, c in zip(df["variant"], df["comparison"],
                                                        strict=True)]
    return df


def cell_notes(data: AuditData) -> dict[tuple[str, str], str]:
    """Per (variant, comparison): how the variant combined with the study's own keys."""
    by: dict[tuple[str, str, str], list[str]] = {}
    for n in data.plan.get("notes", []):
        txt = (f"{n['config']} keeps {n['key']} = {n['config_value']!r} (its contrast), "
               f"not {n['variant_value']!r}" if n["rule"] == "kept" else
               f"{n['config']}: {n['key']} = {n['variant_value']!r} replaces the study's "
               f"{n['config_value']!r}")
        by.setdefault((n["variant"], n["study"], n["config"]), []).append(txt)
    out = {}
    for v in data.variants:
        for c in data.plan["comparisons"]:
            parts = by.get((v, c["study"], c["a"]), []) + by.get((v, c["study"], c["b"]), [])
            if parts:
                out[(v, c["key"])] = "; ".join(parts)
    return out


def outcome_table(data: AuditData) -> pd.DataFrame:
    """Per variant: shares of the runs by how they ended, and the aircraft never arrived."""
    rows = []
    for v in data.variants:
        r = data.runs[data.runs["variant"] == v]
        ok = r[r["ok"]]
        n = len(r)
        row: dict[str, Any] = {"variant": v, "runs": n, "runs_ok": len(ok)}
        for s in STATUSES:
            row[s] = int((ok["status"] == s).sum())
            row[f"{s}_share"] = row[s] / n if n else math.nan
        row["failed"] = n - len(ok)
        na, nr = int(ok["n_aircraft"].sum()), int(ok["n_arrived"].sum())
        row.update({"aircraft": na, "never_arrived": na - nr,
                    "never_arrived_share": (na - nr) / na if na else math.nan})
        rows.append(row)
    return pd.DataFrame(rows)


def robustness_table(effects: pd.DataFrame, variants: Sequence[str]) -> pd.DataFrame:
    """Per comparison: the baseline's direction and significance, and the variants under
    which either changes (variants without a result are listed as such)."""
    rows = []
    for comp, g in effects.groupby("comparison", sort=False):
        g = g.set_index("variant")
        base = g.loc[variants[0]]
        flips, sig_changes, missing = [], [], []
        for v in variants[1:]:
            x = g.loc[v]
            if not np.isfinite(x["effect"]):
                missing.append(v)
                continue
            if x["direction"] != base["direction"]:
                flips.append(v)
            if bool(x["significant"]) != bool(base["significant"]):
                sig_changes.append(v)
        rows.append({"comparison": comp, "baseline_effect": base["effect"],
                     "baseline_direction": base["direction"],
                     "baseline_significant": bool(base["significant"]),
                     "robust": not flips and not sig_changes and not missing,
                     "direction_changes_under": " ".join(flips),
                     "significance_changes_under": " ".join(sig_changes),
                     "no_result_under": " ".join(missing)})
    return pd.DataFrame(rows)


# -- figures ----------------------------------------------------------------------

def fig_forest(effects: pd.DataFrame, comp: Mapping[str, str], variants: Sequence[str],
               path: Path) -> Path:
    g = effects[effects["comparison"] == comp["key"]].set_index("variant").reindex(variants)
    fig = new_figure(6.0, 0.32 * len(variants) + 1.1)
    ax = fig.add_subplot(1, 1, 1)
    y = np.arange(len(variants))[::-1]
    for yy, (_v, r) in zip(y, g.iterrows(), strict=True):
        if not np.isfinite(r["effect"]):
            continue
        colour = "#b2182b" if r["effect"] > 0 else "#2166ac"
        lo, hi = r["effect_ci_lo"], r["effect_ci_hi"]
        if np.isfinite(lo) and np.isfinite(hi):
            ax.plot([100 * lo, 100 * hi], [yy, yy], color=colour, lw=1.5)
        ax.plot([100 * r["effect"]], [yy], "o", color=colour,
                mfc=colour if r["significant"] else "white", ms=6)
        if np.isfinite(r["pooled_effect"]):
            ax.plot([100 * r["pooled_effect"]], [yy], "d", color="0.3", mfc="none", ms=5)
    ax.axvline(0, color="0.5", lw=0.8)
    ax.set_yticks(y)
    ax.set_yticklabels(variants, fontsize=8)
    ax.set_xlabel(f"{comp['b']} / {comp['a']} - 1 (%), mean travel time")
    ax.set_title(f"{comp['study']}: {comp['label']}", fontsize=9)
    ax.grid(axis="x", color="0.9")
    return save_figure(fig, path)


def claims_verdicts(data: AuditData) -> tuple[pd.DataFrame, pd.DataFrame, int] | None:
    """(verdicts, comparisons, seeds) of the claims file the audit names, one form per
    variant, over the most seeds every run has reached (one look), or None."""
    if not data.plan.get("claims"):
        return None
    from ..claims.data import from_plan
    from ..claims.evaluate import evaluate, reached_look

    table = pd.read_parquet(data.dir / STUDY_TABLE)
    plan = {**data.plan, "looks": []}
    n, _planned = reached_look(from_plan(data.dir, plan, data.info, table, data.variants,
                                         read=False))
    if not n:
        return None
    cd = from_plan(data.dir, plan, data.info, table, data.variants, n_seeds=n)
    verdicts, comps = evaluate(cd, n, n_looks=1)
    return verdicts, comps, n


# -- the report -------------------------------------------------------------------

@dataclass
class AuditReport:
    out: Path
    html: Path
    tables: list[Path]
    figures: list[Path]
    effects: dict[str, pd.DataFrame]
    outcomes: pd.DataFrame
    robustness: pd.DataFrame
    damaged: list[str] = field(default_factory=list)  # refused runs, one line each


def write_audit_report(audit_dir: str | Path, out: str | Path | None = None) -> AuditReport:
    """``report.html`` (self-contained), CSV tables and forest plots of an audit folder.
    Default folder: ``AUDIT_DIR/report``."""
    data = load_audit(audit_dir)
    outd = Path(out) if out is not None else data.dir / "report"
    figd = report_folders(outd)
    effects = {m: effect_table(data, m) for m in METRICS}
    outcomes = outcome_table(data)
    robust = {m: robustness_table(effects[m], data.variants) for m in METRICS}
    figs = []
    for comp in data.plan["comparisons"]:
        name = comp["key"].replace(":", "-")
        figs.append(fig_forest(effects["travel"], comp, data.variants,
                               figd / f"forest-{name}.png"))
    tables = []
    for m, df in effects.items():
        tables.append(outd / f"audit-{m}.csv")
        atomic_write_text(tables[-1], df.to_csv(index=False))
        tables.append(outd / f"audit-robustness-{m}.csv")
        atomic_write_text(tables[-1], robust[m].to_csv(index=False))
    tables.append(outd / "audit-outcomes.csv")
    atomic_write_text(tables[-1], outcomes.to_csv(index=False))
    tables.append(outd / "audit-runs.csv")
    atomic_write_text(tables[-1], data.runs.to_csv(index=False))
    tables.append(outd / "audit-variants.csv")
    atomic_write_text(tables[-1], pd.DataFrame(
        [{"variant": v["name"], "overrides": "; ".join(f"{k} = {val!r}" for k, val in
                                                       v["overrides"].items())}
         for v in data.plan["variants"]]).to_csv(index=False))
    tables.append(outd / "audit-notes.csv")
    atomic_write_text(tables[-1], pd.DataFrame(
        data.plan.get("notes", []),
        columns=["variant", "study", "config", "key", "rule", "config_value",
                 "variant_value"]).to_csv(index=False))
    claims = claims_verdicts(data)
    if claims is not None:
        for name, df in (("audit-verdicts.csv", claims[0]),
                         ("audit-verdict-comparisons.csv", claims[1])):
            tables.append(outd / name)
            atomic_write_text(tables[-1], df.to_csv(index=False))
    page = _html(data, effects, outcomes, robust, figs, claims)
    html_path = outd / "report.html"
    atomic_write_text(html_path, page)
    return AuditReport(outd, html_path, tables, figs, effects, outcomes, robust["travel"],
                       list(data.damaged))


# -- HTML -------------------------------------------------------------------------

AUDIT_CSS = CSS + VERDICT_CSS + """
td.cell{text-align:left;font-size:.95em;line-height:1.25;white-space:normal;min-width:8em}
td:first-child{white-space:normal}
table.wrap td{white-space:normal;overflow-wrap:anywhere}
td.up-sig{background:#f4a582}td.up{background:#fde0d2}
td.down-sig{background:#92c5de}td.down{background:#deebf7}
td.na{background:#f7f7f7;color:#888}
.small{font-size:.85em;color:#333}
"""


def _pct(x: float) -> str:
    return f"{100 * x:+.1f}%" if np.isfinite(x) else "&ndash;"


def _p(x: float) -> str:
    if not np.isfinite(x):
        return "&ndash;"
    return f"{x:.2g}" if x >= 1e-4 else f"{x:.0e}"


def _cell_html(r: Mapping[str, Any]) -> str:
    if not np.isfinite(r["effect"]):
        return f"<td class='cell na'>no result ({plural(int(r['n_seeds']), 'seed')})</td>"
    cls = ("up" if r["effect"] > 0 else "down") + ("-sig" if r["significant"] else "")
    mark = " &dagger;" if r["notes"] else ""
    title = html.escape(r["notes"]) if r["notes"] else ""
    return (f"<td class='cell {cls}' title='{title}'><b>{_pct(r['effect'])}</b>{mark} "
            f"[{_pct(r['effect_ci_lo'])}, {_pct(r['effect_ci_hi'])}]<br>"
            f"<span class='small'>t p {_p(r['paired_p_holm'])} &middot; W p "
            f"{_p(r['wilcoxon_p_holm'])} &middot; n {int(r['n_seeds'])}<br>pooled "
            f"{_pct(r['pooled_effect'])}, Welch p {_p(r['welch_p_holm'])}</span></td>")


def _main_tables(data: AuditData, df: pd.DataFrame, outcomes: pd.DataFrame | None) -> str:
    """The main table, one part per study (its comparisons across), so that a page of
    three studies' comparisons stays readable on a narrow screen; the run outcomes
    follow as their own part."""
    studies: dict[str, list[Mapping[str, Any]]] = {}
    for c in data.plan["comparisons"]:
        studies.setdefault(c["study"], []).append(c)
    parts = [f"<h3>{html.escape(st)}</h3>" + _main_table(data, df, comps, None)
             for st, comps in studies.items()]
    if outcomes is not None:
        parts.append("<h3>Run outcomes</h3>" + _main_table(data, df, [], outcomes))
    return "\n".join(parts)


def _main_table(data: AuditData, df: pd.DataFrame, comps: Sequence[Mapping[str, Any]],
                outcomes: pd.DataFrame | None) -> str:
    head = "<th>variant</th>" + "".join(
        f"<th>{html.escape(c['label'])}</th>" for c in comps)
    if outcomes is not None:
        head += ("<th>complete / gridlock / stalled / max_time (failed)</th>"
                 "<th>never arrived</th>")
    idx = df.set_index(["variant", "comparison"])
    oc = outcomes.set_index("variant") if outcomes is not None else None
    body = []
    for v in data.variants:
        cells = [f"<td>{html.escape(v)}</td>"]
        cells += [_cell_html({**idx.loc[(v, c["key"])].to_dict()}) for c in comps]
        if oc is not None:
            o = oc.loc[v]
            shares = " / ".join(f"{100 * o[f'{s}_share']:.0f}%" for s in STATUSES)
            cells.append(f"<td>{shares} ({int(o['failed'])})</td>")
            cells.append(f"<td>{100 * o['never_arrived_share']:.1f}%</td>"
                         if np.isfinite(o["never_arrived_share"]) else "<td>&ndash;</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _robust_html(rb: pd.DataFrame) -> str:
    rows = []
    for r in rb.itertuples(index=False):
        sig = "significant" if r.baseline_significant else "not significant"
        rows.append(f"<tr><td>{html.escape(r.comparison)}</td><td>{_pct(r.baseline_effect)} "
                    f"({html.escape(r.baseline_direction)}, {sig})</td>"
                    f"<td>{'yes' if r.robust else 'no'}</td>"
                    f"<td>{html.escape(r.direction_changes_under) or '&ndash;'}</td>"
                    f"<td>{html.escape(r.significance_changes_under) or '&ndash;'}</td>"
                    f"<td>{html.escape(r.no_result_under) or '&ndash;'}</td></tr>")
    return ("<table class='wrap'><thead><tr><th>comparison</th><th>baseline</th><th>same "
            "under every variant</th><th>direction changes under</th>"
            "<th>significance changes under</th><th>no result under</th></tr></thead>"
            "<tbody>" + "".join(rows) + "</tbody></table>")


def _html(data: AuditData, effects: Mapping[str, pd.DataFrame], outcomes: pd.DataFrame,
          robust: Mapping[str, pd.DataFrame], figs: Sequence[Path],
          claims: tuple[pd.DataFrame, pd.DataFrame, int] | None = None) -> str:
    """The page: what was run, the claims' verdicts (if the audit names a claims file),
    the effect tables, the forest plots, the notes, the outcomes and the failed runs."""
    parts = [*_html_head(data), refused_note(data.damaged), *_html_claims(data, claims)]
    titles = {"travel": "Mean travel time (arrived aircraft)",
              "airspace": "Time in the airspace (every aircraft that entered)",
              "entropy": "Final airspace entropy"}
    for m, df in effects.items():
        parts += [f"<h2>{titles[m]}</h2>", LEGEND,
                  _main_tables(data, df, outcomes if m == "travel" else None)]
        if m == "travel":
            parts.append(OUTCOMES_NOTE)
        parts += ["<h3>Which comparisons hold under every variant</h3>",
                  _robust_html(robust[m])]
    parts.append("<h2>Forest plots (mean travel time)</h2><p class='note'>Per comparison, "
                 "one row per variant: the per-seed effect (dot, filled when significant "
                 "per seed) with its 95% interval, and the pooled effect (diamond).</p>"
                 "<div class='cols' style='--n:2'>")
    parts += [f"<figure>{html_img(f, f.stem)}</figure>" for f in figs]
    parts.append("</div>")
    parts += [*_html_notes(data), *_html_outcomes(outcomes), *_html_failed(data),
              "</body></html>"]
    return "\n".join(parts)


LEGEND = ("<p class='note'>Each cell: the per-seed effect, mean over seeds of "
          "m_b(s)/m_a(s) - 1 (b the configuration named first, a the study's "
          "reference), with its 95% t-interval over the seeds; t p: paired t-test, W p: "
          "Wilcoxon signed-rank test, both on the per-seed values and Holm-adjusted over "
          "the cells of this table; n: seeds both runs finished; pooled: mean of b over "
          "mean of a over every aircraft of the finished runs (for entropy one value per "
          "run) - 1, Welch p Holm-adjusted over the table. Red: b higher than the "
          "reference, blue: b lower; strong colour: significant per seed (paired t p "
          f"(Holm) &lt; {ALPHA}). &dagger;: the variant replaced a setting of the study "
          "or a configuration kept its own key (hover for the note; all notes below "
          "and in audit-notes.csv).</p>")
OUTCOMES_NOTE = ("<p class='note'>Run outcomes per variant: shares of all its runs "
                 "(every configuration and seed) that ended complete, gridlocked, "
                 "stalled or at max_time, failed runs in brackets; never arrived: "
                 "aircraft of its finished runs still in the airspace or waiting at "
                 "the run end.</p>")


def _html_head(data: AuditData) -> list[str]:
    plan = data.plan
    seeds = sorted(set(data.runs["seed"]))
    n_ok = int(data.runs["ok"].sum())
    name = data.info.get("name", data.dir.name)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>hexbridge audit: "
             f"{html.escape(name)}</title><style>{AUDIT_CSS}</style></head><body>",
             f"<h1>hexbridge sensitivity audit: {html.escape(name)}</h1>",
             f"<p class='note'>hexbridge {__version__}, written "
             f"{time.strftime('%Y-%m-%d %H:%M:%S')} from the run tables of "
             f"<code>{html.escape(str(data.dir))}</code>. {len(data.variants)} variants x "
             f"{len(plan['comparisons'])} comparisons of {len(plan['studies'])} studies; "
             f"{plural(len(seeds), 'seed')} ({html.escape(', '.join(map(str, seeds)))}); {n_ok} of "
             f"{len(data.runs)} runs finished.</p>",
             "<h2>Variants</h2><table><thead><tr><th>variant</th><th>overrides</th>"
             "<th>configurations run</th></tr></thead><tbody>"]
    for v in plan["variants"]:
        ov = "; ".join(f"{k} = {val!r}" for k, val in v["overrides"].items()) or "none"
        parts.append(f"<tr><td>{html.escape(v['name'])}</td><td>{html.escape(ov)}</td>"
                     f"<td>{len(plan['unique'][v['name']])}</td></tr>")
    parts.append("</tbody></table>")
    parts.append("<p class='note'><b>How a variant combines with a study.</b> "
                 f"{html.escape(plan.get('rule', ''))} Configurations whose resolved "
                 "scenarios are equal in two studies run once per variant.</p>")
    return parts


def _html_claims(data: AuditData, claims: tuple[pd.DataFrame, pd.DataFrame, int] | None
                 ) -> list[str]:
    if claims is None:
        return []
    verdicts, comps, n = claims
    src = Path(data.plan.get("claims_source", "")).name
    return [f"<h2>Verdicts of the claims ({html.escape(src)})</h2><p class='note'>The "
            f"claims judged under every variant over the first {n} seeds (one look: alpha "
            f"0.05 split over each claim's comparisons only); in audit-verdicts.csv and "
            f"audit-verdict-comparisons.csv.</p>",
            verdict_tables(verdicts, comps, data.variants, data.plan["claims"]),
            f"<p class='note'>{html.escape(CLAIMS_LEGEND)}</p>",
            f"<p class='note'>{html.escape(GRIDLOCK_NOTE)}</p>"]


def _html_notes(data: AuditData) -> list[str]:
    notes = data.plan.get("notes", [])
    parts = [f"<h2>Notes: variants and the studies' own settings ({len(notes)})</h2>"]
    if notes:
        parts.append("<table class='wrap'><thead><tr><th>variant</th><th>study</th>"
                     "<th>configuration</th>"
                     "<th>key</th><th>rule</th><th>configuration's value</th>"
                     "<th>variant's value</th></tr></thead><tbody>")
        for n in notes:
            rule = ("kept by the configuration" if n["rule"] == "kept"
                    else "replaced by the variant")
            parts.append("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in (
                n["variant"], n["study"], n["config"], n["key"], rule,
                repr(n["config_value"]), repr(n["variant_value"]))) + "</tr>")
        parts.append("</tbody></table>")
    return parts


def _html_outcomes(outcomes: pd.DataFrame) -> list[str]:
    parts = ["<h2>Outcomes per variant</h2>"]
    cols = ["variant", "runs", "runs_ok", *STATUSES, "failed", "aircraft", "never_arrived",
            "never_arrived_share"]
    parts.append("<table><thead><tr>" + "".join(f"<th>{c.replace('_', '_<wbr>')}</th>"
                                                 for c in cols) + "</tr></thead><tbody>")
    for vals in outcomes[cols].itertuples(index=False, name=None):
        vals = list(vals)
        vals[-1] = f"{100 * vals[-1]:.1f}%" if np.isfinite(vals[-1]) else "-"
        parts.append("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in vals)
                     + "</tr>")
    parts.append("</tbody></table>")
    return parts


def _html_failed(data: AuditData) -> list[str]:
    failed = data.runs[~data.runs["ok"]]
    parts = [f"<h2>Runs</h2><p>{len(data.runs)} runs, {len(failed)} not finished "
             "(every run in audit-runs.csv)</p>"]
    if len(failed):  # a table only when there is a row to show
        parts.append("<table><thead><tr><th>run</th><th>seed</th><th>status</th>"
                     "<th>error</th></tr></thead><tbody>")
        for r in failed.itertuples(index=False):
            parts.append(f"<tr><td>{html.escape(r.config)}</td><td>{r.seed}</td>"
                         f"<td>{html.escape(r.status)}</td><td>{html.escape(r.error)}</td></tr>")
        parts.append("</tbody></table>")
    return parts
