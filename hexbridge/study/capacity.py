"""Capacity studies: sweep an entry limit on open demands, and trace the MFD.

A capacity file (``kind = "capacity"``) names a base scenario, the seeds, the
configurations (as a comparison study does), the entry limit to sweep, the open demands
to sweep it on and, optionally, the constant-volume runs that trace each configuration's
macroscopic fundamental diagram (MFD)::

    name = "capacity"
    kind = "capacity"
    base = "../paper.toml"
    seeds = 3

    [base_overrides]
    "routing.view" = "windowed"

    [configs.adaptive]
    "kt.mode" = "adaptive"
    [configs.fixed0]
    "kt.mode" = "fixed"
    "kt.value" = 0.0

    [capacity]
    limit = "max_in_airspace"          # or "max_density_at_origin" (holding.<limit>)
    values = [10, 20, 30, 40, 50, 60, 70, 80, 90]

    [capacity.demands.paper]           # no overrides: the base's traffic as it is
    [capacity.demands.doubled]         # overrides of the base (traffic.*, end.*, ...)
    "traffic.batch_sizes" = [8, 10, 8, 10, 80, 40, 20, 8, 10, 12, 8, 6,
                             20, 80, 40, 20, 10, 20, 60, 40, 20, 12, 10, 6]

    [capacity.mfd]                     # optional: constant traffic (traffic.kind = "constant")
    volumes = [10, 20, 30, 40, 50, 60, 70, 80, 90]
    duration_s = 3600.0                # releases keep the volume up to here (the run ends)
    warmup_s = 900.0                   # the steady outflow is measured after this

A demand must be open traffic (not ``constant``) and must not set the swept limit. Every
(configuration, demand, limit value) is one run configuration
``<config>+<demand>+L<value>`` with ``holding.<limit> = value`` (the value 0 is the limit
off); every (configuration, volume) of the MFD is ``<config>+mfd+n<volume>``, constant
traffic of that volume with both entry limits off, ending at ``duration_s``. The file
compiles into one :class:`~hexbridge.results.spec.Study` of kind ``capacity`` that the
study executor runs, resumes and records like any study; its plan (which run is which
cell) is ``Study.capacity``, written to ``STUDY_DIR/capacity.json`` for the report
(:mod:`hexbridge.report.capacity.report`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..model.config import ConfigError, apply_overrides, scenario_from_dict
from ..results.spec import (
    ConfigSpec,
    Study,
    _check_header,
    _check_name,
    _seeds,
    flatten_overrides,
    resolved_base,
)
from .kinds import StudyKind, register

CAPACITY_PLAN = "capacity.json"
CAPACITY_KEYS = {"name", "kind", "description", "base", "base_overrides", "seeds", "configs",
                 "capacity"}
SWEEP_KEYS = {"limit", "values", "demands", "mfd"}
MFD_KEYS = {"volumes", "duration_s", "warmup_s"}
LIMITS = ("max_in_airspace", "max_density_at_origin")
MFD_DEMAND = "mfd"
RUN_SEP = "+"


def limit_tag(value: float) -> str:
    return f"L{value:g}"


def _configs(raw: Any, limit_key: str) -> list[tuple[str, dict[str, Any]]]:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError("configs: must hold at least one [configs.NAME] table")
    out = []
    for name, tbl in raw.items():
        _check_name(f"configs.{name}", name)
        if RUN_SEP in name:
            raise ConfigError(f"configs.{name}: must not contain {RUN_SEP!r}")
        over = flatten_overrides(tbl, f"configs.{name}")
        if limit_key in over:
            raise ConfigError(f"configs.{name}.{limit_key}: set by the capacity sweep "
                              f"(capacity.values), not allowed here")
        out.append((name, over))
    return out


def _values(raw: Any, limit: str) -> tuple[float, ...]:
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"capacity.values: must be a non-empty list of {limit} values, got "
                          f"{raw!r}")
    out: list[float] = []
    for k, v in enumerate(raw):
        ok = not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v) \
            and v >= 0
        if limit == "max_in_airspace":
            ok = ok and isinstance(v, int)
        if not ok:
            what = "an integer >= 0" if limit == "max_in_airspace" else "a number >= 0"
            raise ConfigError(f"capacity.values[{k}]: must be {what} (0 = off), got {v!r}")
        if v in out:
            raise ConfigError(f"capacity.values[{k}]: {v!r} is listed twice")
        out.append(v)
    return tuple(out)


def _demands(raw: Any, limit_key: str) -> list[tuple[str, dict[str, Any]]]:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError("capacity.demands: must hold at least one [capacity.demands.NAME] "
                          "table ([capacity.demands.paper] with no overrides is the base's "
                          "traffic)")
    out = []
    for name, tbl in raw.items():
        _check_name(f"capacity.demands.{name}", name)
        if RUN_SEP in name or name == MFD_DEMAND:
            raise ConfigError(f"capacity.demands.{name}: must not contain {RUN_SEP!r} nor be "
                              f"{MFD_DEMAND!r} (the MFD's runs)")
        over = flatten_overrides(tbl, f"capacity.demands.{name}")
        if limit_key in over:
            raise ConfigError(f"capacity.demands.{name}.{limit_key}: set by the sweep "
                              f"(capacity.values), not allowed here")
        out.append((name, over))
    return out


def _number(tbl: Mapping[str, Any], key: str, default: float) -> float:
    v = tbl.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise ConfigError(f"capacity.mfd.{key}: must be a number of seconds >= 0, got {v!r}")
    return float(v)


def _mfd(raw: Any, n_cells: int) -> dict[str, Any] | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise ConfigError("capacity.mfd: must be a table with volumes, duration_s, warmup_s")
    extra = sorted(set(raw) - MFD_KEYS)
    if extra:
        raise ConfigError(f"capacity.mfd.{extra[0]}: unknown key; allowed keys are "
                          f"{', '.join(sorted(MFD_KEYS))}")
    vols = raw.get("volumes")
    if not isinstance(vols, list) or not vols:
        raise ConfigError(f"capacity.mfd.volumes: must be a non-empty list, got {vols!r}")
    for k, n in enumerate(vols):
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= n_cells:
            raise ConfigError(f"capacity.mfd.volumes[{k}]: must be an integer in 1..{n_cells} "
                              f"(one aircraft per cell), got {n!r}")
    if len(set(vols)) != len(vols):
        raise ConfigError("capacity.mfd.volumes: values must be distinct")
    dur = _number(raw, "duration_s", 3600.0)
    warm = _number(raw, "warmup_s", 900.0)
    if not warm < dur:
        raise ConfigError(f"capacity.mfd.warmup_s: must be below duration_s ({dur:g}), got "
                          f"{warm:g}")
    return {"volumes": list(vols), "duration_s": dur, "warmup_s": warm}


def _sweep(raw: Any) -> tuple[str, Any]:
    if not isinstance(raw, Mapping):
        raise ConfigError("capacity: missing; a capacity study needs [capacity] limit, values "
                          "and [capacity.demands.NAME] tables")
    extra = sorted(set(raw) - SWEEP_KEYS)
    if extra:
        raise ConfigError(f"capacity.{extra[0]}: unknown key; allowed keys are "
                          f"{', '.join(sorted(SWEEP_KEYS))}")
    limit = raw.get("limit")
    if limit not in LIMITS:
        raise ConfigError(f"capacity.limit: must be one of {', '.join(LIMITS)}, got {limit!r}")
    return limit, _values(raw.get("values"), limit)


def capacity_from_dict(data: Mapping[str, Any], folder: str | Path = ".",
                       default_name: str = "capacity", source: str | None = None) -> Study:
    """Build and validate a capacity file (see the module docstring) as a Study of kind
    capacity; every error is one line naming the key. Every run configuration's scenario
    is validated."""
    name, desc = _check_header(data, CAPACITY_KEYS, "a capacity study", default_name)
    base = resolved_base(data, Path(folder))
    seeds = _seeds(data.get("seeds", 1))
    limit, values = _sweep(data.get("capacity"))
    limit_key = f"holding.{limit}"
    configs = _configs(data.get("configs"), limit_key)
    demands = _demands(data["capacity"].get("demands"), limit_key)
    n_cells = scenario_from_dict({**base, "seed": 1}).make_grid().n_cells
    mfd = _mfd(data["capacity"].get("mfd"), n_cells)
    run_configs: list[ConfigSpec] = []
    runs: list[dict[str, Any]] = []

    def add(rc: str, over: dict[str, Any], where: str, row: dict[str, Any]) -> None:
        _check_name(where, rc)
        try:
            sc = scenario_from_dict({**apply_overrides(base, over), "seed": 1, "name": "x"})
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if row["demand"] != MFD_DEMAND and sc.traffic.kind == "constant":
            raise ConfigError(f"{where}: traffic.kind is constant; a demand must be open "
                              f"traffic (batches, releases, pairs or sweep); the MFD's "
                              f"constant runs are [capacity.mfd]")
        run_configs.append(ConfigSpec(rc, tuple(over.items())))
        runs.append({"run": rc, **row})

    # the MFD's runs first (the cheaper ones), then the sweep; the configurations
    # innermost, so that a study stopped half-way has every configuration equally far
    for n in (mfd or {}).get("volumes", []):
        for cname, cover in configs:
            over = {**cover, "traffic.kind": "constant", "traffic.volume": n,
                    "traffic.duration_s": mfd["duration_s"], "traffic.warmup_s":
                    mfd["warmup_s"], "end.max_time_s": mfd["duration_s"],
                    "holding.max_in_airspace": 0, "holding.max_density_at_origin": 0.0}
            add(RUN_SEP.join((cname, MFD_DEMAND, f"n{n}")), over, f"capacity.mfd (configs."
                f"{cname})", {"config": cname, "demand": MFD_DEMAND, "limit": None,
                              "volume": n})
    for dname, dover in demands:
        for v in values:
            for cname, cover in configs:
                rc = RUN_SEP.join((cname, dname, limit_tag(v)))
                add(rc, {**dover, **cover, limit_key: v}, f"capacity.demands.{dname}",
                    {"config": cname, "demand": dname, "limit": v, "volume": None})
    plan = {"limit": limit, "limit_key": limit_key, "values": list(values),
            "configs": [c for c, _ in configs],
            "config_overrides": {c: o for c, o in configs},
            "demands": [{"name": d, "overrides": o} for d, o in demands],
            "mfd": mfd, "runs": runs}
    return Study(name=name, base=base, seeds=seeds, configs=tuple(run_configs),
                 kind="capacity", reference=None, description=desc, source=source,
                 capacity=plan)


def is_capacity_data(data: Mapping[str, Any]) -> bool:
    """A capacity file as written (with [capacity]), not its resolved form."""
    return data.get("kind") == "capacity" and "capacity" in data


KIND = register(StudyKind("capacity",
                          compiles=lambda data: "capacity" in data or "configs" not in data,
                          from_dict=capacity_from_dict))
