"""``python -m hexbridge.cli``: the command line."""

from . import console

console()
