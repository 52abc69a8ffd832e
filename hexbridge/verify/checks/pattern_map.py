"""The pattern map (docs/model.md sections 2, 9): the traversals give the cumulative counts
and the last timeseries row's entropies."""

from __future__ import annotations

import math

import numpy as np

from ...model import entropy as entropy_mod
from ...model.geometry import N_EDGES
from ...model.patternmap import PatternMap
from ..index import RunIndex


def check_pattern_map(ix: RunIndex) -> None:
    """docs/model.md sections 2, 9: the traversals fed to a :class:`PatternMap` give the cumulative
    counts and the last timeseries row's three entropies."""
    ix.require("traversals")
    tv = ix.t["traversals"]
    g = ix.g
    n = len(tv)
    pm = PatternMap(g.n_cells)
    ref = np.zeros((g.n_cells, N_EDGES, N_EDGES))
    if n:
        order = ix.tv.seq_order
        cells = ix.tv.cell[order]
        ent = ix.tv.ent.astype(np.int64)[order]
        exi = ix.tv.exi.astype(np.int64)[order]
        t1 = ix.tv.t1[order]
        for c, i, j, t in zip(cells.tolist(), ent.tolist(), exi.tolist(), t1.tolist(),
                              strict=True):
            pm.record(c, i, j, t)
        np.add.at(ref, (cells, ent, exi), 1.0)
    cum = pm.cumulative()
    if not np.array_equal(cum, ref):
        c = int(np.argmax(np.abs(cum - ref).reshape(g.n_cells, -1).max(axis=1)))
        raise ix.fail("pattern map", None, c, None, "PatternMap counts differ")
    ts = ix.t["timeseries"]
    if not len(ts):
        return
    last = ts.iloc[-1]
    T = float(last["t_s"])
    win = pm.windowed(T, ix.sc.routing.window_s)
    for name, val in (("entropy", entropy_mod.airspace_entropy(cum)),
                     ("entropy_weighted", entropy_mod.weighted_entropy(cum)),
                     ("entropy_windowed", entropy_mod.airspace_entropy(win))):
        got = float(last[name])
        if not math.isclose(got, val, rel_tol=1e-9, abs_tol=1e-9):
            raise ix.fail("pattern map", None, None, T,
                          f"{name} {got!r} in the last timeseries row, the traversals "
                          f"give {val!r}")
