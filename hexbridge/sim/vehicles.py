"""The fleet's SUMO vehicles, through the vehicle kernel (:mod:`hexbridge.sumo.adapter`).

:class:`Vehicles` alone decides what SUMO's state says about an aircraft (its edge,
the distance left to the end of its segment, its position, whether it stands at
its stop) and how a segment is handed to SUMO (a stop at its end, so that a hold is
always possible; the hold vehicle class for a move to a new exit). SUMO's state is
read only when the controller acts on an aircraft; positions at most once per
aircraft and step (no subscriptions: SUMO would evaluate them at every step,
skipped ones included).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..errors import InvariantError, RunError
from ..model.config.fleet import FleetClass
from ..model.geometry import MILE_M
from ..sumo.edges import AIRCRAFT_VCLASS, HOLD_VCLASS, class_vtype
from ..sumo.effort import EffortRouter
from .aircraft import EPS_T, Aircraft


class Vehicles:
    """SUMO's view of the fleet (see the module docstring)."""

    def __init__(self, kernel: Any, aircraft: Sequence[Aircraft], airborne: set[int],
                 check: bool, step_s: float):
        self.kernel = kernel
        self.aircraft = aircraft
        self.airborne = airborne
        self.check = check
        self.dt = step_s
        self.step_T = 0.0  # the step whose SUMO state the controller is looking at
        self.entrants: dict[int, tuple[float, float]] = {}  # this step's, at their origins
        self._pos_cache: dict[int, tuple[float, float]] = {}

    def setup(self, classes: Sequence[FleetClass], fleet_on: bool,
              closed_edges: Sequence[str], effort: EffortRouter | None) -> None:
        """The aircraft vehicle types (one per fleet class; without ``[fleet]`` the one
        type of the publication's fleet), the global efforts (``sumo`` router) and the
        edges of closed cells closed to aircraft."""
        self.type_ids = [class_vtype(c.name if fleet_on else None) for c in classes]
        self.class_mph = [c.speed_mph for c in classes]
        for c, tid in zip(classes, self.type_ids, strict=True):
            self.kernel.define_vehicle_type(c.speed_mph * MILE_M / 3600.0, tid)
        if effort is not None:
            effort.set_global_efforts()
        for e in closed_edges:
            self.kernel.disallow(e, [AIRCRAFT_VCLASS, HOLD_VCLASS])

    def vtype(self, a: Aircraft) -> dict[str, Any]:
        """SUMO's type of ``a`` (its class's) and, when its speed is not the class's
        (a speed spread), its own speed (keyword arguments of ``add_vehicle``)."""
        out: dict[str, Any] = {"type_id": self.type_ids[a.cls]}
        if a.speed_mph != self.class_mph[a.cls]:
            out["speed_ms"] = a.v
        return out

    def new_step(self, T: float) -> None:
        """SUMO's state is now the one at ``T``."""
        self._pos_cache = {}
        self.step_T = T
        self.entrants = {}

    def road(self, a: Aircraft, T: float) -> str:
        """SUMO's edge of ``a``; RunError if SUMO does not know the vehicle."""
        try:
            return self.kernel.road(a.id)
        except self.kernel.exc:
            raise RunError(f"{a.id}: in the airspace for the controller but not in SUMO "
                           f"at t={T:g}") from None

    def holder_state(self, a: Aircraft, T: float) -> tuple[str, bool]:
        """SUMO's edge of holder ``a`` and whether it stands at its stop."""
        return self.road(a, T), self.kernel.is_stopped(a.id)

    def remaining(self, a: Aircraft, road: str) -> float:
        """Metres from ``a``'s position on ``road`` to the end of its segment."""
        pos = self.kernel.lane_position(a.id)
        try:
            k = a.seg.index(road)
        except ValueError:
            raise RunError(
                f"{a.id}: SUMO has it on {road!r}, the controller expected one of {a.seg}"
            ) from None
        length = self.kernel.lane_length
        rem = length(road) - pos
        for e in a.seg[k + 1:]:
            rem += length(e)
        return rem

    def length(self, seg: list[str]) -> float:
        return sum(self.kernel.lane_length(e) for e in seg)

    def start_segment(self, a: Aircraft, edges_after: list[str], n_seg: int) -> None:
        """``a``'s next segment is the first ``n_seg`` of ``edges_after``: a stop at its end."""
        a.seg = edges_after[:n_seg]
        a.route_after = edges_after[n_seg:]
        self.kernel.set_stop_at_end(a.id, a.seg[-1])

    def set_route(self, a: Aircraft, road: str, old_rest: list[str], edges: list[str]) -> bool:
        """Route ``a`` from ``road`` over the rest of its segment, then ``edges``. SUMO's
        route from there on is [road, *old_rest, *a.route_after]: only a changed one is
        set (setRoute re-validates the whole route, ~0.1 ms). Returns whether it was."""
        if edges == a.route_after:
            return False
        self.kernel.set_route(a.id, [road, *old_rest, *edges])
        return True

    def to_hold_class(self, a: Aircraft) -> None:
        """Switch ``a`` to the hold vehicle class (for good: SUMO re-checks the whole
        route, driven part included, against the class on every route change)."""
        if not a.hold_class:
            self.kernel.set_vclass(a.id, HOLD_VCLASS)
            a.hold_class = True

    def positions(self) -> dict[int, tuple[float, float]]:
        """Positions (miles) at the current step of the aircraft in the airspace now;
        this step's entrants stand at their origin midpoints. A holder stands still at
        its stop from one step after it reached it until released: its position is
        read once (with check_invariants it is read again every time and compared)."""
        cache = self._pos_cache
        position = self.kernel.position
        out = {}
        aircraft = self.aircraft
        T = self.step_T
        for idx in self.airborne:
            p = self.entrants.get(idx)
            if p is None:
                a = aircraft[idx]
                p = a.still_pos
                if p is None or self.check:
                    p = cache.get(idx)
                    if p is None:
                        x, y = position(a.id)
                        p = cache[idx] = (x / MILE_M, y / MILE_M)
                    if a.still_pos is not None and a.still_pos != p:
                        raise InvariantError(f"{a.id} holding since t={a.hold_start:.2f} moved "
                                             f"from {a.still_pos} to {p} by t={T:.2f}")
                    if a.phase == "hold" and T >= a.hold_start + self.dt - EPS_T:
                        a.still_pos = p
            out[idx] = p
        return out
