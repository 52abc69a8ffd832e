"""Scenario files: TOML loaded into frozen, validated dataclasses.

Every key is checked: an unknown key, a wrong type or a value out of range is a
:class:`ConfigError` whose message names the key (``kt.range_miles``) and what
is allowed. ``--set key=value`` overrides use the same dotted names.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .geometry import MILE_M, N_EDGES, SQRT3, HexGrid

PAPER_BATCH_SIZES = (4, 5, 4, 5, 40, 20, 10, 4, 5, 6, 4, 3, 10, 40, 20, 10, 5, 10, 30, 20, 10, 6,
                     5, 3)
PAPER_BATCH_INTERVAL_S = 500.0


MAX_RINGS = 50  # 7,651 cells; bigger grids exhaust memory in netconvert long before
MAX_STEPS = 10**8  # end.max_time_s / flight.step_s



@dataclass(frozen=True)
class GridConfig:
    rings: int = 5
    edge_miles: float = 2.5
    closed: tuple[tuple[int, int], ...] = ()  # cells (q, r) closed to traffic
    u_scale: tuple[tuple[int, int, float], ...] = ()  # (q, r, factor) scaling U of a cell
    # docs/model.md, Extensions: [lon, lat] of the centre of cell (0, 0); () = plain metres
    origin_lonlat: tuple[float, ...] = ()


@dataclass(frozen=True)
class FlightConfig:
    speed_mph: float = 250.0
    step_s: float = 1.0


@dataclass(frozen=True)
class HoldingConfig:
    t_hold_s: float = 150.0
    policy: str = "exclude-occupied"  # exclude-occupied | exclude-waited
    max_in_airspace: int = 0  # self-limitation entry rule; 0 = off
    # docs/model.md section 5: at a hold timeout the excluded cells are excluded as the next cell
    # only ("next-cell"), or removed from the whole planning graph ("whole-plan")
    exclude_scope: str = "next-cell"
    # docs/model.md, Extensions: an entrant waits while the density (aircraft per sq mi) within
    # kt.range_miles of its origin midpoint is at or above this; 0 = off
    max_density_at_origin: float = 0.0


BEHAVIOURS = ("ownship", "direct")
DEFAULT_CLASS = "ownship"  # the class of every aircraft of a scenario without [fleet]


@dataclass(frozen=True)
class FleetClass:
    """One class of aircraft (docs/model.md, Extensions): its share of the fleet, its speed (a
    uniform draw in speed_mph +- speed_spread_mph) and how it routes."""

    name: str
    share: float
    speed_mph: float
    speed_spread_mph: float = 0.0
    behaviour: str = "ownship"  # ownship | direct

    @property
    def fastest_mph(self) -> float:
        return self.speed_mph + self.speed_spread_mph


@dataclass(frozen=True)
class FleetConfig:
    # () = off: every aircraft an ownship at flight.speed_mph (the publication's fleet)
    classes: tuple[FleetClass, ...] = ()


@dataclass(frozen=True)
class KtConfig:
    mode: str = "adaptive"  # adaptive | fixed
    value: float = 0.0  # k_t in fixed mode
    k_max: float = 6.024
    slope: float = 0.0005
    intercept: float = 15.193
    update_s: float = 100.0
    range_miles: float = 50.0


@dataclass(frozen=True)
class RoutingConfig:
    view: str = "windowed"  # windowed | decayed | none
    window_s: float = 500.0
    tau_s: float = 500.0
    min_arc_cost: float = 0.01
    router: str = "hexbridge"  # hexbridge | sumo
    # docs/model.md section 4: equal-cost first exits, a seeded uniform draw or the lowest edge
    tie_break: str = "random"  # random | lowest-edge


@dataclass(frozen=True)
class PairConfig:
    release_s: float
    origin: tuple[int, int, int]  # (q, r, edge) of a boundary edge
    dest: tuple[int, int, int]


@dataclass(frozen=True)
class TrafficConfig:
    kind: str = "batches"  # batches | releases | pairs | constant | sweep
    batch_sizes: tuple[int, ...] = PAPER_BATCH_SIZES
    batch_times_s: tuple[float, ...] = tuple(PAPER_BATCH_INTERVAL_S * k for k in range(24))
    releases_s: tuple[float, ...] = ()
    pairs: tuple[PairConfig, ...] = ()
    volume: int = 10  # constant: aircraft kept in the airspace
    duration_s: float = 7200.0  # constant: releases stop after this
    warmup_s: float = 1800.0  # constant: excluded from calibration statistics


@dataclass(frozen=True)
class EndConfig:
    max_time_s: float = 40000.0
    # docs/model.md section 6: gridlock = no aircraft changed cell for gridlock_s
    gridlock_s: float = 3600.0
    # docs/model.md section 6: stalled = no aircraft entered or left the airspace for stall_s
    # (a livelock: aircraft change cells but never get out); 0 = off
    stall_s: float = 3600.0


@dataclass(frozen=True)
class OutputConfig:
    sample_s: float = 10.0
    fcd: bool = False
    # SUMO's per-step summary: about a third of SUMO's own stepping time on the
    # paper run, so off unless asked for (statistics.xml is always written)
    summary: bool = False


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


# keys that existed once: what to use instead
REMOVED_KEYS: dict[str, dict[str, str]] = {
    "end": {"gridlock_rule": "removed; the stall rule replaces it: end.stall_s (seconds "
                             "without an aircraft entering or leaving the airspace; status "
                             "'stalled'; 0 = off) ends livelocks, end.gridlock_s gridlocks"},
}


def _to_plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_plain(v) for v in obj]
    return obj


# -- value checkers ----------------------------------------------------------------

def _num(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{key}: must be a number, got {v!r}")
    v = float(v)
    if math.isnan(v):
        raise ConfigError(f"{key}: must be a number, got nan")
    return v


def _int(key: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{key}: must be an integer, got {v!r}")
    return v


def _positive(key: str, v: Any, finite: bool = True) -> float:
    x = _num(key, v)
    if not x > 0 or (finite and math.isinf(x)):
        raise ConfigError(f"{key}: must be a {'finite ' if finite else ''}number > 0, got {v!r}")
    return x


def _nonneg(key: str, v: Any, finite: bool = True) -> float:
    x = _num(key, v)
    if x < 0 or (finite and math.isinf(x)):
        raise ConfigError(f"{key}: must be a {'finite ' if finite else ''}number >= 0, got {v!r}")
    return x


def _choice(key: str, v: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in allowed:
        raise ConfigError(f"{key}: must be one of {', '.join(allowed)}; got {v!r}")
    return v


def _edge_triplet(key: str, v: Any) -> tuple[int, int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(f"{key}: must be [q, r, edge], got {v!r}")
    q, r, e = (_int(f"{key}[{k}]", x) for k, x in enumerate(v))
    if not 0 <= e < N_EDGES:
        raise ConfigError(f"{key}: edge must be in 0..5, got {e}")
    return q, r, e


def _cell_pair(key: str, v: Any) -> tuple[int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ConfigError(f"{key}: must be [q, r], got {v!r}")
    return _int(f"{key}[0]", v[0]), _int(f"{key}[1]", v[1])


def _table_keys(key: str, table: Mapping[str, Any], allowed: set[str],
                required: Sequence[str]) -> None:
    """ConfigError for the first unknown key of ``table`` (at ``key``), naming the
    allowed ones, or for the first ``required`` key it lacks."""
    extra = sorted(set(table) - allowed)
    if extra:
        raise ConfigError(f"{key}.{extra[0]}: unknown key; allowed keys are "
                          f"{', '.join(sorted(allowed))}")
    for req in required:
        if req not in table:
            raise ConfigError(f"{key}.{req}: missing")


def _section(cls: type, data: Any, prefix: str) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix}: must be a table, got {type(data).__name__}")
    names = {f.name for f in fields(cls)}
    for key in sorted(set(data) & set(REMOVED_KEYS.get(prefix, {}))):
        raise ConfigError(f"{prefix}.{key}: {REMOVED_KEYS[prefix][key]}")
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"{prefix}.{unknown[0]}: unknown key; allowed keys are {', '.join(sorted(names))}"
        )
    return cls(**dict(data))


def _validate(sc: Scenario) -> Scenario:
    """The scenario with every value checked and normalised; ConfigError names the key.
    Sections are checked in file order, each by its own function."""
    _check_scenario_name(sc.name)
    seed = _int("seed", sc.seed)
    if seed < 0:
        raise ConfigError(f"seed: must be an integer >= 0, got {seed}")
    grid_cfg, grid = _valid_grid(sc.grid)
    flight = _valid_flight(sc.flight, grid_cfg.edge_miles)
    holding = _valid_holding(sc.holding)
    kt = _valid_kt(sc.kt, flight.step_s)
    routing = _valid_routing(sc.routing)
    traffic = _valid_traffic(sc.traffic, grid)
    fleet = _valid_fleet(sc.fleet, flight, grid_cfg.edge_miles)
    end = _valid_end(sc.end, flight.step_s)
    output = _valid_output(sc.output)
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


def _valid_grid(g: GridConfig) -> tuple[GridConfig, HexGrid]:
    rings = _int("grid.rings", g.rings)
    if not 1 <= rings <= MAX_RINGS:
        raise ConfigError(f"grid.rings: must be an integer in 1..{MAX_RINGS}, got {rings}")
    edge_miles = _positive("grid.edge_miles", g.edge_miles)
    grid = HexGrid(rings, edge_miles)
    if not isinstance(g.closed, (list, tuple)):
        raise ConfigError(f"grid.closed: must be a list of [q, r], got {g.closed!r}")
    closed = tuple(_cell_pair(f"grid.closed[{k}]", c) for k, c in enumerate(g.closed))
    for k, (q, r) in enumerate(closed):
        if (q, r) not in grid.index:
            raise ConfigError(f"grid.closed[{k}]: cell ({q}, {r}) is not in the grid")
    if not isinstance(g.u_scale, (list, tuple)):
        raise ConfigError(f"grid.u_scale: must be a list of [q, r, factor], got {g.u_scale!r}")
    u_scale = []
    for k, item in enumerate(g.u_scale):
        if not isinstance(item, (list, tuple)) or len(item) != 3:
            raise ConfigError(f"grid.u_scale[{k}]: must be [q, r, factor], got {item!r}")
        q, r = _int(f"grid.u_scale[{k}][0]", item[0]), _int(f"grid.u_scale[{k}][1]", item[1])
        if (q, r) not in grid.index:
            raise ConfigError(f"grid.u_scale[{k}]: cell ({q}, {r}) is not in the grid")
        u_scale.append((q, r, _positive(f"grid.u_scale[{k}][2]", item[2])))
    return GridConfig(rings, edge_miles, closed, tuple(u_scale),
                      _valid_origin(g.origin_lonlat)), grid


def _valid_origin(v: Any) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) not in (0, 2):
        raise ConfigError(f"grid.origin_lonlat: must be [longitude, latitude] in degrees, "
                          f"got {v!r}")
    if not v:
        return ()
    lon, lat = _num("grid.origin_lonlat[0]", v[0]), _num("grid.origin_lonlat[1]", v[1])
    if not -180.0 <= lon <= 180.0:
        raise ConfigError(f"grid.origin_lonlat[0]: longitude must be in -180..180, got {lon:g}")
    # UTM covers 80 S to 84 N
    if not -80.0 <= lat <= 84.0:
        raise ConfigError(f"grid.origin_lonlat[1]: latitude must be in -80..84 (UTM), "
                          f"got {lat:g}")
    return (lon, lat)


def _check_step(step: float, speed: float, edge_miles: float, key: str) -> None:
    """The step must not exceed the shortest cell crossing at ``speed`` (mph)."""
    shortest_crossing_s = SQRT3 / 2.0 * edge_miles / speed * 3600.0
    if step > shortest_crossing_s:
        raise ConfigError(
            f"{key}: must not exceed the shortest cell crossing "
            f"({shortest_crossing_s:.2f} s at {speed:g} mph), got {step:g}"
        )


def _check_speed_limit(key: str, speed: float) -> None:
    if speed * MILE_M / 3600.0 > 1000.0:
        raise ConfigError(f"{key}: must be <= {1000.0 * 3600 / MILE_M:.0f} "
                          f"(the network's edge speed), got {speed:g}")


def _valid_flight(fl: FlightConfig, edge_miles: float) -> FlightConfig:
    speed = _positive("flight.speed_mph", fl.speed_mph)
    step = _positive("flight.step_s", fl.step_s)
    _check_step(step, speed, edge_miles, "flight.step_s")
    _check_speed_limit("flight.speed_mph", speed)
    return FlightConfig(speed, step)


def _valid_fleet(fc: FleetConfig, flight: FlightConfig, edge_miles: float) -> FleetConfig:
    """docs/model.md, Extensions: the classes' shares sum to 1, speeds > 0 with a spread below the
    speed, a known behaviour, and a step no longer than the shortest crossing at the
    fastest speed of any class."""
    raw = _seq("fleet.classes", fc.classes)
    classes: list[FleetClass] = []
    names: set[str] = set()
    for k, c in enumerate(raw):
        key = f"fleet.classes[{k}]"
        if isinstance(c, FleetClass):
            c = dataclasses.asdict(c)
        if not isinstance(c, Mapping):
            raise ConfigError(f"{key}: must be a table with name, share, speed_mph "
                              f"(and speed_spread_mph, behaviour)")
        _table_keys(key, c, {f.name for f in fields(FleetClass)}, ("name", "share", "speed_mph"))
        name = c["name"]
        if not isinstance(name, str) or not name or not all(
                x.isascii() and (x.isalnum() or x in "_-") for x in name):
            raise ConfigError(f"{key}.name: must be a non-empty name of letters, digits, "
                              f"'_' and '-' (it names a SUMO vehicle type), got {name!r}")
        if name in names:
            raise ConfigError(f"{key}.name: {name!r} names two classes")
        names.add(name)
        share = _num(f"{key}.share", c["share"])
        if not 0.0 <= share <= 1.0:
            raise ConfigError(f"{key}.share: must be in 0..1, got {share:g}")
        speed = _positive(f"{key}.speed_mph", c["speed_mph"])
        spread = _nonneg(f"{key}.speed_spread_mph", c.get("speed_spread_mph", 0.0))
        if spread >= speed:
            raise ConfigError(f"{key}.speed_spread_mph: must be smaller than speed_mph "
                              f"({speed:g}), got {spread:g}")
        behaviour = _choice(f"{key}.behaviour", c.get("behaviour", "ownship"), BEHAVIOURS)
        _check_speed_limit(f"{key}.speed_mph + speed_spread_mph", speed + spread)
        classes.append(FleetClass(name, share, speed, spread, behaviour))
    if classes:
        total = math.fsum(c.share for c in classes)
        if abs(total - 1.0) > 1e-9:
            raise ConfigError(f"fleet.classes: the shares must sum to 1, got {total:.12g}")
        fastest = max(classes, key=lambda c: c.fastest_mph)
        _check_step(flight.step_s, fastest.fastest_mph, edge_miles,
                    f"flight.step_s (fleet class {fastest.name!r})")
    return FleetConfig(tuple(classes))


def _valid_holding(h: HoldingConfig) -> HoldingConfig:
    t_hold = _nonneg("holding.t_hold_s", h.t_hold_s)
    policy = _choice("holding.policy", h.policy, ("exclude-occupied", "exclude-waited"))
    mia = _int("holding.max_in_airspace", h.max_in_airspace)
    if mia < 0:
        raise ConfigError(f"holding.max_in_airspace: must be >= 0 (0 = off), got {mia}")
    scope = _choice("holding.exclude_scope", h.exclude_scope, ("next-cell", "whole-plan"))
    mdo = _nonneg("holding.max_density_at_origin", h.max_density_at_origin)
    return HoldingConfig(t_hold, policy, mia, scope, mdo)


def _valid_kt(kt: KtConfig, step: float) -> KtConfig:
    mode = _choice("kt.mode", kt.mode, ("adaptive", "fixed"))
    value = _nonneg("kt.value", kt.value)
    k_max = _nonneg("kt.k_max", kt.k_max)
    slope = _positive("kt.slope", kt.slope)
    intercept = _num("kt.intercept", kt.intercept)
    if math.isinf(intercept):
        raise ConfigError(f"kt.intercept: must be finite, got {kt.intercept!r}")
    kt_update = _positive("kt.update_s", kt.update_s)
    if kt_update < step:
        raise ConfigError(f"kt.update_s: must be >= flight.step_s ({step:g}), got {kt_update:g}")
    kt_range = _positive("kt.range_miles", kt.range_miles)
    return KtConfig(mode, value, k_max, slope, intercept, kt_update, kt_range)


def _valid_routing(ro: RoutingConfig) -> RoutingConfig:
    view = _choice("routing.view", ro.view, ("windowed", "decayed", "none"))
    window = _nonneg("routing.window_s", ro.window_s, finite=False)
    tau = _positive("routing.tau_s", ro.tau_s)
    mac = _positive("routing.min_arc_cost", ro.min_arc_cost)
    router = _choice("routing.router", ro.router, ("hexbridge", "sumo"))
    tie_break = _choice("routing.tie_break", ro.tie_break, ("random", "lowest-edge"))
    return RoutingConfig(view, window, tau, mac, router, tie_break)


def _valid_traffic(tr: TrafficConfig, grid: HexGrid) -> TrafficConfig:
    kind = _choice("traffic.kind", tr.kind,
                   ("batches", "releases", "pairs", "constant", "sweep"))
    sizes = tuple(_int(f"traffic.batch_sizes[{k}]", x) for k, x in enumerate(_seq(
        "traffic.batch_sizes", tr.batch_sizes)))
    times = tuple(_nonneg(f"traffic.batch_times_s[{k}]", x) for k, x in enumerate(_seq(
        "traffic.batch_times_s", tr.batch_times_s)))
    releases = tuple(_nonneg(f"traffic.releases_s[{k}]", x) for k, x in enumerate(_seq(
        "traffic.releases_s", tr.releases_s)))
    pairs = _valid_pairs(tr.pairs, grid)
    volume = _int("traffic.volume", tr.volume)
    duration = _positive("traffic.duration_s", tr.duration_s)
    warmup = _nonneg("traffic.warmup_s", tr.warmup_s)
    if kind == "batches":
        if len(sizes) != len(times):
            raise ConfigError(
                f"traffic.batch_times_s: must have one time per batch size "
                f"({len(sizes)} sizes, {len(times)} times)"
            )
        if not sizes or any(s < 0 for s in sizes) or sum(sizes) < 1:
            raise ConfigError("traffic.batch_sizes: must be integers >= 0 with at least one "
                              "aircraft in all")
    elif kind in ("releases", "sweep") and not releases:
        raise ConfigError("traffic.releases_s: must list at least one release time")
    elif kind == "pairs" and not pairs:
        raise ConfigError("traffic.pairs: must list at least one origin/destination pair")
    elif kind == "constant":
        if volume < 1 or volume > grid.n_cells:
            raise ConfigError(f"traffic.volume: must be in 1..{grid.n_cells} (one aircraft per "
                              f"cell), got {volume}")
        if warmup >= duration:
            raise ConfigError(f"traffic.warmup_s: must be < traffic.duration_s ({duration:g}), "
                              f"got {warmup:g}")
    return TrafficConfig(kind, sizes, times, releases, tuple(pairs), volume, duration, warmup)


def _valid_pairs(raw: Any, grid: HexGrid) -> list[PairConfig]:
    pairs_raw = _seq("traffic.pairs", raw)
    pairs = []
    for k, p in enumerate(pairs_raw):
        key = f"traffic.pairs[{k}]"
        if isinstance(p, PairConfig):
            p = dataclasses.asdict(p)
        if not isinstance(p, Mapping):
            raise ConfigError(f"{key}: must be a table with release_s, origin, dest")
        _table_keys(key, p, {"release_s", "origin", "dest"}, ("release_s", "origin", "dest"))
        o = _edge_triplet(f"{key}.origin", p["origin"])
        d = _edge_triplet(f"{key}.dest", p["dest"])
        for nm, (q, r, e) in (("origin", o), ("dest", d)):
            if (q, r) not in grid.index:
                raise ConfigError(f"{key}.{nm}: cell ({q}, {r}) is not in the grid")
            if grid.neighbours[grid.index[(q, r)], e] >= 0:
                raise ConfigError(f"{key}.{nm}: edge {e} of cell ({q}, {r}) is not a boundary edge")
        if o == d:
            raise ConfigError(f"{key}.dest: must differ from the origin")
        pairs.append(PairConfig(_nonneg(f"{key}.release_s", p["release_s"]), o, d))
    return pairs


def _valid_end(en: EndConfig, step: float) -> EndConfig:
    max_time = _positive("end.max_time_s", en.max_time_s)
    if max_time / step > MAX_STEPS:
        raise ConfigError(f"end.max_time_s: at most {MAX_STEPS:.0e} steps of flight.step_s, "
                          f"got {max_time / step:.3g}")
    gridlock = _positive("end.gridlock_s", en.gridlock_s)
    stall = _nonneg("end.stall_s", en.stall_s)
    return EndConfig(max_time, gridlock, stall)


def _valid_output(out: OutputConfig) -> OutputConfig:
    sample = _positive("output.sample_s", out.sample_s)
    if not isinstance(out.fcd, bool):
        raise ConfigError(f"output.fcd: must be true or false, got {out.fcd!r}")
    if not isinstance(out.summary, bool):
        raise ConfigError(f"output.summary: must be true or false, got {out.summary!r}")
    return OutputConfig(sample, out.fcd, out.summary)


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


def _seq(key: str, v: Any) -> tuple[Any, ...]:
    if not isinstance(v, (list, tuple)):
        raise ConfigError(f"{key}: must be a list, got {v!r}")
    return tuple(v)


def scenario_from_dict(data: Mapping[str, Any]) -> Scenario:
    """Build and validate a :class:`Scenario` from a parsed TOML mapping."""
    if not isinstance(data, Mapping):
        raise ConfigError("scenario: must be a table")
    top = {"name", "seed", *SECTIONS}
    unknown = sorted(set(data) - top)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key; allowed keys are {', '.join(sorted(top))}")
    kwargs: dict[str, Any] = {}
    for key in ("name", "seed"):
        if key in data:
            kwargs[key] = data[key]
    for sec, cls in SECTIONS.items():
        if sec in data:
            kwargs[sec] = _section(cls, data[sec], sec)
    return _validate(Scenario(**kwargs))


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` (value in TOML syntax; bare words are strings)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: must be key=value, e.g. kt.mode=fixed")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set {text!r}: key is empty")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Return a copy of ``data`` with dotted-key overrides applied (``kt.mode``: "fixed")."""
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    for key, value in overrides.items():
        parts = key.split(".")
        if len(parts) == 1:
            if parts[0] not in {"name", "seed"}:
                raise ConfigError(f"{key}: unknown key; top-level keys are name, seed, "
                                  f"and sections {', '.join(SECTIONS)}")
            out[parts[0]] = value
        elif len(parts) == 2:
            sec, name = parts
            if sec not in SECTIONS:
                raise ConfigError(f"{key}: unknown section {sec!r}; sections are "
                                  f"{', '.join(SECTIONS)}")
            tbl = out.setdefault(sec, {})
            if not isinstance(tbl, dict):
                raise ConfigError(f"{sec}: must be a table")
            tbl[name] = value
        else:
            raise ConfigError(f"{key}: keys are section.name, e.g. kt.mode")
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; errors name the file and TOML's own message."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None


def load_overrides(path: str | Path) -> dict[str, Any]:
    """Dotted-key overrides from a TOML file of sections, e.g. the ``[kt]`` table that
    ``hexbridge calibrate`` writes (``kt-fit.toml``): ``{"kt.k_max": ..., ...}``. The keys
    are checked when the scenario is validated."""
    out: dict[str, Any] = {}
    for key, value in load_toml(path).items():
        if isinstance(value, Mapping):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None,
                  seed: int | None = None) -> Scenario:
    """Load, override and validate a scenario file."""
    data = load_toml(path)
    data.setdefault("name", Path(path).stem)
    data = apply_overrides(data, dict(overrides or {}))
    if seed is not None:
        data["seed"] = seed
    return scenario_from_dict(data)


def dump_toml(data: Mapping[str, Any]) -> str:
    """Minimal TOML writer for resolved configs (tables, scalars, lists, inline tables)."""
    lines: list[str] = []
    scalars = {k: v for k, v in data.items() if not isinstance(v, Mapping)}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    for k, v in scalars.items():
        lines.append(f"{k} = {toml_value(v)}")
    for name, tbl in tables.items():
        sub_scalars = {k: v for k, v in tbl.items() if not isinstance(v, Mapping)}
        lines.append("")
        lines.append(f"[{name}]")
        for k, v in sub_scalars.items():
            lines.append(f"{k} = {toml_value(v)}")
        for k, v in tbl.items():
            if isinstance(v, Mapping):
                lines.append(f"{k} = {toml_value(v)}")
    return "\n".join(lines) + "\n"


# a TOML basic string holds no raw control character but tab: escape them all, so that a
# free-text value (a study's description) with a newline is still valid, read back as is
_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_TOML_ESCAPES.get(c) or (
            f"\\u{ord(c):04x}" if ord(c) < 32 or c == "\x7f" else c) for c in v) + '"'
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if v is None:
        return '""'
    raise TypeError(f"cannot write {type(v).__name__} to TOML")
