"""What the command modules share: the one-line user error and argument types."""

from __future__ import annotations

import argparse


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def positive_int(name: str):
    """An argparse type: an integer >= 1, named ``name`` in its error."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {v}")
        return v

    return parse
