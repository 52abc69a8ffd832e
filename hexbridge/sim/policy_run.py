"""A run's policy (docs/policies.md): loaded once before SUMO starts, recorded in the run
folder, and a policy's failure written to the run's error log with its traceback."""

from __future__ import annotations

import traceback
from pathlib import Path
from typing import Any

from ..errors import PolicyError
from ..model.config import Scenario
from ..model.policies import LoadedPolicy, load_policy
from ..outputs import atomic_write_text, write_marker

ERROR_LOG = "errors.log"  # the run's own error log (SUMO's is sumo-errors.log)


def write_error_log(out: Path, exc: BaseException) -> None:
    """The one-line error and the traceback (the policy's own exception included) in
    ``out/errors.log``; a folder that cannot be written keeps the run.json record."""
    text = f"{exc}\n\n" + "".join(traceback.format_exception(exc))
    try:
        atomic_write_text(out / ERROR_LOG, text)
    except OSError:
        pass


def run_policy(sc: Scenario, out: Path, info: dict[str, Any]) -> LoadedPolicy:
    """The run's policy, constructed; ``info`` (run.json) gets its record. A policy that
    cannot be loaded marks the run failed (run.json, errors.log) and raises PolicyError."""
    try:
        policy = load_policy(sc.kt)
    except PolicyError as exc:
        info.update({"status": "error", "error": str(exc)})
        write_error_log(out, exc)
        try:
            write_marker(out, info)
        except OSError:
            pass
        raise
    info["policy"] = policy.record()
    return policy


def failed(out: Path, exc: BaseException) -> None:
    """A run stopped by ``exc``: a policy's failure goes to the error log."""
    if isinstance(exc, PolicyError):
        write_error_log(out, exc)
