"""The fleet's state: one :class:`Aircraft` record per aircraft (its model state, its
binding to a SUMO vehicle, its schedule and its statistics), and :class:`RunResult`,
what a run returns. Plain data: the controller's parts change it, none decides here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

EPS_T = 1e-6  # seconds: times this close count as equal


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


@dataclass
class RunResult:
    status: str  # complete | gridlock | stalled | max_time | interrupted
    end_s: float
    aircraft: list[dict[str, Any]]
    traversals: list[dict[str, Any]]
    decisions: list[dict[str, Any]]
    timeseries: list[dict[str, Any]]
    kt_history: list[dict[str, Any]]
    wall_s: float
    timings: dict[str, float]
    holds: list[dict[str, Any]]
    message: str = ""
