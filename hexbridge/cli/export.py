"""The ``export`` command of the CLI: a run over a geo-referenced airspace as GeoJSON
(cells, pattern map, tracks) and its pattern map on longitude/latitude axes."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import CliError


def add_commands(sub) -> None:
    ex = sub.add_parser("export", help="export a run folder (GeoJSON of a geo-referenced run)",
                        description="Export a run folder: give at least one of the flags "
                                    "that say what to write (--geojson, --pattern-figure).")
    ex.add_argument("run_dir", help="run folder (hexbridge run --out)")
    ex.add_argument("--geojson", action="store_true",
                    help="write cells.geojson, patternmap.geojson and tracks.geojson "
                         "(needs grid.origin_lonlat and hexbridge[geo])")
    ex.add_argument("--pattern-figure", action="store_true",
                    help="write pattern-lonlat.png: the pattern map on longitude/latitude "
                         "axes")
    ex.add_argument("--out", default=None, help="output folder (default RUN_DIR/geojson)")
    ex.set_defaults(func=_cmd_export)


def _cmd_export(args: argparse.Namespace) -> int:
    from ..errors import ReportError
    from ..report.geo import fig_pattern_lonlat, write_geojson

    if not (args.geojson or args.pattern_figure):
        raise CliError("say what to export: --geojson and/or --pattern-figure")
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise CliError(f"{run_dir}: no such run folder")
    out = Path(args.out) if args.out is not None else run_dir / "geojson"
    try:
        if args.geojson:
            for p in write_geojson(run_dir, out):
                print(f"wrote {p}")
        if args.pattern_figure:
            print(f"wrote {fig_pattern_lonlat(run_dir, out / 'pattern-lonlat.png')}")
    except ReportError as exc:
        raise CliError(str(exc)) from None
    return 0
