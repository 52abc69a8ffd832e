"""The aircraft record: one :class:`Aircraft` per aircraft (its model state, its
binding to a SUMO vehicle, its schedule and its statistics), and the time constants
the controller's parts share. Plain data: the controller's parts change it, none
decides here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

EPS_T = 1e-6  # seconds: times this close count as equal
# a holder's wake step that never comes: it waits for a neighbour to change (its hold
# timed out while every neighbour was occupied, or its replan found no plan)
NEVER = 2**62


@dataclass
class Aircraft:
    idx: int
    id: str
    release_s: float
    origin: int  # boundary index
    dest: int  # boundary index
    origin_cell: int
    origin_edge: int
    dest_cell: int
    dest_edge: int
    cls: int = 0  # index of its fleet class (Scenario.fleet_classes())
    cls_name: str = ""
    speed_mph: float = 0.0
    v: float = 0.0  # speed in m/s
    direct: bool = False  # a non-equipped aircraft (docs/model.md, Extensions): plans once at entry
    plan_rest: list[tuple[int, int, int]] = field(default_factory=list)  # direct: ahead
    status: str = "pending"  # pending | waiting | airborne | arrived
    entry_s: float = math.nan
    exit_s: float = math.nan
    cell: int = -1
    entry: int = -1
    exit: int = -1  # the exit edge it is flying to
    cell_enter_s: float = math.nan
    phase: str = ""  # fly | hold | holdmove
    seg: list[str] = field(default_factory=list)  # SUMO edges of the current segment
    due_step: int = 0
    hold_start: float = math.nan
    held_edge: int = -1
    holds: int = 0
    hold_s: float = 0.0
    kt: float = 0.0
    next_kt_s: float = math.inf
    path_m: float = 0.0
    cells: int = 0
    wake_step: int = -1
    failed_exclusion: tuple[int, ...] | None = None
    route_after: list[str] = field(default_factory=list)  # SUMO route after the segment
    still_pos: tuple[float, float] | None = None  # position (miles) while stopped holding
    hold_class: bool = False  # switched to the hold vehicle class (for good)
    efforts: np.ndarray | None = None  # per-vehicle SUMO efforts currently set (sumo router)

    def enter(self, t: float) -> None:
        """In the airspace from ``t``: in its origin cell, through its origin edge."""
        self.status = "airborne"
        self.entry_s = t
        self.cell, self.entry, self.cell_enter_s = self.origin_cell, self.origin_edge, t
        self.cells = 1

    def cross_into(self, cell: int, entry: int, t: float) -> None:
        """In ``cell`` from ``t``, entered through edge ``entry``."""
        self.cell, self.entry, self.cell_enter_s = cell, entry, t
        self.cells += 1

    def arrive(self, t: float) -> None:
        """Out of the airspace at its destination at ``t``."""
        self.status, self.exit_s, self.phase = "arrived", t, ""
