"""Scenario files: TOML loaded into frozen, validated dataclasses.

Every key is checked: an unknown key, a wrong type or a value out of range is a
:class:`ConfigError` whose message names the key (``kt.range_miles``) and what
is allowed. ``--set key=value`` overrides use the same dotted names.

Each section of a scenario file is one module of this package, holding the
section's dataclass and the function that validates it: :mod:`.grid`,
:mod:`.flight`, :mod:`.holding`, :mod:`.kt`, :mod:`.routing`, :mod:`.traffic`,
:mod:`.fleet`, :mod:`.end` and :mod:`.output`. :mod:`.scenario` puts them together
(:class:`Scenario`), :mod:`.loader` reads files and overrides, :mod:`.toml_io` reads
and writes TOML, :mod:`.values` holds the checkers the sections share.
"""

from ...errors import ConfigError
from .loader import (
    absolute_policy,
    apply_overrides,
    load_overrides,
    load_scenario,
    parse_override,
    scenario_from_dict,
)
from .scenario import SECTIONS, Scenario
from .toml_io import dump_toml, load_toml, toml_value

__all__ = [
    "SECTIONS",
    "ConfigError",
    "Scenario",
    "absolute_policy",
    "apply_overrides",
    "dump_toml",
    "load_overrides",
    "load_scenario",
    "load_toml",
    "parse_override",
    "scenario_from_dict",
    "toml_value",
]
