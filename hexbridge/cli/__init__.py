"""Command line interface: ``hexbridge netgen | run | study | report | calibrate | export |
replay | policies``.

The CLI is the only place that prints; library code reports through return
values, exceptions and callbacks. Each command module registers its commands
here, side by side (:mod:`.netgen`, :mod:`.run`, :mod:`.study`); their heavy
imports happen when a command runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

# Before numpy is imported: numpy's OpenBLAS starts a thread per core that spins on
# its own for about 0.1 s of CPU, and hexbridge makes no BLAS call worth a thread (a
# study runs one process per core instead). A value set by the user is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .._version import __version__  # noqa: E402
from . import export as _export_cmd  # noqa: E402
from . import netgen as _netgen_cmd  # noqa: E402
from . import policies as _policies_cmd  # noqa: E402
from . import replay as _replay_cmd  # noqa: E402
from . import run as _run_cmd  # noqa: E402
from . import study as _study_cmd  # noqa: E402
from .common import CliError, CliInterrupted, OneLineParser, positive_int  # noqa: E402

COMMAND_MODULES = (_netgen_cmd, _run_cmd, _study_cmd, _export_cmd, _replay_cmd,
                   _policies_cmd)

__all__ = ["CliError", "build_parser", "console", "main", "positive_int"]

# commands after which the process ends without the interpreter's clean-up: every file
# is closed and SUMO too, so there is nothing left to do but free memory; freeing the
# modules of numpy, pandas, pyarrow and libsumo one by one took 0.1 to 0.2 s (about 4%
# of a paper run's whole command, BENCHMARKS.md)
FAST_EXIT_COMMANDS = ("run",)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="hexbridge",
        description="SUMO co-simulation of self-organising air traffic on a hex airspace",
        epilog="hexbridge COMMAND --help lists a command's options; README.md describes "
               "every command",
    )
    p.add_argument("--version", action="version", version=f"hexbridge {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for mod in COMMAND_MODULES:
        mod.add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:  # `hexbridge` alone: what it does and its commands
        parser.print_help()
        return 0
    args, extra = parser.parse_known_args(argv)
    args.argv = argv  # the command as given, for the messages that say to run it again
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
    except CliInterrupted as exc:
        print(f"hexbridge {args.command}: interrupted: {exc}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"hexbridge {args.command}: interrupted", file=sys.stderr)
        return 130


def console() -> None:
    """The ``hexbridge`` command (and ``python -m hexbridge.cli``): :func:`main`, then the
    exit. After the commands of :data:`FAST_EXIT_COMMANDS` the output is flushed and
    the process ends at once (``os._exit``) with main's exit status, unless a profiler
    or tracer is set (``python -m cProfile -o F -m hexbridge.cli run ...``, coverage):
    it writes its results at the normal exit."""
    rc = main()
    watched = sys.getprofile() is not None or sys.gettrace() is not None
    if sys.argv[1:2] and sys.argv[1] in FAST_EXIT_COMMANDS and not watched:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (OSError, ValueError):  # a closed pipe: the normal exit would say nothing more
            pass
        os._exit(rc)
    sys.exit(rc)
