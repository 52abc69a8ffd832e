"""The invariants of a run, checked on its tables alone (no SUMO, no controller):
:func:`check_tables` raises :class:`hexbridge.errors.InvariantError`."""

from ..outputs import load_tables
from .invariants import check_tables

__all__ = ["check_tables", "load_tables"]
