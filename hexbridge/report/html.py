"""The pieces every HTML report is laid out with: the style sheet, tables of
DataFrames with their numbers formatted, embedded PNGs, the report folder."""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ReportError


def _fmt(v: Any, col: str) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "&ndash;"
        if col.endswith("_p") or "_p_" in col:
            return f"{v:.3g}" if v >= 1e-4 else f"{v:.1e}"
        if "rel_diff" in col:
            return f"{100 * v:+.1f}%"
        if col.endswith("_t"):
            return f"{v:.2f}"
        return f"{v:,.1f}"
    return html.escape(str(v))


def html_table(df: pd.DataFrame, cols: Sequence[str] | None = None,
           headers: Mapping[str, str] | None = None) -> str:
    cols = list(cols or df.columns)
    headers = dict(headers or {})
    # a header may wrap at its spaces and after its underscores (narrow windows)
    head = "".join(f"<th>{html.escape(headers.get(c, c)).replace('_', '_<wbr>')}</th>"
                   for c in cols)
    body = []
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if isinstance(v, str) and v.startswith("<span"):
                cells.append(f"<td>{v}</td>")
            else:
                cells.append(f"<td>{_fmt(v, c)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")


def _ci(lo: float, hi: float) -> str:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "<span>&ndash;</span>"
    return f"<span>{lo:,.1f} &ndash; {hi:,.1f}</span>"


def html_img(path: Path, alt: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def report_folders(outd: Path) -> Path:
    """Create a report folder and its ``figures/`` folder (returned); one line if that
    cannot be done. Every report (study, audit, run) starts here."""
    figd = outd / "figures"
    try:
        figd.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"--out {outd}: cannot create the report folder ({exc.strerror})") \
            from None
    return figd


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:1.5em;
color:#222;max-width:1500px}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ccc}
h3{font-size:1em}
table{border-collapse:collapse;font-size:.8em;margin:.5em 0}
th,td{border:1px solid #ccc;padding:2px 4px;text-align:right;white-space:nowrap}
th{background:#f0f0f0;white-space:normal;vertical-align:bottom}
td:first-child,td:nth-child(2){text-align:left}
code{overflow-wrap:anywhere}
@media (max-width:900px){body{margin:.8em}}
.cols{display:grid;grid-template-columns:repeat(var(--n),minmax(0,1fr));gap:1em}
img{max-width:100%;height:auto;border:1px solid #eee}
figure{margin:0}figcaption{font-size:.8em;color:#555}
.note{font-size:.85em;color:#444}dt{font-weight:600;font-size:.85em}dd{font-size:.85em}
table.wrap th,table.wrap td{white-space:normal;text-align:left}
"""


def plural(n: int, word: str) -> str:
    """``1 seed``, ``2 seeds``: a count and its noun, as the pages print them."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def refused_note(damaged: Sequence[str]) -> str:
    """The page's note on the finished runs a report refused
    (:func:`hexbridge.outputs.refused_run`, one line each); empty if none."""
    if not damaged:
        return ""
    return (f"<p class='note'><b>Refused:</b> {len(damaged)} finished runs whose files no "
            f"longer match their run.json (left out; the next <code>hexbridge study</code> "
            f"runs them again): " + "; ".join(html.escape(x) for x in damaged) + "</p>")
