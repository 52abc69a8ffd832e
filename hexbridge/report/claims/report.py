"""The verdict page of a claims folder: ``CLAIMS_DIR/report/`` (docs/claims.md).

Three steps, each usable alone: :mod:`.evaluate` computes the verdicts and
comparisons as tidy tables (written as ``verdicts.csv`` and ``comparisons.csv``),
:mod:`.figures` draws one forest plot per claim from them, and the HTML here
only lays them out: one table, claims down and forms across, each cell a coloured
verdict with its effect and interval, then the forest plots. The report is evaluated
at the largest planned look that every run has reached. ``looks.csv`` (written by
``hexbridge study --until-decided``) holds the verdicts of every look reached.
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ..._version import __version__
from ...errors import ReportError
from ...outputs import atomic_write_text
from ...stats import verdicts as V
from ...stats.inference import MIN_SEEDS
from ..html import CSS, html_img, refused_note, report_folders
from ..looks import look_note as _look_note
from .data import ClaimsData, load_claims
from .evaluate import evaluate, reached_look
from .figures import fig_claim, short

LOOKS_TABLE = "looks.csv"
VERDICTS_TABLE = "verdicts.csv"
COMPARISONS_TABLE = "comparisons.csv"


@dataclass
class ClaimsReport:
    out: Path
    html: Path
    tables: list[Path]
    figures: list[Path]
    verdicts: pd.DataFrame
    comparisons: pd.DataFrame
    seeds: int
    look_note: str
    damaged: list[str] = field(default_factory=list)  # refused runs, one line each


def write_claims_report(claims_dir: str | Path, out: str | Path | None = None, *,
                        seeds: int | None = None) -> ClaimsReport:
    """``verdicts.csv``, ``comparisons.csv``, one forest plot per claim and
    ``report.html`` of a claims folder (default folder ``CLAIMS_DIR/report``), at the
    largest planned look every run has reached, or at the first ``seeds`` seeds (the
    look an until-decided run stopped at)."""
    given = seeds is not None
    if seeds is None:  # the statuses first: only the runs of the look are read
        seeds, planned = reached_look(load_claims(claims_dir, read=False))
    data = load_claims(claims_dir, seeds=seeds)
    if given:
        planned = seeds in data.looks
    if not seeds:
        raise ReportError(f"{data.dir}: no seed has all its runs finished yet; nothing to "
                          f"report")
    verdicts, comps = evaluate(data, seeds)
    outd = Path(out) if out is not None else data.dir / "report"
    note = _look_note(data.looks, seeds, planned, stopped=given)
    return write_pages(data, verdicts, comps, outd, seeds, note)


def write_pages(data: ClaimsData, verdicts: pd.DataFrame, comps: pd.DataFrame, outd: Path,
                seeds: int, note: str) -> ClaimsReport:
    figd = report_folders(outd)
    tables = [outd / VERDICTS_TABLE, outd / COMPARISONS_TABLE]
    atomic_write_text(tables[0], verdicts.to_csv(index=False))
    atomic_write_text(tables[1], comps.to_csv(index=False))
    figs = []
    for claim in data.plan["claims"]:
        if not claim["comparisons"]:
            continue
        cc = comps[comps["claim"] == claim["id"]]
        figs.append(fig_claim(claim | {"tolerance": cc["tolerance"].iloc[0]}, cc, data.forms,
                              figd / f"claim-{claim['id']}.png"))
    looks = outd / LOOKS_TABLE
    page = claims_page(data, verdicts, comps, figs, note,
                       pd.read_csv(looks) if looks.is_file() else None, seeds)
    html_path = outd / "report.html"
    atomic_write_text(html_path, page)
    return ClaimsReport(outd, html_path, tables, figs, verdicts, comps, seeds, note,
                        list(data.damaged))


def append_look(outd: Path, seeds: int, verdicts: pd.DataFrame) -> Path:
    """Add the verdicts of one look to ``looks.csv`` (a look already there is replaced:
    a resumed study evaluates its looks again, to the same verdicts)."""
    report_folders(outd)
    path = outd / LOOKS_TABLE
    cols = ["look", "claim", "form", "verdict", "magnitude", "alpha", "seeds_used",
            "seeds_dropped", "seeds_needed", "deciding", "effect", "lo", "hi", "gridlocked",
            "runs"]
    rows = verdicts.assign(look=seeds)[cols]
    if path.is_file():
        old = pd.read_csv(path, dtype={"seeds_needed": str})
        rows = pd.concat([old[old["look"] != seeds], rows], ignore_index=True)
    atomic_write_text(path, rows.sort_values("look", kind="stable").to_csv(index=False))
    return path


# -- HTML -------------------------------------------------------------------------

VERDICT_CSS = """
table.verdicts th{text-align:left}
table.verdicts td{text-align:left;white-space:normal;vertical-align:top}
table.verdicts td.v{min-width:9em}
td.holds{background:#d9f0d3}td.fails{background:#f4c7c3}td.undecided{background:#eeeeee}
.verdict{font-weight:700;font-size:1.05em}
.small{font-size:.85em;color:#333;overflow-wrap:anywhere}
"""
CLAIMS_CSS = CSS + VERDICT_CSS + ".cols{--n:1}\n"


def _pct(x: Any) -> str:
    x = float(x)
    return f"{100 * x:+.1f}%" if math.isfinite(x) else "&ndash;"


def _p(x: Any) -> str:
    x = float(x)
    if not math.isfinite(x):
        return "&ndash;"
    return f"{x:.2g}" if x >= 1e-4 else f"{x:.1e}"


SHOWN_PCT = 10.0  # a bound above +1,000% is shown as "> +1,000%" (the CSVs keep it)


def _bound(x: Any) -> str:
    x = float(x)
    return f"&gt; +{100 * SHOWN_PCT:,.0f}%" if math.isfinite(x) and x > SHOWN_PCT else _pct(x)


def _interval(r: Mapping[str, Any]) -> str:
    """The effect and its interval as a reader can take them in: an interval from
    (almost) -100% (a ratio near 0) to above +100% (more than double) says nothing and
    reads "wider than +-100%"; a bound above +1,000% reads "> +1,000%". The numbers
    themselves are in verdicts.csv and comparisons.csv."""
    lo, hi = float(r["lo"]), float(r["hi"])
    if math.isfinite(lo) and math.isfinite(hi) and lo <= -0.995 and hi >= 1.0:
        return f"{_bound(r['effect'])} [wider than &plusmn;100%]"
    return f"{_bound(r['effect'])} [{_bound(lo)}, {_bound(hi)}]"


def earlier_verdicts(looks: pd.DataFrame | None, claim: str, form: str, seeds: int,
                     verdict: str) -> list[tuple[int, str]]:
    """(look, verdict) of every look before ``seeds`` in ``looks`` (looks.csv) at which
    the claim's verdict in ``form`` differs from ``verdict`` (the last look's, which
    stands)."""
    if looks is None or not len(looks):
        return []
    r = looks[(looks["claim"] == claim) & (looks["form"] == form) & (looks["look"] < seeds)]
    return [(int(k), str(x)) for k, x in zip(r["look"], r["verdict"], strict=True)
            if str(x) != verdict]


def verdict_cell(v: Mapping[str, Any], comps: pd.DataFrame,
                 earlier: Sequence[tuple[int, str]] = ()) -> str:
    """One cell: the verdict, its magnitude or the seeds it needs, each comparison's
    effect and interval, the runs that gridlocked, and the earlier looks whose verdict
    differs (``earlier``: (seeds, verdict))."""
    lines = [f"<span class='verdict'>{html.escape(v['verdict'])}</span>"]
    if v["magnitude"]:
        lines[0] += f" ({html.escape(v['magnitude'])})"
    if v["expected"] == "never-decreases":
        lines.append(f"{int(v['runs_decreasing'])} of {int(v['runs'])} runs decrease, "
                     f"{int(v['decreasing_samples'])} samples, largest drop "
                     f"{float(v['largest_drop_bits']):.3g} bits")
        w = float(v.get("weighted_decreasing_samples", math.nan))
        lines.append("count-weighted entropy (a check of the recorder, not a verdict): "
                     + (f"{int(w)} decreasing samples in "
                        f"{int(v['weighted_runs_decreasing'])} runs" if math.isfinite(w)
                        else "not recorded"))
    for r in comps.to_dict("records"):
        label = (f"{html.escape(short(r['b']))}/{html.escape(short(r['a']))}: "
                 if len(comps) > 1 else "")
        lines.append(f"{label}{_interval(r)}")
    if len(comps) == 1:
        r = comps.iloc[0]
        pub = (f"; publication p {_p(v['figure_p'])}"
               if v.get("figure_p") is not None and math.isfinite(float(v["figure_p"])) else "")
        lines.append(f"pooled Welch p {_p(r['pooled_welch_p'])}, design effect "
                     f"{float(r['pooled_design_effect']):.3g}{pub}")
    if v["verdict"] == V.UNDECIDED and v["seeds_needed"]:
        need = str(v["seeds_needed"])
        lines.append(f"needs {html.escape(need)} seeds" if need[:1].isdigit()
                     or need.startswith("more than") else f"seeds needed: {html.escape(need)}")
    lines.append(f"{int(v['gridlocked'])} of {int(v['runs'])} runs gridlocked")
    if earlier:
        lines.append("<b>earlier looks differ</b>: " + "; ".join(
            f"{html.escape(x)} at {k} seeds" for k, x in earlier))
    return (f"<td class='v {html.escape(v['verdict'])}'>{lines[0]}<br><span class='small'>"
            + "<br>".join(lines[1:]) + "</span></td>")


def verdict_tables(verdicts: pd.DataFrame, comps: pd.DataFrame, forms: Sequence[str],
                   claims: Sequence[Mapping[str, Any]], per_table: int = 3) -> str:
    """The verdict table cut into parts of at most ``per_table`` forms (an audit's
    variants), so that each part reads on an 800 px screen."""
    parts = [list(forms[k:k + per_table]) for k in range(0, len(forms), per_table)]
    if len(parts) == 1:
        return verdict_table(verdicts, comps, forms, claims)
    return "\n".join(f"<h3>{html.escape(', '.join(p))}</h3>"
                     + verdict_table(verdicts, comps, p, claims) for p in parts)


def verdict_table(verdicts: pd.DataFrame, comps: pd.DataFrame, forms: Sequence[str],
                  claims: Sequence[Mapping[str, Any]], looks: pd.DataFrame | None = None,
                  seeds: int = 0) -> str:
    """The one table: claims down, forms (or an audit's variants) across; with
    ``looks`` (looks.csv) and the look evaluated (``seeds``), each cell names the
    earlier looks whose verdict differs."""
    head = "<th>claim</th>" + "".join(f"<th>{html.escape(f)}</th>" for f in forms)
    vi = verdicts.set_index(["claim", "form"])
    body = []
    for c in claims:
        cells = [f"<td><b>{html.escape(c['id'])}</b><br><span class='small'>"
                 f"{html.escape(c.get('says', ''))}</span></td>"]
        for f in forms:
            cc = comps[(comps["claim"] == c["id"]) & (comps["form"] == f)] if len(comps) \
                else comps
            v = {**vi.loc[(c["id"], f)].to_dict()}
            cells.append(verdict_cell(v, cc, earlier_verdicts(looks, c["id"], f, seeds,
                                                              v["verdict"])))
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f"<table class='verdicts'><thead><tr>{head}</tr></thead><tbody>"
            f"{''.join(body)}</tbody></table>")


LEGEND = (
    "Each cell: the verdict (green holds, red fails, grey undecided), then the effect of "
    "each comparison b/a - 1 (the geometric mean over seeds of the per-seed ratio of the "
    "measure, minus 1) with its interval at the claim's level (familywise 95%: alpha 0.05 "
    "split over the claim's comparisons and the planned looks; an interval from -100% to "
    "above +100% reads 'wider than +-100%'), the seeds an undecided "
    "claim would need at the observed mean and spread (from 3 seeds on), and how many of "
    "the runs involved gridlocked; for a claim of one comparison, the publication's own "
    "test beside it (Welch on the aircraft of all runs pooled, which treats aircraft of "
    "one run as independent) with its design effect 1 + (m - 1) max(ICC, 0). A comparison "
    "holds when its "
    "interval lies on the expected side of 0; it fails when it lies on the other side, "
    "or when it contains 0 and excludes the "
    "publication's figure, or (without a figure) lies inside +-2%. The rule and its "
    "statistics are in docs/claims.md; every number is in verdicts.csv and comparisons.csv.")

GRIDLOCK_NOTE = (
    "Gridlock: a run that gridlocks ends with aircraft stuck in the airspace or never "
    "admitted. Its travel time is the mean of the aircraft that got through, so in a form "
    "where many runs gridlock (the profile as written) the travel verdicts compare the "
    "aircraft that got through, not all of the traffic: a configuration that gridlocks "
    "sooner may look faster. Congestion counts the stuck aircraft to the end of the "
    "release period, so it does not have this bias.")


def _looks_html(looks: pd.DataFrame | None) -> list[str]:
    if looks is None or not len(looks):
        return []
    t = looks.pivot_table(index=["claim", "form"], columns="look", values="verdict",
                          aggfunc="first", sort=False)
    rows = "".join("<tr><td>" + html.escape(f"{c} ({f})") + "</td>" + "".join(
        f"<td class='{html.escape(str(x))}'>{html.escape(str(x))}</td>" for x in r) + "</tr>"
        for (c, f), r in t.iterrows())
    head = "".join(f"<th>{int(k)} seeds</th>" for k in t.columns)
    return ["<h2>Verdicts at each look</h2><p class='note'>From looks.csv: the verdict "
            "of every claim and form at each look the study reached. The level is split "
            "over every planned look, so the intervals of all looks hold together at the "
            "familywise level; a claim's verdict is that of the last look reached (the "
            "most precise), and its cell above names any earlier look whose verdict "
            "differs.</p>",
            f"<table class='verdicts'><thead><tr><th>claim (form)</th>{head}</tr></thead>"
            f"<tbody>{rows}</tbody></table>"]


def gridlock_shares(data: ClaimsData) -> str:
    """One sentence: per form, how many of its finished runs gridlocked."""
    parts = []
    for f in data.forms:
        r = data.runs[(data.runs["form"] == f) & data.runs["finished"]]
        g = int((r["status"] == "gridlock").sum())
        parts.append(f"{html.escape(f)}: {g} of {len(r)} runs gridlocked"
                     + (f" ({100 * g / len(r):.0f}%)" if len(r) else ""))
    return "Here, " + "; ".join(parts) + "."


def few_seeds_note(verdicts: pd.DataFrame) -> str:
    """At the top of the page, as the study report's: the claims decided on fewer than
    :data:`~hexbridge.stats.inference.MIN_SEEDS` seeds, and what their numbers are worth."""
    if not len(verdicts) or "comparisons" not in verdicts:
        return ""
    few = verdicts[(verdicts["comparisons"] > 0) & (verdicts["seeds_used"] < MIN_SEEDS)]
    if not len(few):
        return ""
    seeds = sorted({int(s) for s in few["seeds_used"]})
    n_all = int((verdicts["comparisons"] > 0).sum())
    return (f"<p class='note'><b>Fewer than {MIN_SEEDS} seeds:</b> {len(few)} of {n_all} "
            f"claim cells rest on {' or '.join(map(str, seeds))} "
            f"{'seed' if seeds == [1] else 'seeds'}. Their intervals come from the spread of "
            f"so few per-seed ratios that they are very wide (undefined at one seed), no "
            f"seeds-needed figure is projected from them, and the publication's pooled "
            f"Welch p treats the aircraft of so few runs as independent samples, so it is "
            f"far too small. Run at least {MIN_SEEDS} seeds to read them.</p>")


def claims_page(data: ClaimsData, verdicts: pd.DataFrame, comps: pd.DataFrame,
                figs: Sequence[Path], note: str, looks: pd.DataFrame | None = None,
                seeds: int = 0) -> str:
    name = data.info.get("name", data.dir.name)
    counts = verdicts["verdict"].value_counts()
    tally = ", ".join(f"{int(counts.get(k, 0))} {k}" for k in (V.HOLDS, V.FAILS, V.UNDECIDED))
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><meta name='viewport' "
             f"content='width=device-width'><title>hexbridge claims: {html.escape(name)}"
             f"</title><style>{CLAIMS_CSS}</style></head><body>",
             f"<h1>hexbridge claims: {html.escape(name)}</h1>",
             f"<p class='note'>hexbridge {__version__}, written "
             f"{time.strftime('%Y-%m-%d %H:%M:%S')} from <code>{html.escape(str(data.dir))}"
             f"</code>. {len(data.plan['claims'])} claims in {len(data.forms)} forms: "
             f"{tally}.</p>", f"<p><b>{html.escape(note)}</b></p>", few_seeds_note(verdicts),
             refused_note(data.damaged),
             verdict_table(verdicts, comps, data.forms, data.plan["claims"], looks, seeds),
             f"<p class='note'>{html.escape(LEGEND)}</p>",
             f"<p class='note'>{html.escape(GRIDLOCK_NOTE)} {gridlock_shares(data)}</p>",
             *_looks_html(looks),
             "<h2>Forest plots</h2><p class='note'>One per claim: each comparison in each "
             "form, its effect with its interval at the claim's level, coloured by its "
             "verdict; the dashed line is the publication's figure, the shaded band the "
             "rule's +-2% (or the claim's tolerance). Bounds beyond +-100% are drawn at "
             "the edge.</p><div class='cols'>"]
    parts += [f"<figure>{html_img(f, f.stem)}</figure>" for f in figs]
    parts.append("</div></body></html>")
    return "\n".join(parts)
