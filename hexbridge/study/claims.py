"""Claims files: what a publication says, stated as data, and the runs that judge it.

A claims file (``kind = "claims"``) names comparison studies, the forms the claims are
judged in (named sets of overrides, like an audit's variants), the planned looks and
the claims themselves::

    name = "paper-claims"
    kind = "claims"
    studies = ["../studies/discounting.toml", "../studies/fixed-vs-adaptive.toml"]
    looks = [15, 30, 60, 120]          # seeds at each planned look; the first is the default
    period_end_s = 12000               # end of the measures' time-averages (s)

    [forms.published]                  # no overrides: the profile as written
    [forms.limited]
    "holding.max_in_airspace" = 40

    [[claims]]
    id = "discounting-travel"
    says = "discounting the map lowers travel time"
    measure = "travel"                 # travel, congestion or entropy
    expected = "< 0"                   # < 0, > 0, <= 0, >= 0 or "within 5%"
    figure = -0.18                     # optional: the publication's effect (b/a - 1)
    figure_p = 2.19e-13                # optional: the publication's p-value
    comparisons = [["w500", "no-discount"]]          # [b, a]: the effect is b/a - 1

A comparison may also be a table that sets its own expected sign,
``{b = "fixed0", a = "fixed3", expected = "> 0"}``. A claim with
``expected = "never decreases"`` (measure ``entropy``, no comparisons) is about every run
of every configuration: its cumulative entropy series never falls.

Configurations are named as in their study (``w500``) or, where two studies use the same
name, as ``study:config``. The file compiles into one study, as an audit does: every
study's configurations under every form, shared ones once per form, run configurations
``<form>+<configuration>``. Its plan (the audit plan with ``forms`` as variants, plus the
claims, looks and period) is ``Study.audit``, written to ``STUDY_DIR/claims.json``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..model.config import ConfigError
from ..results.spec import Study, _check_header, _check_name, flatten_overrides, parse_looks
from .kinds import StudyKind, register
from .variants import RUN_SEP, load_comparison_studies, plan_variant_runs

CLAIMS_PLAN = "claims.json"
CLAIMS_KEYS = {"name", "kind", "description", "studies", "forms", "looks", "period_end_s",
               "claims"}
CLAIM_KEYS = {"id", "says", "measure", "expected", "figure", "figure_p", "comparisons"}
COMPARISON_KEYS = {"b", "a", "expected"}
MEASURE_NAMES = ("travel", "congestion", "entropy")
NEVER_DECREASES = "never decreases"
_SIGNS = {"<0": "<0", ">0": ">0", "<=0": "<=0", ">=0": ">=0"}
_WITHIN = re.compile(r"^within\s*(?:\+-|±)?\s*([0-9]*\.?[0-9]+)\s*%$")
EXPECTED_HELP = '"< 0", "> 0", "<= 0", ">= 0", "within X%" or "never decreases"'


def parse_expected(v: Any, key: str) -> tuple[str, float | None]:
    """(``<0``, ``>0``, ``<=0``, ``>=0``, ``within`` or ``never-decreases``; the tolerance
    of ``within`` as a fraction, else None) of an ``expected`` value as written."""
    if not isinstance(v, str):
        raise ConfigError(f"{key}: must be one of {EXPECTED_HELP}, got {v!r}")
    t = v.strip().lower()
    if t == NEVER_DECREASES:
        return "never-decreases", None
    compact = t.replace(" ", "")
    if compact in _SIGNS:
        return _SIGNS[compact], None
    m = _WITHIN.match(t)
    if m and float(m.group(1)) > 0:
        return "within", float(m.group(1)) / 100.0
    raise ConfigError(f"{key}: must be one of {EXPECTED_HELP}, got {v!r}")


def _forms(raw: Any) -> list[tuple[str, dict[str, Any]]]:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError("forms: must hold at least one [forms.NAME] table of overrides "
                          "([forms.published] with none is the profile as written)")
    out: list[tuple[str, dict[str, Any]]] = []
    for name, tbl in raw.items():
        _check_name(f"forms.{name}", name)
        if RUN_SEP in name:
            raise ConfigError(f"forms.{name}: must not contain {RUN_SEP!r}")
        over = flatten_overrides(tbl, f"forms.{name}")
        for other, oover in out:
            if oover == over:
                raise ConfigError(f"forms.{name}: has the same overrides as forms.{other}")
        out.append((name, over))
    return out


def _period(raw: Any) -> float:
    if raw is None:
        return 12_000.0
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw) \
            or raw <= 0:
        raise ConfigError(f"period_end_s: must be a number of seconds > 0, got {raw!r}")
    return float(raw)


def _config_index(studies: list[tuple[str, Study, dict[str, Any], str]]) -> dict[str, str]:
    """Every name a claim may use for a configuration -> ``study:config``: the qualified
    name always, the plain one where one study alone has it."""
    seen: dict[str, list[str]] = {}
    for sname, st, _bo, _k in studies:
        for c in st.config_names:
            seen.setdefault(c, []).append(f"{sname}:{c}")
    out = {q: q for qs in seen.values() for q in qs}
    out.update({c: qs[0] for c, qs in seen.items() if len(qs) == 1})
    return out


def _config(name: Any, index: Mapping[str, str], key: str) -> str:
    if not isinstance(name, str) or name not in index:
        known = sorted(k for k in index if ":" not in k)
        raise ConfigError(f"{key}: unknown configuration {name!r}; the studies have "
                          f"{', '.join(known)} (or study:config)")
    return index[name]


def _comparison(raw: Any, key: str, index: Mapping[str, str], expected: tuple[str, float | None]
                ) -> dict[str, Any]:
    if isinstance(raw, list | tuple):
        if len(raw) != 2:
            raise ConfigError(f"{key}: must be [b, a] (the effect is b/a - 1), got {raw!r}")
        b, a, exp = raw[0], raw[1], expected
    elif isinstance(raw, Mapping):
        extra = sorted(set(raw) - COMPARISON_KEYS)
        if extra:
            raise ConfigError(f"{key}.{extra[0]}: unknown key; allowed keys are "
                              f"{', '.join(sorted(COMPARISON_KEYS))}")
        for k in ("b", "a"):
            if k not in raw:
                raise ConfigError(f"{key}.{k}: missing; a comparison is b vs a")
        b, a = raw["b"], raw["a"]
        exp = parse_expected(raw["expected"], f"{key}.expected") if "expected" in raw \
            else expected
    else:
        raise ConfigError(f"{key}: must be [b, a] or {{b = ..., a = ..., expected = ...}}, "
                          f"got {raw!r}")
    if exp[0] == "never-decreases":
        raise ConfigError(f"{key}.expected: \"{NEVER_DECREASES}\" is for a claim without "
                          f"comparisons")
    qb, qa = _config(b, index, f"{key}.b"), _config(a, index, f"{key}.a")
    if qb == qa:
        raise ConfigError(f"{key}: compares {b!r} with itself")
    return {"b": qb, "a": qa, "expected": exp[0], "tolerance": exp[1]}


def _figure(c: Mapping[str, Any], k: str, key: str) -> float | None:
    v = c.get(k)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{key}.{k}: must be a number, got {v!r}")
    if k == "figure_p" and not 0 <= v <= 1:
        raise ConfigError(f"{key}.{k}: must be a p-value in [0, 1], got {v!r}")
    if k == "figure" and v <= -1:
        raise ConfigError(f"{key}.{k}: must be a relative effect b/a - 1 > -1, got {v!r}")
    return float(v)


def _claim(c: Any, k: int, index: Mapping[str, str], ids: set[str]) -> dict[str, Any]:
    key = f"claims[{k}]"
    if not isinstance(c, Mapping):
        raise ConfigError(f"{key}: must be a [[claims]] table, got {c!r}")
    extra = sorted(set(c) - CLAIM_KEYS)
    if extra:
        raise ConfigError(f"{key}.{extra[0]}: unknown key; allowed keys are "
                          f"{', '.join(sorted(CLAIM_KEYS))}")
    cid = _check_name(f"{key}.id", c.get("id"))
    key = f"claims.{cid}"
    if cid in ids:
        raise ConfigError(f"{key}: duplicate claim id")
    says = c.get("says", "")
    if not isinstance(says, str):
        raise ConfigError(f"{key}.says: must be a string, got {says!r}")
    measure = c.get("measure")
    if measure not in MEASURE_NAMES:
        raise ConfigError(f"{key}.measure: must be one of {', '.join(MEASURE_NAMES)}, got "
                          f"{measure!r}")
    if "expected" not in c:
        raise ConfigError(f"{key}.expected: missing; one of {EXPECTED_HELP}")
    expected = parse_expected(c["expected"], f"{key}.expected")
    raw = c.get("comparisons")
    if expected[0] == "never-decreases":
        if measure != "entropy":
            raise ConfigError(f"{key}.measure: \"{NEVER_DECREASES}\" is a claim about the "
                              f"entropy series; must be entropy, got {measure!r}")
        if raw:
            raise ConfigError(f"{key}.comparisons: a \"{NEVER_DECREASES}\" claim covers "
                              f"every run; give no comparisons")
        comps: list[dict[str, Any]] = []
    else:
        if not isinstance(raw, list) or not raw:
            raise ConfigError(f"{key}.comparisons: must list at least one [b, a] pair")
        comps = [_comparison(x, f"{key}.comparisons[{j}]", index, expected)
                 for j, x in enumerate(raw)]
        pairs = [(x["b"], x["a"]) for x in comps]
        if len(set(pairs)) != len(pairs):
            raise ConfigError(f"{key}.comparisons: lists a comparison twice")
    return {"id": cid, "says": says, "measure": measure, "expected": expected[0],
            "tolerance": expected[1], "figure": _figure(c, "figure", key),
            "figure_p": _figure(c, "figure_p", key), "comparisons": comps}


def parse_claims(raw: Any, studies: list[tuple[str, Study, dict[str, Any], str]]
                 ) -> list[dict[str, Any]]:
    """The ``[[claims]]`` tables of a claims file, validated against the configurations
    of ``studies`` (as :func:`~hexbridge.study.audit.load_comparison_studies` gives
    them): one dict per claim, configurations as ``study:config``."""
    if not isinstance(raw, list) or not raw:
        raise ConfigError("claims: must hold at least one [[claims]] table")
    index = _config_index(studies)
    ids: set[str] = set()
    claims = []
    for k, c in enumerate(raw):
        claims.append(_claim(c, k, index, ids))
        ids.add(claims[-1]["id"])
    return claims


def claims_for_audit(path: Any, folder: Path,
                     studies: list[tuple[str, Study, dict[str, Any], str]]) -> dict[str, Any]:
    """The claims of the claims file an audit names (``claims = "..."``, relative to the
    audit file), judged on the audit's own studies: its configuration names must exist
    there. Returns the plan's additions: ``claims``, ``claims_source``, ``period_end_s``
    (the claims file's studies, forms and looks are not used: the audit's variants are
    the columns and its seeds one look)."""
    from ..model.config import load_toml

    if not isinstance(path, str) or not path:
        raise ConfigError(f"claims: must be the path of a claims file, got {path!r}")
    p = Path(path) if Path(path).is_absolute() else folder / path
    try:
        data = load_toml(p)
    except ConfigError as exc:
        raise ConfigError(f"claims: {exc}") from None
    if data.get("kind") != "claims":
        raise ConfigError(f"claims: {p} is not a claims file (kind = \"claims\")")
    try:
        claims = parse_claims(data.get("claims"), studies)
        period = _period(data.get("period_end_s"))
    except ConfigError as exc:
        raise ConfigError(f"claims: {p.name}: {exc} (in the audit's studies)") from None
    return {"claims": claims, "claims_source": str(p.resolve()), "period_end_s": period}


def claims_from_dict(data: Mapping[str, Any], folder: str | Path = ".",
                     default_name: str = "claims", source: str | None = None) -> Study:
    """Build and validate a claims file (see the module docstring) as a Study of kind
    claims; every error is one line naming the key."""
    folder = Path(folder)
    name, desc = _check_header(data, CLAIMS_KEYS, "a claims file", default_name)
    if "studies" not in data:
        raise ConfigError("studies: missing; list the comparison study files whose "
                          "configurations the claims compare")
    forms = _forms(data.get("forms"))
    looks = parse_looks(data.get("looks"), (15,), "[15, 30, 60, 120]")
    period = _period(data.get("period_end_s"))
    studies, base0 = load_comparison_studies(data["studies"], folder)
    claims = parse_claims(data.get("claims"), studies)
    plan, run_configs = plan_variant_runs(studies, base0, forms, what="forms")
    plan.update({"forms": [f for f, _ in forms], "claims": claims, "looks": list(looks),
                 "period_end_s": period})
    seeds = tuple(range(1, looks[0] + 1))
    return Study(name=name, base={**base0}, seeds=seeds, configs=tuple(run_configs),
                 kind="claims", reference=None, description=desc, source=source, audit=plan)


def is_claims_data(data: Mapping[str, Any]) -> bool:
    """A claims file as written (with claims), not its resolved form."""
    return data.get("kind") == "claims" and ("claims" in data or "studies" in data)


def run_config(plan: Mapping[str, Any], form: str, config: str) -> str:
    """The run configuration that serves ``config`` (``study:config``) in ``form``."""
    return plan["runs"][form][config]


KIND = register(StudyKind("claims", compiles=lambda data: "configs" not in data,
                          from_dict=claims_from_dict))
