"""Scenario files read: a TOML mapping checked key by key into a :class:`Scenario`,
``--set key=value`` overrides and override files."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from ...errors import ConfigError
from .scenario import SECTIONS, Scenario, validate
from .toml_io import load_toml

# keys that existed once: what to use instead
REMOVED_KEYS: dict[str, dict[str, str]] = {
    "end": {"gridlock_rule": "removed; the stall rule replaces it: end.stall_s (seconds "
                             "without an aircraft entering or leaving the airspace; status "
                             "'stalled'; 0 = off) ends livelocks, end.gridlock_s gridlocks"},
}


def _section(cls: type, data: Any, prefix: str) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix}: must be a table, got {type(data).__name__}")
    names = {f.name for f in fields(cls)}
    for key in sorted(set(data) & set(REMOVED_KEYS.get(prefix, {}))):
        raise ConfigError(f"{prefix}.{key}: {REMOVED_KEYS[prefix][key]}")
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"{prefix}.{unknown[0]}: unknown key; allowed keys are {', '.join(sorted(names))}"
        )
    return cls(**dict(data))


def scenario_from_dict(data: Mapping[str, Any]) -> Scenario:
    """Build and validate a :class:`Scenario` from a parsed TOML mapping."""
    if not isinstance(data, Mapping):
        raise ConfigError("scenario: must be a table")
    top = {"name", "seed", *SECTIONS}
    unknown = sorted(set(data) - top)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key; allowed keys are {', '.join(sorted(top))}")
    kwargs: dict[str, Any] = {}
    for key in ("name", "seed"):
        if key in data:
            kwargs[key] = data[key]
    for sec, cls in SECTIONS.items():
        if sec in data:
            kwargs[sec] = _section(cls, data[sec], sec)
    return validate(Scenario(**kwargs))


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` (value in TOML syntax; bare words are strings)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: must be key=value, e.g. kt.mode=fixed")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set {text!r}: key is empty")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Return a copy of ``data`` with dotted-key overrides applied (``kt.mode``: "fixed")."""
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    for key, value in overrides.items():
        parts = key.split(".")
        if len(parts) == 1:
            if parts[0] not in {"name", "seed"}:
                raise ConfigError(f"{key}: unknown key; top-level keys are name, seed, "
                                  f"and sections {', '.join(SECTIONS)}")
            out[parts[0]] = value
        elif len(parts) == 2:
            sec, name = parts
            if sec not in SECTIONS:
                raise ConfigError(f"{key}: unknown section {sec!r}; sections are "
                                  f"{', '.join(SECTIONS)}")
            tbl = out.setdefault(sec, {})
            if not isinstance(tbl, dict):
                raise ConfigError(f"{sec}: must be a table")
            tbl[name] = value
        elif len(parts) == 3 and parts[:2] == ["kt", "params"]:  # a policy's param
            tbl = out.setdefault("kt", {})
            if not isinstance(tbl, dict):
                raise ConfigError("kt: must be a table")
            params = tbl.get("params", {})
            if not isinstance(params, Mapping):
                raise ConfigError("kt.params: must be a table of the policy's params")
            tbl["params"] = {**params, parts[2]: value}
        else:
            raise ConfigError(f"{key}: keys are section.name (e.g. kt.mode) or "
                              f"kt.params.NAME")
    return out


def absolute_policy(data: Mapping[str, Any], folder: str | Path) -> dict[str, Any]:
    """A copy of scenario data whose ``kt.policy``, if it names a file with a relative
    path, names it relative to ``folder`` (the scenario file's), as an absolute path."""
    from ..policies.loading import absolute_spec

    out = dict(data)
    kt = out.get("kt")
    if isinstance(kt, Mapping) and "policy" in kt:
        out["kt"] = {**kt, "policy": absolute_spec(kt["policy"], folder)}
    return out


def load_overrides(path: str | Path) -> dict[str, Any]:
    """Dotted-key overrides from a TOML file of sections, e.g. the ``[kt]`` table that
    ``hexbridge calibrate`` writes (``kt-fit.toml``): ``{"kt.k_max": ..., ...}``. The keys
    are checked when the scenario is validated."""
    out: dict[str, Any] = {}
    for key, value in load_toml(path).items():
        if isinstance(value, Mapping):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None,
                  seed: int | None = None) -> Scenario:
    """Load, override and validate a scenario file."""
    data = load_toml(path)
    data.setdefault("name", Path(path).stem)
    data = absolute_policy(apply_overrides(data, dict(overrides or {})), Path(path).parent)
    if seed is not None:
        data["seed"] = seed
    return scenario_from_dict(data)
