"""The command table of docs/running.md ("The commands") against the parser: every
option of every subcommand (what ``--help`` shows) appears in the table's rows for that
command, so the two cannot drift; and an option with a default says it in its help.
(The site's command-line reference is rendered from the parser itself:
tests/test_cli_reference.py.)"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from hexbridge.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
TABLE_PAGE = ROOT / "docs" / "running.md"


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _shown_options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The options ``--help`` lists (not -h, not the hidden ones)."""
    return [a for a in parser._actions if a.option_strings and a.help != argparse.SUPPRESS
            and not isinstance(a, argparse._HelpAction)]


def _table_rows() -> dict[str, str]:
    """The command table's rows, joined per subcommand (``run``: every row whose command
    cell starts with `hexbridge run`)."""
    rows: dict[str, str] = {}
    for line in TABLE_PAGE.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^\| `hexbridge ([a-z]+)\b", line)
        if m:
            rows[m.group(1)] = rows.get(m.group(1), "") + " " + line
    return rows


def test_the_table_is_found():
    assert {"run", "study", "report", "netgen"} <= set(_table_rows())


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_every_option_of_the_command_is_in_the_command_table(command):
    rows = _table_rows()
    assert command in rows, f"docs/running.md's command table has no row for hexbridge {command}"
    named = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", rows[command]))
    missing = [a.option_strings[-1] for a in _shown_options(_subparsers()[command])
               if not set(a.option_strings) & named]
    assert missing == [], (f"hexbridge {command}: options not in docs/running.md's command table: "
                           f"{', '.join(missing)}")


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_an_option_with_a_default_says_it_in_its_help(command):
    quiet = (None, False, [], argparse.SUPPRESS)
    silent = [a.option_strings[-1] for a in _shown_options(_subparsers()[command])
              if a.default not in quiet and "default" not in (a.help or "")]
    assert silent == [], f"hexbridge {command}: help shows no default for {', '.join(silent)}"


def test_the_workers_default_is_the_same_for_the_cli_and_the_api():
    """--workers and hexbridge.run_study(workers=) both default to one per CPU."""
    import inspect
    import os

    import hexbridge
    from hexbridge.study import default_workers
    from hexbridge.study import run_study as library_run_study

    assert inspect.signature(hexbridge.run_study).parameters["workers"].default is None
    assert inspect.signature(library_run_study).parameters["workers"].default is None
    assert default_workers() == (os.cpu_count() or 1)
    assert "the number of CPUs" in next(a.help for a in _subparsers()["study"]._actions
                                        if "--workers" in a.option_strings)
