"""A run's tables written by pyarrow alone (hexbridge/sim/tables.py) are the files
pandas' ``DataFrame(rows).to_parquet(index=False)`` writes, byte for byte: on
generated rows of every kind of column the writer handles, on rows it leaves to
pandas, and on the tables of real runs. The run's process does not import pandas.
"""

from __future__ import annotations

import io
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexbridge.model.config import load_scenario
from hexbridge.outputs import TABLE_COLUMNS, TABLES
from hexbridge.sim.fleet import RunResult
from hexbridge.sim.tables import arrow_table, frame, write_tables

REPO = Path(__file__).resolve().parents[1]


def _pandas_bytes(name: str, rows: list[dict]) -> bytes:
    buf = io.BytesIO()
    frame(name, rows).to_parquet(buf, index=False)
    return buf.getvalue()


def _arrow_bytes(name: str, rows: list[dict]) -> bytes | None:
    import pyarrow.parquet as pq

    table = arrow_table(name, rows)
    if table is None:
        return None
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="snappy")
    return buf.getvalue()


# -- generated rows ---------------------------------------------------------------------

TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=6)
SMALL_INT = st.integers(-(2 ** 40), 2 ** 40)
FLOAT = (st.floats(allow_nan=True, allow_infinity=True) | st.just(math.nan) | st.just(-0.0)
         | st.floats(allow_nan=True).map(np.float64))  # numpy's floats, as numpy code gives
MISSING = object()  # the row has no such key

# the kinds written without pandas: a value strategy, whether a value may be missing
# (None or no key), and whether the column must have at least one value
HANDLED = {
    "bool": (st.booleans(), False),
    "int": (st.integers(-(2 ** 63), 2 ** 63 - 1), False),
    "int_or_missing": (SMALL_INT, True),
    "float": (FLOAT | SMALL_INT, True),
    "str": (TEXT, True),
    "list_int": (st.lists(SMALL_INT, max_size=4), False),
    "list_empty": (st.just([]), False),  # Arrow's list<null>
}
# columns pandas stores in ways the writer leaves to pandas
LEFT_TO_PANDAS = {
    "bool_or_missing": (st.booleans(), True),
    "float32": (st.floats(width=32).map(np.float32), False),
    "numpy_int": (st.integers(-5, 5).map(np.int64), False),
    "str_and_int": (TEXT | SMALL_INT, False),
    "tuple": (st.tuples(SMALL_INT), False),
    "list_of_str": (st.lists(TEXT, min_size=1, max_size=2), False),
}


@st.composite
def column(draw, kinds: dict, n: int):
    kind = draw(st.sampled_from(sorted(kinds)))
    values, may_miss = kinds[kind]
    out = []
    for _ in range(n):
        if may_miss and draw(st.integers(0, 3)) == 0:
            out.append(draw(st.sampled_from([None, MISSING])))
        else:
            out.append(draw(values))
    if n and all(v is None or v is MISSING for v in out):
        out[draw(st.integers(0, n - 1))] = draw(values)  # at least one value
    if kind == "list_int" and n and not any(out):
        out[0] = [draw(SMALL_INT)]  # all-empty lists are the list_empty kind
    if kind == "str_and_int" and n:  # really both
        out[0], out[-1] = "a", 1
    if kind == "bool_or_missing" and n:
        out[-1] = None
    return kind, out


@st.composite
def table_rows(draw, kinds: dict):
    name = draw(st.sampled_from(TABLES))
    n = draw(st.integers(1, 12))
    extra = draw(st.lists(st.sampled_from(["x", "y", "z"]), unique=True, max_size=3))
    names = [*TABLE_COLUMNS[name], *extra]
    cols = {c: draw(column(kinds, n)) for c in names}
    rows = []
    for i in range(n):
        keys = draw(st.permutations(names))  # rows list their keys in any order
        rows.append({c: cols[c][1][i] for c in keys if cols[c][1][i] is not MISSING})
    return name, rows, {c: k for c, (k, _) in cols.items()}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table_rows(HANDLED))
def test_the_kinds_the_writer_handles_give_pandas_bytes(case):
    name, rows, kinds = case
    if name == "decisions" and kinds["held_edge"] not in ("int", "int_or_missing"):
        rows = [{**r, "held_edge": None} for r in rows]  # the run's held_edge: int or None
    try:
        want = _pandas_bytes(name, rows)
    except (TypeError, ValueError, OverflowError):
        assert _arrow_bytes(name, rows) is None
        return
    got = _arrow_bytes(name, rows)
    assert got is not None, kinds
    assert got == want


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table_rows(LEFT_TO_PANDAS))
def test_other_columns_are_left_to_pandas(case):
    name, rows, _ = case
    assert arrow_table(name, rows) is None


def test_no_rows_give_pandas_empty_table(tmp_path):
    for name in TABLES:
        assert _arrow_bytes(name, []) == _pandas_bytes(name, [])
    write_tables(_result({}), tmp_path)
    dec = pd.read_parquet(tmp_path / "decisions.parquet")
    assert len(dec) == 0 and list(dec.columns) == list(TABLE_COLUMNS["decisions"])
    assert dec["held_edge"].dtype == "Int64" and dec["t_s"].dtype == "float64"


def _result(rows: dict[str, list[dict]]) -> RunResult:
    return RunResult(status="complete", end_s=1.0, aircraft=rows.get("aircraft", []),
                     traversals=rows.get("traversals", []), decisions=rows.get("decisions", []),
                     timeseries=rows.get("timeseries", []), kt_history=rows.get("kt", []),
                     wall_s=0.0, timings={}, holds=rows.get("holds", []))


def test_a_table_left_to_pandas_is_written_by_pandas(tmp_path):
    rows = [{c: 1.5 for c in TABLE_COLUMNS["kt"]} | {"flag": True},
            {c: 2.5 for c in TABLE_COLUMNS["kt"]} | {"flag": None}]  # bool or None: object
    assert arrow_table("kt", rows) is None
    write_tables(_result({"kt": rows}), tmp_path)
    assert (tmp_path / "kt.parquet").read_bytes() == _pandas_bytes("kt", rows)
    assert pd.read_parquet(tmp_path / "kt.parquet")["flag"].tolist() == [True, None]


# -- real runs --------------------------------------------------------------------------

# the demo scenario, and variants whose tables have other columns: holds (limited to 4
# in the airspace: decisions' held_edge is an integer or missing), aircraft that never
# arrive (a run cut short: NaN exit and travel times), a fleet of two classes (speed
# and class columns)
RUNS = {
    "demo": {},
    "limited": {"holding.max_in_airspace": 4},
    "cut_short": {"end.max_time_s": 700.0},
    # no hold timeout yet: every decision's excluded_cells is an empty list
    "no_timeouts": {"end.max_time_s": 300.0},
    "fleet": {"fleet.classes": [
        {"name": "slow", "share": 0.5, "speed_mph": 100.0, "speed_spread_mph": 10.0},
        {"name": "fast", "share": 0.5, "speed_mph": 150.0, "behaviour": "direct"}]},
}


@pytest.mark.sumo
@pytest.mark.parametrize("variant", sorted(RUNS))
def test_a_run_writes_the_files_pandas_writes(tmp_path, variant, monkeypatch, hexbridge_cache):
    from hexbridge.sim.run import run_scenario

    monkeypatch.delenv("HEXBRIDGE_CHECK_INVARIANTS", raising=False)
    sc = load_scenario(REPO / "scenarios" / "demo.toml", RUNS[variant])
    res, out = run_scenario(sc, tmp_path / "run")
    tables = dict(zip(TABLES, (res.aircraft, res.traversals, res.decisions, res.timeseries,
                               res.kt_history, res.holds), strict=True))
    for name, rows in tables.items():
        assert arrow_table(name, rows) is not None, name  # written without pandas
        assert (out / f"{name}.parquet").read_bytes() == _pandas_bytes(name, rows), name
    if variant == "limited":
        assert res.holds and pd.read_parquet(out / "decisions.parquet")["held_edge"].dtype \
            == "Int64"
    if variant == "no_timeouts":
        assert res.decisions and not any(d["excluded_cells"] for d in res.decisions)
    if variant == "cut_short":
        assert res.status == "max_time"
        assert pd.read_parquet(out / "aircraft.parquet")["exit_s"].isna().any()


@pytest.mark.sumo
@pytest.mark.parametrize("sets", [[], ["--set", "end.max_time_s=300"]])
def test_the_run_command_does_not_import_pandas(tmp_path, hexbridge_cache, sets):
    from hexbridge.sim.run import network_for

    # the network first: generating it (once per grid, then cached) writes its edge
    # table with pandas, and a run whose network is cached must not import pandas
    network_for(load_scenario(REPO / "scenarios" / "demo.toml"))
    code = ("import sys\n"
            "from hexbridge.cli import main\n"
            "rc = main(['run', sys.argv[1], '--out', sys.argv[2], '--no-progress', "
            "*sys.argv[3:]])\n"
            "assert 'pandas' not in sys.modules, 'pandas imported'\n"
            "sys.exit(rc)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(REPO / "scenarios" / "demo.toml"),
                           str(tmp_path / "r"), *sets], capture_output=True, text=True,
                          cwd=tmp_path,
                          env={k: v for k, v in os.environ.items()
                               if k != "HEXBRIDGE_CHECK_INVARIANTS"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "r" / "aircraft.parquet").is_file()
