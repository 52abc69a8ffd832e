"""The ``[kt]`` section (docs/model.md section 8, docs/policies.md): the traffic-following
factor k_t, fixed, adaptive on the curve of the density within ``range_miles``, or set by
a policy (``mode = "policy"``, ``policy`` naming it, ``[kt.params]`` its constructor's
keyword arguments)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ...errors import ConfigError
from .values import choice, nonneg, number, positive

MODES = ("adaptive", "fixed", "policy")


@dataclass(frozen=True)
class KtConfig:
    mode: str = "adaptive"  # adaptive | fixed | policy
    value: float = 0.0  # k_t in fixed mode
    k_max: float = 6.024
    slope: float = 0.0005
    intercept: float = 15.193
    update_s: float = 100.0
    range_miles: float = 50.0
    policy: str = ""  # mode = "policy": entry-point name, package.module:Class, file.py:Class
    params: dict[str, Any] = field(default_factory=dict, hash=False)


def valid_kt(kt: KtConfig, step: float) -> KtConfig:
    mode = choice("kt.mode", kt.mode, MODES)
    # the publication's fixed k_t (>= 0); a policy may return any finite k_t
    value = nonneg("kt.value", kt.value)
    k_max = nonneg("kt.k_max", kt.k_max)
    slope = positive("kt.slope", kt.slope)
    intercept = number("kt.intercept", kt.intercept)
    if math.isinf(intercept):
        raise ConfigError(f"kt.intercept: must be finite, got {kt.intercept!r}")
    kt_update = positive("kt.update_s", kt.update_s)
    if kt_update < step:
        raise ConfigError(f"kt.update_s: must be >= flight.step_s ({step:g}), got {kt_update:g}")
    kt_range = positive("kt.range_miles", kt.range_miles)
    policy, params = _valid_policy(mode, kt.policy, kt.params)
    return KtConfig(mode, value, k_max, slope, intercept, kt_update, kt_range, policy, params)


def _valid_policy(mode: str, policy: Any, params: Any) -> tuple[str, dict[str, Any]]:
    if not isinstance(policy, str):
        raise ConfigError(f"kt.policy: must be a string (a registered name, "
                          f"package.module:Class or file.py:Class), got {policy!r}")
    if not isinstance(params, Mapping):
        raise ConfigError(f"kt.params: must be a table of the policy's params, got {params!r}")
    for key in params:
        if not isinstance(key, str) or not key.isidentifier():
            raise ConfigError(f"kt.params.{key}: must be a Python identifier (a keyword "
                              f"argument of the policy's constructor)")
    if mode != "policy":
        if policy:
            raise ConfigError(f"kt.policy: only with kt.mode = \"policy\" (kt.mode is "
                              f"{mode!r}); kt.mode = \"fixed\" and \"adaptive\" are the "
                              f"policies fixed and curve")
        if params:
            raise ConfigError(f"kt.params: only with kt.mode = \"policy\" (kt.mode is {mode!r})")
        return "", {}
    if not policy.strip():
        raise ConfigError("kt.policy: missing; kt.mode = \"policy\" needs kt.policy, a "
                          "registered name (hexbridge policies), package.module:Class or "
                          "file.py:Class")
    name, sep, cls = policy.rpartition(":")
    if sep and not (name and cls.isidentifier()):
        raise ConfigError(f"kt.policy: must be NAME, package.module:Class or file.py:Class, "
                          f"got {policy!r}")
    return policy, dict(params)
