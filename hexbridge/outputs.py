"""The layout of run and study folders, in one place: file names, table schemas,
the finished-run test, atomic writes, the completion marker, the checksums of a
run's files, and the lock that allows one writer per folder.

Engine-free (pandas and pyarrow only): the simulation writes these folders, and the
checker, the report and the calibration read them.
"""

from __future__ import annotations

import errno as _errno
import fcntl
import hashlib
import json
import os
import socket
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pandas is imported where a table is made or read: `hexbridge
    import pandas as pd  # run` and the CLI start without it

from .errors import FolderLocked

RUN_MARKER = "run.json"
# the statuses of a finished run (docs/model.md section 6): everybody arrived, gridlock (no aircraft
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

# what a run writes beside its tables, config.resolved.toml and run.json (run_scenario's
# ``outputs``): "full", also SUMO's tripinfo, vehroute and statistics outputs and the
# replay files (run.sumocfg, routes.rou.xml); "lean", none of them (`hexbridge replay
# RUN_DIR` writes the replay files from the tables afterwards). `hexbridge run` writes
# "full"; a study the one it is given, by default STUDY_OUTPUTS (benchmarks/lean_outputs.py)
OUTPUTS = ("full", "lean")
STUDY_OUTPUTS = "lean"
# how a run's SUMO starts (run_scenario's ``sumo_start``): "fresh", started for the run
# and closed at its end; "reuse", a SUMO the process kept from its previous run loads its
# t = 0 state (hexbridge/sumo/kept.py says when; the tables are the same). `hexbridge run`
# starts fresh; a study's workers reuse by default (benchmarks/study_ratio.py)
SUMO_STARTS = ("fresh", "reuse")
STUDY_SUMO_START = "reuse"
REQUIRED_TABLES = ("aircraft", "traversals", "decisions", "timeseries")  # kt, holds may be absent

# what other commands write into a run folder, as (subfolder, file patterns): the run
# report (`hexbridge report RUN_DIR`), the exports (`hexbridge export`), sumo-gui's
# pictures (`--screenshot`). A new run into the folder removes these with the old run's
# own outputs, so that nothing of an older run is left to be taken for the new one's
# (other files stay). A command that writes something new into a run folder adds it here.
RUN_DERIVED: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("report", ("report.html", "animation.gif", "mfd*.csv", "figures/*.png")),
    ("geojson", ("*.geojson", "pattern-lonlat.png")),
    ("screenshots", ("t*s.png",)),
    ("bluesky", ("*",)),
    (".", ("trajectories*", "replay-tripinfo.xml")),
)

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
    except BaseException as exc:
        if isinstance(exc, OSError) and (not exc.filename or exc.filename == tmp):
            exc.filename = str(path)  # name the file meant, not its temporary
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


# -- checksums of a run's files -----------------------------------------------------
# run.json's "files": {name: {"size": bytes, "sha256": hex}} for every table and SUMO
# output the run wrote; a finished run whose files no longer match is damaged
FILES_KEY = "files"
HASH = "sha256"


def file_record(path: Path) -> dict[str, Any]:
    """Size and SHA-256 of a file."""
    with open(path, "rb") as fh:
        digest = hashlib.file_digest(fh, HASH).hexdigest()
        size = os.fstat(fh.fileno()).st_size
    return {"size": size, HASH: digest}


def record_files(run_dir: Path, names: Iterator[str] | list[str]) -> dict[str, dict[str, Any]]:
    """The ``files`` record of run.json for the named files of ``run_dir`` (those that
    exist), in name order."""
    d = Path(run_dir)
    return {n: file_record(d / n) for n in sorted(set(names)) if (d / n).is_file()}


def damaged_files(run_dir: str | os.PathLike[str], marker: dict[str, Any] | None
                  ) -> list[str]:
    """What no longer matches the ``files`` record of a run's ``run.json``, one entry per
    file (``aircraft.parquet: 512 bytes, run.json recorded 20,480 (truncated?)``); empty
    if everything matches, or if the run.json has no record (runs made before the record
    existed are taken as they are)."""
    rec = (marker or {}).get(FILES_KEY)
    if not isinstance(rec, dict):
        return []
    d = Path(run_dir)
    out = []
    for name, want in rec.items():
        p = d / name
        try:
            size = p.stat().st_size
        except FileNotFoundError:
            out.append(f"{name}: missing")
            continue
        except OSError as exc:
            out.append(f"{name}: cannot read ({exc.strerror})")
            continue
        try:
            want_size, want_hash = int(want["size"]), str(want[HASH])
        except (KeyError, TypeError, ValueError):
            out.append(f"{name}: run.json's record of it is unreadable")
            continue
        if size != want_size:
            how = "truncated?" if size < want_size else "appended to?"
            out.append(f"{name}: {size:,} bytes, run.json recorded {want_size:,} ({how})")
            continue
        try:
            got = file_record(p)[HASH]
        except OSError as exc:
            out.append(f"{name}: cannot read ({exc.strerror})")
            continue
        if got != want_hash:
            out.append(f"{name}: contents changed (its {HASH} differs from run.json's)")
    return out


def refused_run(run_dir: str | os.PathLike[str], marker: dict[str, Any] | None,
                name: str) -> str | None:
    """The check every report makes of a finished run before it reads its tables: None
    if its files match its ``run.json`` record, else the one line naming the run and
    what is wrong (``fixed0-s1: aircraft.parquet: 512 bytes, run.json recorded 20,480
    (truncated?)``; ``name`` is the run's name in its study). A report leaves such a run
    out, says so on its page and prints ``refused STUDY_DIR: run <line>``."""
    bad = damaged_files(run_dir, marker)
    return f"{name}: " + "; ".join(bad) if bad else None


def run_name(config: str, seed: int) -> str:
    """A study run's name in a report's lines: ``<config>-s<seed>``."""
    return f"{config}-s{int(seed)}"


# -- write failures -----------------------------------------------------------------

def errno_text(exc: OSError) -> str:
    """``[Errno 28] No space left on device (ENOSPC)``."""
    code = exc.errno
    name = _errno.errorcode.get(code, "") if code is not None else ""
    msg = os.strerror(code) if code is not None else str(exc)
    return f"[Errno {code}] {msg}" + (f" ({name})" if name else "")


def is_complete(run_dir: Path) -> bool:
    m = read_marker(run_dir)
    return bool(m and m.get("complete"))


# -- one writer per folder ------------------------------------------------------------
# One writer per folder: an exclusive lock on a run folder or a study folder.
#
# Whoever writes in a run folder (``hexbridge run``, a study worker running that run) or
# in a study folder (``hexbridge study``, ``hexbridge calibrate``) holds
# ``fcntl.flock(LOCK_EX)`` on the folder's ``hexbridge.lock`` for as long as it writes.
# A second writer fails at once with :class:`FolderLocked`, one line naming the folder
# and the process holding it, before it writes anything.
#
# * The kernel decides, not the file's content: a flock belongs to the open file, so it
#   goes away when the process that holds it dies, however it dies (SIGKILL included).
#   The content (pid, host, command, start time, rewritten by every holder) only names
#   the holder in the error message; a stale content never blocks anybody.
# * The lock file stays in the folder after the writer is done (removing it would let
#   two writers lock two different files of the same name).
# * Readers (``hexbridge report``) never take the lock: :func:`lock_holder` looks the
#   holder up in ``/proc/locks`` (Linux), which does not touch the lock, so a reader can
#   never make a writer fail.
# * flock is advisory and per host: on a network file system shared by several hosts
#   (NFS) it depends on the server whether locks are seen across hosts.
#
# (standard library only)

LOCK_FILE = "hexbridge.lock"



class FolderLock:
    """A held lock; :meth:`release` (or leaving the ``with`` block) lets it go."""

    def __init__(self, folder: Path, fd: int):
        self.folder = folder
        self._fd: int | None = fd

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                fcntl.flock(fd, fcntl.LOCK_UN)
            finally:
                os.close(fd)

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()

    def __del__(self) -> None:  # a lock dropped without release: the fd closes anyway
        try:
            self.release()
        except Exception:  # noqa: BLE001 - interpreter shutting down
            pass


def acquire(folder: str | os.PathLike[str], what: str) -> FolderLock:
    """Take the folder's lock (the folder must exist) or raise :class:`FolderLocked`.

    ``what`` says who holds it (``hexbridge run``, ``study worker``), recorded with the
    pid, host and command line for the error message of the next writer. An OSError
    (the folder cannot be written) is left to the caller.
    """
    d = Path(folder)
    path = d / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (_errno.EWOULDBLOCK, _errno.EAGAIN, _errno.EACCES):
            raise FolderLocked(f"{d}: in use by {holder_text(d)}; nothing was written "
                               f"(wait for it to finish, or use another folder)") from None
        raise
    info = {"pid": os.getpid(), "host": socket.gethostname(), "what": what,
            "command": " ".join(sys.argv), "since": time.time()}
    try:  # informative only: a full disk must not stop the lock from being held
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
    except OSError:
        pass
    return FolderLock(d, fd)


def lock_writable_folder(folder: Path, what: str, noun: str,
                         error: type[Exception]) -> FolderLock:
    """Create ``folder``, take its lock and check that it can be written: the first thing
    a run or a study does. A folder that cannot be created or written is one line,
    ``error("--out DIR: cannot ... the <noun> (errno)")``, and the lock is not kept."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock = acquire(folder, what)
    except OSError as exc:
        raise error(f"--out {folder}: cannot create the {noun} ({errno_text(exc)})") \
            from None
    try:
        probe_write(folder)
    except OSError as exc:
        lock.release()
        raise error(f"--out {folder}: cannot write in the {noun} ({errno_text(exc)})") \
            from None
    return lock


def probe_write(folder: str | os.PathLike[str]) -> None:
    """Write (and remove) a small file in ``folder``: raises OSError if that fails. A real
    write, because ``os.access`` says yes to root in a read-only folder and knows nothing
    of a full disk or a file size limit."""
    probe = Path(folder) / f".{LOCK_FILE}.probe-{os.getpid()}"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"hexbridge write probe\n")
            fh.flush()
            os.fsync(fh.fileno())
    finally:
        try:
            probe.unlink()
        except OSError:
            pass


def _read_info(folder: Path) -> dict[str, Any]:
    try:
        data = json.loads((folder / LOCK_FILE).read_text(encoding="utf-8"))
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def holder_text(folder: str | os.PathLike[str]) -> str:
    """Who holds the folder's lock, as the holder wrote it: ``pid 123 on host h
    (hexbridge run demo.toml), since 18:03:05``."""
    d = Path(folder)
    info = _read_info(d)
    pid = info.get("pid")
    found = lock_holder(d)
    if found is not None and found != pid:  # the holder has not written its name yet
        return f"pid {found} on this host"
    if not pid:
        return "another process" + (f" (pid {found})" if found else "")
    since = info.get("since")
    when = (time.strftime(", since %Y-%m-%d %H:%M:%S", time.localtime(float(since)))
            if isinstance(since, (int, float)) else "")
    cmd = " ".join(str(info.get("command", "")).split())
    if len(cmd) > 160:
        cmd = cmd[:157] + "..."
    what = str(info.get("what", ""))
    return (f"pid {pid} on host {info.get('host', '?')} ({what}"
            f"{': ' + cmd if cmd else ''}){when}")


def lock_holder(folder: str | os.PathLike[str]) -> int | None:
    """The pid holding the folder's lock, else None; found in ``/proc/locks`` without
    touching the lock (None too where ``/proc/locks`` does not exist)."""
    try:
        st = os.stat(Path(folder) / LOCK_FILE)
        text = Path("/proc/locks").read_text()
    except OSError:
        return None
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in text.splitlines():
        parts = line.split()
        # "1: FLOCK  ADVISORY  WRITE 12616 fe:00:2148720 0 EOF" (waiters have "->")
        if len(parts) >= 6 and parts[1] == "FLOCK" and parts[5] == key:
            try:
                return int(parts[4])
            except ValueError:
                return None
    return None


def is_locked(folder: str | os.PathLike[str]) -> bool | None:
    """True if a writer holds the folder's lock, False if not, None if unknown."""
    if not Path("/proc/locks").exists():
        return None
    return lock_holder(folder) is not None
