"""The docs site's command-line reference is rendered from the parser
(``hexbridge.cli.markdown``, called by the build hook ``docs/hooks/cli_reference.py``):
every subcommand has its section, and every option and argument that ``--help`` lists
appears in that section with its help text, so the page cannot drift from ``--help``."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from hexbridge.cli import build_parser
from hexbridge.cli.markdown import render_markdown

ROOT = Path(__file__).resolve().parents[1]


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _sections() -> dict[str, str]:
    """The rendered page split at its ``## hexbridge NAME`` headings."""
    text = render_markdown(build_parser())
    parts = re.split(r"^## hexbridge ?([a-z]*)\n", text, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}


def _shown(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if a.help != argparse.SUPPRESS
            and not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]


def test_every_subcommand_has_a_section():
    assert set(_sections()) == {"", *_subparsers()}
    assert len(_subparsers()) >= 7


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_every_option_and_argument_is_in_its_section(command):
    section = _sections()[command]
    parser = _subparsers()[command]
    rows = [ln for ln in section.splitlines() if ln.startswith("| `")]
    missing = []
    for action in _shown(parser):
        names = action.option_strings or [action.metavar or action.dest]
        # an optional positional (nargs "*" or "?") renders as `[NAME ...]`
        row = next((r for r in rows if all(f"`{n}" in r or f"`[{n}" in r for n in names)),
                   None)
        if row is None:
            missing.append("/".join(names))
            continue
        # the help text too, in its first words (escaped as the table cell escapes it)
        first = " ".join((action.help or "").split()[:3]).split("%(")[0]
        first = first.replace("<", "&lt;").replace(">", "&gt;").replace("|", "\\|")
        assert first in row, (command, names, first, row)
    assert missing == [], f"hexbridge {command}: not in its reference section: {missing}"
    assert f"hexbridge {command} [-h]" in section  # the usage block, as --help prints it


def test_the_usage_block_is_the_parsers_own():
    parser = _subparsers()["study"]
    fmt = parser.formatter_class(prog=parser.prog, width=88)
    fmt.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups, prefix="")
    assert fmt.format_help().strip() in _sections()["study"]


def test_the_site_renders_the_reference_into_its_page():
    import importlib.util

    spec = importlib.util.spec_from_file_location("cli_reference",
                                                  ROOT / "docs/hooks/cli_reference.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    page = (ROOT / "docs/reference/cli.md").read_text(encoding="utf-8")
    assert hook.MARKER in page
    assert "docs/hooks/cli_reference.py" in (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    out = hook.on_page_markdown(page, None, None, None)
    assert hook.MARKER not in out and "## hexbridge export" in out and "`--scheduler ADDR`" in out
