"""The ``[routing]`` section (docs/model.md sections 3, 4): the pattern map's view,
the arc costs' floor, the router and the tie-break."""

from __future__ import annotations

from dataclasses import dataclass

from .values import choice, nonneg, positive


@dataclass(frozen=True)
class RoutingConfig:
    view: str = "windowed"  # windowed | decayed | none
    window_s: float = 500.0
    tau_s: float = 500.0
    min_arc_cost: float = 0.01
    router: str = "hexbridge"  # hexbridge | sumo
    # docs/model.md section 4: equal-cost first exits, a seeded uniform draw or the lowest edge
    tie_break: str = "random"  # random | lowest-edge


def valid_routing(ro: RoutingConfig) -> RoutingConfig:
    view = choice("routing.view", ro.view, ("windowed", "decayed", "none"))
    window = nonneg("routing.window_s", ro.window_s, finite=False)
    tau = positive("routing.tau_s", ro.tau_s)
    mac = positive("routing.min_arc_cost", ro.min_arc_cost)
    router = choice("routing.router", ro.router, ("hexbridge", "sumo"))
    tie_break = choice("routing.tie_break", ro.tie_break, ("random", "lowest-edge"))
    return RoutingConfig(view, window, tau, mac, router, tie_break)
