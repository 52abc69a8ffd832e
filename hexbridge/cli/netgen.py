"""The ``netgen`` command of the CLI: the SUMO network of a hex airspace."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import ConfigError, NetgenError
from .common import CliError


def add_commands(sub) -> None:
    ng = sub.add_parser("netgen", help="generate the SUMO network of a hex airspace")
    ng.add_argument("--rings", type=int, default=5, metavar="R",
                    help="rings around the centre cell (>= 1; default 5, as sumo_net/)")
    ng.add_argument("--edge-miles", type=float, default=2.5, metavar="S",
                    help="hexagon edge length, miles (default 2.5, as sumo_net/)")
    ng.add_argument("--out", required=True,
                    help="output folder (required: there is no default, so the committed "
                         "sumo_net/ is never rewritten by accident)")
    ng.add_argument("--origin-lonlat", metavar="LON,LAT", default=None,
                    help="geo-reference the network: the centre cell at this longitude, "
                         "latitude (degrees; UTM of that point; needs hexbridge[geo])")
    ng.add_argument("--force", action="store_true",
                    help="write into a non-empty folder that holds no hexbridge network")
    ng.set_defaults(func=_cmd_netgen)


def _cmd_netgen(args: argparse.Namespace) -> int:
    from ..sumo.netgen import META_FILE, generate_network

    if args.rings < 1:
        raise CliError(f"--rings must be >= 1, got {args.rings}")
    if not (math.isfinite(args.edge_miles) and args.edge_miles > 0):
        raise CliError(f"--edge-miles must be a finite number > 0, got {args.edge_miles}")
    out = Path(args.out)
    replaced = out.is_dir() and (out / META_FILE).is_file()
    if out.is_dir() and any(out.iterdir()) and not replaced and not args.force:
        raise CliError(f"--out {out}: the folder is not empty and holds no hexbridge network "
                       f"(no {META_FILE}); give an empty or new folder, or --force")
    origin = _origin(args.origin_lonlat)
    try:
        path = generate_network(args.rings, args.edge_miles, args.out, origin_lonlat=origin)
    except (NetgenError, ConfigError) as exc:
        raise CliError(str(exc)) from None
    what = "replaced the network in" if replaced else "wrote"
    print(f"{what} {path} ({args.rings} rings, {args.edge_miles} mi edges)")
    return 0


def _origin(text: str | None) -> tuple[float, ...]:
    """``LON,LAT`` checked like ``grid.origin_lonlat``; () without it."""
    if text is None:
        return ()
    from ..model.config.grid import valid_origin as _valid_origin

    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 2:
        raise CliError(f"--origin-lonlat: must be LON,LAT in degrees, got {text!r}")
    try:
        return _valid_origin(parts)
    except ConfigError as exc:
        raise CliError(str(exc).replace("grid.origin_lonlat", "--origin-lonlat")) from None
