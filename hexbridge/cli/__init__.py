"""Command line interface: ``hexbridge netgen | run | study | report | calibrate | export``.

The CLI is the only place that prints; library code reports through return
values, exceptions and callbacks. Each command module registers its commands
here, side by side (:mod:`.netgen`, :mod:`.run`, :mod:`.study`); their heavy
imports happen when a command runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from . import export as _export_cmd
from . import netgen as _netgen_cmd
from . import run as _run_cmd
from . import study as _study_cmd
from .common import CliError, positive_int

COMMAND_MODULES = (_netgen_cmd, _run_cmd, _study_cmd, _export_cmd)

__all__ = ["CliError", "build_parser", "main", "positive_int"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hexbridge",
        description="SUMO co-simulation of self-organising air traffic on a hex airspace",
    )
    p.add_argument("--version", action="version", version=f"hexbridge {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for mod in COMMAND_MODULES:
        mod.add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        # `--set kt.mode fixed`: the value went astray; say what --set takes
        loose = [v for v in getattr(args, "set", None) or [] if "=" not in v]
        if loose:
            print(f"hexbridge {args.command}: error: --set takes KEY=VALUE in one word, e.g. "
                  f"--set {loose[0]}={extra[0]}; got --set {loose[0]} {extra[0]}",
                  file=sys.stderr)
            return 2
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return int(args.func(args) or 0)
    except CliError as exc:
        print(f"hexbridge {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hexbridge {args.command}: interrupted", file=sys.stderr)
        return 130
