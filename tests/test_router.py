"""Router (docs/model.md section 4 and the hold-timeout replan of section 5) against a
networkx oracle."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model.geometry import HexGrid
from hexbridge.model.router import Plan, Router, reference_plan

GRIDS = {rings: HexGrid(rings=rings) for rings in (1, 2, 5)}
ROUTERS = {rings: Router(g) for rings, g in GRIDS.items()}


def random_costs(rng, n, p_inf, integer):
    if integer:  # many exact ties
        c = rng.integers(1, 4, (n, 6, 6)).astype(float)
    else:
        c = rng.uniform(0.01, 10.0, (n, 6, 6))
    c[rng.random((n, 6, 6)) < p_inf] = np.inf
    return c


def check_plan(grid, costs, plan: Plan, cell, entry, dest, excluded, first):
    dc, de = (int(v) for v in grid.boundary[dest])
    cr = plan.crossings
    assert cr[0] == (cell, entry, plan.exit_edge)
    j0 = plan.exit_edge
    # first arc never leaves through a non-existent neighbour unless it is the destination
    assert grid.neighbours[cell, j0] >= 0 or (cell, j0) == (dc, de)
    assert cr[-1][0] == dc and cr[-1][2] == de
    total = 0.0
    for k, (x, i, j) in enumerate(cr):
        w = (first[j] if first is not None else costs[x, i, j]) if k == 0 else costs[x, i, j]
        assert math.isfinite(w)
        total += w
        if k + 1 < len(cr):
            y, i2, _ = cr[k + 1]
            assert grid.neighbours[x, j] == y  # continuity
            assert i2 == (j + 3) % 6
            assert y not in excluded
    assert total == pytest.approx(plan.cost, rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(
    rings=st.sampled_from([1, 2, 5]),
    seed=st.integers(0, 2**32 - 1),
    p_inf=st.sampled_from([0.0, 0.1, 0.4]),
    integer=st.booleans(),
    n_excl=st.integers(0, 6),
    use_first=st.booleans(),
)
def test_matches_networkx_oracle(rings, seed, p_inf, integer, n_excl, use_first):
    grid, router = GRIDS[rings], ROUTERS[rings]
    rng = np.random.default_rng(seed)
    n = grid.n_cells
    costs = random_costs(rng, n, p_inf, integer)
    cell = int(rng.integers(n))
    entry = int(rng.integers(6))
    dest = int(rng.integers(grid.n_boundary))
    excluded = sorted({int(x) for x in rng.integers(0, n, n_excl)})
    first = None
    if use_first:
        first = random_costs(rng, 1, p_inf, integer)[0, 0]
    plan = router.plan(costs, cell, entry, dest, excluded=excluded, first_arc_costs=first)
    ref = reference_plan(grid, costs, cell, entry, dest, excluded=excluded, first_arc_costs=first)
    if ref is None:
        assert plan is None
        return
    assert plan is not None
    assert plan.cost == pytest.approx(ref, rel=1e-9)
    check_plan(grid, costs, plan, cell, entry, dest, set(excluded), first)
    # tie-breaking: the smallest exit among first arcs whose total is within 1e-9 of the best
    base = costs[cell, entry] if first is None else first
    totals = []
    for j in range(6):
        only = np.full(6, np.inf)
        only[j] = base[j]
        r = reference_plan(grid, costs, cell, entry, dest, excluded, first_arc_costs=only)
        totals.append(math.inf if r is None else r)
    best = min(totals)
    assert plan.exit_edge == min(j for j in range(6) if totals[j] <= best * (1 + 1e-9))


def test_plan_is_deterministic_and_u_turn_allowed():
    grid, router = GRIDS[1], ROUTERS[1]
    costs = np.full((7, 6, 6), 10.0)
    # in the centre cell, entered through edge 0 (from the neighbour across 0)
    centre = grid.cell_index(0, 0)
    east = grid.neighbours[centre, 0]
    dest = next(
        k for k, (c, e) in enumerate(grid.boundary) if c == east and grid.neighbours[c, e] < 0
    )
    costs[centre, 0, 0] = 0.01  # U-turn back into the east cell is cheapest
    p = router.plan(costs, centre, 0, dest)
    assert p is not None and p.exit_edge == 0
    assert p.crossings[1][0] == east and p.crossings[1][1] == 3
    assert router.plan(costs, centre, 0, dest) == p
    assert p.cost == pytest.approx(reference_plan(grid, costs, centre, 0, dest))


def test_first_arc_never_leaves_the_grid():
    grid, router = GRIDS[2], ROUTERS[2]
    n = grid.n_cells
    costs = np.full((n, 6, 6), 5.0)
    costs[grid.neighbours < 0] = 5.0
    for cell in range(n):
        for i in range(6):
            # make every boundary exit of this cell nearly free
            costs[cell, i, grid.neighbours[cell] < 0] = 0.01
    for dest in (0, 7, 20):
        dc, de = grid.boundary[dest]
        for cell in range(n):
            p = router.plan(costs, cell, 0, dest)
            assert p is not None
            j = p.exit_edge
            assert grid.neighbours[cell, j] >= 0 or (cell, j) == (dc, de)


def test_destination_in_current_cell():
    grid, router = GRIDS[1], ROUTERS[1]
    costs = np.full((7, 6, 6), 1.0)
    dc, de = (int(v) for v in grid.boundary[3])
    p = router.plan(costs, dc, (de + 1) % 6, 3)
    assert p == Plan(exit_edge=de, cost=1.0, crossings=((dc, (de + 1) % 6, de),), tied=(de,))


def test_unreachable_returns_none():
    grid, router = GRIDS[2], ROUTERS[2]
    n = grid.n_cells
    dest = 5
    dc = int(grid.boundary[dest, 0])
    costs = np.ones((n, 6, 6))
    centre = grid.cell_index(0, 0)
    # all inf
    assert router.plan(np.full((n, 6, 6), np.inf), centre, 0, dest) is None
    assert reference_plan(grid, np.full((n, 6, 6), np.inf), centre, 0, dest) is None
    # every first arc inf
    first = np.full(6, np.inf)
    assert router.plan(costs, centre, 0, dest, first_arc_costs=first) is None
    assert reference_plan(grid, costs, centre, 0, dest, first_arc_costs=first) is None
    # the destination cell excluded and we are not in it
    assert router.plan(costs, centre, 0, dest, excluded=[dc]) is None
    assert reference_plan(grid, costs, centre, 0, dest, excluded=[dc]) is None
    # every neighbour excluded
    nbs = [int(x) for x in grid.neighbours[centre] if x >= 0]
    assert router.plan(costs, centre, 0, dest, excluded=nbs) is None
    assert reference_plan(grid, costs, centre, 0, dest, excluded=nbs) is None
    # ... but from the destination cell itself the goal stays reachable
    p = router.plan(costs, dc, 0, dest, excluded=[dc] + nbs)
    assert p is not None and len(p.crossings) == 1


def test_hold_replan_first_arc():
    # hold-timeout replan: first arc costs replace costs[cell, entry] only
    grid, router = GRIDS[1], ROUTERS[1]
    rng = np.random.default_rng(3)
    costs = rng.uniform(0.5, 3.0, (7, 6, 6))
    centre = grid.cell_index(0, 0)
    first = np.full(6, 50.0)
    first[4] = 0.01
    p = router.plan(costs, centre, 1, 10, first_arc_costs=first)
    assert p is not None and p.exit_edge == 4
    assert p.cost == pytest.approx(
        reference_plan(grid, costs, centre, 1, 10, first_arc_costs=first)
    )


def test_bad_input():
    grid, router = GRIDS[1], ROUTERS[1]
    costs = np.ones((7, 6, 6))
    with pytest.raises(ValueError, match="cell"):
        router.plan(costs, 7, 0, 0)
    with pytest.raises(ValueError, match=r"entry.*0\.\.5"):
        router.plan(costs, 0, 6, 0)
    with pytest.raises(ValueError, match="dest"):
        router.plan(costs, 0, 0, grid.n_boundary)
    with pytest.raises(ValueError, match="excluded"):
        router.plan(costs, 0, 0, 0, excluded=[99])
    with pytest.raises(ValueError, match="costs"):
        router.plan(np.ones((6, 6, 6)), 0, 0, 0)
    with pytest.raises(ValueError, match="costs"):
        router.plan(-costs, 0, 0, 0)
    bad = costs.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="costs"):
        router.plan(bad, 0, 0, 0)
    with pytest.raises(ValueError, match="first_arc_costs"):
        router.plan(costs, 0, 0, 0, first_arc_costs=np.ones(5))
    with pytest.raises(ValueError, match="cell"):
        reference_plan(grid, costs, -1, 0, 0)
    with pytest.raises(ValueError, match="grid"):
        Router("not a grid")  # type: ignore[arg-type]


def test_plan_speed_91_cells():
    grid, router = GRIDS[5], ROUTERS[5]
    rng = np.random.default_rng(0)
    costs = rng.uniform(0.01, 10.0, (grid.n_cells, 6, 6))
    times = []
    for _ in range(300):
        c, e, d = int(rng.integers(91)), int(rng.integers(6)), int(rng.integers(66))
        t0 = time.perf_counter()
        router.plan(costs, c, e, d)
        times.append(time.perf_counter() - t0)
    assert np.median(times) < 5e-3  # measured ~0.14 ms; generous bound for slow CI


# -- fast path (check=False, Python-scalar first arcs) against the frozen reference ----


def same_plan(a: Plan | None, b: Plan | None) -> bool:
    """Equal plans with bit-identical costs (and Python types)."""
    if a is None or b is None:
        return a is None and b is None
    return (
        a == b
        and type(b.cost) is float
        and b.cost.hex() == a.cost.hex()
        and type(b.exit_edge) is int
        and all(type(v) is int for cr in b.crossings for v in cr)
    )


@settings(max_examples=200, deadline=None)
@given(
    rings=st.sampled_from([1, 2, 5]),
    seed=st.integers(0, 2**32 - 1),
    p_inf=st.sampled_from([0.0, 0.1, 0.4, 0.9]),
    integer=st.booleans(),
    n_excl=st.integers(0, 8),
    use_first=st.booleans(),
)
def test_fast_plan_bit_identical_to_reference(rings, seed, p_inf, integer, n_excl, use_first):
    grid, router = GRIDS[rings], ROUTERS[rings]
    rng = np.random.default_rng(seed)
    n = grid.n_cells
    for _ in range(5):
        costs = random_costs(rng, n, p_inf, integer)
        cell = int(rng.integers(n))
        entry = int(rng.integers(6))
        dest = int(rng.integers(grid.n_boundary))
        excluded = tuple(sorted({int(x) for x in rng.integers(0, n, n_excl)}))
        first = random_costs(rng, 1, p_inf, integer)[0, 0] if use_first else None
        ref = router._plan_reference(costs, cell, entry, dest, excluded, first)
        for kw in ({}, {"check": False}):
            for exc in (excluded, list(excluded), set(excluded)):
                got = router.plan(costs, cell, entry, dest, excluded=exc, first_arc_costs=first,
                                  **kw)
                assert same_plan(ref, got), (ref, got)


def test_fast_plan_edge_cases_match_reference():
    grid, router = GRIDS[2], ROUTERS[2]
    n = grid.n_cells
    rng = np.random.default_rng(7)
    centre = grid.cell_index(0, 0)
    nbs = [int(x) for x in grid.neighbours[centre] if x >= 0]
    dc, de = (int(v) for v in grid.boundary[5])
    ones = np.ones((n, 6, 6))
    cases = [
        (np.full((n, 6, 6), np.inf), centre, 0, 5, (), None),  # unreachable
        (ones, centre, 0, 5, (), np.full(6, np.inf)),  # every first arc inf
        (ones, centre, 0, 5, (dc,), None),  # destination cell excluded
        (ones, centre, 0, 5, tuple(nbs), None),  # every neighbour excluded
        (ones, dc, 0, 5, (dc, *nbs), None),  # ... but the goal is in this cell
        (ones, dc, (de + 1) % 6, 5, (), None),  # destination in the current cell
        (np.zeros((n, 6, 6)), centre, 3, 5, (), None),  # zero costs: all ties
        (ones, centre, 2, 5, (), np.array([1.0, 1.0 + 1e-10, 0.5, 0.5, np.inf, 0.0])),
    ]
    for _ in range(50):  # many exact and near ties
        c = rng.integers(1, 3, (n, 6, 6)).astype(float)
        c[rng.random((n, 6, 6)) < 0.05] *= 1.0 + 1e-10
        cases.append((c, int(rng.integers(n)), int(rng.integers(6)),
                      int(rng.integers(grid.n_boundary)), (), None))
    for costs, cell, entry, dest, exc, first in cases:
        ref = router._plan_reference(costs, cell, entry, dest, exc, first)
        assert same_plan(ref, router.plan(costs, cell, entry, dest, exc, first))
        assert same_plan(ref, router.plan(costs, cell, entry, dest, exc, first, check=False))
    # a generator of excluded cells is consumed once and still honoured
    ref = router._plan_reference(ones, centre, 0, 5, tuple(nbs[:3]))
    got = router.plan(ones, centre, 0, 5, excluded=(x for x in nbs[:3]), check=False)
    assert same_plan(ref, got)


def test_fast_plan_does_not_leak_exclusions_between_calls():
    grid, router = GRIDS[2], ROUTERS[2]
    n = grid.n_cells
    costs = np.random.default_rng(1).uniform(0.1, 5.0, (n, 6, 6))
    centre = grid.cell_index(0, 0)
    nbs = [int(x) for x in grid.neighbours[centre] if x >= 0]
    free = router.plan(costs, centre, 0, 3, check=False)
    router.plan(costs, centre, 0, 3, excluded=tuple(nbs[:4]), check=False)
    assert same_plan(free, router.plan(costs, centre, 0, 3, check=False))
    assert same_plan(free, router._plan_reference(costs, centre, 0, 3))


# -- equal-cost first exits (docs/model.md section 4) ------------------------------------------


def _tied_by_brute_force(grid, costs, cell, entry, dest, first=None):
    """Every first exit's best total (networkx, one query per exit) and the exits within
    a relative 1e-9 of the least."""
    fac = costs[cell, entry] if first is None else first
    dc, de = (int(v) for v in grid.boundary[dest])
    totals = []
    for j in range(6):
        if (cell, j) == (dc, de):
            totals.append(float(fac[j]))
            continue
        nb = int(grid.neighbours[cell, j])
        rest = None if nb < 0 else reference_plan(grid, costs, nb, (j + 3) % 6, dest)
        totals.append(math.inf if rest is None or not np.isfinite(fac[j])
                      else float(fac[j]) + rest)
    best = min(totals)
    return tuple(j for j in range(6) if totals[j] <= best + 1e-9 * best)


@pytest.mark.parametrize("search", ["compiled", "scipy"])
def test_tied_first_exits_and_the_two_rules(search):
    """On a grid without traffic (every arc U + 1) ties are everywhere. The tied set is
    exactly the exits whose best path is within 1e-9 of the optimum; the lowest-edge
    rule takes the lowest, a draw u takes tied[floor(u * len(tied))]."""
    grid = GRIDS[2]
    router = Router(grid, search)
    costs = np.broadcast_to(grid.U, (grid.n_cells, 6, 6)) + 1.0
    n_multi = 0
    for cell in range(grid.n_cells):
        for dest in range(0, grid.n_boundary, 3):
            entry = int(cell % 6)
            want = _tied_by_brute_force(grid, costs, cell, entry, dest)
            low = router.plan(costs, cell, entry, dest)
            assert low.tied == want and low.exit_edge == want[0]
            for u in (0.0, 0.2, 0.5, 0.7, 0.999999):
                p = router.plan(costs, cell, entry, dest, tie_draw=u)
                assert p.tied == want
                assert p.exit_edge == want[int(u * len(want))]
                assert p.crossings[0] == (cell, entry, p.exit_edge)
                assert p.cost == pytest.approx(low.cost, rel=1e-9)
            n_multi += len(want) > 1
    assert n_multi >= 10  # the grid really is tie-rich


def test_compiled_and_scipy_agree_on_ties_and_draws():
    grid = GRIDS[2]
    a, b = Router(grid, "compiled"), Router(grid, "scipy")
    rng = np.random.default_rng(7)
    for _ in range(200):
        costs = np.broadcast_to(grid.U, (grid.n_cells, 6, 6)) + rng.choice(
            [1.0, 0.5], size=(grid.n_cells, 6, 6), p=[0.9, 0.1])
        cell, entry = int(rng.integers(grid.n_cells)), int(rng.integers(6))
        dest, u = int(rng.integers(grid.n_boundary)), float(rng.random())
        excl = [int(x) for x in rng.choice(grid.n_cells, 2) if x != cell]
        assert a.plan(costs, cell, entry, dest, excl, tie_draw=u) == \
            b.plan(costs, cell, entry, dest, excl, tie_draw=u)


def test_random_ties_are_uniform_over_the_tied_exits():
    """Uniform draws give each tied exit its share (seeded: the same counts every time)."""
    grid = GRIDS[2]
    router = ROUTERS[2]
    costs = np.broadcast_to(grid.U, (grid.n_cells, 6, 6)) + 1.0
    case = next((c, e, d) for c in range(grid.n_cells) for e in range(6)
                for d in range(grid.n_boundary)
                if len(router.plan(costs, c, e, d).tied) >= 2)
    tied = router.plan(costs, *case).tied
    rng = np.random.default_rng(2026)
    n = 6000
    counts = {j: 0 for j in tied}
    for u in rng.random(n):
        counts[router.plan(costs, *case, tie_draw=float(u)).exit_edge] += 1
    for j in tied:
        assert abs(counts[j] / n - 1 / len(tied)) < 0.03, counts


@pytest.mark.parametrize("bad", [1.0, -0.1, math.nan, True, "0.5"])
def test_bad_tie_draw_is_refused(bad):
    router = ROUTERS[1]
    with pytest.raises(ValueError, match="tie_draw"):
        router.plan(np.ones((7, 6, 6)), 0, 0, 0, tie_draw=bad)
