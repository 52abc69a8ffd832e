"""The ``[kt]`` section (docs/model.md section 8): the traffic-following factor k_t,
fixed or adaptive on the curve of the density within ``range_miles``."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import ConfigError
from .values import choice, nonneg, number, positive


@dataclass(frozen=True)
class KtConfig:
    mode: str = "adaptive"  # adaptive | fixed
    value: float = 0.0  # k_t in fixed mode
    k_max: float = 6.024
    slope: float = 0.0005
    intercept: float = 15.193
    update_s: float = 100.0
    range_miles: float = 50.0


def valid_kt(kt: KtConfig, step: float) -> KtConfig:
    mode = choice("kt.mode", kt.mode, ("adaptive", "fixed"))
    value = nonneg("kt.value", kt.value)
    k_max = nonneg("kt.k_max", kt.k_max)
    slope = positive("kt.slope", kt.slope)
    intercept = number("kt.intercept", kt.intercept)
    if math.isinf(intercept):
        raise ConfigError(f"kt.intercept: must be finite, got {kt.intercept!r}")
    kt_update = positive("kt.update_s", kt.update_s)
    if kt_update < step:
        raise ConfigError(f"kt.update_s: must be >= flight.step_s ({step:g}), got {kt_update:g}")
    kt_range = positive("kt.range_miles", kt.range_miles)
    return KtConfig(mode, value, k_max, slope, intercept, kt_update, kt_range)
