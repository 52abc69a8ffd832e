"""Flight (docs/model.md section 7): a crossing lasts at least its flown distance over the speed
plus its holds; ``path_miles`` sums the distances."""

from __future__ import annotations

import math

from ...model.geometry import MILE_M
from ..index import RunIndex, col

LEN_TOL_M = 0.01  # per SUMO edge: netconvert writes lengths with 2 decimals


def check_flight(ix: RunIndex) -> None:
    """docs/model.md section 7: a crossing lasts at least its flown distance (edge-midpoint
    distances, ``4 s`` for a U-turn, hold-timeout moves included) over the speed plus its holds;
    an arrived aircraft's ``path_miles`` is that distance summed."""
    ix.require("aircraft", "traversals", "decisions", "holds")
    g, tol = ix.g, ix.tol
    U = g.U  # flown distances (u_scale scales costs, not distances)
    h_start, h_end = ix.h.start, ix.h.end
    paths = col(ix.t["aircraft"], "path_miles")
    for a in ix.order:
        total = 0.0
        nseg = 0
        for x in a.crossings:
            if x.exit < 0:
                continue
            chain = [x.entry, *x.targets]
            dist = sum(float(U[i, j]) for i, j in zip(chain, chain[1:], strict=False))
            total += dist
            nseg_x = len(chain) - 1 + (2 if x.entry == x.targets[0] else 0)
            nseg += nseg_x
            held_s = sum(h_end[k] - h_start[k] for k in x.holds)
            v = ix.v_mps if math.isnan(a.v_mps) else a.v_mps
            need = dist / v + held_s
            # SUMO's lane lengths are rounded (netconvert writes 2 decimals)
            slack = tol + nseg_x * LEN_TOL_M / (v * MILE_M)
            if x.exit_s - x.enter_s < need - slack:
                raise ix.fail("flight", a.id, x.cell, x.exit_s,
                              f"crossing {x.entry}->{x.exit} took "
                              f"{x.exit_s - x.enter_s:.3f} s, needs {need:.3f} s "
                              f"({dist:.4f} mi at {v * 3600.0:g} mph + "
                              f"{held_s:.3f} s holding)")
        if a.status == "arrived":
            got = float(paths[a.row])
            if abs(got - total) > LEN_TOL_M * max(nseg, 1) / MILE_M + 1e-9:
                raise ix.fail("flight", a.id, a.dest_cell, a.exit_s,
                              f"path_miles {got:.6f}, its crossings add up to "
                              f"{total:.6f}")
