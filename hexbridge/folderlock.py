"""One writer per folder: an exclusive lock on a run folder or a study folder.

Whoever writes in a run folder (``hexbridge run``, a study worker running that run) or
in a study folder (``hexbridge study``, ``hexbridge calibrate``) holds
``fcntl.flock(LOCK_EX)`` on the folder's ``hexbridge.lock`` for as long as it writes.
A second writer fails at once with :class:`FolderLocked`, one line naming the folder
and the process holding it, before it writes anything.

* The kernel decides, not the file's content: a flock belongs to the open file, so it
  goes away when the process that holds it dies, however it dies (SIGKILL included).
  The content (pid, host, command, start time, rewritten by every holder) only names
  the holder in the error message; a stale content never blocks anybody.
* The lock file stays in the folder after the writer is done (removing it would let
  two writers lock two different files of the same name).
* Readers (``hexbridge report``) never take the lock: :func:`lock_holder` looks the
  holder up in ``/proc/locks`` (Linux), which does not touch the lock, so a reader can
  never make a writer fail.
* flock is advisory and per host: on a network file system shared by several hosts
  (NFS) it depends on the server whether locks are seen across hosts.

Engine-free (standard library only).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

from .errors import FolderLocked

LOCK_FILE = "hexbridge.lock"

__all__ = ["LOCK_FILE", "FolderLock", "FolderLocked", "acquire", "holder_text", "is_locked",
           "lock_holder", "probe_write"]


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
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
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
