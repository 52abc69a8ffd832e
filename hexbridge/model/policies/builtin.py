"""The publication's two laws as policies: ``fixed`` (``kt.mode = "fixed"``) and
``curve`` (``kt.mode = "adaptive"``), registered under the entry-point group
``hexbridge.policies`` like any researcher's own (docs/policies.md)."""

from __future__ import annotations

from ..kt import KtCurve


class Fixed:
    """The same k_t for every aircraft at every update (the publication's fixed k_t)."""

    uses_density = False  # needs no count, area or density: updates need no positions

    def __init__(self, value: float = 0.0):
        self.value = float(value)

    def kt(self, obs) -> float:
        return self.value


class Curve:
    """The publication's sigmoid of the density in range (its adaptive k_t).

    k_t = k_max / (1 + exp(-(rho / slope - intercept))), rho in aircraft per sq mi."""

    def __init__(self, k_max: float = 6.024, slope: float = 0.0005, intercept: float = 15.193):
        self.curve = KtCurve(float(k_max), float(slope), float(intercept))

    def kt(self, obs) -> float:
        return float(self.curve(obs.rho))
