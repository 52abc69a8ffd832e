"""The value checkers of the scenario's sections: each returns the value checked
(normalised) or raises :class:`ConfigError` naming the key and what is allowed."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ...errors import ConfigError
from ..geometry import N_EDGES


def number(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{key}: must be a number, got {v!r}")
    v = float(v)
    if math.isnan(v):
        raise ConfigError(f"{key}: must be a number, got nan")
    return v


def integer(key: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{key}: must be an integer, got {v!r}")
    return v


def positive(key: str, v: Any, finite: bool = True) -> float:
    x = number(key, v)
    if not x > 0 or (finite and math.isinf(x)):
        raise ConfigError(f"{key}: must be a {'finite ' if finite else ''}number > 0, got {v!r}")
    return x


def nonneg(key: str, v: Any, finite: bool = True) -> float:
    x = number(key, v)
    if x < 0 or (finite and math.isinf(x)):
        raise ConfigError(f"{key}: must be a {'finite ' if finite else ''}number >= 0, got {v!r}")
    return x


def choice(key: str, v: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in allowed:
        raise ConfigError(f"{key}: must be one of {', '.join(allowed)}; got {v!r}")
    return v


def edge_triplet(key: str, v: Any) -> tuple[int, int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(f"{key}: must be [q, r, edge], got {v!r}")
    q, r, e = (integer(f"{key}[{k}]", x) for k, x in enumerate(v))
    if not 0 <= e < N_EDGES:
        raise ConfigError(f"{key}: edge must be in 0..5, got {e}")
    return q, r, e


def cell_pair(key: str, v: Any) -> tuple[int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ConfigError(f"{key}: must be [q, r], got {v!r}")
    return integer(f"{key}[0]", v[0]), integer(f"{key}[1]", v[1])


def table_keys(key: str, table: Mapping[str, Any], allowed: set[str],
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


def sequence(key: str, v: Any) -> tuple[Any, ...]:
    if not isinstance(v, (list, tuple)):
        raise ConfigError(f"{key}: must be a list, got {v!r}")
    return tuple(v)
