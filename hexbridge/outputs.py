"""The layout of run and study folders, in one place: file names, table schemas,
the finished-run test, atomic writes and the completion marker.

Engine-free (pandas only): the simulation writes these folders, and the
checker, the report and the calibration read them.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pandas is imported where a table is made or read: `hexbridge
    import pandas as pd  # run` and the CLI start without it

RUN_MARKER = "run.json"
# the statuses of a finished run (SPEC section 5): everybody arrived, gridlock (no aircraft
# changed cell for end.gridlock_s), stalled (none entered or left for end.stall_s), or
# end.max_time_s reached; "interrupted" and "error" are not finished
FINAL_STATUSES = ("complete", "gridlock", "stalled", "max_time")
RESOLVED_CONFIG = "config.resolved.toml"

# a run's Parquet tables (``<name>.parquet``) and their leading columns, in the order
# written; the rows' other keys follow in the controller's order
TABLE_COLUMNS: dict[str, tuple[str, ...]] = {
    "aircraft": ("aircraft_id", "origin_q", "origin_r", "origin_edge", "dest_q", "dest_r",
                 "dest_edge", "release_s", "entry_s", "exit_s", "travel_s", "entry_delay_s",
                 "path_miles", "cells", "holds", "hold_s", "status"),
    "traversals": ("aircraft_id", "q", "r", "entry_edge", "exit_edge", "enter_s", "exit_s"),
    "decisions": ("aircraft_id", "t_s", "q", "r", "entry_edge", "exit_edge", "k_t",
                  "path_cost", "reason", "held_edge"),
    "timeseries": ("t_s", "in_airspace", "waiting", "mean_kt", "entropy", "entropy_weighted",
                   "entropy_windowed"),
    "kt": ("aircraft_id", "t_s", "k_t", "rho"),
    "holds": ("aircraft_id", "q", "r", "held_edge", "start_s", "end_s"),
}
TABLES = tuple(TABLE_COLUMNS)
REQUIRED_TABLES = ("aircraft", "traversals", "decisions", "timeseries")  # kt, holds may be absent

# a study folder: STUDY_DIR/{study.parquet, study.resolved.toml, study.json, runs/, net/}
STUDY_TABLE = "study.parquet"
STUDY_RESOLVED = "study.resolved.toml"
STUDY_INFO = "study.json"
RUNS_DIR = "runs"
NET_DIR = "net"


def study_run_dir(study_dir: str | os.PathLike[str], config: str, seed: int) -> Path:
    """The run folder of (configuration, seed) in a study folder."""
    return Path(study_dir) / RUNS_DIR / f"{config}-s{seed}"


def is_finished(marker: dict[str, Any] | None) -> bool:
    """A run.json that says the folder is whole and the run ended with a final status."""
    return bool(marker and marker.get("complete") and marker.get("status") in FINAL_STATUSES)


def empty_table(name: str) -> pd.DataFrame:
    """A table with no rows and its schema's columns."""
    import pandas as pd

    return pd.DataFrame({c: pd.Series(dtype="float64") for c in TABLE_COLUMNS[name]})


def load_tables(run_dir: str | os.PathLike[str]) -> dict[str, pd.DataFrame]:
    """The Parquet tables of a run folder by name (``aircraft``, ``traversals``, ...).

    Raises FileNotFoundError if one of aircraft, traversals, decisions or
    timeseries is missing; kt and holds are empty tables when absent.
    """
    import pandas as pd

    d = Path(run_dir)
    out: dict[str, pd.DataFrame] = {}
    for name in TABLES:
        p = d / f"{name}.parquet"
        if p.is_file():
            out[name] = pd.read_parquet(p)
        elif name in REQUIRED_TABLES:
            raise FileNotFoundError(f"{p}: missing (not a complete run folder?)")
        else:
            out[name] = empty_table(name)
    return out


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextmanager
def atomic_path(path: Path) -> Iterator[str]:
    """A temporary path beside ``path``; renamed onto it when the block ends without
    an error, removed otherwise, so ``path`` is never seen half-written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", dir=path.parent)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _umask_mode())  # mkstemp makes 0600 files
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file, fsync and a rename."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_parquet(path: Path, df: pd.DataFrame) -> None:
    """Write a table as Parquet through a temporary file and a rename."""
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False)


def write_marker(run_dir: Path, info: dict[str, Any]) -> None:
    """The run's status file, written last: its ``complete`` flag says the folder is whole."""
    atomic_write_text(run_dir / RUN_MARKER, json.dumps(info, indent=1, default=str) + "\n")


def read_marker(run_dir: Path) -> dict[str, Any] | None:
    try:
        return json.loads((Path(run_dir) / RUN_MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def is_complete(run_dir: Path) -> bool:
    m = read_marker(run_dir)
    return bool(m and m.get("complete"))
