"""The command-line reference as Markdown, rendered from the parser itself.

The docs site's command-line page is made by :func:`render_markdown` at build time
(``docs/hooks/cli_reference.py``), so it shows what ``hexbridge COMMAND --help`` shows:
every subcommand's usage, description, arguments and options, and nothing else.
"""

from __future__ import annotations

import argparse

# the width of the usage blocks, fixed so that the page does not depend on the terminal
USAGE_WIDTH = 88


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """(name, one-line help, parser) of every subcommand, in the parser's order."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            out += [(name, helps.get(name, ""), sp) for name, sp in action.choices.items()]
    return out


def _formatter(parser: argparse.ArgumentParser) -> argparse.HelpFormatter:
    return parser.formatter_class(prog=parser.prog, width=USAGE_WIDTH)


def _usage(parser: argparse.ArgumentParser) -> str:
    fmt = _formatter(parser)
    fmt.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups, prefix="")
    return fmt.format_help().strip()


def _cell(text: str, code: bool = False) -> str:
    """Text for a Markdown table cell: one line, pipes escaped; outside code spans also
    ``<``, ``>`` (read as HTML otherwise: ``runs/<scenario>``) and ``*``."""
    text = " ".join(text.split()).replace("|", "\\|")
    if code:
        return text
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace(
        "*", "\\*")


def _argument(parser: argparse.ArgumentParser, action: argparse.Action) -> tuple[str, str]:
    """The (argument, what it does) cells of one argument, as ``--help`` lists it."""
    fmt = _formatter(parser)
    if action.option_strings:
        if action.nargs == 0:
            names = action.option_strings
        else:
            metavar = fmt._format_args(action, fmt._get_default_metavar_for_optional(action))
            names = [f"{opt} {metavar}" for opt in action.option_strings]
    else:
        names = [fmt._format_args(action, fmt._get_default_metavar_for_positional(action))]
    what = fmt._expand_help(action) if action.help else ""
    return ", ".join(f"`{_cell(n, code=True)}`" for n in names), _cell(what)


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    rows = [_argument(parser, a) for a in parser._actions
            if a.help != argparse.SUPPRESS and not isinstance(a, argparse._HelpAction)
            and not isinstance(a, argparse._SubParsersAction)]
    if not rows:
        return []
    return ["| argument | what it does |", "|---|---|", *(f"| {a} | {w} |" for a, w in rows)]


def render_markdown(parser: argparse.ArgumentParser, heading_level: int = 2) -> str:
    """The reference of ``parser`` and every subcommand: a section per subcommand
    (heading ``hexbridge NAME``) with its one-line help, its description, its usage
    block and a table of its arguments and options."""
    hashes = "#" * heading_level
    lines = [f"{hashes} {parser.prog}", "", parser.description or "", "",
             "```text", f"{_usage(parser)}", "```", "", *_arguments_table(parser), ""]
    for name, summary, sub in _subcommands(parser):
        lines += [f"{hashes} {parser.prog} {name}", ""]
        if summary:
            lines += [summary[0].upper() + summary[1:] + ("" if summary.endswith(".") else "."),
                      ""]
        if sub.description:
            lines += [sub.description, ""]
        lines += ["```text", _usage(sub), "```", "", *_arguments_table(sub), ""]
    return "\n".join(lines).rstrip() + "\n"
