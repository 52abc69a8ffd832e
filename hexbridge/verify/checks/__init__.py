"""One function per invariant of :mod:`hexbridge.verify.invariants`, each reading a
:class:`~hexbridge.verify.index.RunIndex` only and raising the first
:class:`~hexbridge.errors.InvariantError` it finds."""

from .conservation import (
    COST_RTOL,
    LEN_TOL_M,
    STATUSES,
    check_capacity,
    check_conservation,
    check_continuity,
    check_decisions,
    check_entries,
    check_flight,
    check_holding,
    check_kt,
    check_optimal,
    check_pattern_map,
    check_timeseries,
)

__all__ = [
    "COST_RTOL",
    "LEN_TOL_M",
    "STATUSES",
    "check_capacity",
    "check_conservation",
    "check_continuity",
    "check_decisions",
    "check_entries",
    "check_flight",
    "check_holding",
    "check_kt",
    "check_optimal",
    "check_pattern_map",
    "check_timeseries",
]
