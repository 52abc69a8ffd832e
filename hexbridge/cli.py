"""Command line interface: ``hexbridge netgen | run | study | report | calibrate``.

The CLI is the only place that prints; library code reports through return
values, exceptions and callbacks.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from . import __version__


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _positive_int(name: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {v}")
        return v

    return parse


def _cmd_netgen(args: argparse.Namespace) -> int:
    from .netgen import NetgenError, generate_network

    if args.rings < 1:
        raise CliError(f"--rings must be >= 1, got {args.rings}")
    if not (math.isfinite(args.edge_miles) and args.edge_miles > 0):
        raise CliError(f"--edge-miles must be a finite number > 0, got {args.edge_miles}")
    try:
        path = generate_network(args.rings, args.edge_miles, args.out)
    except NetgenError as exc:
        raise CliError(str(exc)) from None
    print(f"wrote {path} ({args.rings} rings, {args.edge_miles} mi edges)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hexbridge",
        description="SUMO co-simulation of self-organising air traffic on a hex airspace",
    )
    p.add_argument("--version", action="version", version=f"hexbridge {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    ng = sub.add_parser("netgen", help="generate the SUMO network of a hex airspace")
    ng.add_argument("--rings", type=int, default=5, help="rings around the centre cell (>= 1)")
    ng.add_argument("--edge-miles", type=float, default=2.5, help="hexagon edge length, miles")
    ng.add_argument("--out", default="sumo_net", help="output folder (default sumo_net)")
    ng.set_defaults(func=_cmd_netgen)

    _add_more_commands(sub)
    return p


def _add_more_commands(sub) -> None:
    """Hook for the simulation commands (kept separate so netgen has no heavy imports)."""
    try:
        from . import cli_sim
    except ImportError:  # pragma: no cover - during bootstrapping only
        return
    cli_sim.add_commands(sub, CliError, _positive_int)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CliError as exc:
        print(f"hexbridge {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hexbridge {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
