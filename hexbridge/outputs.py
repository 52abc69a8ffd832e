"""Run folders: atomic table writes, resolved config, completion marker."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

RUN_MARKER = "run.json"
# the statuses of a finished run (SPEC section 5): everybody arrived, gridlock (no aircraft
# changed cell for end.gridlock_s), stalled (none entered or left for end.stall_s), or
# end.max_time_s reached; "interrupted" and "error" are not finished
FINAL_STATUSES = ("complete", "gridlock", "stalled", "max_time")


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
