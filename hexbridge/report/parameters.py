"""The scenario a run ran, as a short table for its report: k_t, the routing view (W),
the density range R_s, the holds, the limits, the traffic and the end rules, each with
the configuration key it comes from. Read from the run's ``config.resolved.toml`` (a
dict), so that the page says what was run without the reader opening the file."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import pandas as pd


def _num(v: Any, unit: str = "") -> str:
    x = float(v) if v is not None else math.nan
    if math.isnan(x):
        return "?"
    if math.isinf(x):
        return "infinity"
    s = f"{x:,.0f}" if x == int(x) and abs(x) >= 1 else f"{x:g}"
    return f"{s} {unit}".rstrip()


def _policy(rec: Mapping[str, Any]) -> str:
    """The policy's record (docs/policies.md): name, params, origin, source hash."""
    params = ", ".join(f"{k} = {v!r}" for k, v in dict(rec.get("params", {})).items())
    return (f"{rec.get('name', '?')} ({params or 'no params'}); from {rec.get('origin', '?')}"
            f"; source sha256 {str(rec.get('source_sha256', ''))[:12] or '?'}")


def _kt(kt: Mapping[str, Any]) -> str:
    if kt.get("mode") == "policy":
        return (f"policy {kt.get('policy', '?')}: see the policy row; set every "
                f"{_num(kt.get('update_s'), 's')}")
    if kt.get("mode") == "fixed":
        return f"fixed, k_t = {_num(kt.get('value', 0.0))}"
    return (f"adaptive: k_t = k_max / (1 + exp(-(rho / slope - intercept))), "
            f"k_max = {_num(kt.get('k_max'))}, slope = {_num(kt.get('slope'))}, "
            f"intercept = {_num(kt.get('intercept'))}; set every "
            f"{_num(kt.get('update_s'), 's')}")


def _view(ro: Mapping[str, Any]) -> str:
    view = ro.get("view")
    if view == "windowed":
        return f"windowed, W = {_num(ro.get('window_s'), 's')}"
    if view == "decayed":
        return f"decayed, tau = {_num(ro.get('tau_s'), 's')}"
    if view is None:
        return "?"
    return "none (cumulative map, W = infinity)"


def _range(kt: Mapping[str, Any], h: Mapping[str, Any]) -> str:
    r = _num(kt.get("range_miles", math.nan), "mi")
    if kt.get("mode") == "fixed" and not float(h.get("max_density_at_origin", 0.0) or 0.0):
        return f"{r} (not used: fixed k_t)"
    return r


def _limits(h: Mapping[str, Any]) -> str:
    parts = []
    if int(h.get("max_in_airspace", 0) or 0) > 0:
        parts.append(f"at most {int(h['max_in_airspace'])} aircraft in the airspace")
    if float(h.get("max_density_at_origin", 0.0) or 0.0) > 0:
        parts.append(f"entry waits at a density >= {_num(h['max_density_at_origin'])} "
                     f"aircraft / sq mi within R_s of the origin")
    return "; ".join(parts) or "none"


def _traffic(tr: Mapping[str, Any]) -> str:
    kind = tr.get("kind", "?")
    if kind == "batches":
        sizes = list(tr.get("batch_sizes", []))
        return f"batches: {len(sizes)} batches, {sum(sizes)} aircraft"
    if kind == "constant":
        return (f"constant: {tr.get('volume')} aircraft kept in the airspace for "
                f"{_num(tr.get('duration_s'), 's')}")
    if kind == "pairs":
        return f"pairs: {len(tr.get('pairs', []))} given origin-destination pairs"
    return f"{kind}: {len(tr.get('releases_s', []))} releases"


def _end(end: Mapping[str, Any]) -> str:
    stall = float(end.get("stall_s", math.nan))
    return (f"at {_num(end.get('max_time_s', math.nan), 's')}; gridlock after "
            f"{_num(end.get('gridlock_s', math.nan), 's')} without a cell change; "
            + (f"stalled after {_num(stall, 's')} without an entry or exit" if stall != 0
               else "no stall rule"))


def scenario_parameters(cfg: Mapping[str, Any]) -> pd.DataFrame:
    """One row per parameter (``parameter``, ``value``, ``key``) of a resolved scenario
    dict (``config.resolved.toml``); a missing section gives empty values, not an error."""
    g, kt = cfg.get("grid", {}), cfg.get("kt", {})
    ro, h = cfg.get("routing", {}), cfg.get("holding", {})
    fl, tr, end = cfg.get("flight", {}), cfg.get("traffic", {}), cfg.get("end", {})
    classes = cfg.get("fleet", {}).get("classes", [])
    rows = [
        ("grid", f"{g.get('rings', '?')} rings, edge {_num(g.get('edge_miles', math.nan), 'mi')}"
                 + (f", {len(g['closed'])} cells closed" if g.get("closed") else ""),
         "grid.rings, grid.edge_miles, grid.closed"),
        ("k_t", _kt(kt), "kt.mode, kt.value" if kt.get("mode") == "fixed"
         else "kt.mode, kt.k_max, kt.slope, kt.intercept, kt.update_s"),
        ("R_s (density range)", _range(kt, h), "kt.range_miles"),
        ("routing view", _view(ro), "routing.view, routing.window_s, routing.tau_s"),
        ("router, ties", f"{ro.get('router', '?')}, {ro.get('tie_break', '?')}",
         "routing.router, routing.tie_break"),
        ("hold", f"{_num(h.get('t_hold_s', math.nan), 's')}, {h.get('policy', '?')}, "
                 f"{h.get('exclude_scope', '?')}",
         "holding.t_hold_s, holding.policy, holding.exclude_scope"),
        ("limits", _limits(h), "holding.max_in_airspace, holding.max_density_at_origin"),
        ("flight", f"{_num(fl.get('speed_mph', math.nan), 'mph')}, step "
                   f"{_num(fl.get('step_s', math.nan), 's')}",
         "flight.speed_mph, flight.step_s"),
        ("fleet", ", ".join(str(c.get("name", "?")) for c in classes) if classes
         else "one class (ownships)", "fleet.classes"),
        ("traffic", _traffic(tr), "traffic.kind"),
        ("end", _end(end), "end.max_time_s, end.gridlock_s, end.stall_s"),
    ]
    if cfg.get("policy"):  # the law that set k_t, as the run recorded it
        rows.insert(2, ("policy", _policy(cfg["policy"]), "kt.policy, kt.params"))
    return pd.DataFrame(rows, columns=["parameter", "value", "key"])
