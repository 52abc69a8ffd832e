"""The ``[grid]`` section: the hexagonal airspace, its closed cells, its cells' cost
scaling and its place on the Earth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ...errors import ConfigError
from ..geometry import HexGrid
from .values import cell_pair, integer, number, positive

MAX_RINGS = 50  # 7,651 cells; bigger grids exhaust memory in netconvert long before


@dataclass(frozen=True)
class GridConfig:
    rings: int = 5
    edge_miles: float = 2.5
    closed: tuple[tuple[int, int], ...] = ()  # cells (q, r) closed to traffic
    u_scale: tuple[tuple[int, int, float], ...] = ()  # (q, r, factor) scaling U of a cell
    # docs/model.md, Extensions: [lon, lat] of the centre of cell (0, 0); () = plain metres
    origin_lonlat: tuple[float, ...] = ()


def valid_grid(g: GridConfig) -> tuple[GridConfig, HexGrid]:
    rings = integer("grid.rings", g.rings)
    if not 1 <= rings <= MAX_RINGS:
        raise ConfigError(f"grid.rings: must be an integer in 1..{MAX_RINGS}, got {rings}")
    edge_miles = positive("grid.edge_miles", g.edge_miles)
    grid = HexGrid(rings, edge_miles)
    if not isinstance(g.closed, (list, tuple)):
        raise ConfigError(f"grid.closed: must be a list of [q, r], got {g.closed!r}")
    closed = tuple(cell_pair(f"grid.closed[{k}]", c) for k, c in enumerate(g.closed))
    for k, (q, r) in enumerate(closed):
        if (q, r) not in grid.index:
            raise ConfigError(f"grid.closed[{k}]: cell ({q}, {r}) is not in the grid")
    if not isinstance(g.u_scale, (list, tuple)):
        raise ConfigError(f"grid.u_scale: must be a list of [q, r, factor], got {g.u_scale!r}")
    u_scale = []
    for k, item in enumerate(g.u_scale):
        if not isinstance(item, (list, tuple)) or len(item) != 3:
            raise ConfigError(f"grid.u_scale[{k}]: must be [q, r, factor], got {item!r}")
        q, r = integer(f"grid.u_scale[{k}][0]", item[0]), integer(f"grid.u_scale[{k}][1]", item[1])
        if (q, r) not in grid.index:
            raise ConfigError(f"grid.u_scale[{k}]: cell ({q}, {r}) is not in the grid")
        u_scale.append((q, r, positive(f"grid.u_scale[{k}][2]", item[2])))
    return GridConfig(rings, edge_miles, closed, tuple(u_scale),
                      valid_origin(g.origin_lonlat)), grid


def valid_origin(v: Any) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) not in (0, 2):
        raise ConfigError(f"grid.origin_lonlat: must be [longitude, latitude] in degrees, "
                          f"got {v!r}")
    if not v:
        return ()
    lon, lat = number("grid.origin_lonlat[0]", v[0]), number("grid.origin_lonlat[1]", v[1])
    if not -180.0 <= lon <= 180.0:
        raise ConfigError(f"grid.origin_lonlat[0]: longitude must be in -180..180, got {lon:g}")
    # UTM covers 80 S to 84 N
    if not -80.0 <= lat <= 84.0:
        raise ConfigError(f"grid.origin_lonlat[1]: latitude must be in -80..84 (UTM), "
                          f"got {lat:g}")
    return (lon, lat)
