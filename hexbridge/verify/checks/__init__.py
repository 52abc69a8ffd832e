"""One function per invariant of :mod:`hexbridge.verify.invariants`, each reading a
:class:`~hexbridge.verify.index.RunIndex` only and raising the first
:class:`~hexbridge.errors.InvariantError` it finds. Each first raises the
structural error found building the parts of the index it reads
(:meth:`RunIndex.require`), so any one can run alone.

One module per family of checks: :mod:`.conservation`, :mod:`.continuity` (and
capacity), :mod:`.decisions` (decisions acted on), :mod:`.holding`, :mod:`.entries`,
:mod:`.flight`, :mod:`.timeseries`, :mod:`.pattern_map`, :mod:`.kt` and
:mod:`.optimal` (decisions optimal)."""

from .conservation import STATUSES, check_conservation
from .continuity import check_capacity, check_continuity
from .decisions import check_decisions
from .entries import check_entries
from .flight import LEN_TOL_M, check_flight
from .holding import check_holding
from .kt import check_kt
from .optimal import COST_RTOL, check_optimal
from .pattern_map import check_pattern_map
from .timeseries import check_timeseries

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
