"""The ``[fleet]`` section (docs/model.md, Extensions): classes of aircraft, each with
its share of the fleet, its speed and how it routes."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from ...errors import ConfigError
from .flight import FlightConfig, check_speed_limit, check_step
from .values import choice, nonneg, number, positive, sequence, table_keys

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


def valid_fleet(fc: FleetConfig, flight: FlightConfig, edge_miles: float) -> FleetConfig:
    """docs/model.md, Extensions: the classes' shares sum to 1, speeds > 0 with a spread below the
    speed, a known behaviour, and a step no longer than the shortest crossing at the
    fastest speed of any class."""
    raw = sequence("fleet.classes", fc.classes)
    classes: list[FleetClass] = []
    names: set[str] = set()
    for k, c in enumerate(raw):
        key = f"fleet.classes[{k}]"
        if isinstance(c, FleetClass):
            c = dataclasses.asdict(c)
        if not isinstance(c, Mapping):
            raise ConfigError(f"{key}: must be a table with name, share, speed_mph "
                              f"(and speed_spread_mph, behaviour)")
        table_keys(key, c, {f.name for f in fields(FleetClass)}, ("name", "share", "speed_mph"))
        name = c["name"]
        if not isinstance(name, str) or not name or not all(
                x.isascii() and (x.isalnum() or x in "_-") for x in name):
            raise ConfigError(f"{key}.name: must be a non-empty name of letters, digits, "
                              f"'_' and '-' (it names a SUMO vehicle type), got {name!r}")
        if name in names:
            raise ConfigError(f"{key}.name: {name!r} names two classes")
        names.add(name)
        share = number(f"{key}.share", c["share"])
        if not 0.0 <= share <= 1.0:
            raise ConfigError(f"{key}.share: must be in 0..1, got {share:g}")
        speed = positive(f"{key}.speed_mph", c["speed_mph"])
        spread = nonneg(f"{key}.speed_spread_mph", c.get("speed_spread_mph", 0.0))
        if spread >= speed:
            raise ConfigError(f"{key}.speed_spread_mph: must be smaller than speed_mph "
                              f"({speed:g}), got {spread:g}")
        behaviour = choice(f"{key}.behaviour", c.get("behaviour", "ownship"), BEHAVIOURS)
        check_speed_limit(f"{key}.speed_mph + speed_spread_mph", speed + spread)
        classes.append(FleetClass(name, share, speed, spread, behaviour))
    if classes:
        total = math.fsum(c.share for c in classes)
        if abs(total - 1.0) > 1e-9:
            raise ConfigError(f"fleet.classes: the shares must sum to 1, got {total:.12g}")
        fastest = max(classes, key=lambda c: c.fastest_mph)
        check_step(flight.step_s, fastest.fastest_mph, edge_miles,
                    f"flight.step_s (fleet class {fastest.name!r})")
    return FleetConfig(tuple(classes))
