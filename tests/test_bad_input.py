"""Bad input (issue 7): every scenario field validated, one-line errors naming the field.

A table of bad scenarios, each checked to raise ConfigError whose single-line
message names the offending key; a hypothesis fuzz of the TOML loader that must
never raise anything but ConfigError.
"""

from __future__ import annotations

import math
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexbridge.model.config import (
    SECTIONS,
    ConfigError,
    apply_overrides,
    load_scenario,
    parse_override,
    scenario_from_dict,
)

WALL = [[0, -2], [0, -1], [0, 0], [0, 1], [0, 2]]
PAIR = {"release_s": 0, "origin": [2, 0, 0], "dest": [-2, 0, 3]}

# (id, scenario mapping, the key the message must name)
BAD = [
    ("unknown-top-key", {"colour": "red"}, "colour"),
    ("unknown-section-key", {"kt": {"rangee": 5}}, "kt.rangee"),
    ("section-not-table", {"grid": 5}, "grid"),
    ("name-empty", {"name": ""}, "name"),
    ("name-with-slash", {"name": "../x"}, "name"),
    ("seed-negative", {"seed": -1}, "seed"),
    ("seed-float", {"seed": 1.5}, "seed"),
    ("rings-zero", {"grid": {"rings": 0}}, "grid.rings"),
    ("rings-string", {"grid": {"rings": "5"}}, "grid.rings"),
    ("rings-huge", {"grid": {"rings": 10_000}}, "grid.rings"),
    ("edge-zero", {"grid": {"edge_miles": 0}}, "grid.edge_miles"),
    ("edge-negative", {"grid": {"edge_miles": -2.5}}, "grid.edge_miles"),
    ("edge-nan", {"grid": {"edge_miles": math.nan}}, "grid.edge_miles"),
    ("edge-bool", {"grid": {"edge_miles": True}}, "grid.edge_miles"),
    ("closed-outside", {"grid": {"closed": [[9, 9]]}}, "grid.closed[0]"),
    ("closed-not-pair", {"grid": {"closed": [[1, 2, 3]]}}, "grid.closed[0]"),
    ("closed-disconnects", {"grid": {"rings": 2, "closed": WALL},
                            "traffic": {"kind": "pairs", "pairs": [PAIR]}}, "grid.closed"),
    ("u-scale-zero", {"grid": {"u_scale": [[0, 0, 0.0]]}}, "grid.u_scale[0][2]"),
    ("speed-zero", {"flight": {"speed_mph": 0}}, "flight.speed_mph"),
    ("speed-supersonic-net", {"flight": {"speed_mph": 5000}}, "flight.speed_mph"),
    ("step-zero", {"flight": {"step_s": 0}}, "flight.step_s"),
    ("step-longer-than-crossing", {"flight": {"step_s": 40}}, "flight.step_s"),
    ("t-hold-negative", {"holding": {"t_hold_s": -1}}, "holding.t_hold_s"),
    ("policy-unknown", {"holding": {"policy": "wait"}}, "holding.policy"),
    ("max-in-airspace-negative", {"holding": {"max_in_airspace": -3}},
     "holding.max_in_airspace"),
    ("kt-mode-unknown", {"kt": {"mode": "auto"}}, "kt.mode"),
    ("kt-negative", {"kt": {"mode": "fixed", "value": -1}}, "kt.value"),
    ("kt-slope-zero", {"kt": {"slope": 0}}, "kt.slope"),
    ("range-zero", {"kt": {"range_miles": 0}}, "kt.range_miles"),
    ("range-negative", {"kt": {"range_miles": -50}}, "kt.range_miles"),
    ("kt-update-below-step", {"kt": {"update_s": 0.5}}, "kt.update_s"),
    ("window-negative", {"routing": {"window_s": -1}}, "routing.window_s"),
    ("tau-zero", {"routing": {"tau_s": 0}}, "routing.tau_s"),
    ("min-arc-zero", {"routing": {"min_arc_cost": 0}}, "routing.min_arc_cost"),
    ("router-unknown", {"routing": {"router": "astar"}}, "routing.router"),
    ("view-unknown", {"routing": {"view": "sliding"}}, "routing.view"),
    ("traffic-kind-unknown", {"traffic": {"kind": "poisson"}}, "traffic.kind"),
    ("batches-lengths-differ", {"traffic": {"batch_sizes": [1, 2, 3],
                                            "batch_times_s": [0, 500]}},
     "traffic.batch_times_s"),
    ("batch-size-string", {"traffic": {"batch_sizes": ["4"], "batch_times_s": [0]}},
     "traffic.batch_sizes[0]"),
    ("batch-time-negative", {"traffic": {"batch_sizes": [4], "batch_times_s": [-5]}},
     "traffic.batch_times_s[0]"),
    ("releases-empty", {"traffic": {"kind": "releases", "releases_s": []}},
     "traffic.releases_s"),
    ("pairs-empty", {"traffic": {"kind": "pairs", "pairs": []}}, "traffic.pairs"),
    ("origin-not-boundary", {"traffic": {"kind": "pairs", "pairs": [
        {"release_s": 0, "origin": [0, 0, 1], "dest": [5, 0, 0]}]}}, "traffic.pairs[0].origin"),
    ("origin-edge-7", {"traffic": {"kind": "pairs", "pairs": [
        {"release_s": 0, "origin": [5, 0, 7], "dest": [-5, 0, 3]}]}}, "traffic.pairs[0].origin"),
    ("dest-equals-origin", {"traffic": {"kind": "pairs", "pairs": [
        {"release_s": 0, "origin": [5, 0, 0], "dest": [5, 0, 0]}]}}, "traffic.pairs[0].dest"),
    ("pair-missing-dest", {"traffic": {"kind": "pairs", "pairs": [
        {"release_s": 0, "origin": [5, 0, 0]}]}}, "traffic.pairs[0].dest"),
    ("pair-unknown-key", {"traffic": {"kind": "pairs", "pairs": [
        {**PAIR, "speed": 3}]}}, "traffic.pairs[0].speed"),
    ("volume-over-cells", {"traffic": {"kind": "constant", "volume": 500}}, "traffic.volume"),
    ("warmup-after-duration", {"traffic": {"kind": "constant", "warmup_s": 9000,
                                           "duration_s": 100}}, "traffic.warmup_s"),
    ("max-time-zero", {"end": {"max_time_s": 0}}, "end.max_time_s"),
    ("max-time-too-many-steps", {"end": {"max_time_s": 1e12}}, "end.max_time_s"),
    ("gridlock-zero", {"end": {"gridlock_s": 0}}, "end.gridlock_s"),
    ("gridlock-rule-removed", {"end": {"gridlock_rule": "progress"}}, "end.gridlock_rule"),
    ("stall-negative", {"end": {"stall_s": -1}}, "end.stall_s"),
    ("stall-inf", {"end": {"stall_s": float("inf")}}, "end.stall_s"),
    ("scope-unknown", {"holding": {"exclude_scope": "next"}}, "holding.exclude_scope"),
    ("tie-break-unknown", {"routing": {"tie_break": "first"}}, "routing.tie_break"),
    ("sample-zero", {"output": {"sample_s": 0}}, "output.sample_s"),
    ("fcd-not-bool", {"output": {"fcd": "yes"}}, "output.fcd"),
    ("summary-not-bool", {"output": {"summary": 1}}, "output.summary"),
]


def test_the_table_is_large_enough():
    assert len(BAD) >= 30
    assert len({b[0] for b in BAD}) == len(BAD)


@pytest.mark.parametrize("case,data,key", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_gives_one_line_naming_the_field(case, data, key):
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(data)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(key) or f" {key}" in msg or f"{key}:" in msg, msg


@pytest.mark.parametrize("text,key", [
    ("kt.nope=1", "kt.nope"),
    ("kt.range_miles=-1", "kt.range_miles"),
    ("nosuch.key=1", "nosuch.key"),
    ("kt=3", "kt"),
    ("a.b.c=1", "a.b.c"),
])
def test_bad_overrides_name_the_key(text, key):
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(apply_overrides({}, dict([parse_override(text)])))
    assert key in str(info.value)


def test_override_without_equals_sign():
    with pytest.raises(ConfigError, match="key=value"):
        parse_override("kt.mode")


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[kt\nmode = 'fixed'\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(bad)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError):
        load_scenario(binary)


def test_good_overrides_parse_as_toml_values():
    assert parse_override("routing.window_s=inf") == ("routing.window_s", math.inf)
    assert parse_override("kt.mode=fixed") == ("kt.mode", "fixed")
    assert parse_override("kt.value=3") == ("kt.value", 3)
    sc = scenario_from_dict(apply_overrides({}, {"routing.window_s": math.inf}))
    assert sc.routing.window_s == math.inf


# -- fuzzing the loader ---------------------------------------------------------------

KEYS = sorted({f.name for cls in SECTIONS.values() for f in cls.__dataclass_fields__.values()}
              | {"bogus", "name", "seed"})
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS), inner, max_size=4)),
    max_leaves=12)
sections = st.dictionaries(st.sampled_from(KEYS), values, max_size=5)
documents = st.dictionaries(st.sampled_from([*SECTIONS, "name", "seed", "bogus"]),
                            st.one_of(sections, values), max_size=6)


def _drop_none(obj):
    """TOML has no null: what a TOML file can hold."""
    if isinstance(obj, dict):
        return {k: _drop_none(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_drop_none(v) for v in obj if v is not None]
    return obj


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents)
def test_fuzzed_scenarios_raise_only_config_errors(doc):
    try:
        scenario_from_dict(_drop_none(doc))
    except ConfigError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="[]=.\"' \nabcdefgkmnorstuvwxyz0123456789_-+", max_size=80))
def test_fuzzed_toml_text_raises_only_config_errors(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("fuzz") / "s.toml"
    p.write_text(text, encoding="utf-8")
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        with pytest.raises(ConfigError, match="not valid TOML"):
            load_scenario(p)
        return
    try:
        load_scenario(p)
    except ConfigError as exc:
        assert "\n" not in str(exc)
