"""MkDocs hook: the command-line page is rendered from the parser at build time.

``docs/reference/cli.md`` holds the marker below; this hook replaces it with
:func:`hexbridge.cli.markdown.render_markdown` of :func:`hexbridge.cli.build_parser`,
so the page shows what ``hexbridge COMMAND --help`` shows and cannot drift from it.
"""

from __future__ import annotations

MARKER = "<!-- hexbridge: the command-line reference, rendered from the parser -->"


def on_page_markdown(markdown, page, config, files):
    if MARKER not in markdown:
        return markdown
    from hexbridge.cli import build_parser
    from hexbridge.cli.markdown import render_markdown

    return markdown.replace(MARKER, render_markdown(build_parser()))
