"""The compiled kernels (hexbridge.model._speedups) return what scipy and numpy return.

Which of two equal-cost paths a search returns depends on the order in which it
settles nodes of equal distance, and results for a seed depend on that. The
graphs here are full of ties (small integer weights, unusable arcs) so that a
different settle order shows up as a different predecessor. The cost kernel must
give numpy's floats bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

import hexbridge.model.costs as costs_mod
import hexbridge.model.router as router_mod
from hexbridge.model.geometry import HexGrid
from hexbridge.model.router import Router

StateGraph = router_mod._StateGraph
N_EDGES_CELLS = 6


def test_the_compiled_kernels_were_built():
    # setup.py builds them when a C compiler is present (this machine has gcc);
    # without them the router uses scipy and the costs numpy: same results, slower
    assert StateGraph is not None, \
        "hexbridge.model._speedups was not built: pip install -e . with gcc"
    assert costs_mod._cell_costs_counts is not None
    assert costs_mod._hold_costs_counts is not None
    assert router_mod.DEFAULT_DIJKSTRA == "compiled"


def random_graph(rng, n, weights):
    """CSR graph with n nodes, arcs in random order, tied weights, some +inf."""
    m = int(rng.integers(n, 6 * n + 1))
    src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
    if weights == "ties":
        w = rng.integers(1, 4, m).astype(float)
    elif weights == "halves":
        w = rng.integers(1, 5, m) * 0.5
    else:
        w = rng.random(m) + 0.01
    w[rng.random(m) < 0.05] = np.inf
    g = sp.csr_matrix((w, (src, dst)), shape=(n, n))
    g.sum_duplicates()
    return g


def run_compiled(g, source, targets=None, n_cells=0, excluded=()):
    """The compiled search on the plain graph ``g`` (its data as the cost array)."""
    n = g.shape[0]
    dist, pred = np.empty(n), np.empty(n, dtype=np.int32)
    cells = np.full(N_EDGES_CELLS * n_cells, -1, dtype=np.int64)  # no grid: no neighbours
    graph = StateGraph(g.indptr, g.indices, np.arange(g.nnz), g.nnz, cells,
                       np.zeros_like(cells))
    settled = graph.search(g.data, excluded, source, targets, dist, pred)
    return dist, pred, settled


@pytest.mark.parametrize("weights", ["ties", "halves", "distinct"])
def test_full_search_equals_scipy_on_graphs_full_of_ties(weights):
    rng = np.random.default_rng(11)
    differing_preds_possible = 0
    for _ in range(600):
        g = random_graph(rng, int(rng.integers(1, 70)), weights)
        s = int(rng.integers(0, g.shape[0]))
        d_ref, p_ref = dijkstra(g, directed=True, indices=s, return_predecessors=True)
        dist, pred, settled = run_compiled(g, s)
        np.testing.assert_array_equal(dist, d_ref)
        np.testing.assert_array_equal(pred, p_ref)
        assert settled == int(np.isfinite(d_ref).sum())
        differing_preds_possible += int(np.isfinite(d_ref).sum() > 3)
    assert differing_preds_possible > 300  # the graphs are not trivially small


def test_stopping_at_the_targets_keeps_their_distances_and_paths():
    rng = np.random.default_rng(12)
    stopped_early = 0
    for _ in range(600):
        g = random_graph(rng, int(rng.integers(2, 70)), "ties")
        n = g.shape[0]
        s = int(rng.integers(0, n))
        d_ref, p_ref = dijkstra(g, directed=True, indices=s, return_predecessors=True)
        targets = tuple(int(t) for t in rng.integers(0, n, int(rng.integers(0, 7))))
        dist, pred, settled = run_compiled(g, s, targets)
        for t in targets:
            assert dist[t] == d_ref[t]
            node = t
            while node != s and p_ref[node] >= 0:  # the whole path back to the source
                assert pred[node] == p_ref[node]
                node = p_ref[node]
        stopped_early += settled < int(np.isfinite(d_ref).sum())
    assert stopped_early > 200


def test_excluded_cells_block_the_rows_of_their_six_states():
    rng = np.random.default_rng(13)
    for _ in range(200):
        n_cells = int(rng.integers(1, 10))
        n = 6 * n_cells + int(rng.integers(1, 4))
        g = random_graph(rng, n, "ties")
        excluded = tuple(int(y) for y in rng.choice(n_cells, int(rng.integers(1, n_cells + 1)),
                                                   replace=False))
        blocked = g.copy()
        for y in excluded:
            blocked.data[blocked.indptr[6 * y]:blocked.indptr[6 * y + 6]] = np.inf
        s = int(rng.integers(0, n))
        d_ref, p_ref = dijkstra(blocked, directed=True, indices=s, return_predecessors=True)
        dist, pred, _ = run_compiled(g, s, None, n_cells, excluded)
        np.testing.assert_array_equal(dist, d_ref)
        np.testing.assert_array_equal(pred, p_ref)


@pytest.mark.parametrize("rings", [1, 2, 5])
def test_router_plans_are_the_same_with_either_search(rings):
    g = HexGrid(rings, 2.5)
    compiled, scipy_router = Router(g, "compiled"), Router(g, "scipy")
    rng = np.random.default_rng(rings)
    multi_cell = 0
    for trial in range(400):
        kind = trial % 3
        if kind == 0:  # ties everywhere
            C = rng.integers(1, 3, (g.n_cells, 6, 6)).astype(float)
        elif kind == 1:
            C = np.round(rng.random((g.n_cells, 6, 6)) * 4, 1) + 0.01
        else:
            C = rng.random((g.n_cells, 6, 6)) + 0.01
        if trial % 7 == 0:
            C[rng.integers(0, g.n_cells)] = np.inf  # a closed cell
        c = int(rng.integers(0, g.n_cells))
        entry = int(rng.integers(0, 6))
        dest = int(rng.integers(0, g.n_boundary))
        excluded = tuple(int(y) for y in rng.choice(g.n_cells, int(rng.integers(0, 3)),
                                                   replace=False) if y != c)
        first = None
        if trial % 4 == 0:  # a hold timeout's first arcs
            first = np.where(rng.random(6) < 0.2, np.inf, rng.integers(1, 3, 6).astype(float))
        a = compiled.plan(C, c, entry, dest, excluded, first)
        b = scipy_router.plan(C, c, entry, dest, excluded, first)
        assert a == b
        multi_cell += a is not None and len(a.crossings) > 2
    assert multi_cell > 100


def test_bad_search_choice_and_bad_arrays_are_refused():
    g = HexGrid(1, 2.5)
    with pytest.raises(ValueError, match="dijkstra must be one of compiled, scipy"):
        Router(g, "fibonacci")
    r = Router(g, "compiled")
    graph = r._compiled
    C = np.ones((g.n_cells, 6, 6))
    dist, pred = np.empty(r.n_nodes), np.empty(r.n_nodes, dtype=np.int32)
    ok = (C, (), r.n_states, None, dist, pred)
    assert graph.search(*ok) == r.n_nodes - (g.n_boundary - 1)  # every state and one goal
    cases = {
        "costs must be a contiguous array of 8-byte items": (C.astype(np.float32),),
        "costs must hold 252 values": (C[:1],),
        "excluded cell out of range": (C, (g.n_cells,)),
        "source out of range": (C, (), r.n_nodes),
        "target out of range": (C, (), r.n_states, (-1,)),
        "dist and pred must have one item per node": (C, (), r.n_states, None, dist[:-1]),
    }
    for message, head in cases.items():
        with pytest.raises(ValueError, match=message):
            graph.search(*head, *ok[len(head):])
    with pytest.raises(TypeError):
        graph.search(C, [0], *ok[2:])  # excluded must be a tuple
    with pytest.raises(ValueError, match="plan: cell, entry, goal or destination out of range"):
        graph.plan(C, None, g.n_cells, 0, r.n_states, 0, 0, (), 1e-9, -1.0)
    indptr, indices = r._indptr, r._indices  # the CSR arrays (no scipy matrix built)
    with pytest.raises(ValueError, match="indices or order out of range"):
        StateGraph(indptr, indices, r._order, 10, NO_GRID, NO_GRID)
    with pytest.raises(ValueError, match="do not describe one CSR graph"):
        StateGraph(indptr[:-1], indices, r._order, C.size, NO_GRID, NO_GRID)
    with pytest.raises(ValueError, match="neighbours or targets out of range"):
        StateGraph(indptr, indices, r._order, C.size, np.full(42, 7), np.zeros(42, np.int64))


NO_GRID = np.empty(0, dtype=np.int64)


@pytest.mark.parametrize("view", ["counts", "sparse counts", "empty"])
def test_the_cost_kernel_gives_numpys_floats(view):
    rng = np.random.default_rng(21)
    g = HexGrid(5, 2.5)
    U = costs_mod.scaled_u(g, rng.uniform(0.5, 2.0, g.n_cells))
    U[3, 1, 2] = np.inf  # an unusable pair
    for _ in range(50):
        if view == "counts":
            T = rng.integers(0, 40, (g.n_cells, 6, 6)).astype(float)
        elif view == "sparse counts":
            T = np.where(rng.random((g.n_cells, 6, 6)) < 0.05,
                         rng.integers(1, 9, (g.n_cells, 6, 6)), 0).astype(float)
        else:
            T = np.zeros((g.n_cells, 6, 6))
        k = float(rng.choice([0.0, 1.0, 2.5, rng.uniform(0, 6.5)]))
        floor = float(rng.choice([0.01, 0.3, 1.7]))
        ref = np.maximum(U + costs_mod.traffic_term(T, k), floor)  # the checked path
        out = np.empty_like(U)
        assert costs_mod._cell_costs_counts(U, T, k, floor, out)
        np.testing.assert_array_equal(out, ref)
        assert out.tobytes() == ref.tobytes()  # same bits, -0.0 and all
        fast = costs_mod.cell_costs(U, T, k, floor, check=False)
        assert fast.tobytes() == ref.tobytes()
        for x in range(g.n_cells):  # every cell, an entry and a held edge each
            entry, held = (int(v) for v in rng.integers(0, 6, 2))
            hold_ref = costs_mod.hold_first_arc_costs(U[x], T[x], k, entry, held, floor)
            hold_out = np.empty(6)
            assert costs_mod._hold_costs_counts(U[x, held], T[x], entry, held, k, floor,
                                                hold_out)
            assert hold_out.tobytes() == hold_ref.tobytes()
            hold_fast = costs_mod.hold_first_arc_costs(U[x], T[x], k, entry, held, floor,
                                                       check=False)
            assert hold_fast.tobytes() == hold_ref.tobytes()


def test_the_cost_kernel_refuses_views_that_are_not_counts():
    g = HexGrid(2, 2.5)
    U = costs_mod.scaled_u(g)
    out = np.empty_like(U)
    T = np.zeros((g.n_cells, 6, 6))
    T[4, 0, 1] = 0.5  # a decayed view's weight: numpy's own summation order matters
    assert costs_mod._cell_costs_counts(U, T, 1.0, 0.01, out) is False
    T[4, 0, 1] = 2.0 ** 53  # too large for an exact sum
    assert costs_mod._cell_costs_counts(U, T, 1.0, 0.01, out) is False
    T[4, 0, 1] = 3.0
    assert costs_mod._cell_costs_counts(U, T, 1.0, 0.01, out) is True
    with pytest.raises(ValueError, match="U, T and out must all hold n"):
        costs_mod._cell_costs_counts(U, T[:2], 1.0, 0.01, out)
    six = np.empty(6)
    assert costs_mod._hold_costs_counts(U[4, 2], T[4], 0, 2, 1.0, 0.01, six) is True
    T[4, 3, 3] = 0.25
    assert costs_mod._hold_costs_counts(U[4, 2], T[4], 0, 2, 1.0, 0.01, six) is False
    with pytest.raises(ValueError, match="entry and held must be edges 0..5"):
        costs_mod._hold_costs_counts(U[4, 2], T[4], 6, 2, 1.0, 0.01, six)
    with pytest.raises(ValueError, match="U_row and out must hold 6 values, T_cell 36"):
        costs_mod._hold_costs_counts(U[4], T[4], 0, 2, 1.0, 0.01, six)
    hold_ref = np.maximum(U[4, 2] + costs_mod.traffic_term(T[4], 1.0)[0], 0.01)
    hold_ref[2] = np.inf
    fallback = costs_mod.hold_first_arc_costs(U[4], T[4], 1.0, 0, 2, 0.01, check=False)
    assert fallback.tobytes() == hold_ref.tobytes()
    T[4, 3, 3] = 3.0
    # the numpy fallback gives the decayed view's costs
    T[4, 0, 1] = 0.5
    ref = np.maximum(U + costs_mod.traffic_term(T, 1.0), 0.01)
    assert costs_mod.cell_costs(U, T, 1.0, 0.01, check=False).tobytes() == ref.tobytes()


def test_a_search_or_a_refused_call_leaves_no_state_behind():
    # the graph keeps scratch flags (targets, excluded cells) between calls
    g = HexGrid(2, 2.5)
    used, fresh = Router(g, "compiled"), Router(g, "compiled")
    rng = np.random.default_rng(31)
    C = rng.integers(1, 3, (g.n_cells, 6, 6)).astype(float)
    dist, pred = np.empty(used.n_nodes), np.empty(used.n_nodes, dtype=np.int32)
    for trial in range(40):
        c, entry = int(rng.integers(g.n_cells)), int(rng.integers(6))
        dest = int(rng.integers(g.n_boundary))
        targets = tuple(int(t) for t in rng.integers(0, used.n_states, 3))
        used._compiled.search(C, (int(rng.integers(g.n_cells)),), used.n_states, targets,
                              dist, pred)
        with pytest.raises(ValueError):  # refused after marking every state and a cell
            used._compiled.search(C, (0, g.n_cells), used.n_states,
                                  (*range(used.n_states), -1), dist, pred)
        assert used.plan(C, c, entry, dest) == fresh.plan(C, c, entry, dest), trial


@pytest.mark.parametrize("bad", [np.nan, -0.5, -np.inf])
def test_costs_dijkstra_cannot_use_are_refused_not_searched(bad):
    # a negative or NaN weight could settle a node twice and overrun the queue
    g = HexGrid(1, 2.5)
    r = Router(g, "compiled")
    graph, goal = r._compiled, r.n_states
    C = np.ones((g.n_cells, 6, 6))
    dist, pred = np.empty(r.n_nodes), np.empty(r.n_nodes, dtype=np.int32)
    poisoned = C.copy()
    poisoned[3, 2, 4] = bad
    with pytest.raises(ValueError, match=r"costs must be >= 0 \(\+inf allowed\), no NaN"):
        graph.plan(poisoned, None, 0, 0, goal, 0, 0, (), 1e-9, -1.0)
    with pytest.raises(ValueError, match=r"costs must be >= 0 \(\+inf allowed\), no NaN"):
        graph.search(poisoned, (), goal, None, dist, pred)
    with pytest.raises(ValueError, match=r"first must be >= 0 \(\+inf allowed\), no NaN"):
        graph.plan(C, np.full(6, bad), 0, 0, goal, 0, 0, (), 1e-9, -1.0)
    with pytest.raises(ValueError, match="tie_rtol must be a finite number >= 0"):
        graph.plan(C, None, 0, 0, goal, 0, 0, (), bad, -1.0)
    inf_ok = C.copy()
    inf_ok[3] = np.inf  # an unusable cell is fine
    assert graph.plan(inf_ok, None, 0, 0, goal, 0, 0, (), 1e-9, -1.0) is not None
