"""A whole scenario: its name, seed and sections, and its validation (every section
checked in file order by its own module, then what spans sections)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ...errors import ConfigError
from ..geometry import MILE_M, HexGrid
from .end import EndConfig, valid_end
from .fleet import DEFAULT_CLASS, FleetClass, FleetConfig, valid_fleet
from .flight import FlightConfig, valid_flight
from .grid import GridConfig, valid_grid
from .holding import HoldingConfig, valid_holding
from .kt import KtConfig, valid_kt
from .output import OutputConfig, valid_output
from .routing import RoutingConfig, valid_routing
from .traffic import PairConfig, TrafficConfig, valid_traffic
from .values import integer


@dataclass(frozen=True)
class Scenario:
    name: str = "scenario"
    seed: int = 1
    grid: GridConfig = field(default_factory=GridConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    holding: HoldingConfig = field(default_factory=HoldingConfig)
    kt: KtConfig = field(default_factory=KtConfig)
    routing: RoutingConfig = field(default_factory=RoutingConfig)
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    fleet: FleetConfig = field(default_factory=FleetConfig)
    end: EndConfig = field(default_factory=EndConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    @property
    def speed_ms(self) -> float:
        """Aircraft speed in metres per second."""
        return self.flight.speed_mph * MILE_M / 3600.0

    @property
    def fleet_on(self) -> bool:
        """A ``[fleet]`` with classes is given (docs/model.md, Extensions)."""
        return bool(self.fleet.classes)

    def fleet_classes(self) -> tuple[FleetClass, ...]:
        """The fleet's classes; without ``[fleet]`` the one class of the publication:
        ownships at ``flight.speed_mph``."""
        if self.fleet.classes:
            return self.fleet.classes
        return (FleetClass(DEFAULT_CLASS, 1.0, self.flight.speed_mph, 0.0, "ownship"),)

    def make_grid(self) -> HexGrid:
        return HexGrid(self.grid.rings, self.grid.edge_miles)

    def to_dict(self) -> dict[str, Any]:
        return _to_plain(dataclasses.asdict(self))


SECTIONS: dict[str, type] = {
    "grid": GridConfig,
    "flight": FlightConfig,
    "holding": HoldingConfig,
    "kt": KtConfig,
    "routing": RoutingConfig,
    "traffic": TrafficConfig,
    "fleet": FleetConfig,
    "end": EndConfig,
    "output": OutputConfig,
}


def _to_plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_plain(v) for v in obj]
    return obj


def validate(sc: Scenario) -> Scenario:
    """The scenario with every value checked and normalised; ConfigError names the key.
    Sections are checked in file order, each by its own function."""
    _check_scenario_name(sc.name)
    seed = integer("seed", sc.seed)
    if seed < 0:
        raise ConfigError(f"seed: must be an integer >= 0, got {seed}")
    grid_cfg, grid = valid_grid(sc.grid)
    flight = valid_flight(sc.flight, grid_cfg.edge_miles)
    holding = valid_holding(sc.holding)
    kt = valid_kt(sc.kt, flight.step_s)
    routing = valid_routing(sc.routing)
    traffic = valid_traffic(sc.traffic, grid)
    fleet = valid_fleet(sc.fleet, flight, grid_cfg.edge_miles)
    end = valid_end(sc.end, flight.step_s)
    output = valid_output(sc.output)
    closed_set = set(grid_cfg.closed)
    for k, pc in enumerate(traffic.pairs):
        for nm, (q, r, _e) in (("origin", pc.origin), ("dest", pc.dest)):
            if (q, r) in closed_set:
                raise ConfigError(f"traffic.pairs[{k}].{nm}: cell ({q}, {r}) is closed")
    if grid_cfg.closed:
        _check_connected(grid, closed_set, list(traffic.pairs))
    return Scenario(name=sc.name, seed=seed, grid=grid_cfg, flight=flight, holding=holding,
                    kt=kt, routing=routing, traffic=traffic, fleet=fleet, end=end,
                    output=output)


def _check_scenario_name(name: Any) -> None:
    # the name makes run folder names (runs/<name>-s<seed>): no path separators, no '..',
    # no control characters (NUL, newlines), so it can never point outside --out
    if not isinstance(name, str) or not name or ".." in name or any(
            c in "/\\" or ord(c) < 32 or c == "\x7f" for c in name):
        raise ConfigError(f"name: must be a non-empty string without path separators, '..' "
                          f"or control characters, got {name!r}")


def _check_connected(grid: HexGrid, closed: set[tuple[int, int]],
                     pairs: list[PairConfig]) -> None:
    """Closed cells must leave every origin connected to every destination it may get.

    In an open cell every entry may be followed by every exit, so a destination is
    reachable exactly when its cell is open and joined to the origin's open cell by
    open neighbours: one breadth-first search labels the open cells' components."""
    closed_idx = {grid.index[c] for c in closed}
    open_b = [b for b in range(grid.n_boundary) if int(grid.boundary[b, 0]) not in closed_idx]
    if not open_b:
        raise ConfigError("grid.closed: every boundary cell is closed; no origin is left")
    component = _open_components(grid, closed_idx)
    if pairs:
        wanted = [(grid.boundary_index(grid.index[p.origin[:2]], p.origin[2]),
                   grid.boundary_index(grid.index[p.dest[:2]], p.dest[2])) for p in pairs]
    else:
        allowed = ~grid.boundary_adjacency
        wanted = [(o, d) for o in open_b for d in open_b if allowed[o, d]]
    for o, d in wanted:
        oc, oe = (int(x) for x in grid.boundary[o])
        dc, de = (int(x) for x in grid.boundary[d])
        if component[oc] < 0 or component[oc] != component[dc]:
            raise ConfigError(
                f"grid.closed: the closed cells disconnect origin {grid.coord(oc) + (oe,)} "
                f"from destination {grid.coord(dc) + (de,)}"
            )


def _open_components(grid: HexGrid, closed_idx: set[int]) -> list[int]:
    """The component number of every open cell (neighbours joined), -1 for closed ones."""
    component = [-1] * grid.n_cells
    nb = grid.neighbours.tolist()
    n = 0
    for start in range(grid.n_cells):
        if start in closed_idx or component[start] >= 0:
            continue
        component[start] = n
        todo = [start]
        while todo:
            c = todo.pop()
            for x in nb[c]:
                if x >= 0 and x not in closed_idx and component[x] < 0:
                    component[x] = n
                    todo.append(x)
        n += 1
    return component
