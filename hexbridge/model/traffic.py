"""Traffic: release schedules and origin/destination draws (docs/model.md section 10).

A seed fixes every draw. Origins and destinations are drawn uniformly from the
boundary edges; they differ and do not share a vertex. The draws use their own
random stream, so configurations compared under one seed see identical
origin/destination sets whatever else they change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import ConfigError, Scenario
from .geometry import HexGrid


@dataclass(frozen=True)
class Release:
    """One aircraft to release: time (s) and boundary indices (rows of grid.boundary)."""

    release_s: float
    origin: int
    dest: int


class OdSampler:
    """Draws (origin, destination) boundary indices: uniform, distinct, no shared vertex."""

    def __init__(self, grid: HexGrid, seed: int, closed_cells: set[int] | None = None):
        self.grid = grid
        self.rng = np.random.default_rng([int(seed), 0x0D])
        self.allowed = ~grid.boundary_adjacency  # excludes equal and vertex-sharing edges
        self.origins = np.arange(grid.n_boundary)
        if closed_cells:  # closed cells are neither origins nor destinations
            open_b = np.array([int(c) not in closed_cells for c in grid.boundary[:, 0]])
            self.allowed &= open_b[None, :]
            self.origins = np.flatnonzero(open_b)

    def draw(self) -> tuple[int, int]:
        """A uniform origin and a uniform allowed destination (boundary indices)."""
        o = int(self.origins[self.rng.integers(len(self.origins))])
        return o, self.draw_dest(o)

    def draw_dest(self, origin: int) -> int:
        """A uniform destination for ``origin``: not equal, sharing no vertex."""
        choices = np.flatnonzero(self.allowed[origin])
        return int(choices[self.rng.integers(len(choices))])


FLEET_STREAM = 0xF1EE7  # the class and speed draws' own random stream: [seed, FLEET_STREAM]


class FleetSampler:
    """Class and speed of each aircraft (docs/model.md, Extensions), in creation order, from a
    random stream of their own: a seed keeps its origins, destinations and release
    times whatever the fleet. Two uniform draws per aircraft (class, then speed), so an
    aircraft's class does not depend on the spreads. Without ``[fleet]`` nothing is
    drawn: every aircraft is an ownship at ``flight.speed_mph``."""

    def __init__(self, sc: Scenario):
        self.classes = sc.fleet_classes()
        self.on = sc.fleet_on
        self.rng = np.random.default_rng([int(sc.seed), FLEET_STREAM])
        self.cum = np.cumsum([c.share for c in self.classes])

    def draw(self) -> tuple[int, float]:
        """(class index, speed in mph) of the next aircraft."""
        if not self.on:
            return 0, self.classes[0].speed_mph
        u_class, u_speed = self.rng.random(2)
        k = int(np.searchsorted(self.cum, u_class * self.cum[-1], side="right"))
        k = min(k, len(self.classes) - 1)
        while self.classes[k].share == 0.0:  # a class of share 0 is never drawn
            k -= 1
        c = self.classes[k]
        return k, c.speed_mph + c.speed_spread_mph * (2.0 * float(u_speed) - 1.0)


def boundary_of(grid: HexGrid, triplet: tuple[int, int, int]) -> int:
    q, r, e = triplet
    return grid.boundary_index(grid.cell_index(q, r), e)


def initial_releases(sc: Scenario, grid: HexGrid, sampler: OdSampler) -> list[Release]:
    """The releases known at the start, in creation order (release time, then listing order).

    For ``constant`` traffic these are the first ``volume`` aircraft at t = 0; the
    controller draws the followers from the same sampler as aircraft leave.
    """
    tr = sc.traffic
    if tr.kind == "pairs":
        out = [Release(p.release_s, boundary_of(grid, p.origin), boundary_of(grid, p.dest))
               for p in tr.pairs]
    elif tr.kind == "batches":
        times = [t for t, n in zip(tr.batch_times_s, tr.batch_sizes, strict=True)
                 for _ in range(n)]
        out = [Release(t, *sampler.draw()) for t in times]
    elif tr.kind == "releases":
        out = [Release(t, *sampler.draw()) for t in tr.releases_s]
    elif tr.kind == "sweep":  # one aircraft from every boundary edge at each release time
        out = [Release(t, int(o), sampler.draw_dest(int(o))) for t in tr.releases_s
               for o in sampler.origins]
    elif tr.kind == "constant":
        out = [Release(0.0, *sampler.draw()) for _ in range(tr.volume)]
    else:  # pragma: no cover - validated
        raise ConfigError(f"traffic.kind: unknown {tr.kind!r}")
    order = sorted(range(len(out)), key=lambda k: (out[k].release_s, k))
    return [out[k] for k in order]
