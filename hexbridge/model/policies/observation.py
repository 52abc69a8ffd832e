"""What a policy sees when it sets an aircraft's k_t: one read-only :class:`Observation`
per call of ``kt(obs)`` (docs/policies.md, "The observation")."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

# the policies' own random streams: aircraft ``idx`` of a run with seed ``s`` draws from
# numpy.random.default_rng([s, POLICY_STREAM, idx]), apart from every other stream
POLICY_STREAM = 0x9011C7

FIELDS = ("t_s", "aircraft", "fleet_class", "cell", "dest", "in_airspace", "n",
          "area_sq_mi", "rho", "range_miles", "prev_kt")


class Observation:
    """The state one aircraft's k_t is set from (read-only).

    ``t_s`` time (s); ``aircraft`` its id; ``fleet_class`` its class name; ``cell`` its
    cell ``(q, r)``; ``dest`` its exit edge ``(q, r, edge)``; ``in_airspace`` the aircraft
    in the airspace; ``n``, ``area_sq_mi`` and ``rho`` the count (ownship included), the
    clipped range-disc area (sq mi) and the density (aircraft per sq mi) within
    ``range_miles`` (None for a policy with ``uses_density = False``); ``prev_kt`` its
    k_t before this update (None at entry); ``rng`` a numpy Generator of its own."""

    __slots__ = ("_rng", "_rng_of", *FIELDS)
    t_s: float
    aircraft: str
    fleet_class: str
    cell: tuple[int, int] | None
    dest: tuple[int, int, int]
    in_airspace: int
    n: int | None
    area_sq_mi: float | None
    rho: float | None
    range_miles: float
    prev_kt: float | None
    _rng: np.random.Generator | None
    _rng_of: Callable[[], np.random.Generator]

    def __init__(self, t_s: float, aircraft: str, fleet_class: str,
                 cell: tuple[int, int] | None,
                 dest: tuple[int, int, int], in_airspace: int, n: int | None,
                 area_sq_mi: float | None, rho: float | None, range_miles: float,
                 prev_kt: float | None, rng_of: Callable[[], np.random.Generator]):
        put = object.__setattr__
        put(self, "t_s", t_s)
        put(self, "aircraft", aircraft)
        put(self, "fleet_class", fleet_class)
        put(self, "cell", cell)
        put(self, "dest", dest)
        put(self, "in_airspace", in_airspace)
        put(self, "n", n)
        put(self, "area_sq_mi", area_sq_mi)
        put(self, "rho", rho)
        put(self, "range_miles", range_miles)
        put(self, "prev_kt", prev_kt)
        put(self, "_rng_of", rng_of)
        put(self, "_rng", None)

    @property
    def rng(self) -> np.random.Generator:
        """The aircraft's own generator, seeded from the run's seed and the aircraft (the
        same generator at every update of that aircraft, made at its first use)."""
        r = self._rng
        if r is None:
            r = self._rng_of()
            object.__setattr__(self, "_rng", r)
        return r

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"the observation is read-only: cannot set {name!r}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"the observation is read-only: cannot delete {name!r}")

    def __repr__(self) -> str:
        inner = ", ".join(f"{f}={getattr(self, f)!r}" for f in FIELDS)
        return f"Observation({inner})"


def aircraft_rng(seed: int, idx: int) -> np.random.Generator:
    """The policy generator of aircraft ``idx`` (creation order) in a run of ``seed``."""
    return np.random.default_rng([int(seed), POLICY_STREAM, int(idx)])
