"""The ``[output]`` section: the sampling period and the optional SUMO outputs."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import ConfigError
from .values import positive


@dataclass(frozen=True)
class OutputConfig:
    sample_s: float = 10.0
    fcd: bool = False
    # SUMO's per-step summary: about a third of SUMO's own stepping time on the
    # paper run, so off unless asked for (statistics.xml is always written)
    summary: bool = False


def valid_output(out: OutputConfig) -> OutputConfig:
    sample = positive("output.sample_s", out.sample_s)
    if not isinstance(out.fcd, bool):
        raise ConfigError(f"output.fcd: must be true or false, got {out.fcd!r}")
    if not isinstance(out.summary, bool):
        raise ConfigError(f"output.summary: must be true or false, got {out.summary!r}")
    return OutputConfig(sample, out.fcd, out.summary)
