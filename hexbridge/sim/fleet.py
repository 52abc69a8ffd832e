"""The fleet's state: one :class:`Aircraft` record per aircraft (its model state, its
binding to a SUMO vehicle, its schedule and its statistics), and :class:`RunResult`,
what a run returns. Plain data: the controller's parts change it, none decides here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvariantError
from ..model.geometry import MILE_M, HexGrid
from ..model.traffic import FleetSampler, Release

if TYPE_CHECKING:
    from .entry import EntryQueue
    from .occupancy import Occupancy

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
    # the holds still going on at the end (holds' schema, end_s NaN): not in holds.parquet,
    # but stops that never end in the replay file (routes.rou.xml)
    open_holds: list[dict[str, Any]] = field(default_factory=list)


def new_aircraft(aircraft: list[Aircraft], grid: HexGrid, rel: Release,
                 fleet: FleetSampler) -> Aircraft:
    """Append the aircraft of release ``rel`` to the fleet, its class and speed drawn
    from ``fleet``; returns it."""
    idx = len(aircraft)
    oc, oe = (int(x) for x in grid.boundary[rel.origin])
    dc, de = (int(x) for x in grid.boundary[rel.dest])
    k, mph = fleet.draw()
    c = fleet.classes[k]
    a = Aircraft(idx, f"a{idx:05d}", float(rel.release_s), int(rel.origin), int(rel.dest),
                 oc, oe, dc, de, k, c.name, mph, mph * MILE_M / 3600.0,
                 c.behaviour == "direct")
    aircraft.append(a)
    return a


def check_conservation(T: float, n_aircraft: int, entries: EntryQueue, airborne: set[int],
                       n_arrived: int, occ: Occupancy) -> None:
    """Every aircraft is exactly one of: not yet released, waiting, airborne, arrived;
    and the airborne ones occupy one cell each (with check_invariants, every step)."""
    unreleased = entries.unreleased()
    total = unreleased + entries.n_waiting + len(airborne) + n_arrived
    if total != n_aircraft:
        raise InvariantError(
            f"conservation: at t={T:.2f} {unreleased} unreleased + {entries.n_waiting} "
            f"waiting + {len(airborne)} airborne + {n_arrived} arrived != "
            f"{n_aircraft} aircraft")
    occupied = occ.n_occupied()
    if len(airborne) != occupied:
        raise InvariantError(f"capacity: at t={T:.2f} {len(airborne)} aircraft in the "
                             f"airspace but {occupied} cells occupied")
