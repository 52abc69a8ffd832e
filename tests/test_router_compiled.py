"""The compiled Dijkstra (hexbridge._dijkstra) returns what scipy's returns.

Which of two equal-cost paths a search returns depends on the order in which it
settles nodes of equal distance, and results for a seed depend on that. The
graphs here are full of ties (small integer weights, unusable arcs) so that a
different settle order shows up as a different predecessor.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

import hexbridge.router as router_mod
from hexbridge.geometry import HexGrid
from hexbridge.router import Router

search = router_mod._compiled_search


def test_the_compiled_search_was_built():
    # setup.py builds it when a C compiler is present (this machine has gcc); a
    # router without it falls back to scipy: same results, about 3x slower per plan
    assert search is not None, "hexbridge._dijkstra was not built: pip install -e . with gcc"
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
    n = g.shape[0]
    dist, pred = np.empty(n), np.empty(n, dtype=np.int32)
    order = np.arange(g.nnz, dtype=np.int64)
    settled = search(g.data, order, g.indices.astype(np.int32), g.indptr.astype(np.int32),
                     n_cells, excluded, source, targets, dist, pred)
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
    C = np.ones((g.n_cells, 6, 6))
    dist, pred = np.empty(r.n_nodes), np.empty(r.n_nodes, dtype=np.int32)
    ok = (C, r._order, r._indices, r._indptr, g.n_cells, (), r.n_states, None, dist, pred)
    assert search(*ok) == r.n_nodes - (g.n_boundary - 1)  # every state and one goal
    cases = {
        "costs must be a contiguous array of 8-byte items": (C.astype(np.float32),),
        "source out of range": ok[:6] + (r.n_nodes,),
        "excluded cell out of range": ok[:5] + ((g.n_cells,),),
        "target out of range": ok[:7] + ((-1,),),
        "array sizes do not match": ok[:8] + (dist[:-1],),
        "indices or order out of range": (C[:1],),
    }
    for message, head in cases.items():
        args = head + ok[len(head):]
        with pytest.raises(ValueError, match=message):
            search(*args)
    with pytest.raises(TypeError, match="excluded must be a tuple"):
        search(*ok[:5], [0], *ok[6:])
