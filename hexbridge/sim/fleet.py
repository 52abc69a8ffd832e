"""The fleet: :func:`new_aircraft` adds the aircraft of a release (its class and speed
drawn), and :class:`RunResult` is what a run returns, its records as rows. The record
itself is :class:`hexbridge.sim.aircraft.Aircraft`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..model.geometry import MILE_M, HexGrid
from ..model.traffic import FleetSampler, Release
from .aircraft import Aircraft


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
