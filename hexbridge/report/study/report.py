"""Study reports: summary tables, significance tests, figures and one HTML file.

Everything here reads the tables that the runs wrote (``study.parquet``, each run's
``run.json`` and ``aircraft``/``timeseries``/``traversals`` Parquet tables); nothing
reaches into a simulation. Which aircraft a figure includes is said where it is shown:

* travel time: aircraft that arrived, in runs that finished (complete, gridlock,
  stalled or max_time); aircraft still in the airspace or still waiting at the end of a run
  have no travel time, and are counted as ``never_arrived``;
* time in the airspace: every aircraft that entered, the ones that did not arrive
  counted up to the end of their run;
* entry delay: aircraft that entered (``entry_delay_all``: also the ones never
  admitted, counted up to the end of their run).

Runs that failed (error, interrupted, not run) are counted and left out of every
statistic. Times in seconds, entropy in bits.

The steps are modules of their own, each usable alone: :mod:`.data` reads the
folder, :mod:`hexbridge.stats` and :mod:`.tables` compute the tidy tables (the CSVs),
:mod:`.figures` and :mod:`..pattern` draw from them, :mod:`.html` lays them
out. This module writes the report, and keeps the names other modules import from it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ...errors import ReportError
from ...outputs import atomic_write_text, study_run_dir
from ...stats.inference import (
    CI_LEVEL,
    Interval,
    _finite,
    holm,
    paired_tests,
    t_interval,
    welch_test,
)
from ..figures import _hours, config_colours, new_figure, save_figure
from ..html import CSS, _ci, _fmt, html_img, html_table, report_folders
from ..pattern import _curve, _run_grid, fig_pattern, hex_axes, pattern_counts
from .data import (
    REPORT_AIRCRAFT_COLUMNS,
    StudyData,
    code_versions,
    load_study_data,
    pattern_run,
    per_seed_means,
)
from .figures import (
    ENTROPY_VARIANTS,
    RUN_OUTCOMES,
    fig_entropy,
    fig_kt,
    fig_statuses,
    fig_traffic,
    fig_travel,
)
from .html import SUMMARY_LEGEND, _html
from .tables import (
    TEST_COLUMNS,
    _arrived_travel,
    _mean,
    _test_row,
    _with_holm,
    comparison_table,
    cross_comparison_table,
    mean_series,
    summary_table,
)

# the names other modules, benchmarks and users import from here (a module of its own
# each in its step's module; kept here so that no import breaks)
__all__ = [
    "CI_LEVEL", "CSS", "ENTROPY_VARIANTS", "RUN_OUTCOMES", "SUMMARY_LEGEND", "TEST_COLUMNS",
    "Interval", "Report", "StudyData", "_arrived_travel", "_ci", "_curve", "_finite", "_fmt",
    "_hours", "_html", "_mean", "_run_grid", "_test_row", "_with_holm", "code_versions",
    "comparison_table", "config_colours", "cross_comparison_table", "fig_entropy", "fig_kt",
    "fig_pattern", "fig_statuses", "fig_traffic", "fig_travel", "hex_axes", "holm",
    "html_img", "html_table", "load_study_data", "mean_series", "paired_tests",
    "new_figure", "pattern_counts", "pattern_run", "per_seed_means", "report_folders",
    "save_figure", "summary_table", "t_interval", "welch_test", "write_report",
]


# -- the report -------------------------------------------------------------------

@dataclass
class Report:
    out: Path
    html: Path
    tables: list[Path]
    figures: list[Path]
    summary: pd.DataFrame
    tests: pd.DataFrame
    cross_tests: pd.DataFrame | None
    studies: list[StudyData] = field(default_factory=list)


def _study_figures(d: StudyData, colours: Mapping[str, Any], figd: Path) -> dict[str, Any]:
    """One study's figures: statuses, traffic, entropy, k_t and each configuration's
    pattern map (of its lowest seed with a finished run)."""
    f: dict[str, Any] = {
        "statuses": fig_statuses(d, figd / f"{d.label}-statuses.png"),
        "traffic": fig_traffic(d, colours, figd / f"{d.label}-traffic.png"),
        "entropy": fig_entropy(d, colours, figd / f"{d.label}-entropy.png"),
        "kt": fig_kt(d, colours, figd / f"{d.label}-kt.png"),
        "pattern": {},
    }
    for cfg in d.configs:
        seed = pattern_run(d, cfg)
        if seed is None:
            continue
        rd = study_run_dir(d.dir, cfg, seed)
        try:
            trav = pd.read_parquet(rd / "traversals.parquet")
        except (OSError, ValueError):
            continue
        grid, closed = _run_grid(rd)
        f["pattern"][cfg] = fig_pattern(
            grid, pattern_counts(trav),
            f"{d.label} / {cfg}, seed {seed}: traffic pattern map",
            figd / f"{d.label}-pattern-{cfg}.png", closed)
    return f


def write_report(study_dirs: Sequence[str | Path], out: str | Path | None = None, *,
                 reference: str | None = None) -> Report:
    """Tables (CSV), figures (PNG) and ``report.html`` for one study folder, or two side by
    side (e.g. a study and its limited twin). Default folder: ``STUDY_DIR/report``."""
    dirs = [Path(d) for d in study_dirs]
    if not 1 <= len(dirs) <= 2:
        raise ReportError(f"give one or two study folders, got {len(dirs)}")
    # of the runs' aircraft tables, the columns the report needs (study.parquet has the
    # per-run measures)
    datas = [load_study_data(d, aircraft_columns=REPORT_AIRCRAFT_COLUMNS) for d in dirs]
    if len(datas) == 2 and datas[0].label == datas[1].label:
        datas[0].label += "-1"
        datas[1].label += "-2"
    for d in datas:
        if d.study.kind == "calibration":
            raise ReportError(f"{d.dir}: a calibration study; use hexbridge calibrate "
                              f"{d.dir} --fit-only")
    outd = Path(out) if out is not None else dirs[0] / "report"
    figd = report_folders(outd)
    names: list[str] = []
    for d in datas:
        names += [c for c in d.configs if c not in names]
    colours = config_colours(names)
    summaries, tests, figures = [], [], []
    per_study_figs: list[dict[str, Any]] = []
    for d in datas:
        ref = reference if reference is not None else d.study.reference
        if reference is not None and reference not in d.configs:
            raise ReportError(f"--reference {reference!r}: not a configuration of {d.label} "
                              f"({', '.join(d.configs)})")
        summ = summary_table(d)
        summ.insert(0, "study", d.label)
        summaries.append(summ)
        tt = comparison_table(d, ref)
        tt.insert(0, "study", d.label)
        tests.append(tt)
        f = _study_figures(d, colours, figd)
        figures += [f["statuses"], f["traffic"], f["entropy"], f["kt"],
                    *f["pattern"].values()]
        per_study_figs.append(f)
    travel_png = fig_travel([(d.label, s) for d, s in zip(datas, summaries, strict=True)],
                            colours, figd / "travel.png")
    figures.insert(0, travel_png)
    summary = pd.concat(summaries, ignore_index=True)
    tests_df = pd.concat(tests, ignore_index=True)
    cross = cross_comparison_table(datas[0], datas[1]) if len(datas) == 2 else None
    runs = pd.concat([d.runs.assign(study=d.label) for d in datas], ignore_index=True)
    runs = runs[["study", *[c for c in runs.columns if c != "study"]]]
    tables = [outd / "summary.csv", outd / "tests.csv", outd / "runs.csv"]
    atomic_write_text(tables[0], summary.to_csv(index=False))
    atomic_write_text(tables[1], tests_df.to_csv(index=False))
    atomic_write_text(tables[2], runs.drop(columns=["run_dir"], errors="ignore")
                      .to_csv(index=False))
    if cross is not None:
        tables.append(outd / "tests-across.csv")
        atomic_write_text(tables[-1], cross.to_csv(index=False))
    page = _html(datas, summary, tests_df, cross, runs, travel_png, per_study_figs)
    page = _with_classes(datas, outd, tables, page)
    from ..mfd import study_mfd  # the MFD per configuration: figure, CSVs, a section

    mfd_html, mfd_tables, mfd_figs = study_mfd(datas, outd, figd)
    tables += mfd_tables
    figures += mfd_figs
    page = page.replace("</body></html>", mfd_html + "\n</body></html>")
    html_path = outd / "report.html"
    atomic_write_text(html_path, page)
    return Report(outd, html_path, tables, figures, summary, tests_df, cross, datas)


def _with_classes(datas: Sequence[StudyData], outd: Path, tables: list[Path],
                  page: str) -> str:
    """A fleet of several classes (SPEC section 10): ``classes.csv`` and a section of the
    page with travel time and holds by class (:mod:`.fleet`)."""
    from .fleet import class_html, class_table, has_classes

    ac = pd.concat([d.aircraft.assign(study=d.label) for d in datas], ignore_index=True)
    if not has_classes(ac):
        return page
    tab = pd.concat([class_table(d.aircraft).assign(study=d.label) for d in datas],
                    ignore_index=True)
    tab = tab[["study", *[c for c in tab.columns if c != "study"]]]
    tables.append(outd / "classes.csv")
    atomic_write_text(tables[-1], tab.to_csv(index=False))
    return page.replace("</body></html>", class_html(tab) + "\n</body></html>")
