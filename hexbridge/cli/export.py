"""The ``export`` command of the CLI: a run over a geo-referenced airspace as GeoJSON
(cells, pattern map, tracks) and its pattern map on longitude/latitude axes; any run
(placed by ``--origin-lonlat`` if it is not geo-referenced) as a BlueSky scenario and
as trajectories on the columns of the ``traffic`` library."""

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
    ex.add_argument("--bluesky", action="store_true",
                    help="write RUN_DIR/bluesky/run.scn: a BlueSky scenario that flies the run")
    ex.add_argument("--trajectories", action="store_true",
                    help="write RUN_DIR/trajectories.parquet: one row per aircraft per "
                         "sample on the columns traffic.core.Traffic reads")
    ex.add_argument("--origin-lonlat", default=None, metavar="LON,LAT",
                    help="place a run that is not geo-referenced: the centre of cell (0, 0) "
                         "at LON,LAT, as grid.origin_lonlat would")
    ex.add_argument("--altitude-ft", type=float, default=3000.0,
                    help="the aircraft's altitude in feet (default 3000)")
    ex.add_argument("--aircraft-type", action="append", default=[], metavar="CLASS=TYPE",
                    help="with --bluesky: the BlueSky aircraft type of a fleet class "
                         "(repeatable; default A320)")
    ex.add_argument("--exact", action="store_true",
                    help="with --bluesky: a MOVE at every sample and turn of each track (a "
                         "position-exact replay) instead of waypoints")
    ex.add_argument("--csv", action="store_true",
                    help="with --trajectories: also write trajectories.csv")
    ex.add_argument("--t0", default="2025-01-01T00:00Z",
                    help="with --trajectories: the UTC time of the run's t = 0 "
                         "(default 2025-01-01T00:00Z)")
    ex.add_argument("--sample-s", type=float, default=None,
                    help="sample interval in seconds: with --trajectories the positions are "
                         "then rebuilt from the tables (default: SUMO's fcd.xml if the run has "
                         "it, else every flight.step_s); with --exact the MOVE interval "
                         "(default flight.step_s)")
    ex.add_argument("--out", default=None, help="output folder (default RUN_DIR/geojson)")
    ex.set_defaults(func=_cmd_export)


def _cmd_export(args: argparse.Namespace) -> int:
    from ..errors import ReportError
    from ..export.geojson import write_geojson
    from ..report.run.geo import fig_pattern_lonlat

    if not (args.geojson or args.pattern_figure or args.bluesky or args.trajectories):
        raise CliError("say what to export: --geojson, --pattern-figure, --bluesky and/or "
                       "--trajectories")
    for name, given, needs, ok in (("--exact", args.exact, "--bluesky", args.bluesky),
                                   ("--aircraft-type", args.aircraft_type, "--bluesky",
                                    args.bluesky),
                                   ("--csv", args.csv, "--trajectories", args.trajectories)):
        if given and not ok:
            raise CliError(f"{name}: only with {needs}")
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise CliError(f"{run_dir}: no such run folder")
    out = Path(args.out) if args.out is not None else run_dir / "geojson"
    try:
        if args.bluesky or args.trajectories:
            _export_atm(args, run_dir)
        if args.geojson:
            for p in write_geojson(run_dir, out):
                print(f"wrote {p}")
        if args.pattern_figure:
            print(f"wrote {fig_pattern_lonlat(run_dir, out / 'pattern-lonlat.png')}")
    except ReportError as exc:
        raise CliError(str(exc)) from None
    return 0


def _types(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, actype = item.partition("=")
        if not sep or not name or not actype:
            raise CliError(f"--aircraft-type: must be CLASS=TYPE (e.g. ownship=B738), "
                           f"got {item!r}")
        out[name] = actype
    return out


def _export_atm(args: argparse.Namespace, run_dir: Path) -> None:
    """--bluesky and --trajectories (ReportError goes up to the caller)."""
    from ..export.bluesky import write_scenario
    from ..export.trajectories import load_run, parse_origin, trajectories, write_trajectories

    origin = parse_origin(args.origin_lonlat) if args.origin_lonlat is not None else None
    types = _types(args.aircraft_type)
    rg = load_run(run_dir, origin)
    if args.bluesky:
        path = write_scenario(rg, alt_ft=args.altitude_ft, types=types, exact=args.exact,
                              sample_s=args.sample_s)
        print(f"wrote {path}")
    if args.trajectories:
        df = trajectories(rg, t0=args.t0, sample_s=args.sample_s, alt_ft=args.altitude_ft)
        for p in write_trajectories(rg, df, csv=args.csv):
            print(f"wrote {p} ({len(df)} rows)")
