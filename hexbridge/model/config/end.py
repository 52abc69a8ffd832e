"""The ``[end]`` section (docs/model.md section 6): the longest run, the gridlock rule
and the stall rule."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import ConfigError
from .values import nonneg, positive

MAX_STEPS = 10**8  # end.max_time_s / flight.step_s


@dataclass(frozen=True)
class EndConfig:
    max_time_s: float = 40000.0
    # docs/model.md section 6: gridlock = no aircraft changed cell for gridlock_s
    gridlock_s: float = 3600.0
    # docs/model.md section 6: stalled = no aircraft entered or left the airspace for stall_s
    # (a livelock: aircraft change cells but never get out); 0 = off
    stall_s: float = 3600.0


def valid_end(en: EndConfig, step: float) -> EndConfig:
    max_time = positive("end.max_time_s", en.max_time_s)
    if max_time / step > MAX_STEPS:
        raise ConfigError(f"end.max_time_s: at most {MAX_STEPS:.0e} steps of flight.step_s, "
                          f"got {max_time / step:.3g}")
    gridlock = positive("end.gridlock_s", en.gridlock_s)
    stall = nonneg("end.stall_s", en.stall_s)
    return EndConfig(max_time, gridlock, stall)
