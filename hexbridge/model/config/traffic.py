"""The ``[traffic]`` section: the release schedule (the publication's batches, release
times, explicit origin/destination pairs, constant volume or a sweep)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...errors import ConfigError
from ..geometry import HexGrid
from .values import choice, edge_triplet, integer, nonneg, positive, sequence, table_keys

PAPER_BATCH_SIZES = (4, 5, 4, 5, 40, 20, 10, 4, 5, 6, 4, 3, 10, 40, 20, 10, 5, 10, 30, 20, 10, 6,
                     5, 3)
PAPER_BATCH_INTERVAL_S = 500.0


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


def valid_traffic(tr: TrafficConfig, grid: HexGrid) -> TrafficConfig:
    kind = choice("traffic.kind", tr.kind,
                  ("batches", "releases", "pairs", "constant", "sweep"))
    sizes = tuple(integer(f"traffic.batch_sizes[{k}]", x) for k, x in enumerate(sequence(
        "traffic.batch_sizes", tr.batch_sizes)))
    times = tuple(nonneg(f"traffic.batch_times_s[{k}]", x) for k, x in enumerate(sequence(
        "traffic.batch_times_s", tr.batch_times_s)))
    releases = tuple(nonneg(f"traffic.releases_s[{k}]", x) for k, x in enumerate(sequence(
        "traffic.releases_s", tr.releases_s)))
    pairs = valid_pairs(tr.pairs, grid)
    volume = integer("traffic.volume", tr.volume)
    duration = positive("traffic.duration_s", tr.duration_s)
    warmup = nonneg("traffic.warmup_s", tr.warmup_s)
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


def valid_pairs(raw: Any, grid: HexGrid) -> list[PairConfig]:
    pairs_raw = sequence("traffic.pairs", raw)
    pairs = []
    for k, p in enumerate(pairs_raw):
        key = f"traffic.pairs[{k}]"
        if isinstance(p, PairConfig):
            p = dataclasses.asdict(p)
        if not isinstance(p, Mapping):
            raise ConfigError(f"{key}: must be a table with release_s, origin, dest")
        table_keys(key, p, {"release_s", "origin", "dest"}, ("release_s", "origin", "dest"))
        o = edge_triplet(f"{key}.origin", p["origin"])
        d = edge_triplet(f"{key}.dest", p["dest"])
        for nm, (q, r, e) in (("origin", o), ("dest", d)):
            if (q, r) not in grid.index:
                raise ConfigError(f"{key}.{nm}: cell ({q}, {r}) is not in the grid")
            if grid.neighbours[grid.index[(q, r)], e] >= 0:
                raise ConfigError(f"{key}.{nm}: edge {e} of cell ({q}, {r}) is not a boundary edge")
        if o == d:
            raise ConfigError(f"{key}.dest: must differ from the origin")
        pairs.append(PairConfig(nonneg(f"{key}.release_s", p["release_s"]), o, d))
    return pairs
