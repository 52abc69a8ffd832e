"""What the command modules share: the one-line user error, the parser that prints
its errors in one line, and argument types."""

from __future__ import annotations

import argparse
import sys


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


class CliInterrupted(Exception):
    """Ctrl-C, with what the user should know (what is kept, how to go on): printed as
    ``hexbridge CMD: interrupted: MESSAGE``, exit status 130."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``hexbridge run: error: argument
    --seed: ...``, then where the options are listed), not argparse's usage block.
    Subcommands' parsers are of the same class."""

    def error(self, message: str):  # type: ignore[override]
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def plural(n: int, word: str) -> str:
    """``1 seed``, ``2 seeds``, ``0 runs``."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _int_at_least(low: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") \
                from None
        if v < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {v}")
        return v

    return parse


def positive_int(name: str = ""):
    """An argparse type: an integer >= 1 (argparse's error names the option)."""
    return _int_at_least(1)


def seed_int(text: str) -> int:
    """An argparse type: a seed, an integer >= 0."""
    return _int_at_least(0)(text)
