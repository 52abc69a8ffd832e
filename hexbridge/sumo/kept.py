"""One SUMO kept open between the runs of a process: a study worker's runs skip SUMO's
start and network load.

A study worker runs one run after another. Started afresh, SUMO loads the network
again for every run (about 0.6 s of CPU for the paper grid, as much as SUMO's stepping
of a limited run). Kept, the first run starts SUMO and saves its state right after
the start (t = 0: no vehicle, route or vehicle type of any run yet); every later run
loads that state (libsumo's ``simulation.loadState``), which clears the vehicles and
routes of the run before and keeps the network.

When a run may keep SUMO (:meth:`hexbridge.sumo.adapter.SumoAdapter.start` with
``keep``; :func:`hexbridge.sim.run.run_scenario` with ``sumo_start="reuse"``):

- libsumo, never sumo-gui;
- no SUMO output file: SUMO writes its outputs (statistics, tripinfo, summary, fcd)
  when it closes, so a run that asks for any starts and closes its own SUMO;
- the same command line but the seed: the network file, the step length and every
  option; another command line closes the kept SUMO and starts a new one;
- a run that changed the network's own state (the ``sumo`` router's global efforts,
  lanes closed to aircraft) or failed closes SUMO at its end: the next run starts it
  again.

SUMO's random seed is then the first run's. Nothing of a hexbridge run draws on SUMO's
random numbers (the aircraft type has no driver imperfection and no speed deviation;
every insertion gives its lane, position and speed), and tests/test_sumo_reuse.py runs
seeds one after another in one process and compares every table with a fresh
process's. SUMO's error log is the kept SUMO's own file; each run's
``sumo-errors.log`` receives what SUMO wrote into it during that run.

Process state, on purpose: libsumo holds one simulation per process.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

STATE_FILE = "state-t0.xml"
LOG_FILE = "sumo-errors.log"


@dataclass
class KeptSumo:
    """The open SUMO of this process: its command line (the seed left out) and the
    folder of its saved t = 0 state and error log."""

    key: tuple[str, ...]
    folder: Path

    @property
    def state(self) -> str:
        return str(self.folder / STATE_FILE)

    @property
    def log(self) -> Path:
        return self.folder / LOG_FILE

    def log_size(self) -> int:
        try:
            return self.log.stat().st_size
        except OSError:
            return 0


_kept: KeptSumo | None = None


def sumo_key(args: Sequence[str]) -> tuple[str, ...]:
    """A SUMO command line without its ``--seed`` (and ``--error-log``): runs whose
    lines agree on the rest can share one SUMO."""
    out: list[str] = []
    skip = False
    for a in args:
        if skip:
            skip = False
        elif a in ("--seed", "--error-log"):
            skip = True
        else:
            out.append(a)
    return tuple(out)


def matching(args: Sequence[str]) -> KeptSumo | None:
    """The kept SUMO, if it was started with ``args`` but the seed."""
    if _kept is not None and _kept.key == sumo_key(args):
        return _kept
    return None


def current() -> KeptSumo | None:
    """The kept SUMO of this process, if there is one."""
    return _kept


def new_folder() -> Path:
    """A folder for the state and error log of a SUMO about to be started and kept."""
    return Path(tempfile.mkdtemp(prefix="hexbridge-sumo-"))


def keep(api: Any, args: Sequence[str], folder: Path) -> KeptSumo:
    """Save the state of the SUMO just started with ``args`` (its error log in
    ``folder``) and keep it as this process's."""
    global _kept
    api.simulation.saveState(str(folder / STATE_FILE))
    _kept = KeptSumo(sumo_key(args), folder)
    return _kept


def forget(close: bool = True) -> None:
    """Close the kept SUMO (``close``: it is still open) and remove its folder."""
    global _kept
    k, _kept = _kept, None
    if k is None:
        return
    if close:
        try:
            import libsumo  # kept only after libsumo started

            libsumo.close()
        except Exception:  # noqa: BLE001 - closing a dead connection
            pass
    shutil.rmtree(k.folder, ignore_errors=True)


def read_from(path: str | Path, offset: int) -> bytes:
    """The bytes of the file ``path`` from ``offset`` on (none if it cannot be read)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(offset)
            return fh.read()
    except OSError:
        return b""


def copy_log(folder: Path, offset: int, dest: str | None) -> None:
    """Write to a run's error log ``dest`` what the kept SUMO wrote into its own log
    (in ``folder``) from byte ``offset`` on: what SUMO said during that run."""
    if dest:
        with open(dest, "wb") as out:
            out.write(read_from(folder / LOG_FILE, offset))


def drop_folder(folder: Path) -> None:
    shutil.rmtree(folder, ignore_errors=True)


atexit.register(forget)
