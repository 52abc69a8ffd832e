"""A test double of the vehicle kernel (:class:`hexbridge.sumo.adapter.SumoAdapter`):
the controller's rules can be driven without SUMO. It records every command, keeps
each vehicle's route, and answers the controller's reads from what a test sets."""

from __future__ import annotations

from collections.abc import Sequence


class KernelError(Exception):
    """What the double raises for a vehicle it does not know (SUMO's TraCIException)."""


class KernelDouble:
    exc = KernelError

    def __init__(self, lane_m: float = 4000.0):
        self.lane_m = lane_m
        self.now = 0.0
        self.calls: list[tuple] = []
        self.routes: dict[str, list[str]] = {}
        self.roads: dict[str, str] = {}
        self.lane_pos: dict[str, float] = {}
        self.positions: dict[str, tuple[float, float]] = {}
        self.stopped: set[str] = set()
        self.vclass: dict[str, str] = {}

    # -- set-up
    def define_vehicle_type(self, speed_ms: float, type_id: str = "") -> None:
        self.calls.append(("define_vehicle_type", speed_ms))

    def set_global_effort(self, edge: str, effort: float) -> None:
        self.calls.append(("set_global_effort", edge, effort))

    def disallow(self, edge: str, classes: Sequence[str]) -> None:
        self.calls.append(("disallow", edge, tuple(classes)))

    def lane_length(self, edge: str) -> float:
        return self.lane_m

    # -- time
    def time(self) -> float:
        return self.now

    def step_to(self, t: float) -> None:
        self.now = t

    # -- vehicles
    def add_vehicle(self, veh: str, edges: Sequence[str], depart_pos: float,
                    type_id: str = "", speed_ms: float | None = None) -> None:
        self.calls.append(("add_vehicle", veh, list(edges)))
        self.routes[veh] = list(edges)
        self.roads[veh] = edges[0]
        self.lane_pos[veh] = depart_pos

    def set_route(self, veh: str, edges: Sequence[str]) -> None:
        self.calls.append(("set_route", veh, list(edges)))
        self.routes[veh] = list(edges)

    def set_stop_at_end(self, veh: str, edge: str) -> None:
        self.calls.append(("set_stop_at_end", veh, edge))

    def release_stop(self, veh: str, edge: str, stopped: bool) -> None:
        self.calls.append(("release_stop", veh, edge, stopped))
        self.stopped.discard(veh)

    def set_vclass(self, veh: str, vclass: str) -> None:
        self.calls.append(("set_vclass", veh, vclass))
        self.vclass[veh] = vclass

    def road(self, veh: str) -> str:
        try:
            return self.roads[veh]
        except KeyError:
            raise KernelError(veh) from None

    def lane_position(self, veh: str) -> float:
        return self.lane_pos[veh]

    def position(self, veh: str) -> tuple[float, float]:
        return self.positions.get(veh, (0.0, 0.0))

    def is_stopped(self, veh: str) -> bool:
        return veh in self.stopped

    def expected_vehicles(self) -> int:
        return 0

    def commands(self, name: str) -> list[tuple]:
        return [c for c in self.calls if c[0] == name]
