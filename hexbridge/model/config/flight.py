"""The ``[flight]`` section: the aircraft's speed and the step, which must not exceed
the shortest cell crossing."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import ConfigError
from ..geometry import MILE_M, SQRT3
from .values import positive


@dataclass(frozen=True)
class FlightConfig:
    speed_mph: float = 250.0
    step_s: float = 1.0


def check_step(step: float, speed: float, edge_miles: float, key: str) -> None:
    """The step must not exceed the shortest cell crossing at ``speed`` (mph)."""
    shortest_crossing_s = SQRT3 / 2.0 * edge_miles / speed * 3600.0
    if step > shortest_crossing_s:
        raise ConfigError(
            f"{key}: must not exceed the shortest cell crossing "
            f"({shortest_crossing_s:.2f} s at {speed:g} mph), got {step:g}"
        )


def check_speed_limit(key: str, speed: float) -> None:
    if speed * MILE_M / 3600.0 > 1000.0:
        raise ConfigError(f"{key}: must be <= {1000.0 * 3600 / MILE_M:.0f} "
                          f"(the network's edge speed), got {speed:g}")


def valid_flight(fl: FlightConfig, edge_miles: float) -> FlightConfig:
    speed = positive("flight.speed_mph", fl.speed_mph)
    step = positive("flight.step_s", fl.step_s)
    check_step(step, speed, edge_miles, "flight.step_s")
    check_speed_limit("flight.speed_mph", speed)
    return FlightConfig(speed, step)
