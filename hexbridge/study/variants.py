"""Comparison studies under named variants, the machinery the audit (its variants) and
the claims file (its forms) share: the studies they name, loaded and checked against one
shared base scenario (:func:`load_comparison_studies`), and the runs that serve every
study's configuration under every variant (:func:`plan_variant_runs`), one run per
distinct resolved scenario. How a variant combines with a configuration is
:data:`COMBINE_RULE` (docs/audit.md).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..model.config import ConfigError, apply_overrides, load_toml, scenario_from_dict
from ..results.spec import (
    ConfigSpec,
    Study,
    _check_name,
    _load_base,
    flatten_overrides,
    parse_study,
    policy_relative_to,
)

RUN_SEP = "+"  # run configuration = <variant>+<configuration>


def _resolved(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    d = scenario_from_dict({**apply_overrides(base, over), "seed": 1, "name": "x"}).to_dict()
    d.pop("seed", None)
    d.pop("name", None)
    return d


def _at(resolved: Mapping[str, Any], key: str) -> Any:
    sec, name = key.split(".", 1)
    return resolved.get(sec, {}).get(name)


def _load_comparisons(raw: Any, folder: Path) -> list[tuple[str, dict[str, Any], Path, str]]:
    """(key for errors, study data, folder of relative paths, source) of every study."""
    items: list[tuple[str, Any]]
    if isinstance(raw, list):
        items = [(f"comparisons[{k}]", v) for k, v in enumerate(raw)]
    elif isinstance(raw, Mapping):
        items = [(f"comparisons.{k}", {"name": k, **v} if isinstance(v, Mapping) else v)
                 for k, v in raw.items()]
    else:
        raise ConfigError("comparisons: must list study files, e.g. [\"discounting.toml\"], "
                          "or hold [comparisons.NAME] tables")
    if not items:
        raise ConfigError("comparisons: must name at least one study")
    out = []
    for key, v in items:
        if isinstance(v, str):
            p = Path(v) if Path(v).is_absolute() else folder / v
            try:
                data = load_toml(p)
            except ConfigError as exc:
                raise ConfigError(f"{key}: {exc}") from None
            data.setdefault("name", p.stem)
            out.append((key, data, p.parent, str(p.resolve())))
        elif isinstance(v, Mapping):
            out.append((key, dict(v), folder, ""))
        else:
            raise ConfigError(f"{key}: must be a study file path or a study table, got {v!r}")
    return out


StudyEntry = tuple[str, Study, dict[str, Any], str]  # (name, study, base_overrides, key)


def load_comparison_studies(raw: Any, folder: Path) -> tuple[list[StudyEntry], dict[str, Any]]:
    """The comparison studies an audit (or a claims file) names, validated, and their one
    shared base scenario (resolved, with its ``name``); ``raw`` is the file's list or table
    of studies, ``folder`` the folder its relative paths start from."""
    studies: list[StudyEntry] = []
    base0: dict[str, Any] | None = None
    base_key0 = ""
    for key, sdata, sfolder, ssrc in _load_comparisons(raw, folder):
        if sdata.get("kind", "comparison") != "comparison":
            raise ConfigError(f"{key}: must be a comparison study, got kind "
                              f"{sdata.get('kind')!r}")
        try:
            st = parse_study(sdata, folder=sfolder, default_name=str(sdata.get("name")),
                                 source=ssrc or None)
        except ConfigError as exc:
            raise ConfigError(f"{key}: {exc}") from None
        if st.reference is None:
            raise ConfigError(f"{key}: study {st.name} needs a reference configuration "
                              f"(reference = \"...\"): its comparisons are each "
                              f"configuration against it")
        if st.name in {s[0] for s in studies}:
            raise ConfigError(f"{key}: study name {st.name!r} is used twice")
        base = _load_base(sdata["base"], sfolder)
        base.pop("seed", None)
        base_name = base.pop("name", "base")
        norm = _resolved(base, {})
        if base0 is None:
            base0, base_key0 = {**norm, "name": base_name}, key
        elif {k: v for k, v in base0.items() if k != "name"} != norm:
            raise ConfigError(f"{key}: study {st.name} has another base scenario than "
                              f"{base_key0}; an audit's studies must share one base")
        bo = policy_relative_to(flatten_overrides(sdata.get("base_overrides", {}),
                                                  f"{key}.base_overrides"), sfolder)
        studies.append((st.name, st, bo, key))
    assert base0 is not None
    return studies, base0


def _study_configs(studies: list[StudyEntry], base_plain: Mapping[str, Any]
                   ) -> tuple[list[tuple[str, str, dict[str, Any], set[str]]],
                              list[dict[str, str]]]:
    """Each configuration's overrides (its study's base_overrides and its own) with the
    keys a variant must not replace, and every configuration-vs-reference comparison."""
    cfgs = []
    comparisons = []
    for sname, st, bo, _key in studies:
        ref_res = _resolved(base_plain, {**bo, **st.config(st.reference).override_dict})
        for c in st.configs:
            own = c.override_dict
            eff = {**bo, **own}
            protected: set[str] = set()
            if c.name != st.reference:
                res = _resolved(base_plain, eff)
                protected = {k for k in own if "." in k and _at(res, k) != _at(ref_res, k)}
                comparisons.append({"key": f"{sname}:{c.name}-vs-{st.reference}",
                                    "study": sname, "a": st.reference, "b": c.name,
                                    "label": f"{c.name} vs {st.reference}"})
            cfgs.append((sname, c.name, eff, protected))
    return cfgs, comparisons


def _with_variant(vname: str, vover: Mapping[str, Any], sname: str, cname: str,
                  eff: Mapping[str, Any], protected: set[str], notes: list[dict[str, Any]]
                  ) -> dict[str, Any]:
    """A configuration's overrides under a variant (the combine rule), noting every key
    the rule keeps or replaces."""
    over = dict(eff)
    for k, v in vover.items():
        if k in protected:
            notes.append({"variant": vname, "study": sname, "config": cname, "key": k,
                          "rule": "kept", "config_value": eff[k], "variant_value": v})
            continue
        if k in eff and eff[k] != v:
            notes.append({"variant": vname, "study": sname, "config": cname, "key": k,
                          "rule": "replaced", "config_value": eff[k], "variant_value": v})
        over[k] = v
    return over


def plan_variant_runs(studies: list[StudyEntry], base0: Mapping[str, Any],
                      variants: list[tuple[str, dict[str, Any]]], what: str = "variants"
                      ) -> tuple[dict[str, Any], list[ConfigSpec]]:
    """The plan of running every study's configurations under every variant, shared
    configurations once per variant, and the run configurations
    (``<variant>+<configuration>``). ``what`` names the variants' table in errors
    (``variants`` for an audit, ``forms`` for a claims file)."""
    base_plain = {k: v for k, v in base0.items() if k != "name"}
    cfgs, comparisons = _study_configs(studies, base_plain)
    run_configs: list[ConfigSpec] = []
    runs: dict[str, dict[str, str]] = {}
    unique: dict[str, list[str]] = {}
    notes: list[dict[str, Any]] = []
    for vname, vover in variants:
        try:
            _resolved(base_plain, vover)
        except ConfigError as exc:
            raise ConfigError(f"{what}.{vname}.{exc}") from None
        groups: dict[str, str] = {}
        used: set[str] = set()
        runs[vname] = {}
        unique[vname] = []
        for sname, cname, eff, protected in cfgs:
            over = _with_variant(vname, vover, sname, cname, eff, protected, notes)
            try:
                res = _resolved(base_plain, over)
            except ConfigError as exc:
                raise ConfigError(f"{what}.{vname}: with {sname}.{cname}: {exc}") from None
            sig = json.dumps(res, sort_keys=True, default=str)
            if sig not in groups:
                uname = cname if cname not in used else f"{sname}.{cname}"
                used.add(uname)
                rc = _check_name(f"{what}.{vname}", f"{vname}{RUN_SEP}{uname}")
                groups[sig] = rc
                unique[vname].append(uname)
                run_configs.append(ConfigSpec(rc, tuple(over.items())))
            runs[vname][f"{sname}:{cname}"] = groups[sig]
    plan = {
        "variants": [{"name": n, "overrides": o} for n, o in variants],
        "studies": [{"name": s, "reference": st.reference, "configs": st.config_names,
                     "description": st.description, "source": st.source or "",
                     "base_overrides": bo} for s, st, bo, _k in studies],
        "comparisons": comparisons,
        "runs": runs,
        "unique": unique,
        "notes": notes,
        "rule": COMBINE_RULE,
    }
    return plan, run_configs


COMBINE_RULE = (
    "A variant's overrides are applied on top of each configuration: the study's "
    "base_overrides and the configuration's own table, the variant winning, except the "
    "keys a configuration other than the study's reference sets in its own table to a "
    "value that differs from the reference's (the contrast the comparison is about, e.g. "
    "no-discount's routing.view = \"none\"): those the configuration keeps. Where the "
    "variant replaces a study's own setting, or a configuration keeps its key, the cell is "
    "marked and the note lists it.")
