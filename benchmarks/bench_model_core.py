"""Per-call speed of the engine-free model core on the controller's hot path.

    python benchmarks/bench_model_core.py            # default: 3000 calls per function
    python benchmarks/bench_model_core.py --calls 10000 --seed 2

Builds the 91-cell grid (R = 5, s = 2.5 mi), a pattern map with a few hundred
random traversal records, random k_t in [0, 6] and random routing queries, and
prints the median per-call time (microseconds) of each function the
controller calls, the reference ("old") implementation beside the fast path
("new"). Every "new" result is also compared with the "old" one and the
script fails if any differs in a single bit. The machines are shared: quote
medians, and compare figures of one invocation only.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from hexbridge.model import costs, entropy, kt, patternmap
from hexbridge.model.geometry import HexGrid
from hexbridge.model.kt import KtCurve, densities_in_range
from hexbridge.model.patternmap import PatternMap
from hexbridge.model.router import Router

WINDOW_S = 500.0
TAU_S = 500.0


def paired_median_us(old: Callable, new: Callable, args: Sequence[object],
                     repeat: int = 3) -> tuple[float, float, bool]:
    """Median wall time (us) of one ``old(arg)`` and one ``new(arg)`` call, the two
    interleaved input by input (so machine noise hits both alike), over ``repeat``
    passes of ``args``; and whether every pair of results was bit-identical."""
    t_old, t_new = [], []
    ok = True
    clock = time.perf_counter
    for r in range(repeat):
        for a in args:
            t0 = clock()
            x = old(a)
            t1 = clock()
            y = new(a)
            t2 = clock()
            t_old.append(t1 - t0)
            t_new.append(t2 - t1)
            if r == 0 and ok and not same(x, y):
                ok = False
    return statistics.median(t_old) * 1e6, statistics.median(t_new) * 1e6, ok


# -- the implementations before the fast paths, where the modules no longer hold them --


old_entropy_check = entropy._check_reference


def old_airspace_entropy(T):
    arr, b = old_entropy_check(T)
    return float(entropy._cell_entropy_reference(arr, b)[0].sum())


def old_weighted_entropy(T):
    arr, b = old_entropy_check(T)
    h, total = entropy._cell_entropy_reference(arr, b)
    return float((total * h).sum())


old_clipped_areas = kt._clipped_areas_reference


def old_densities_in_range(grid, positions, range_miles, owners=None):
    p = kt._check_positions(positions)
    r = kt._check_range(range_miles)
    if p.shape[0] == 0:
        return np.zeros(0)
    own = p if owners is None else p[np.asarray(owners, dtype=np.int64)]
    area = old_clipped_areas(grid, own, r)
    if not (area > 0).all():
        raise ValueError("outside")
    diff = own[:, None, :] - p[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    return np.count_nonzero(dist <= r, axis=1) / area


# -- helpers ----------------------------------------------------------------------


def same(a: object, b: object) -> bool:
    """Bit-identical results (arrays: same shape, dtype and bytes; floats: same bits)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a_, b_ = np.asarray(a), np.asarray(b)
        return a_.shape == b_.shape and a_.dtype == b_.dtype and a_.tobytes() == b_.tobytes()
    if isinstance(a, float) and isinstance(b, float):
        return type(a) is type(b) and a.hex() == b.hex()
    return a == b


def record_random(pm: PatternMap, rng: np.random.Generator, n_cells: int, t: float) -> None:
    pm.record(int(rng.integers(n_cells)), int(rng.integers(6)), int(rng.integers(6)), t)


def bench_views(n_cells: int, calls: int, seed: int) -> tuple[list[tuple[str, float, float]],
                                                             list[str]]:
    """Controller pattern: one new traversal and ~3 s of simulated time per decision.
    Two maps get the same records; "old" queries its map with the small-batch
    loop disabled (``_SMALL_BATCH = 0``: the vectorised ufunc.at update only)."""
    rng = np.random.default_rng(seed)
    maps = [PatternMap(n_cells), PatternMap(n_cells)]

    def rec(t: float) -> None:
        c, i, j = (int(v) for v in rng.integers((n_cells, 6, 6)))
        for pm in maps:
            pm.record(c, i, j, t)

    for _ in range(300):
        rec(float(rng.uniform(0.0, 1000.0)))
    saved = patternmap._SMALL_BATCH
    clock = time.perf_counter
    kinds = ("windowed", "decayed", "cumulative")
    times: dict[tuple[str, int], list[float]] = {(k, m): [] for k in kinds for m in (0, 1)}
    bad: list[str] = []
    now = 1000.0
    try:
        for _ in range(calls):
            now += float(rng.uniform(0.0, 6.0))
            rec(now)
            for kind in kinds:
                out = []
                for m, pm in enumerate(maps):
                    patternmap._SMALL_BATCH = 0 if m == 0 else saved
                    t0 = clock()
                    if kind == "windowed":
                        v = pm.windowed(now, WINDOW_S)
                    elif kind == "decayed":
                        v = pm.decayed(now, TAU_S)
                    else:
                        v = pm.cumulative()
                    times[(kind, m)].append(clock() - t0)
                    out.append(v)
                if not same(out[0], out[1]) and f"PatternMap.{kind}" not in bad:
                    bad.append(f"PatternMap.{kind}")
    finally:
        patternmap._SMALL_BATCH = saved
    rows = []
    for kind in kinds:
        arg = "()" if kind == "cumulative" else f"(now, {WINDOW_S:g})"
        rows.append((f"PatternMap.{kind}{arg}  [+1 record per call]",
                     statistics.median(times[(kind, 0)]) * 1e6,
                     statistics.median(times[(kind, 1)]) * 1e6))
    return rows, bad


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calls", type=int, default=3000, help="distinct inputs per function")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    n_calls, seed = args.calls, args.seed

    grid = HexGrid(rings=5, edge_miles=2.5)
    n = grid.n_cells
    router = Router(grid)
    rng = np.random.default_rng(seed)
    U = costs.scaled_u(grid)
    closed = np.zeros(n, dtype=bool)
    closed[rng.choice(n, 2, replace=False)] = True

    # routing views: windowed / cumulative maps with a few hundred records
    views = []
    for _ in range(16):
        pm = PatternMap(n)
        for _ in range(int(rng.integers(100, 500))):
            record_random(pm, rng, n, float(rng.uniform(0.0, 2000.0)))
        views.append(pm.windowed(2000.0, WINDOW_S))
        views.append(pm.cumulative())
    kts = rng.uniform(0.0, 6.0, n_calls).tolist()
    cc_args = [(views[k % len(views)], kts[k]) for k in range(n_calls)]
    cost_arrays = [costs.cell_costs(U, v, k, 0.01, closed) for v, k in cc_args[:64]]

    rows: list[tuple[str, float, float]] = []
    bad: list[str] = []

    def compare(name: str, old: Callable, new: Callable, inputs: Sequence) -> None:
        t_old, t_new, ok = paired_median_us(old, new, inputs)
        if not ok:
            bad.append(name)
        rows.append((name, t_old, t_new))

    compare("cell_costs(U, view, kt, 0.01, closed)  [check=True -> check=False]",
            lambda a: costs.cell_costs(U, a[0], a[1], 0.01, closed),
            lambda a: costs.cell_costs(U, a[0], a[1], 0.01, closed, check=False),
            cc_args)
    # no closed cell, a view of counts: the compiled kernel when it was built
    compare("cell_costs(U, view, kt, 0.01)  [check=True -> check=False, no closed cell]",
            lambda a: costs.cell_costs(U, a[0], a[1], 0.01),
            lambda a: costs.cell_costs(U, a[0], a[1], 0.01, check=False),
            cc_args)

    hold_args = []
    for k in range(n_calls):
        c = int(rng.integers(n))
        hold_args.append((c, views[k % len(views)][c], kts[k], int(rng.integers(6)),
                          int(rng.integers(6))))
    compare("hold_first_arc_costs(...)  [check=True -> check=False]",
            lambda a: costs.hold_first_arc_costs(U[a[0]], a[1], a[2], a[3], a[4], 0.01),
            lambda a: costs.hold_first_arc_costs(U[a[0]], a[1], a[2], a[3], a[4], 0.01,
                                                 check=False),
            hold_args)

    plan_args = []
    for k in range(n_calls):
        cell = int(rng.integers(n))
        exc = tuple(int(x) for x in rng.choice(n, int(rng.integers(0, 3)), replace=False)
                    if x != cell) if k % 4 == 0 else ()
        first = None
        if k % 10 == 0:
            first = costs.hold_first_arc_costs(U[cell], views[0][cell], kts[k], 0, 1, 0.01)
        plan_args.append((cost_arrays[k % len(cost_arrays)], cell, int(rng.integers(6)),
                          int(rng.integers(grid.n_boundary)), exc, first))
    compare("Router.plan(C, cell, entry, dest, excluded, first)  [reference -> checked]",
            lambda a: router._plan_reference(*a),
            lambda a: router.plan(*a),
            plan_args)
    compare(f"Router.plan(...)  [reference -> check=False, {router.dijkstra} search]",
            lambda a: router._plan_reference(*a),
            lambda a: router.plan(*a, check=False),
            plan_args)
    scipy_router = Router(grid, "scipy")
    compare(f"Router.plan(..., check=False)  [scipy search -> {router.dijkstra}]",
            lambda a: scipy_router.plan(*a, check=False),
            lambda a: router.plan(*a, check=False),
            plan_args)

    curve = KtCurve()
    rhos = np.concatenate([rng.uniform(0.0, 0.02, n_calls - 4), [0.0, 1e-300, 1.0, 1e6]]).tolist()
    compare("KtCurve.__call__(rho: float)  [numpy path -> scalar path]",
            curve._call_array, curve, rhos)

    dens_args = []
    for _ in range(n_calls):
        m = int(rng.integers(2, 40))
        cells = rng.choice(n, m, replace=False)
        P = grid.centres[cells] + rng.uniform(-1.0, 1.0, (m, 2))
        owners = np.sort(rng.choice(m, int(rng.integers(1, min(m, 3) + 1)), replace=False))
        dens_args.append((P, owners))
    compare("densities_in_range(grid, P, 50, owners)  [old -> checked]",
            lambda a: old_densities_in_range(grid, a[0], 50.0, owners=a[1]),
            lambda a: densities_in_range(grid, a[0], 50.0, owners=a[1]),
            dens_args)
    compare("densities_in_range(...)  [old -> check=False]",
            lambda a: old_densities_in_range(grid, a[0], 50.0, owners=a[1]),
            lambda a: densities_in_range(grid, a[0], 50.0, owners=a[1], check=False),
            dens_args)

    compare("entropy.airspace_entropy(view)",
            old_airspace_entropy, entropy.airspace_entropy, views * (n_calls // len(views) // 4))
    compare("entropy.weighted_entropy(view)",
            old_weighted_entropy, entropy.weighted_entropy, views * (n_calls // len(views) // 4))

    view_rows, view_bad = bench_views(n, n_calls, seed)
    rows += view_rows
    bad += view_bad

    width = max(len(r[0]) for r in rows)
    print(f"91-cell grid, {n_calls} inputs per function, median us per call")
    print(f"{'function':<{width}}  {'old':>8}  {'new':>8}  {'speed-up':>8}")
    for name, old_us, new_us in rows:
        print(f"{name:<{width}}  {old_us:8.2f}  {new_us:8.2f}  {old_us / new_us:7.1f}x")
    if bad:
        sys.exit(f"fast path differs from the reference: {', '.join(bad)}")
    print("all fast-path results bit-identical to the reference")


if __name__ == "__main__":
    main()
