"""The report of one run folder: figures (PNG) and one self-contained HTML page.

``hexbridge report RUN_DIR`` (and :func:`hexbridge.api.make_report`). Everything is read
from the run folder's own tables (``aircraft``, ``traversals``, ``timeseries``, ``kt``,
``holds``, ``decisions``), ``run.json`` and ``config.resolved.toml``; nothing reaches
into a simulation. In steps: :mod:`.data` reads the folder and makes the tidy tables,
:mod:`.figures` and :mod:`.animation` draw from them (with the shared helpers of
:mod:`hexbridge.report.figures`, :mod:`~hexbridge.report.pattern` and
:mod:`~hexbridge.report.html`), and this module lays out the page; the PNGs are written
into ``OUT/figures`` and embedded in ``OUT/report.html``, which opens on its own. Which
aircraft a figure includes is said in its caption.

With ``animate=True`` the page also holds ``OUT/animation.gif``: the aircraft on the hex
grid over time with the clock, drawn from the tables. Inside a cell an aircraft is
drawn on the straight line from the midpoint of the edge it entered by to the midpoint
of the edge it leaves by, at constant speed between the times the tables give (cell
entry, hold start and end, cell exit); an aircraft still in the airspace at the end is
drawn flying to the exit its last decision chose and standing there. The GIF is
written with matplotlib's Pillow writer (no ffmpeg).

Screenshots: every PNG in ``RUN_DIR/screenshots/`` (e.g. from sumo-gui) is shown in a
section of its own.
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..._version import __version__
from ...outputs import atomic_write_text
from ..html import CSS, _fmt, html_img, report_folders
from ..parameters import scenario_parameters
from ..pattern import fig_pattern, pattern_counts
from .animation import (  # noqa: F401 - importable from here as before
    ANIMATION_FILE,
    FPS,
    MAX_FRAMES,
    frame_positions,
    frame_times,
    write_animation,
)
from .data import (  # noqa: F401
    KT_SIDE,
    SCREENSHOTS_DIR,
    _load,
    _Run,
    holds_per_cell,
    is_run_dir,
    kt_spread,
)
from .figures import (  # noqa: F401
    fig_entropy,
    fig_histograms,
    fig_holds,
    fig_kt,
    fig_traffic,
)


@dataclass
class RunReport:
    """What :func:`write_run_report` wrote: the page, its figures, the animation (None
    without ``animate``) and the screenshots shown (those of ``RUN_DIR/screenshots``)."""

    out: Path
    html: Path
    figures: dict[str, Path]
    animation: Path | None = None
    animation_s: float = math.nan  # wall seconds spent making the animation
    screenshots: list[Path] = field(default_factory=list)



# -- the page ---------------------------------------------------------------------

CAPTIONS = {
    "traffic": "Aircraft in the airspace (holders included), holding, and released but "
               "waiting to enter (timeseries.parquet; aircraft not yet released are not "
               "counted), and on the right axis the aircraft arrived so far.",
    "kt": "k_t of the aircraft in the airspace: the line is timeseries.mean_kt; the bands "
          "are the 10-90% range and the minimum-maximum of each aircraft's current k_t "
          "(its last setting in kt.parquet) at the sample times.",
    "entropy": "Airspace entropy at each sample (timeseries.parquet): of the cumulative "
               "pattern map, count-weighted, and of the windowed map (routing.window_s).",
    "histograms": "Travel time (exit - entry) of the arrived aircraft, and entry delay "
                  "(entry - release) of the aircraft that entered; aircraft never admitted "
                  "have no entry delay here (aircraft.entry_delay_s counts them to the run "
                  "end).",
    "holds": "Holds per cell from holds.parquet: ended holds only (a hold still open at "
             "the run end has no row); closed cells hatched.",
    "pattern": "The traffic pattern map of the run: every used (cell, entry edge, exit "
               "edge) pair, line width, darkness and opacity growing with its "
               "traversals (traversals.parquet), so that the most used pairs stand out; "
               "closed cells grey.",
    "pattern_lonlat": "The same pattern map over the real region (grid.origin_lonlat): "
                      "longitude and latitude, UTM zone of the origin.",
}
ORDER = ("traffic", "kt", "entropy", "histograms", "holds", "pattern")
GEO_FIGURES = ("pattern_lonlat",)  # only for a geo-referenced run (grid.origin_lonlat)


def _facts(run: _Run) -> list[tuple[str, Any]]:
    m, ac = run.marker, run.tables["aircraft"]
    arrived = ac[ac["status"] == "arrived"]
    entered = ac[ac["entry_s"].notna()]
    counts = ac["status"].value_counts().to_dict()
    return [
        ("status", f"{m.get('status', '?')}" + (f" ({m['message']})" if m.get("message")
                                                else "")),
        ("end_s (s)", float(m.get("end_s", math.nan))),
        ("aircraft", len(ac)),
        ("by status", ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))),
        ("mean travel, arrived (s)", float(arrived["travel_s"].mean()) if len(arrived)
         else math.nan),
        ("mean entry delay, entered (s)", float(entered["entry_delay_s"].mean())
         if len(entered) else math.nan),
        ("holds (ended / all)", f"{len(run.tables['holds'])} / {int(ac['holds'].sum())}"),
        ("final entropy (bits)", float(run.tables["timeseries"]["entropy"].iloc[-1])
         if len(run.tables["timeseries"]) else math.nan),
        ("wall_s (s, simulation loop)", float(m.get("wall_s", math.nan))),
    ]


def _scenario_html(run: _Run) -> list[str]:
    """The scenario's parameters (k_t, W, R_s, holds, limits...) in a short table."""
    rows = scenario_parameters(run.config)
    parts = ["<h2>The scenario</h2><p class='note'>From <code>config.resolved.toml</code> "
             "(docs/model.md says what each parameter does).</p>",
             "<table class='wrap'><thead><tr><th>parameter</th><th>value</th><th>keys</th>"
             "</tr></thead><tbody>"]
    for r in rows.itertuples(index=False):
        parts.append(f"<tr><td>{html.escape(r.parameter)}</td><td>{html.escape(r.value)}</td>"
                     f"<td><code>{html.escape(r.key)}</code></td></tr>")
    parts.append("</tbody></table>")
    return parts


def _page(run: _Run, figs: dict[str, Path], animation: Path | None,
          shots: Sequence[Path]) -> str:
    title = f"hexbridge run report: {run.label}"
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             f"</title><style>{CSS}</style></head><body>", f"<h1>{html.escape(title)}</h1>",
             f"<p class='note'>hexbridge {__version__}, written "
             f"{time.strftime('%Y-%m-%d %H:%M:%S')} from the tables of "
             f"<code>{html.escape(str(run.dir))}</code> (docs/tables.md says what every "
             f"column means).</p>", "<h2>The run</h2><table><tbody>"]
    for k, v in _facts(run):
        parts.append(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v, k)}</td></tr>")
    parts.append("</tbody></table>")
    parts += _scenario_html(run)
    parts.append("<h2>Figures</h2>")
    for key in (*ORDER, *GEO_FIGURES):
        if key in figs:
            parts.append(f"<figure>{html_img(figs[key], key)}<figcaption>"
                         f"{html.escape(CAPTIONS[key])}</figcaption></figure>")
    if animation is not None:
        import base64

        data = base64.b64encode(animation.read_bytes()).decode("ascii")
        parts.append("<h2>Animation</h2><figure><img alt='animation' "
                     f"src='data:image/gif;base64,{data}'><figcaption>The aircraft on the "
                     f"grid over time (blue flying, red holding), drawn from the tables: "
                     f"inside a cell on straight lines between edge midpoints at the "
                     f"tables' times; {html.escape(animation.name)} beside this page."
                     f"</figcaption></figure>")
    if shots:
        parts.append(f"<h2>Screenshots</h2><p class='note'>The PNGs of "
                     f"<code>{html.escape(str(run.dir / SCREENSHOTS_DIR))}</code>.</p>")
        for p in shots:
            parts.append(f"<figure>{html_img(p, p.name)}<figcaption>{html.escape(p.name)}"
                         f"</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_run_report(run_dir: str | Path, out: str | Path | None = None, *,
                     animate: bool = False, frame_s: float | None = None,
                     progress: Callable[[int, int], None] | None = None) -> RunReport:
    """Figures (PNG) and ``report.html`` of one run folder, by default in
    ``RUN_DIR/report``; with ``animate`` also ``animation.gif`` (``frame_s``: simulated
    seconds between frames; ``progress(frame, frames)`` after each frame drawn). Raises
    ReportError for a folder that holds no run or no tables."""
    d = Path(run_dir)
    run = _load(d)
    outd = Path(out) if out is not None else d / "report"
    figd = report_folders(outd)
    figs = {
        "traffic": fig_traffic(run, figd / "traffic.png"),
        "kt": fig_kt(run, figd / "kt.png"),
        "entropy": fig_entropy(run, figd / "entropy.png"),
        "histograms": fig_histograms(run, figd / "histograms.png"),
        "holds": fig_holds(run, figd / "holds.png"),
        "pattern": fig_pattern(run.grid, pattern_counts(run.tables["traversals"]),
                               f"{run.label}: traffic pattern map", figd / "pattern.png",
                               run.closed),
    }
    from .geo import geo_pattern_figure  # a geo-referenced run: its map in lon/lat too

    if (geo := geo_pattern_figure(d, figd / "pattern-lonlat.png")) is not None:
        figs["pattern_lonlat"] = geo
    anim, anim_s = None, math.nan
    if animate:
        t0 = time.perf_counter()
        anim = write_animation(run, outd / ANIMATION_FILE, frame_s, progress)
        anim_s = time.perf_counter() - t0
    shots_dir = d / SCREENSHOTS_DIR
    shots = sorted(p for p in shots_dir.glob("*.png") if p.is_file()) if shots_dir.is_dir() \
        else []
    from ..mfd import default_bin_width, write_mfd  # the run's MFD: figure, CSV, section

    key = (run.label, int(run.marker.get("seed", 0)))
    mfd = write_mfd({key: run.tables["timeseries"]}, outd, figd, f"{run.label}: MFD",
                    bin_width=default_bin_width(run.grid.n_cells))
    figs["mfd"] = mfd.figure
    page = outd / "report.html"
    atomic_write_text(page, _page(run, figs, anim, shots).replace(
        "</body></html>", mfd.html + "\n</body></html>"))
    return RunReport(outd, page, figs, anim, anim_s, shots)
