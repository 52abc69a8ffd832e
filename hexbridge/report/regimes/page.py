"""The page of a regime map: ``REGIMES_DIR/report/`` (docs/regimes.md).

Led by the map (volumes across with their densities, policy rows down, each cell
coloured by its effect on travel time on a diverging scale centred on 0 and marked with
its verdict), then each row's answer in a sentence, the best fixed k_t per volume with
its bootstrap interval, the figure, the verdicts at each look (``looks.csv``) and every
cell's numbers. ``regimes.csv`` (one row per cell), ``answers.csv`` and
``best-fixed-kt.csv`` are written beside it.
"""

from __future__ import annotations

import html
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ..._version import __version__
from ...errors import ReportError
from ...outputs import atomic_write_text
from ...stats import regimes as R
from ..html import CSS, html_img, plural, refused_note, report_folders
from ..looks import look_note as _look_note
from .data import RegimesData, load_regimes
from .figures import fig_effects, fig_map
from .tables import answers, best_fixed, cell_table, reached_look

LOOKS_TABLE = "looks.csv"
CELLS_TABLE = "regimes.csv"
ANSWERS_TABLE = "answers.csv"
BEST_TABLE = "best-fixed-kt.csv"
MARKS = {R.PAYS: "&#10003; pays", R.COSTS: "&#10007; costs", R.NO_DIFFERENCE: "= no diff.",
         R.UNDECIDED: "? undecided"}
LOOK_COLUMNS = ["look", "row", "volume", "density", "seeds", "verdict", "effect", "lo",
                "hi", "alpha", "seeds_needed", "gridlocked", "runs"]


@dataclass
class RegimesReport:
    out: Path
    html: Path
    tables: list[Path]
    figures: list[Path]
    cells: pd.DataFrame
    answers: pd.DataFrame
    best: pd.DataFrame
    seeds: int
    look_note: str
    damaged: list[str] = field(default_factory=list)  # refused runs, one line each


def evaluate_regimes(regimes_dir: str | Path, seeds: int) -> pd.DataFrame:
    """The cell table of a regime folder over its first ``seeds`` seeds: what the
    until-decided loop reads after each look."""
    return cell_table(load_regimes(regimes_dir, seeds=seeds), seeds)


def append_look(outd: Path, seeds: int, cells: pd.DataFrame) -> Path:
    """Add the verdicts of one look to ``looks.csv`` (a look already there is replaced)."""
    report_folders(outd)
    path = outd / LOOKS_TABLE
    rows = cells.assign(look=seeds)[LOOK_COLUMNS]
    if path.is_file():
        old = pd.read_csv(path, dtype={"seeds_needed": str})
        rows = pd.concat([old[old["look"] != seeds], rows], ignore_index=True)
    atomic_write_text(path, rows.sort_values("look", kind="stable").to_csv(index=False))
    return path


def write_regimes_report(regimes_dir: str | Path, out: str | Path | None = None, *,
                         seeds: int | None = None) -> RegimesReport:
    """The tables, figure and ``report.html`` of a regime folder (default folder
    ``REGIMES_DIR/report``), at the largest planned look every run has reached, or at the
    first ``seeds`` seeds (the look an until-decided run stopped at)."""
    given = seeds is not None
    if seeds is None:
        seeds, planned = reached_look(load_regimes(regimes_dir, read=False))
    data = load_regimes(regimes_dir, seeds=seeds)
    if given:
        planned = seeds in data.looks
    if not seeds:
        raise ReportError(f"{data.dir}: no two seeds have all their runs finished yet; "
                          f"nothing to report")
    cells = cell_table(data, seeds)
    ans = answers(cells, data.rows)
    best = best_fixed(data, seeds)
    outd = Path(out) if out is not None else data.dir / "report"
    figd = report_folders(outd)
    tables = [outd / CELLS_TABLE, outd / ANSWERS_TABLE, outd / BEST_TABLE]
    for p, df in zip(tables, (cells, ans, best), strict=True):
        atomic_write_text(p, df.to_csv(index=False))
    figs = [fig_effects(cells, data.rows, figd / "effects.png"),
            fig_map(cells, data.rows, data.volumes, [data.density(v) for v in data.volumes],
                    figd / "map.png", scale_limit(cells))]
    looks = outd / LOOKS_TABLE
    note = _look_note(data.looks, seeds, planned, stopped=given,
                      decided="every cell decided")
    page = regimes_page(data, cells, ans, best, figs, note,
                        pd.read_csv(looks, dtype={"seeds_needed": str})
                        if looks.is_file() else None)
    path = outd / "report.html"
    atomic_write_text(path, page)
    return RegimesReport(outd, path, tables, figs, cells, ans, best, seeds, note,
                         list(data.damaged))


# -- HTML -------------------------------------------------------------------------

MAP_CSS = """
table.map{table-layout:fixed;width:100%;max-width:60em}
table.map th,table.map td{white-space:normal;text-align:center;padding:3px 2px;
font-size:.95em;overflow-wrap:anywhere}
table.map th.rowname,table.map td.rowname{text-align:left;width:7em}
table.map td .m{display:block;font-size:.8em}
table.looks td.pays{background:#d1e5f0}table.looks td.costs{background:#fddbc7}
table.looks td.no.difference{background:#eeeeee}
.scale{display:inline-block;width:12em;height:.8em;vertical-align:middle;
background:linear-gradient(to right,#2166ac,#f7f7f7,#b2182b);border:1px solid #ccc}
table.wrap{max-width:100%}table.wrap td{overflow-wrap:anywhere}
"""


def _pct(x: Any, signed: bool = True) -> str:
    x = float(x)
    if not math.isfinite(x):
        return "&ndash;"
    return f"{100 * x:+.1f}%" if signed else f"{100 * x:.1f}%"


def colour(effect: float, limit: float) -> tuple[str, str]:
    """(background, text colour) of an effect on the diverging scale: blue below 0
    (faster than the baseline), white at 0, red above; ±``limit`` at the ends."""
    if not math.isfinite(effect):
        return "#ffffff", "#222222"
    t = max(-1.0, min(1.0, effect / limit)) if limit > 0 else 0.0
    end = (0x21, 0x66, 0xAC) if t < 0 else (0xB2, 0x18, 0x2B)
    mid = (0xF7, 0xF7, 0xF7)
    rgb = [round(m + abs(t) * (e - m)) for m, e in zip(mid, end, strict=True)]
    return "#" + "".join(f"{c:02x}" for c in rgb), "#ffffff" if abs(t) > 0.6 else "#222222"


def scale_limit(cells: pd.DataFrame) -> float:
    """The effect at the ends of the colour scale: the largest |effect| of the map,
    at least 5% and at most 50%."""
    e = cells["effect"].abs()
    e = e[e.notna()]
    return min(0.5, max(0.05, float(e.max()) if len(e) else 0.05))


def map_table(data: RegimesData, cells: pd.DataFrame) -> str:
    """Volumes across (with densities), rows down; each cell its colour, effect and
    verdict mark, its interval in the tooltip."""
    lim = scale_limit(cells)
    head = "<th class='rowname'>row</th>" + "".join(
        f"<th>{v}<br><span class='small'>{1000 * data.density(v):.1f}</span></th>"
        for v in data.volumes)
    idx = cells.set_index(["row", "volume"])
    body = []
    for r in data.rows:
        tds = [f"<td class='rowname'><b>{html.escape(r)}</b></td>"]
        for v in data.volumes:
            c = idx.loc[(r, v)]
            bg, fg = colour(float(c["effect"]), lim)
            tip = (f"{r} at {v} aircraft: {_pct(c['effect'])} [{_pct(c['lo'])}, "
                   f"{_pct(c['hi'])}], {c['verdict']}, {plural(int(c['seeds']), 'seed')}")
            tds.append(f"<td class='cell {html.escape(c['verdict'])}' style='background:{bg};"
                       f"color:{fg}' title='{html.escape(html.unescape(tip))}'>"
                       f"{_pct(c['effect'])}<span class='m'>{MARKS[c['verdict']]}</span></td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    return (f"<table class='map'><thead><tr>{head}</tr></thead><tbody>{''.join(body)}"
            f"</tbody></table><p class='note'>Columns: aircraft kept in the airspace "
            f"(volume N) and below it the density in aircraft per 1,000 sq mi (N over the "
            f"reference disc's {data.plan['reference_area_sq_mi']:,.0f} sq mi). Colour: "
            f"the effect on travel time, <span class='scale'></span> from "
            f"{_pct(-lim)} (blue, faster than no traffic-following) through 0 (white) to "
            f"{_pct(lim)} (red, slower). Marks: &#10003; pays (interval below 0), &#10007; "
            f"costs (above 0), = no difference (inside &plusmn;2%), ? undecided.</p>")


def _cells_html(cells: pd.DataFrame) -> str:
    rows = []
    for c in cells.to_dict("records"):
        need = html.escape(str(c["seeds_needed"])) if c["verdict"] == R.UNDECIDED else ""
        rows.append(
            f"<tr><td>{html.escape(c['row'])}</td><td>{c['volume']}</td>"
            f"<td>{_pct(c['effect'])} [{_pct(c['lo'])}, {_pct(c['hi'])}]</td>"
            f"<td>{html.escape(c['verdict'])}</td><td>{need}</td><td>{int(c['seeds'])}</td>"
            f"<td>{_pct(c['throughput_effect'])} [{_pct(c['throughput_lo'])}, "
            f"{_pct(c['throughput_hi'])}]</td><td>{int(c['gridlocked'])} of "
            f"{int(c['runs'])}</td></tr>")
    return ("<table class='wrap'><thead><tr><th>row</th><th>N</th><th>travel time "
            "effect [interval]</th><th>verdict</th><th>seeds needed</th><th>seeds</th>"
            "<th>throughput effect [interval]</th><th>gridlocked</th></tr></thead><tbody>"
            + "".join(rows) + "</tbody></table>")


def _best_html(best: pd.DataFrame) -> str:
    if not len(best):
        return ("<p class='note'>The map has fewer than two fixed k_t (rows and baseline): "
                "no best fixed k_t to show.</p>")
    rows = "".join(
        f"<tr><td>{int(b['volume'])}</td><td>{1000 * b['density']:.1f}</td>"
        f"<td>{b['best_kt']:g}</td><td>"
        + (f"{b['best_kt_lo']:g} &ndash; {b['best_kt_hi']:g}" if math.isfinite(
            b["best_kt_lo"]) else "&ndash;")
        + f"</td><td>{_pct(b['best_kt_share'], False)}</td><td>{int(b['seeds'])}</td>"
          f"<td>{b['travel_s']:,.0f}</td></tr>" for b in best.to_dict("records"))
    return ("<table class='wrap'><thead><tr><th>N</th><th>density per 1,000 sq mi</th>"
            "<th>best fixed k_t</th><th>95% bootstrap interval</th><th>share of draws</th>"
            "<th>seeds</th><th>its mean travel time (s)</th></tr></thead><tbody>"
            f"{rows}</tbody></table><p class='note'>Among the fixed k_t of the map ("
            f"{html.escape(str(best['kt_values'].iloc[0]))}): the one with the least mean "
            "travel time over the seeds where all of them finished; the interval is the "
            "2.5% and 97.5% quantiles of that choice over 2,000 resamplings of the seeds "
            "(the same seeds for every k_t), the share how often the resampling picks "
            "it.</p>")


def _looks_html(looks: pd.DataFrame | None, cells: pd.DataFrame) -> list[str]:
    if looks is None or not len(looks):
        return []
    t = looks.pivot_table(index=["row", "volume"], columns="look", values="verdict",
                          aggfunc="first", sort=False)
    last = cells.set_index(["row", "volume"])["verdict"]
    body = []
    for (r, v), x in t.iterrows():
        tds = "".join(f"<td class='{html.escape(str(y))}'>{html.escape(str(y))}</td>"
                      for y in x)
        now = last.get((r, v))
        differs = [str(y) for y in x if isinstance(y, str) and y != now]
        flag = (" (earlier: " + html.escape(", ".join(dict.fromkeys(differs))) + ")"
                if differs and now is not None else "")
        body.append(f"<tr><td>{html.escape(f'{r} at {v}')}{flag}</td>{tds}</tr>")
    head = "".join(f"<th>{int(k)} seeds</th>" for k in t.columns)
    return ["<h2>Verdicts at each look</h2><p class='note'>From looks.csv. The verdict of "
            "a cell is that of the last look reached (the level is split over every "
            "planned look, so the intervals of all looks hold together); where an earlier "
            "look's verdict differs, the row names it.</p>",
            f"<table class='looks wrap'><thead><tr><th>cell</th>{head}</tr></thead><tbody>"
            f"{''.join(body)}</tbody></table>"]


def _setup(data: RegimesData, seeds: int) -> str:
    p = data.plan
    kt = "; ".join(f"{html.escape(r)}: " + html.escape(", ".join(
        f"{k} = {v}" for k, v in p["row_kt"][r].items())) for r in data.rows)
    base = html.escape(", ".join(f"{k} = {v}" for k, v in p["baseline"].items()))
    differs = [k for k, d in p.get("defaults", {}).items() if not d]
    dur = (f" (not the default 7,200 s and 1,800 s: {', '.join(differs)} set by the file)"
           if differs else "")
    return (f"Constant traffic: N aircraft kept in the airspace up to {p['duration_s']:,.0f} "
            f"s, the first {p['warmup_s']:,.0f} s a warm-up{dur}. Measure: the mean travel "
            f"time of the aircraft that enter between the two and arrive; throughput: "
            f"arrivals per hour between them. Each cell compares its row with the baseline "
            f"({base}) at the same volume and seed: the effect is the geometric mean over "
            f"seeds of the ratio row / baseline, minus 1, with its interval at familywise "
            f"95% per row (alpha 0.05 split over the row's {len(data.volumes)} volumes and "
            f"the {max(1, len(data.looks))} planned looks). Rows: {kt}. Seeds: the first "
            f"{seeds} of the study.")


def regimes_page(data: RegimesData, cells: pd.DataFrame, ans: pd.DataFrame,
                 best: pd.DataFrame, figs: list[Path], note: str,
                 looks: pd.DataFrame | None = None) -> str:
    name = data.info.get("name", data.dir.name)
    tally = ", ".join(f"{int((cells['verdict'] == v).sum())} {v}" for v in R.CELL_VERDICTS)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><meta name='viewport' "
             f"content='width=device-width'><title>hexbridge regime map: "
             f"{html.escape(name)}</title><style>{CSS}{MAP_CSS}.small{{font-size:.8em}}"
             f"</style></head><body>",
             f"<h1>Where traffic-following pays: {html.escape(name)}</h1>",
             f"<p><b>{html.escape(note)}</b> {len(cells)} cells: {tally}.</p>",
             refused_note(data.damaged), map_table(data, cells),
             f"<p class='note'>{_setup(data, int(cells['seeds'].max() if len(cells) else 0))}"
             f"</p>", "<h2>Each row's answer</h2><ul>"]
    parts += [f"<li>{html.escape(a)}</li>" for a in ans["answer"]]
    parts += ["</ul>", "<h2>Best fixed k_t per volume</h2>", _best_html(best),
              "<h2>Effects against the volume</h2>",
              f"<figure>{html_img(figs[0], 'effects')}<figcaption>Each row's effect on "
              f"travel time with its interval at the row's level; the grey band is "
              f"&plusmn;2%. Filled markers: decided cells (down: pays, up: costs, square: no "
              f"difference); open: undecided. The map as an image is figures/map.png."
              f"</figcaption></figure>",
              *_looks_html(looks, cells), "<h2>Every cell</h2>", _cells_html(cells),
              f"<p class='note'>hexbridge {__version__}, written "
              f"{time.strftime('%Y-%m-%d %H:%M:%S')} from <code>{html.escape(str(data.dir))}"
              f"</code>. Every number is in {CELLS_TABLE}, {ANSWERS_TABLE} and {BEST_TABLE}."
              f"</p></body></html>"]
    return "\n".join(parts)
