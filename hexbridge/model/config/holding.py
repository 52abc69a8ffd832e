"""The ``[holding]`` section (docs/model.md section 5): the hold time, what a hold
timeout excludes, and the entry rules."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import ConfigError
from .values import choice, integer, nonneg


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


def valid_holding(h: HoldingConfig) -> HoldingConfig:
    t_hold = nonneg("holding.t_hold_s", h.t_hold_s)
    policy = choice("holding.policy", h.policy, ("exclude-occupied", "exclude-waited"))
    mia = integer("holding.max_in_airspace", h.max_in_airspace)
    if mia < 0:
        raise ConfigError(f"holding.max_in_airspace: must be >= 0 (0 = off), got {mia}")
    scope = choice("holding.exclude_scope", h.exclude_scope, ("next-cell", "whole-plan"))
    mdo = nonneg("holding.max_density_at_origin", h.max_density_at_origin)
    return HoldingConfig(t_hold, policy, mia, scope, mdo)
