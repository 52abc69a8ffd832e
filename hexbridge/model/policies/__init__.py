"""Policies: the traffic-following law as a plug-in (docs/policies.md). Engine-free.

A policy is a class whose constructor takes the scenario's ``[kt.params]`` and whose
``kt(obs)`` sets an aircraft's k_t from an :class:`Observation`; an optional
``following(share, kt)`` replaces the cost's traffic term ``kt * share``. The
publication's laws are the built-ins ``fixed`` and ``curve`` (:mod:`.builtin`);
:mod:`.loading` finds and constructs a policy, :mod:`.calls` calls it and checks what
it returns.
"""

from .builtin import Curve, Fixed
from .calls import (
    call_following,
    call_kt,
    following_costs,
    following_hold_costs,
    shares,
)
from .loading import (
    BUILTINS,
    GROUP,
    LoadedPolicy,
    absolute_spec,
    find_class,
    is_file_spec,
    load_policy,
    params_of,
    registered,
    spec_of,
)
from .observation import FIELDS, POLICY_STREAM, Observation, aircraft_rng

__all__ = [
    "BUILTINS", "FIELDS", "GROUP", "POLICY_STREAM", "Curve", "Fixed", "LoadedPolicy",
    "Observation", "absolute_spec", "aircraft_rng", "call_following", "call_kt",
    "find_class", "following_costs", "following_hold_costs", "is_file_spec",
    "load_policy", "params_of", "registered", "shares", "spec_of",
]
