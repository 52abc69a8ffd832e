"""The run's tables as DataFrames: the controller's rows in the schemas of
:data:`hexbridge.outputs.TABLE_COLUMNS`, written as Parquet into the run folder."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

from ..outputs import TABLE_COLUMNS, atomic_write_parquet, empty_table
from .controller import RunResult


def frame(name: str, rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The rows of table ``name``: its schema's columns first, the rows' other keys after."""
    if not rows:
        return empty_table(name)
    import pandas as pd  # here, not at import: the run imports it only to write tables

    columns = list(TABLE_COLUMNS[name])
    df = pd.DataFrame(rows)
    rest = [c for c in df.columns if c not in columns]
    return df[[*columns, *rest]]


def result_tables(res: RunResult) -> dict[str, pd.DataFrame]:
    """The six tables of a run result by name."""
    tables = {
        "aircraft": frame("aircraft", res.aircraft),
        "traversals": frame("traversals", res.traversals),
        "decisions": frame("decisions", res.decisions),
        "timeseries": frame("timeseries", res.timeseries),
        "kt": frame("kt", res.kt_history),
        "holds": frame("holds", res.holds),
    }
    if "held_edge" in tables["decisions"]:
        tables["decisions"]["held_edge"] = tables["decisions"]["held_edge"].astype("Int64")
    return tables


def write_tables(res: RunResult, out: Path) -> dict[str, pd.DataFrame]:
    """Write the run's tables as ``<name>.parquet`` into ``out``; returns them."""
    tables = result_tables(res)
    for name, df in tables.items():
        atomic_write_parquet(out / f"{name}.parquet", df)
    return tables
