"""A study as a study folder holds it: the study (:class:`Study`: base scenario,
configurations, seeds), its resolved file ``study.resolved.toml`` written by
:func:`dump_study` and read back by :func:`read_study_dir`, and the parser of a
comparison or calibration study file (:func:`parse_study`).

The workers (:mod:`hexbridge.study`) and every report (:mod:`hexbridge.report`) read
a study from here; the study kinds that compile from a file of their own (audit,
claims, capacity, regimes) are in :mod:`hexbridge.study`, and their resolved form is read
here like any other study.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._version import __version__
from ..model.config import (
    ConfigError,
    Scenario,
    absolute_policy,
    apply_overrides,
    load_toml,
    scenario_from_dict,
    toml_value,
)
from ..outputs import STUDY_RESOLVED

STUDY_KINDS = ("comparison", "calibration", "audit", "claims", "capacity", "regimes")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$")
_TOP_KEYS = {
    "comparison": {"name", "kind", "description", "base", "base_overrides", "seeds",
                   "reference", "configs"},
    "calibration": {"name", "kind", "description", "base", "base_overrides", "seeds",
                    "calibration"},
    # an audit's resolved form (study.resolved.toml): its run configurations, inline base
    "audit": {"name", "kind", "description", "base", "seeds", "configs"},
    # a claims file's resolved form: the same (its plan is claims.json)
    "claims": {"name", "kind", "description", "base", "seeds", "configs"},
    # a capacity file's resolved form: the same (its plan is capacity.json)
    "capacity": {"name", "kind", "description", "base", "seeds", "configs"},
    # a regime file's resolved form: the same (its plan is regimes.json)
    "regimes": {"name", "kind", "description", "base", "seeds", "configs"},
}



@dataclass(frozen=True)
class ConfigSpec:
    """One configuration of a study: a name and dotted-key overrides of the base."""

    name: str
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def override_dict(self) -> dict[str, Any]:
        return dict(self.overrides)


@dataclass(frozen=True)
class CalibrationSpec:
    """Fixed-k_t sweeps at constant traffic volumes (docs/model.md section 10, calibration)."""

    volumes: tuple[int, ...]
    kt_values: tuple[float, ...]


@dataclass(frozen=True)
class Study:
    """A validated study: ``base`` is the scenario data every configuration starts from
    (base overrides already applied)."""

    name: str
    base: dict[str, Any] = field(hash=False)
    seeds: tuple[int, ...]
    configs: tuple[ConfigSpec, ...]
    kind: str = "comparison"
    reference: str | None = None
    description: str = ""
    calibration: CalibrationSpec | None = None
    source: str | None = None
    # an audit's plan (hexbridge.study.audit): variants, studies, comparisons, runs, notes
    audit: dict[str, Any] | None = field(default=None, hash=False, compare=False)
    # a capacity study's plan (hexbridge.study.capacity): limit, values, demands, mfd, runs
    capacity: dict[str, Any] | None = field(default=None, hash=False, compare=False)
    # a regime map's plan (hexbridge.study.regimes): volumes, rows, looks, runs
    regimes: dict[str, Any] | None = field(default=None, hash=False, compare=False)

    @property
    def config_names(self) -> list[str]:
        return [c.name for c in self.configs]

    def config(self, name: str) -> ConfigSpec:
        for c in self.configs:
            if c.name == name:
                return c
        raise KeyError(name)

    def scenario_data(self, config: str, seed: int) -> dict[str, Any]:
        """The scenario mapping of one run (not yet validated)."""
        data = apply_overrides(self.base, self.config(config).override_dict)
        data["name"] = f"{self.name}-{config}"
        data["seed"] = int(seed)
        return data

    def scenario(self, config: str, seed: int) -> Scenario:
        """The validated scenario of one run; a ConfigError names ``configs.NAME.key``."""
        try:
            return scenario_from_dict(self.scenario_data(config, seed))
        except ConfigError as exc:
            raise ConfigError(f"configs.{config}.{exc}") from None

    def with_seeds(self, n: int) -> Study:
        """The study restricted (or extended) to ``n`` seeds: the first ``n`` of its seeds,
        continued with consecutive seeds after its last one."""
        if n < 1:
            raise ConfigError(f"--seeds: must be >= 1, got {n}")
        seeds = list(self.seeds[:n])
        nxt = max(self.seeds) + 1
        while len(seeds) < n:
            seeds.append(nxt)
            nxt += 1
        return dataclasses.replace(self, seeds=tuple(seeds))


# -- loading --------------------------------------------------------------------------

def flatten_overrides(table: Mapping[str, Any], key: str) -> dict[str, Any]:
    """Dotted keys from a table that may mix ``"kt.mode" = ...`` and nested ``[x.kt]``."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{key}: must be a table of overrides, e.g. \"kt.mode\" = \"fixed\"")
    out: dict[str, Any] = {}

    def walk(tbl: Mapping[str, Any], prefix: str) -> None:
        for k, v in tbl.items():
            dotted = f"{prefix}{k}"
            if isinstance(v, Mapping):
                walk(v, dotted + ".")
            else:
                out[dotted] = v

    walk(table, "")
    for k in out:
        if k in ("name", "seed"):
            raise ConfigError(f"{key}.{k}: set by the study (its name and seeds), not allowed "
                              f"here")
    return out


def policy_relative_to(overrides: dict[str, Any], folder: str | Path) -> dict[str, Any]:
    """Overrides whose ``kt.policy``, if it names a file by a relative path, names it
    relative to ``folder`` (the study file's), as an absolute path."""
    from ..model.policies import absolute_spec

    if "kt.policy" in overrides:
        return {**overrides, "kt.policy": absolute_spec(overrides["kt.policy"], folder)}
    return overrides


def _check_name(key: str, v: Any) -> str:
    # names make folder names (runs/<config>-s<seed>, runs/studies/<name>): never '..'
    if not isinstance(v, str) or not _NAME_RE.match(v) or ".." in v:
        key = key if key.isprintable() else repr(key)  # a configuration name with a newline
        raise ConfigError(f"{key}: must be 1-64 letters, digits or _.+- (starting with a letter "
                          f"or digit, no '..'), got {v!r}")
    return v


def _seeds(v: Any) -> tuple[int, ...]:
    if isinstance(v, bool):
        raise ConfigError(f"seeds: must be a count >= 1 or a list of seeds, got {v!r}")
    if isinstance(v, int):
        if v < 1:
            raise ConfigError(f"seeds: must be a count >= 1 or a list of seeds, got {v}")
        return tuple(range(1, v + 1))
    if isinstance(v, list):
        if not v:
            raise ConfigError("seeds: must list at least one seed")
        out = []
        for k, s in enumerate(v):
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise ConfigError(f"seeds[{k}]: must be an integer >= 0, got {s!r}")
            out.append(s)
        if len(set(out)) != len(out):
            dup = next(s for s in out if out.count(s) > 1)
            raise ConfigError(f"seeds: seed {dup} is listed twice")
        return tuple(out)
    raise ConfigError(f"seeds: must be a count >= 1 or a list of seeds, got {v!r}")


def parse_looks(raw: Any, default: tuple[int, ...], example: str) -> tuple[int, ...]:
    """A claims or regime file's planned ``looks``: seed counts >= 2, each larger than
    the one before (``default`` when absent; ``example`` shown in the error)."""
    if raw is None:
        return tuple(default)
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"looks: must be a list of seed counts, e.g. {example}, "
                          f"got {raw!r}")
    out: list[int] = []
    for k, v in enumerate(raw):
        if isinstance(v, bool) or not isinstance(v, int) or v < 2:
            raise ConfigError(f"looks[{k}]: must be a seed count >= 2, got {v!r}")
        if out and v <= out[-1]:
            raise ConfigError(f"looks[{k}]: must be larger than the look before it "
                              f"({out[-1]}), got {v}")
        out.append(v)
    return tuple(out)


def _load_base(v: Any, folder: Path) -> dict[str, Any]:
    if isinstance(v, str):
        p = (folder / v) if not Path(v).is_absolute() else Path(v)
        try:
            data = load_toml(p)
        except ConfigError as exc:
            raise ConfigError(f"base: {exc}") from None
        data.setdefault("name", p.stem)
        return absolute_policy(data, p.parent)  # a policy file relative to the base file
    if isinstance(v, Mapping):
        return {k: (dict(x) if isinstance(x, Mapping) else x) for k, x in v.items()}
    raise ConfigError(f"base: must be a scenario file path or a [base] table, got {v!r}")


def _calibration(v: Any) -> CalibrationSpec:
    if not isinstance(v, Mapping):
        raise ConfigError("calibration: must be a table with volumes and kt_values")
    allowed = {"volumes", "kt_values"}
    extra = sorted(set(v) - allowed)
    if extra:
        raise ConfigError(f"calibration.{extra[0]}: unknown key; allowed keys are "
                          f"{', '.join(sorted(allowed))} (durations go in [base_overrides]: "
                          f"traffic.duration_s, traffic.warmup_s, end.max_time_s)")
    for req in ("volumes", "kt_values"):
        if req not in v:
            raise ConfigError(f"calibration.{req}: missing")
    vols, kts = v["volumes"], v["kt_values"]
    if not isinstance(vols, list) or not vols:
        raise ConfigError(f"calibration.volumes: must be a non-empty list, got {vols!r}")
    if not isinstance(kts, list) or not kts:
        raise ConfigError(f"calibration.kt_values: must be a non-empty list, got {kts!r}")
    volumes = []
    for k, n in enumerate(vols):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"calibration.volumes[{k}]: must be an integer >= 1, got {n!r}")
        volumes.append(n)
    values = []
    for k, x in enumerate(kts):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                or x < 0:
            raise ConfigError(f"calibration.kt_values[{k}]: must be a finite number >= 0, "
                              f"got {x!r}")
        values.append(float(x))
    for nm, seq in (("volumes", volumes), ("kt_values", values)):
        if len(set(seq)) != len(seq):
            raise ConfigError(f"calibration.{nm}: values must be distinct")
    return CalibrationSpec(tuple(volumes), tuple(values))


def calibration_config_name(volume: int, kt: float) -> str:
    return f"n{volume:02d}-kt{kt:g}"


def calibration_configs(cal: CalibrationSpec) -> tuple[ConfigSpec, ...]:
    """One configuration per (volume, fixed k_t): constant traffic of that volume."""
    out = []
    for n in cal.volumes:
        for k in cal.kt_values:
            out.append(ConfigSpec(calibration_config_name(n, k), (
                ("traffic.kind", "constant"), ("traffic.volume", n),
                ("kt.mode", "fixed"), ("kt.value", float(k)))))
    return tuple(out)


def _check_header(data: Mapping[str, Any], allowed: set[str] | frozenset[str], what: str,
                  default_name: str) -> tuple[str, str]:
    """The keys every study file shares: no unknown top-level key (one line naming it and
    the allowed ones), a valid ``name`` and a string ``description``."""
    extra = sorted(set(data) - set(allowed))
    if extra:
        raise ConfigError(f"{extra[0]}: unknown key for {what}; allowed keys are "
                          f"{', '.join(sorted(allowed))}")
    name = _check_name("name", data.get("name", default_name))
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError(f"description: must be a string, got {desc!r}")
    return name, desc


def resolved_base(data: Mapping[str, Any], folder: Path) -> dict[str, Any]:
    """A study file's base scenario with its ``base_overrides`` applied, validated and
    resolved (every option set; no ``seed``). Errors name ``base`` or
    ``base_overrides``."""
    if "base" not in data:
        raise ConfigError("base: missing; give a scenario file (base = \"../paper.toml\") or "
                          "a [base] table")
    base = _load_base(data["base"], folder)
    base_over = policy_relative_to(
        flatten_overrides(data.get("base_overrides", {}), "base_overrides"), folder)
    try:
        base = apply_overrides(base, base_over)
    except ConfigError as exc:
        raise ConfigError(f"base_overrides.{exc}") from None
    base.pop("seed", None)
    try:
        base = scenario_from_dict({**base, "seed": 1}).to_dict()
    except ConfigError as exc:
        where = "base_overrides" if str(exc).split(":", 1)[0] in base_over else "base"
        raise ConfigError(f"{where}.{exc}") from None
    base.pop("seed", None)
    return base


def parse_study(data: Mapping[str, Any], folder: str | Path = ".",
                    default_name: str = "study", source: str | None = None) -> Study:
    """Build and validate a comparison or calibration study, or the resolved form of a
    compiled kind (its run configurations, as ``study.resolved.toml`` holds them), from
    a parsed TOML mapping. Relative ``base`` paths are resolved against ``folder``.
    Every configuration's scenario is validated (seed 1)."""
    if not isinstance(data, Mapping):
        raise ConfigError("study: must be a table")
    kind = data.get("kind", "comparison")
    if kind not in STUDY_KINDS:
        raise ConfigError(f"kind: must be one of {', '.join(STUDY_KINDS)}; got {kind!r}")
    name, desc = _check_header(data, _TOP_KEYS[kind], f"a {kind} study", default_name)
    base = resolved_base(data, Path(folder))
    seeds = _seeds(data.get("seeds", 1))
    cal = None
    if kind == "calibration":
        if "calibration" not in data:
            raise ConfigError("calibration: missing; a calibration study needs "
                              "[calibration] volumes and kt_values")
        cal = _calibration(data["calibration"])
        n_cells = scenario_from_dict({**base, "seed": 1}).make_grid().n_cells
        for k, n in enumerate(cal.volumes):
            if n > n_cells:
                raise ConfigError(f"calibration.volumes[{k}]: {n} exceeds the grid's {n_cells} "
                                  f"cells (one aircraft per cell)")
        configs = calibration_configs(cal)
        reference = None
    else:
        raw = data.get("configs")
        if not isinstance(raw, Mapping) or not raw:
            raise ConfigError("configs: must hold at least one [configs.NAME] table")
        specs = []
        for cname, tbl in raw.items():
            _check_name(f"configs.{cname}", cname)
            over = policy_relative_to(flatten_overrides(tbl, f"configs.{cname}"), folder)
            specs.append(ConfigSpec(cname, tuple(over.items())))
        configs = tuple(specs)
        reference = data.get("reference")
        if reference is not None and reference not in {c.name for c in configs}:
            raise ConfigError(f"reference: must name one of the configurations "
                              f"({', '.join(c.name for c in configs)}), got {reference!r}")
    st = Study(name=name, base=base, seeds=seeds, configs=configs, kind=kind,
               reference=reference, description=desc, calibration=cal, source=source)
    for c in st.configs:
        st.scenario(c.name, st.seeds[0])
    return st


def dump_study(st: Study) -> str:
    """The resolved study as TOML (inline base, explicit seeds); :func:`read_study_dir` reads it."""
    lines = [f"# resolved study, written by hexbridge {__version__}"]
    if st.source:  # a comment line: a control character (newline) in the path would end it
        lines.append("# from " + re.sub(r"[\x00-\x1f\x7f]", "?", st.source))
    lines += [f"name = {toml_value(st.name)}", f"kind = {toml_value(st.kind)}"]
    if st.description:
        lines.append(f"description = {toml_value(st.description)}")
    lines.append(f"seeds = {toml_value(list(st.seeds))}")
    if st.reference:
        lines.append(f"reference = {toml_value(st.reference)}")
    lines += ["", "[base]"]
    for k, v in st.base.items():
        if not isinstance(v, Mapping):
            lines.append(f"{k} = {toml_value(v)}")
    for k, v in st.base.items():
        if isinstance(v, Mapping):
            lines += ["", f"[base.{k}]"]
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
    if st.kind == "calibration" and st.calibration is not None:
        lines += ["", "[calibration]",
                  f"volumes = {toml_value(list(st.calibration.volumes))}",
                  f"kt_values = {toml_value(list(st.calibration.kt_values))}"]
    else:
        for c in st.configs:
            lines += ["", f"[configs.{_toml_key(c.name)}]"]
            lines += [f"{_toml_key(k)} = {toml_value(v)}" for k, v in c.overrides]
    return "\n".join(lines) + "\n"


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else toml_value(k)


def read_study_dir(study_dir: str | Path) -> Study:
    """The study of a study folder, from its ``study.resolved.toml``."""
    d = Path(study_dir)
    p = d / STUDY_RESOLVED
    if not p.is_file():
        raise ConfigError(f"{d}: not a study folder (no {STUDY_RESOLVED}); run hexbridge study")
    return parse_study(load_toml(p), folder=d, default_name=d.name, source=str(p))
