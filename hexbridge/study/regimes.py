"""Regime maps: where a traffic-following policy pays against none, volume by volume.

A regime file (``kind = "regimes"``, docs/regimes.md) names a base scenario, the
constant traffic volumes, the policy rows, the baseline and the planned looks::

    name = "paper-regimes"
    kind = "regimes"
    base = "../paper.toml"
    volumes = [5, 10, 15, 20, 25, 35, 45, 55, 70]   # aircraft kept in the airspace
    looks = [10, 20, 40, 80]                         # seeds at each planned look
    duration_s = 7200.0                              # releases keep the volume up to here
    warmup_s = 1800.0                                # aircraft entering earlier not counted

    [base_overrides]                                 # optional, as in any study
    "end.max_time_s" = 12000.0

    [baseline]                                       # a [kt] table; default fixed k_t = 0
    mode = "fixed"
    value = 0.0

    [rows.fixed3]                                    # each row: a [kt] table
    mode = "fixed"
    value = 3.0

    [rows.adaptive]
    mode = "adaptive"

A row (and the baseline) is a ``[kt]`` table passed through to the scenario as it is
(``kt.<key> = value`` for each of its keys, a nested table such as ``params`` as one
value), so that every k_t mode the scenario knows is a row. A ``policy`` naming a file
(``"path/file.py:Class"``) is taken relative to the regime file.

Every (row or baseline, volume) is one run configuration ``<row>+n<volume>``
(``baseline+n<volume>`` for the baseline): constant traffic (``traffic.kind =
"constant"``) of that volume for ``duration_s`` with both entry limits off. Every
configuration runs the same seeds, so each row shares its seeds with the baseline at
every volume. The file compiles into one :class:`~hexbridge.results.spec.Study` of kind
``regimes``, whose seeds are the first look's; its plan (which run is which cell, the
densities, the looks) is ``Study.regimes``, written to ``STUDY_DIR/regimes.json`` for
the report (:mod:`hexbridge.report.regimes`).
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
    parse_looks,
    resolved_base,
)
from .kinds import StudyKind, register

REGIMES_PLAN = "regimes.json"
REGIMES_KEYS = {"name", "kind", "description", "base", "base_overrides", "volumes", "rows",
                "baseline", "looks", "duration_s", "warmup_s"}
DEFAULT_VOLUMES = (5, 10, 15, 20, 25, 35, 45, 55, 70)
DEFAULT_LOOKS = (10, 20, 40, 80)
DEFAULT_DURATION_S = 7200.0
DEFAULT_WARMUP_S = 1800.0
DEFAULT_BASELINE = {"mode": "fixed", "value": 0.0}
BASELINE = "baseline"
RUN_SEP = "+"
# set by the map for every run: a row must not set them
MAP_KEYS = ("traffic.kind", "traffic.volume", "traffic.duration_s", "traffic.warmup_s",
            "holding.max_in_airspace", "holding.max_density_at_origin")


def run_name(row: str, volume: int) -> str:
    """The run configuration of ``row`` (or ``baseline``) at ``volume``."""
    return f"{row}{RUN_SEP}n{volume}"


def _volumes(raw: Any, n_cells: int) -> list[int]:
    if raw is None:
        raw = list(DEFAULT_VOLUMES)
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"volumes: must be a non-empty list of aircraft counts, got {raw!r}")
    for k, n in enumerate(raw):
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= n_cells:
            raise ConfigError(f"volumes[{k}]: must be an integer in 1..{n_cells} (one "
                              f"aircraft per cell of the grid), got {n!r}")
    if len(set(raw)) != len(raw):
        dup = next(n for n in raw if raw.count(n) > 1)
        raise ConfigError(f"volumes: {dup} is listed twice")
    return sorted(raw)


def _seconds(data: Mapping[str, Any], key: str, default: float) -> float:
    v = data.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise ConfigError(f"{key}: must be a number of seconds >= 0, got {v!r}")
    return float(v)


def _kt_table(raw: Any, key: str, folder: Path) -> dict[str, Any]:
    """A row's ``[kt]`` table as overrides ``kt.<key>``; a file policy made absolute."""
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError(f"{key}: must be a [kt] table, e.g. mode = \"fixed\" and "
                          f"value = 3.0, got {raw!r}")
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if not isinstance(k, str) or not k or "." in k:
            raise ConfigError(f"{key}.{k}: must be a key of the [kt] table (mode, value, "
                              f"k_max, ...)")
        if k == "policy" and isinstance(v, str):
            v = _policy_path(v, folder)
        out[f"kt.{k}"] = dict(v) if isinstance(v, Mapping) else v
    return out


def _policy_path(v: str, folder: Path) -> str:
    """``path/file.py:Class`` relative to the regime file, made absolute (a module path
    or a registered name is left as it is)."""
    path, sep, cls = v.rpartition(":")
    if sep and path.endswith(".py") and not Path(path).is_absolute():
        return f"{(folder / path).resolve()}:{cls}"
    return v


def _rows(raw: Any, folder: Path) -> list[tuple[str, dict[str, Any]]]:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError("rows: must hold at least one [rows.NAME] table (a [kt] table: "
                          "mode = \"fixed\", value = 3.0)")
    out: list[tuple[str, dict[str, Any]]] = []
    for name, tbl in raw.items():
        _check_name(f"rows.{name}", name)
        if RUN_SEP in name or name == BASELINE:
            raise ConfigError(f"rows.{name}: must not contain {RUN_SEP!r} nor be "
                              f"{BASELINE!r} (the [baseline] table)")
        over = _kt_table(tbl, f"rows.{name}", folder)
        for other, oover in out:
            if oover == over:
                raise ConfigError(f"rows.{name}: the same [kt] table as rows.{other}")
        out.append((name, over))
    return out


def _plan_runs(base: dict[str, Any], volumes: list[int], rows: list[tuple[str, dict]],
               baseline: dict[str, Any], timing: tuple[float, float]
               ) -> tuple[list[ConfigSpec], list[dict[str, Any]]]:
    duration, warmup = timing
    specs: list[ConfigSpec] = []
    runs: list[dict[str, Any]] = []
    # volumes outermost (the small, cheap ones first), the rows innermost: a map stopped
    # half-way has every row equally far
    for n in volumes:
        for row, over, where in ([(BASELINE, baseline, "baseline")]
                                 + [(r, o, f"rows.{r}") for r, o in rows]):
            full = {**over, "traffic.kind": "constant", "traffic.volume": n,
                    "traffic.duration_s": duration, "traffic.warmup_s": warmup,
                    "holding.max_in_airspace": 0, "holding.max_density_at_origin": 0.0}
            try:
                scenario_from_dict({**apply_overrides(base, full), "seed": 1, "name": "x"})
            except ConfigError as exc:
                raise ConfigError(f"{where}.{exc}") from None
            rc = run_name(row, n)
            specs.append(ConfigSpec(rc, tuple(full.items())))
            runs.append({"run": rc, "row": row, "volume": n})
    return specs, runs


def regimes_from_dict(data: Mapping[str, Any], folder: str | Path = ".",
                      default_name: str = "regimes", source: str | None = None) -> Study:
    """Build and validate a regime file (see the module docstring) as a Study of kind
    regimes; every error is one line naming the key. Every run's scenario is validated."""
    folder = Path(folder)
    name, desc = _check_header(data, REGIMES_KEYS, "a regime map", default_name)
    base = resolved_base(data, folder)
    over = set(_flat_keys(data.get("base_overrides", {})))
    for k in MAP_KEYS:
        if k in over:
            raise ConfigError(f"base_overrides.{k}: set by the regime map (volumes, "
                              f"duration_s, warmup_s; entry limits off), not allowed here")
    grid = scenario_from_dict({**base, "seed": 1}).make_grid()
    volumes = _volumes(data.get("volumes"), grid.n_cells)
    looks = list(parse_looks(data.get("looks"), DEFAULT_LOOKS, "[10, 20, 40, 80]"))
    duration = _seconds(data, "duration_s", DEFAULT_DURATION_S)
    warmup = _seconds(data, "warmup_s", DEFAULT_WARMUP_S)
    if not warmup < duration:
        raise ConfigError(f"warmup_s: must be below duration_s ({duration:g}), got "
                          f"{warmup:g}")
    baseline = _kt_table(data.get("baseline", DEFAULT_BASELINE), "baseline", folder)
    rows = _rows(data.get("rows"), folder)
    for r, o in rows:
        if o == baseline:
            raise ConfigError(f"rows.{r}: the same [kt] table as the baseline")
    specs, runs = _plan_runs(base, volumes, rows, baseline, (duration, warmup))
    area = float(grid.reference_area)
    plan = {"volumes": volumes, "rows": [r for r, _ in rows],
            "row_kt": {r: _unprefix(o) for r, o in rows}, "baseline": _unprefix(baseline),
            "looks": looks, "duration_s": duration, "warmup_s": warmup,
            "reference_area_sq_mi": area,
            "density": {str(n): n / area for n in volumes},
            "defaults": {"duration_s": duration == DEFAULT_DURATION_S,
                         "warmup_s": warmup == DEFAULT_WARMUP_S},
            "runs": runs}
    return Study(name=name, base=base, seeds=tuple(range(1, looks[0] + 1)),
                 configs=tuple(specs), kind="regimes", reference=None, description=desc,
                 source=source, regimes=plan)


def _unprefix(over: Mapping[str, Any]) -> dict[str, Any]:
    return {k.split(".", 1)[1]: v for k, v in over.items()}


def _flat_keys(tbl: Any, prefix: str = "") -> list[str]:
    if not isinstance(tbl, Mapping):
        return []
    out = []
    for k, v in tbl.items():
        if isinstance(v, Mapping):
            out += _flat_keys(v, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k}")
    return out


def is_regimes_data(data: Mapping[str, Any]) -> bool:
    """A regime file as written (with rows), not its resolved form."""
    return data.get("kind") == "regimes" and "configs" not in data


KIND = register(StudyKind("regimes", compiles=lambda data: "configs" not in data,
                          from_dict=regimes_from_dict))
