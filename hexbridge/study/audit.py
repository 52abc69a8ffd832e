"""Sensitivity audits: the comparison studies of docs/model.md section 10 under named variants.

An audit file (``kind = "audit"``) names comparison studies and variants::

    name = "audit"
    kind = "audit"
    seeds = 15                                    # default: the first study's seeds
    comparisons = ["discounting.toml", "fixed-vs-adaptive.toml", "range.toml"]

    [variants.baseline]                           # no overrides: the defaults

    [variants.hold-whole-plan]
    "holding.exclude_scope" = "whole-plan"

An audit may name a claims file (``claims = "../claims/paper.toml"``): its claims are
then judged under every variant too (their configuration names must exist in the
audit's studies), and the audit report adds their verdict table, one column per variant.

``comparisons`` is a list of study files (relative to the audit file), or a table
``[comparisons.NAME]`` of study files (a string) or inline study tables (``base``,
``base_overrides``, ``configs``, ``reference``). Every study needs a ``reference``: its
comparisons are each other configuration against it. All studies share one base scenario.

How a variant combines with a study (one rule, applied everywhere): the variant's keys
are applied on top of the study's ``base_overrides`` and the configuration's own table
(the variant wins), except the keys a non-reference configuration sets in its own table
to a value that differs from its reference's: those are what the comparison is about
(``no-discount``'s ``routing.view = "none"``, ``fixed3``'s ``kt.mode`` and ``kt.value``,
``rs15``'s ``kt.range_miles``) and the configuration keeps them. Every key the rule keeps
or replaces is listed in the plan's ``notes`` (and in the report).

Configurations whose resolved scenarios are equal (adaptive k_t, R_s = 50 mi, W = 500 s
is in all three shipped studies) run once per variant. The audit compiles into one
:class:`~hexbridge.results.spec.Study` of kind ``audit`` whose configurations are
``<variant>+<configuration>``: the study executor runs, resumes and records it like any
study. The plan (variants, studies, comparisons, which run serves which study's
configuration under which variant, the notes) is ``Study.audit``, written to
``STUDY_DIR/audit.json``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..model.config import ConfigError, load_toml
from ..results.spec import Study, _check_header, _check_name, _seeds, flatten_overrides
from .kinds import StudyKind, register
from .variants import (  # noqa: F401 - importable from here as before
    COMBINE_RULE,
    RUN_SEP,
    StudyEntry,
    load_comparison_studies,
    plan_variant_runs,
)

AUDIT_PLAN = "audit.json"
AUDIT_KEYS = {"name", "kind", "description", "seeds", "comparisons", "variants", "claims"}
BASELINE = "baseline"


def _variants(raw: Any) -> list[tuple[str, dict[str, Any]]]:
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError("variants: must hold [variants.NAME] tables of overrides")
    out: list[tuple[str, dict[str, Any]]] = []
    for name, tbl in raw.items():
        _check_name(f"variants.{name}", name)
        if RUN_SEP in name:
            raise ConfigError(f"variants.{name}: must not contain {RUN_SEP!r}")
        over = flatten_overrides(tbl, f"variants.{name}")
        if name == BASELINE and over:
            raise ConfigError(f"variants.{BASELINE}: must have no overrides (it is the "
                              f"defaults), got {', '.join(over)}")
        if name != BASELINE and not over:
            raise ConfigError(f"variants.{name}: has no overrides; only {BASELINE} has none")
        out.append((name, over))
    if BASELINE not in {n for n, _ in out}:
        out.insert(0, (BASELINE, {}))
    return out


def _duplicate_variant(exc: ConfigError) -> ConfigError:
    """tomllib's "Cannot declare ('variants', 'x') twice" as a one-line error naming it."""
    m = re.search(r"Cannot declare \('variants', '([^']*)'\) twice(?: \(at (line \d+))?",
                  str(exc))
    if m:
        where = f" ({m.group(2)})" if m.group(2) else ""
        return ConfigError(f"variants.{m.group(1)}: duplicate variant name{where}")
    return exc


def load_audit_toml(path: Path) -> dict[str, Any]:
    try:
        return load_toml(path)
    except ConfigError as exc:
        raise _duplicate_variant(exc) from None


def audit_from_dict(data: Mapping[str, Any], folder: str | Path = ".",
                    default_name: str = "audit", source: str | None = None) -> Study:
    """Build and validate an audit (see the module docstring) as a Study of kind audit."""
    folder = Path(folder)
    name, desc = _check_header(data, AUDIT_KEYS, "an audit", default_name)
    if "comparisons" not in data:
        raise ConfigError("comparisons: missing; list the study files, e.g. comparisons = "
                          "[\"discounting.toml\", \"fixed-vs-adaptive.toml\", \"range.toml\"]")
    variants = _variants(data.get("variants"))
    studies, base0 = load_comparison_studies(data["comparisons"], folder)
    seeds = _seeds(data["seeds"]) if "seeds" in data else studies[0][1].seeds
    plan, run_configs = plan_variant_runs(studies, base0, variants)
    if "claims" in data:  # the verdicts of a claims file, one column per variant
        from .claims import claims_for_audit

        plan.update(claims_for_audit(data["claims"], folder, studies))
    return Study(name=name, base={**base0}, seeds=tuple(seeds), configs=tuple(run_configs),
                 kind="audit", reference=None, description=desc, source=source, audit=plan)


def is_audit_data(data: Mapping[str, Any]) -> bool:
    """An audit file as written (with variants and comparisons), not its resolved form."""
    return data.get("kind") == "audit" and ("comparisons" in data or "variants" in data)


KIND = register(StudyKind("audit", compiles=lambda data: "configs" not in data,
                          from_dict=audit_from_dict))
