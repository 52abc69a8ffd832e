"""Study files: one base scenario, named configurations, many seeds.

A study file (TOML) names a base scenario, the seeds and the configurations::

    name = "discounting"              # optional, default: the file's stem
    base = "../paper.toml"            # relative to the study file, or an inline [base] table
    seeds = 15                        # seeds 1..15, or an explicit list [3, 7, 11]
    reference = "adaptive"            # optional: test each configuration against this one

    [base_overrides]                  # optional, applied to the base for every configuration
    "holding.max_in_airspace" = 40

    [configs.adaptive]                # dotted keys, or nested tables ([configs.x.kt])
    "routing.view" = "windowed"

    [configs.none]
    "routing.view" = "none"

``kind = "calibration"`` studies generate their configurations from a
``[calibration]`` table (``volumes``, ``kt_values``; see
:mod:`hexbridge.report.calibration.report`).
Audits, claims files, capacity studies and regime maps compile into a study of run
configurations (:mod:`.audit`, :mod:`.claims`, :mod:`.capacity`, :mod:`.regimes`).

Every (configuration, seed) is one task: it builds and validates its scenario and
calls :func:`hexbridge.sim.run.run_scenario` into ``STUDY_DIR/runs/<config>-s<seed>``
with the study's one shared network. Tasks run in Dask worker processes, one at a
time per process (libsumo allows one simulation per process). A run whose
``run.json`` says complete with a final status (complete, gridlock, stalled, max_time) and
whose resolved config matches is kept when the study is run again; all others are
(re)run. A failing run is recorded (its ``run.json`` and a row of
``STUDY_DIR/study.parquet``) and never stops the others.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from ..model.config import ConfigError
from ..results.spec import (  # noqa: F401 - the study's names, importable from here as before
    STUDY_KINDS,
    CalibrationSpec,
    ConfigSpec,
    Study,
    _check_header,
    _check_name,
    _load_base,
    _seeds,
    calibration_config_name,
    calibration_configs,
    dump_study,
    flatten_overrides,
    parse_study,
    policy_relative_to,
    read_study_dir,
    resolved_base,
)
from .kinds import study_kind

SCHEDULER_SCHEMES = ("tcp", "tls", "inproc", "ws", "wss")


def study_from_dict(data: Mapping[str, Any], folder: str | Path = ".",
                    default_name: str = "study", source: str | None = None) -> Study:
    """Build and validate a study from a parsed TOML mapping. Relative ``base`` paths are
    resolved against ``folder``. Every configuration's scenario is validated (seed 1)."""
    if not isinstance(data, Mapping):
        raise ConfigError("study: must be a table")
    kind = data.get("kind", "comparison")
    if kind not in STUDY_KINDS:
        raise ConfigError(f"kind: must be one of {', '.join(STUDY_KINDS)}; got {kind!r}")
    compiled = study_kind(kind)  # audit, claims, capacity, regimes: a compiler of their own
    if compiled is not None and compiled.compiles(data):
        return compiled.from_dict(data, folder=folder, default_name=default_name,
                                  source=source)
    return parse_study(data, folder=folder, default_name=default_name, source=source)


def load_study(path: str | Path) -> Study:
    """Read and validate a study file."""
    from .audit import load_audit_toml

    p = Path(path)
    data = load_audit_toml(p)
    return study_from_dict(data, folder=p.parent, default_name=p.stem, source=str(p.resolve()))


# -- scheduler addresses --------------------------------------------------------------

def check_scheduler_address(addr: str) -> str:
    """Validate ``scheme://host:port`` (scheme tcp, tls, inproc, ws or wss; port 1..65535)
    without connecting. Returns the address; ValueError says what is wrong."""
    if not isinstance(addr, str) or "://" not in addr:
        raise ValueError(f"--scheduler {addr!r}: must look like tcp://host:port")
    # urlsplit drops leading spaces, tabs and newlines and lower-cases the scheme, but Dask
    # gets the address as typed: check the text itself
    if any(c.isspace() or not c.isprintable() for c in addr):
        raise ValueError(f"--scheduler {addr!r}: must not contain spaces or control "
                         f"characters")
    scheme = addr.split("://", 1)[0]
    if scheme not in SCHEDULER_SCHEMES:
        raise ValueError(f"--scheduler {addr!r}: scheme must be one of "
                         f"{', '.join(SCHEDULER_SCHEMES)}, got {scheme!r}")
    try:
        parts = urlsplit(addr)
    except ValueError as exc:
        raise ValueError(f"--scheduler {addr!r}: {exc}") from None
    if parts.path or parts.query or parts.fragment or parts.username or "@" in addr:
        raise ValueError(f"--scheduler {addr!r}: must be scheme://host:port and nothing else")
    host = parts.hostname
    if not host or not re.fullmatch(r"[A-Za-z0-9._:-]+", host):
        raise ValueError(f"--scheduler {addr!r}: host is missing or invalid")
    try:
        port = parts.port
    except ValueError:
        raise ValueError(f"--scheduler {addr!r}: port must be an integer in 1..65535") from None
    if port is None or not 1 <= port <= 65535:
        raise ValueError(f"--scheduler {addr!r}: port must be an integer in 1..65535")
    return addr
