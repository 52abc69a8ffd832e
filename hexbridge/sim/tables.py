"""The run's tables: the controller's rows in the schemas of
:data:`hexbridge.outputs.TABLE_COLUMNS`, written as Parquet into the run folder.

A table is what ``pandas.DataFrame(rows)`` makes of the rows (its schema's columns
first, the rows' other keys after, in the order they first appear), written with
``DataFrame.to_parquet(index=False)``. Importing pandas costs a run about a third of
a second, more than building and writing its six tables, so :func:`arrow_table`
builds the same Parquet file with pyarrow alone: the same columns, the same types
pandas infers, the same ``pandas`` schema metadata, so that the file is the same,
byte for byte (tests/test_tables_arrow.py compares the two writers on real runs and
on generated rows). It does this for the kinds of column a run writes (booleans,
integers, floats, strings and lists of integers, each as pandas infers it from
Python values); a table with any other column, or under a pandas older than 3, is
written through pandas (:func:`frame`), as before.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

from ..outputs import TABLE_COLUMNS, atomic_path, atomic_write_parquet, empty_table
from .controller import RunResult

# (table, column) that the run writes as pandas' nullable Int64 (missing where the
# row has None): see result_tables
NULLABLE_INT = {("decisions", "held_edge")}
INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1


def frame(name: str, rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The rows of table ``name``: its schema's columns first, the rows' other keys after."""
    if rows:
        import pandas as pd  # here, not at import: the run imports it only to write tables

        columns = list(TABLE_COLUMNS[name])
        df = pd.DataFrame(rows)
        rest = [c for c in df.columns if c not in columns]
        df = df[[*columns, *rest]]
    else:
        df = empty_table(name)
    for table, col in NULLABLE_INT:
        if table == name and col in df:
            df[col] = df[col].astype("Int64")
    return df


def result_tables(res: RunResult) -> dict[str, pd.DataFrame]:
    """The six tables of a run result by name, as pandas DataFrames."""
    return {name: frame(name, rows) for name, rows in _table_rows(res).items()}


def _table_rows(res: RunResult) -> dict[str, list[dict[str, Any]]]:
    return {"aircraft": res.aircraft, "traversals": res.traversals,
            "decisions": res.decisions, "timeseries": res.timeseries,
            "kt": res.kt_history, "holds": res.holds}


def write_tables(res: RunResult, out: Path) -> None:
    """Write the run's tables as ``<name>.parquet`` into ``out``."""
    for name, rows in _table_rows(res).items():
        path = out / f"{name}.parquet"
        table = arrow_table(name, rows)
        if table is None:
            atomic_write_parquet(path, frame(name, rows))
        else:
            import pyarrow.parquet as pq

            with atomic_path(path) as tmp:
                pq.write_table(table, tmp, compression="snappy")


# -- the same file without pandas -----------------------------------------------------

def _column_order(name: str, rows: list[dict[str, Any]]) -> list[str]:
    """pandas' columns of ``DataFrame(rows)`` reordered as :func:`frame` does."""
    seen: dict[str, None] = {}
    for r in rows:
        for k in r:
            if k not in seen:
                seen[k] = None
    first = list(TABLE_COLUMNS[name])
    for c in first:  # a schema column no row has: pandas' frame[[...]] raises
        if c not in seen:
            return []
    return [*first, *(c for c in seen if c not in first)]


def _kind(values: list[Any], nullable_int: bool) -> str | None:
    """How pandas stores a column of these Python values: "bool", "int", "float",
    "str", "list_int", "list_empty" or "Int64" (nullable_int), None for anything else."""
    types = {type(v) for v in values}
    missing = type(None) in types
    types.discard(type(None))
    if nullable_int:  # may be missing in every row (a run without hold timeouts)
        return "Int64" if types <= {int} and _in_int64(values) else None
    if not types:
        return None  # all missing: an object column of None
    if types == {bool}:
        return None if missing else "bool"
    if types == {int}:
        if not _in_int64(values):
            return None
        return "float" if missing else "int"
    if all(t is int or issubclass(t, float) for t in types):  # numpy's float64 too
        return "float"
    if types == {str}:
        return "str"
    if types == {list} and not missing:
        items = {type(x) for v in values for x in v}
        if not items:  # every list empty (a run without hold timeouts: excluded_cells)
            return "list_empty"
        if items == {int} and _in_int64([x for v in values for x in v]):
            return "list_int"
    return None


def _in_int64(values: list[Any]) -> bool:
    return all(v is None or INT64_MIN <= v <= INT64_MAX for v in values)


# the pandas_type and numpy_type of pandas' metadata for each kind
_KINDS = {
    "bool": ("bool", "bool"),
    "int": ("int64", "int64"),
    "Int64": ("int64", "Int64"),
    "float": ("float64", "float64"),
    "str": ("object", "str"),
    "list_int": ("list[int64]", "object"),
    "list_empty": ("list[empty]", "object"),
}


def _array(kind: str, values: list[Any]) -> pa.Array:
    """The Arrow array pandas' writer makes of the column, built from its buffers:
    ``pyarrow.array`` would import pandas to ask whether the values are a Series."""
    import numpy as np
    import pyarrow as pa

    n = len(values)
    if kind == "float":  # pandas' NaN is Arrow's null
        data = np.array([math.nan if v is None else v for v in values], dtype=np.float64)
        return _from_buffers(pa.float64(), n, ~np.isnan(data), pa.py_buffer(data))
    if kind == "bool":
        bits = np.packbits(np.array(values, dtype=bool), bitorder="little")
        return _from_buffers(pa.bool_(), n, None, pa.py_buffer(bits))
    valid = np.array([v is not None for v in values], dtype=bool)
    if kind in ("int", "Int64"):
        data = np.array([0 if v is None else v for v in values], dtype=np.int64)
        return _from_buffers(pa.int64(), n, valid, pa.py_buffer(data))
    if kind == "str":
        encoded = [b"" if v is None else v.encode("utf-8") for v in values]
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum([len(b) for b in encoded], out=offsets[1:])
        return _from_buffers(pa.large_string(), n, valid, pa.py_buffer(offsets),
                             pa.py_buffer(b"".join(encoded)))
    # list_int: a list of integers in every row; list_empty: an empty list in every
    # row, which Arrow types as a list of nulls
    offsets = np.zeros(n + 1, dtype=np.int32)
    np.cumsum([len(v) for v in values], out=offsets[1:])
    if kind == "list_empty":
        item = pa.null()
        child = pa.Array.from_buffers(item, 0, [None])
    else:
        item = pa.int64()
        flat = np.array([x for v in values for x in v], dtype=np.int64)
        child = _from_buffers(item, len(flat), None, pa.py_buffer(flat))
    return pa.ListArray.from_buffers(pa.list_(item), n, [None, pa.py_buffer(offsets)],
                                     children=[child])


def _from_buffers(typ: pa.DataType, n: int, valid: Any, *buffers: pa.Buffer) -> pa.Array:
    """An Arrow array of ``n`` values; ``valid`` a boolean mask (None: no nulls)."""
    import numpy as np
    import pyarrow as pa

    if valid is None or bool(valid.all()):
        bitmap, nulls = None, 0
    else:
        bitmap = pa.py_buffer(np.packbits(valid, bitorder="little"))
        nulls = int(n - valid.sum())
    return pa.Array.from_buffers(typ, n, [bitmap, *buffers], null_count=nulls)


def arrow_table(name: str, rows: list[dict[str, Any]]) -> pa.Table | None:
    """Table ``name`` as the Arrow table pandas would write for :func:`frame`, or
    None where this module does not know pandas' answer (the table then goes
    through pandas)."""
    if not _pandas_3():
        return None
    if not rows:  # empty_table: float64 columns (held_edge Int64, as in frame)
        columns = list(TABLE_COLUMNS[name])
        kinds = ["Int64" if (name, c) in NULLABLE_INT else "float" for c in columns]
        data: list[list[Any]] = [[] for _ in columns]
    else:
        columns = _column_order(name, rows)
        if not columns:
            return None
        data = [[r.get(c) for r in rows] for c in columns]
        kinds = []
        for c, vals in zip(columns, data, strict=True):
            k = _kind(vals, (name, c) in NULLABLE_INT)
            if k is None:
                return None
            kinds.append(k)
    import pyarrow as pa

    arrays = [_array(k, v) for k, v in zip(kinds, data, strict=True)]
    meta = _pandas_metadata(columns, kinds)
    schema = pa.schema([pa.field(c, a.type) for c, a in zip(columns, arrays, strict=True)],
                       metadata={b"pandas": meta})
    return pa.Table.from_arrays(arrays, schema=schema)


def _pandas_metadata(columns: list[str], kinds: list[str]) -> bytes:
    """The ``pandas`` schema metadata pyarrow's ``Table.from_pandas`` writes for a
    frame of these columns without its index."""
    import pyarrow as pa

    cols = [{"name": c, "field_name": c, "pandas_type": _KINDS[k][0],
             "numpy_type": _KINDS[k][1], "metadata": None}
            for c, k in zip(columns, kinds, strict=True)]
    meta = {"index_columns": [], "column_indexes": [], "columns": cols, "attributes": {},
            "creator": {"library": "pyarrow", "version": pa.__version__},
            "pandas_version": _pandas_version()}
    return json.dumps(meta).encode("utf8")


@functools.cache
def _pandas_version() -> str:
    """The installed pandas' version, read from its distribution (without importing it)."""
    from importlib.metadata import version

    return version("pandas")


def _pandas_3() -> bool:
    """pandas 3 or newer: strings are its ``str`` type (Arrow large_string), which the
    metadata above describes; older pandas writes them as objects."""
    try:
        return int(_pandas_version().split(".")[0]) >= 3
    except (ValueError, ImportError):
        return False
