"""Least-cost routing over cell crossings (docs/model.md section 4). Engine-free.

State graph: state ``cell * 6 + entry`` means "just entered ``cell`` through
edge ``entry``"; after the ``6 n`` states come one goal node per boundary edge
in ``grid.boundary`` order. From state ``(X, i)`` there is one arc per exit
``j`` with weight ``costs[X, i, j]``: to state ``(Y, (j + 3) % 6)`` when ``Y``,
the neighbour across ``j``, exists, otherwise (``j`` a boundary edge) to that
edge's goal node. Only the destination's goal node is searched from, so arcs
to the other goal nodes are dead ends: there are no usable arcs out of the
grid but the one to the goal. U-turns (``j == i``) are ordinary arcs. Arcs into
an excluded cell get weight ``np.inf``.

The CSR structure of the transposed graph is built once per grid; a query
runs one Dijkstra from the goal over it, which gives the states' cost-to-goal.
Costs are in the units of the cost array (miles, docs/model.md section 3).

Equal-cost first exits (docs/model.md section 4): only the first arc of a plan is acted
on. The exits ``j`` whose total ``first[j] + cost-to-goal(target of j)`` is within
a relative ``TIE_RTOL`` (1e-9) of the least total are tied; they come out in
``Plan.tied`` (increasing edge order). Without ``tie_draw`` the lowest tied exit
is taken (``routing.tie_break = "lowest-edge"``); with ``tie_draw = u`` in
[0, 1) the tied exit ``tied[floor(u * len(tied))]``, so a uniform ``u`` from the
run's own tie stream gives a uniform choice (``"random"``, the default). The
totals come from the one search from the goal, so a tie costs nothing extra, and
the choice depends on the search's distances only, never on the order in which it
settles equal-distance states.

The rest of the path, after the first arc, follows the search's predecessors:
Two searches give the same result (same paths, same floating-point costs):
``"compiled"``, the C code of :mod:`hexbridge.model._speedups` (``StateGraph.plan``:
the search reads the weights from the cost array and stops once the current
cell's neighbour states are settled, then the first arc and the path as below);
and ``"scipy"``, ``scipy.sparse.csgraph.dijkstra`` over the whole graph and the
rest in Python. Among equal-cost paths both take the one their settle order gives:
increasing cost-to-goal, equal costs in decreasing state index (scipy's order
since its Dijkstra uses a priority queue; the C search keeps it, see its
header). The compiled search is the default when the module was built at
install (it needs a C compiler); without it the router uses scipy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .geometry import N_EDGES, HexGrid, check_edge

try:
    from ._speedups import StateGraph as _StateGraph
except ImportError:  # built without a C compiler: scipy's search, same results
    _StateGraph = None

DIJKSTRA_SEARCHES = ("compiled", "scipy")
# the search a Router uses unless told otherwise
DEFAULT_DIJKSTRA = "compiled" if _StateGraph is not None else "scipy"


def _dijkstra(graph, goal: int) -> tuple[np.ndarray, np.ndarray]:
    """scipy's search from ``goal`` over the transposed graph (imported on first use)."""
    from scipy.sparse.csgraph import dijkstra

    return dijkstra(graph, directed=True, indices=goal, return_predecessors=True)

TIE_RTOL = 1e-9  # first arcs within this relative tolerance of the best count as ties


@dataclass(frozen=True)
class Plan:
    """Result of a routing query.

    ``exit_edge``: the first arc's exit edge (the only thing acted on);
    ``cost``: total path cost (cost units, miles), first and final arcs
    included; ``crossings``: ``(cell, entry_edge, exit_edge)`` for every cell
    crossing of the path, the first in the current cell, the last leaving the
    destination cell through the destination edge.
    """

    exit_edge: int
    cost: float
    crossings: tuple[tuple[int, int, int], ...]
    tied: tuple[int, ...] = ()  # the tied first exits (increasing), exit_edge among them


def _check_dest(grid: HexGrid, dest) -> int:
    if (
        isinstance(dest, bool)
        or not isinstance(dest, (int, np.integer))
        or not (0 <= int(dest) < grid.n_boundary)
    ):
        raise ValueError(f"dest must be a boundary index in 0..{grid.n_boundary - 1}, got {dest!r}")
    return int(dest)


def _check_costs(grid: HexGrid, costs) -> np.ndarray:
    arr = np.ascontiguousarray(costs, dtype=np.float64)
    want = (grid.n_cells, N_EDGES, N_EDGES)
    if arr.shape != want:
        raise ValueError(f"costs must have shape {want}, got {arr.shape}")
    if not (arr >= 0).all():
        raise ValueError("costs must be >= 0 (np.inf for unusable pairs), no NaN")
    return arr


def _check_first(first_arc_costs) -> np.ndarray | None:
    if first_arc_costs is None:
        return None
    arr = np.ascontiguousarray(first_arc_costs, dtype=np.float64)
    if arr.shape != (N_EDGES,):
        raise ValueError(f"first_arc_costs must have shape (6,), got {arr.shape}")
    if not (arr >= 0).all():
        raise ValueError("first_arc_costs must be >= 0 (np.inf allowed), no NaN")
    return arr


def _check_tie_draw(tie_draw) -> float | None:
    if tie_draw is None:
        return None
    if isinstance(tie_draw, bool) or not isinstance(tie_draw, (int, float, np.floating)) or \
            not (0.0 <= float(tie_draw) < 1.0):
        raise ValueError(f"tie_draw must be None or a number in [0, 1), got {tie_draw!r}")
    return float(tie_draw)


def _check_excluded(grid: HexGrid, excluded) -> list[int]:
    if excluded is None:
        return []
    if not isinstance(excluded, Iterable):
        raise ValueError(f"excluded must be an iterable of cell indices, got {excluded!r}")
    out = []
    for c in excluded:
        if (
            isinstance(c, bool)
            or not isinstance(c, (int, np.integer))
            or not (0 <= int(c) < grid.n_cells)
        ):
            raise ValueError(f"excluded must hold cell indices in 0..{grid.n_cells - 1}, got {c!r}")
        out.append(int(c))
    return out


class Router:
    """Dijkstra router over the cell-crossing state graph of one grid."""

    def __init__(self, grid: HexGrid, dijkstra: str | None = None):
        if not isinstance(grid, HexGrid):
            raise ValueError(f"grid must be a HexGrid, got {type(grid).__name__}")
        if dijkstra is None:
            dijkstra = DEFAULT_DIJKSTRA
        if dijkstra not in DIJKSTRA_SEARCHES:
            raise ValueError(f"dijkstra must be one of {', '.join(DIJKSTRA_SEARCHES)}, "
                             f"got {dijkstra!r}")
        if dijkstra == "compiled" and _StateGraph is None:
            raise ValueError("dijkstra 'compiled' needs hexbridge.model._speedups, which was not "
                             "built (no C compiler at install); use 'scipy'")
        self.dijkstra = dijkstra
        self.grid = grid
        n = grid.n_cells
        self.n_states = N_EDGES * n
        self.n_nodes = self.n_states + grid.n_boundary
        nb = grid.neighbours
        # target node of arc (X, i, j): independent of i
        tgt = np.empty((n, N_EDGES), dtype=np.int64)
        opp = (np.arange(N_EDGES) + 3) % N_EDGES
        inside = nb >= 0
        tgt[inside] = (nb * N_EDGES + opp[None, :])[inside]
        bc, be = grid.boundary[:, 0], grid.boundary[:, 1]
        tgt[bc, be] = self.n_states + np.arange(grid.n_boundary)
        self._target = tgt  # (n, 6)
        self._target_list = tgt.tolist()
        self._nb_list = nb.tolist()
        # one arc per cost entry, flat index X*36 + i*6 + j
        src = np.repeat(np.arange(self.n_states), N_EDGES)
        dst = np.repeat(tgt[:, None, :], N_EDGES, axis=1).reshape(-1)
        order = np.argsort(dst, kind="stable")
        self._order = order  # CSR data position -> flat cost index
        counts = np.bincount(dst, minlength=self.n_nodes)
        indptr = np.zeros(self.n_nodes + 1, dtype=np.int32)
        np.cumsum(counts, out=indptr[1:])
        self._indptr = indptr
        self._indptr_list = indptr.tolist()
        # transposed graph: row = forward target, column = forward source
        indices = self._indices = src[order].astype(np.int32)
        self._data = np.zeros(order.size)
        self._graph = None
        self._compiled = None
        if dijkstra == "compiled":  # scipy is not imported: `hexbridge run` starts faster
            self._compiled = _StateGraph(indptr, indices, order, n * N_EDGES ** 2,
                                         nb.reshape(-1), tgt.reshape(-1))
        self._dest_cell = grid.boundary[:, 0].tolist()
        self._dest_edge = grid.boundary[:, 1].tolist()

    def _scipy_graph(self):
        """The transposed graph as a scipy CSR matrix (built, and scipy imported, on first
        use: only the scipy search and the reference paths need it)."""
        if self._graph is None:
            import scipy.sparse as sp

            self._graph = sp.csr_matrix((self._data, self._indices, self._indptr),
                                        shape=(self.n_nodes, self.n_nodes))
        return self._graph

    def plan(
        self,
        costs: np.ndarray,
        cell: int,
        entry: int,
        dest: int,
        excluded: Iterable[int] = (),
        first_arc_costs: np.ndarray | None = None,
        *,
        tie_draw: float | None = None,
        check: bool = True,
    ) -> Plan | None:
        """Least-cost path from state "just entered ``cell`` through ``entry``" to
        boundary edge ``dest`` (row of ``grid.boundary``).

        ``costs`` (n, 6, 6) arc costs (miles, np.inf = unusable), ``excluded``
        cells that no arc may enter, ``first_arc_costs`` (6,) replacing
        ``costs[cell, entry, :]`` for the first arc only (hold timeout; np.inf
        for an exit that must not be the first). Ties between first exits within
        1e-9 relative: the lowest exit index, or with ``tie_draw`` (a number in
        [0, 1)) the tied exit ``tied[floor(tie_draw * len(tied))]`` (module
        docstring). Returns None if the goal cannot be reached.

        ``check=False`` skips the input checks, for callers that build valid
        inputs themselves: ``costs`` a float64 (n, 6, 6) array >= 0,
        ``first_arc_costs`` None or a float64 (6,) array >= 0, ``cell``,
        ``entry``, ``dest`` and the ``excluded`` cells Python ints in range
        (``excluded`` a tuple, list or set). Same result as the checked call.
        """
        if check:
            grid = self.grid
            c = grid.check_cell(cell)
            i = check_edge("entry", entry)
            d = _check_dest(grid, dest)
            arr = _check_costs(grid, costs)
            first = _check_first(first_arc_costs)
            exc: Iterable[int] = _check_excluded(grid, excluded)
            u = _check_tie_draw(tie_draw)
        else:
            c, i, d, arr, first, exc = cell, entry, dest, costs, first_arc_costs, excluded
            u = tie_draw
        return self._plan(arr, c, i, d, exc, first, -1.0 if u is None else u)

    def _plan(
        self,
        arr: np.ndarray,
        c: int,
        i: int,
        d: int,
        exc: Iterable[int],
        first: np.ndarray | None,
        u: float,
    ) -> Plan | None:
        """:meth:`plan` on checked inputs (``u < 0``: the lowest tied exit). Compiled: all
        of it in C. Scipy: the search, then Python scalars and lists for the six first
        arcs and the predecessor walk (same floats, same ties as numpy)."""
        dest_cell, dest_edge = self._dest_cell[d], self._dest_edge[d]
        goal = self.n_states + d
        if self._compiled is not None:
            found = self._compiled.plan(arr, first, c, i, goal, dest_cell, dest_edge,
                                        tuple(exc) if exc else (), TIE_RTOL, u)
            if found is None:
                return None
            return Plan(exit_edge=found[0], cost=found[1], crossings=found[2], tied=found[3])
        data = self._scipy_graph().data
        np.take(arr.reshape(-1), self._order, out=data)
        excl: set[int] | tuple[()] = ()
        if exc:  # no set() built for the usual empty tuple
            excl = set(exc)
            indptr = self._indptr_list
            for y in excl:
                data[indptr[N_EDGES * y] : indptr[N_EDGES * y + N_EDGES]] = np.inf
        dist, pred = _dijkstra(self._graph, goal)

        fac = (arr[c, i, :] if first is None else first).tolist()
        nbrow = self._nb_list[c]
        trow = self._target_list[c]
        inf = math.inf
        totals = [inf] * N_EDGES
        for j in range(N_EDGES):
            if c == dest_cell and j == dest_edge:
                totals[j] = fac[j]
            elif nbrow[j] >= 0 and nbrow[j] not in excl:
                totals[j] = fac[j] + dist.item(trow[j])
        best = min(totals)
        if not best < inf:
            return None
        thr = best + TIE_RTOL * best
        tied = tuple(j for j in range(N_EDGES) if totals[j] <= thr)
        j0 = tied[0] if u < 0 else tied[min(int(u * len(tied)), len(tied) - 1)]
        cost = totals[j0]

        crossings = [(c, i, j0)]
        node = goal if (c == dest_cell and j0 == dest_edge) else trow[j0]
        n_states = self.n_states
        while node != goal:
            x, e = divmod(node, N_EDGES)
            nxt = pred.item(node)
            if nxt == goal:
                crossings.append((x, e, dest_edge))
            elif 0 <= nxt < n_states:
                crossings.append((x, e, (nxt % N_EDGES + 3) % N_EDGES))
            else:  # pragma: no cover - defensive: dist[node] is finite
                raise RuntimeError("broken predecessor chain")
            node = nxt
        return Plan(exit_edge=j0, cost=cost, crossings=tuple(crossings), tied=tied)

    def _plan_reference(
        self,
        costs: np.ndarray,
        cell: int,
        entry: int,
        dest: int,
        excluded: Iterable[int] = (),
        first_arc_costs: np.ndarray | None = None,
    ) -> Plan | None:
        """The numpy implementation of :meth:`plan` before the fast path (kept as the
        test oracle and benchmark baseline of :meth:`plan`; the tied exits added, the
        lowest taken)."""
        grid = self.grid
        c = grid.check_cell(cell)
        i = check_edge("entry", entry)
        d = _check_dest(grid, dest)
        arr = _check_costs(grid, costs)
        first = _check_first(first_arc_costs)
        exc = _check_excluded(grid, excluded)

        data = self._scipy_graph().data
        np.take(arr.reshape(-1), self._order, out=data)
        indptr = self._indptr
        for y in exc:
            data[indptr[N_EDGES * y] : indptr[N_EDGES * y + N_EDGES]] = np.inf
        goal = self.n_states + d
        dist, pred = _dijkstra(self._graph, goal)

        fac = arr[c, i, :] if first is None else first
        excl = set(exc)
        nbrow = self._nb_list[c]
        trow = self._target_list[c]
        dest_cell, dest_edge = self._dest_cell[d], self._dest_edge[d]
        totals = np.full(N_EDGES, np.inf)
        for j in range(N_EDGES):
            if c == dest_cell and j == dest_edge:
                totals[j] = fac[j]
            elif nbrow[j] >= 0 and nbrow[j] not in excl:
                totals[j] = fac[j] + dist[trow[j]]
        best = float(totals.min())
        if not np.isfinite(best):
            return None
        tied = tuple(int(j) for j in np.flatnonzero(totals <= best + TIE_RTOL * best))
        j0 = tied[0]
        cost = float(totals[j0])

        crossings = [(c, i, j0)]
        node = goal if (c == dest_cell and j0 == dest_edge) else trow[j0]
        n_states = self.n_states
        while node != goal:
            x, e = divmod(int(node), N_EDGES)
            nxt = int(pred[node])
            if nxt == goal:
                crossings.append((x, e, dest_edge))
            elif 0 <= nxt < n_states:
                crossings.append((x, e, (nxt % N_EDGES + 3) % N_EDGES))
            else:  # pragma: no cover - defensive: dist[node] is finite
                raise RuntimeError("broken predecessor chain")
            node = nxt
        return Plan(exit_edge=j0, cost=cost, crossings=tuple(crossings), tied=tied)


def reference_plan(
    grid: HexGrid,
    costs: np.ndarray,
    cell: int,
    entry: int,
    dest: int,
    excluded: Iterable[int] = (),
    first_arc_costs: np.ndarray | None = None,
) -> float | None:
    """Test oracle: optimal path cost (miles) of the same query as :meth:`Router.plan`,
    computed with a freshly built networkx graph; None if unreachable."""
    import networkx as nx

    c = grid.check_cell(cell)
    i = check_edge("entry", entry)
    d = _check_dest(grid, dest)
    arr = _check_costs(grid, costs)
    first = _check_first(first_arc_costs)
    excl = set(_check_excluded(grid, excluded))
    dest_cell, dest_edge = (int(v) for v in grid.boundary[d])

    g = nx.DiGraph()
    goal = "goal"

    def arcs_out(x: int, weights) -> list[tuple[object, float]]:
        out: list[tuple[object, float]] = []
        for j in range(N_EDGES):
            w = float(weights[j])
            if not np.isfinite(w):
                continue
            if x == dest_cell and j == dest_edge:
                out.append((goal, w))
                continue
            y = int(grid.neighbours[x, j])
            if y < 0 or y in excl:
                continue
            out.append(((y, (j + 3) % N_EDGES), w))
        return out

    for x in range(grid.n_cells):
        for e in range(N_EDGES):
            for v, w in arcs_out(x, arr[x, e]):
                g.add_edge((x, e), v, weight=w)
    source: object = (c, i)
    if first is not None:
        source = "start"
        g.add_node(source)
        for v, w in arcs_out(c, first):
            g.add_edge(source, v, weight=w)
    if goal not in g or source not in g:
        return None
    try:
        return float(nx.dijkstra_path_length(g, source, goal, weight="weight"))
    except nx.NetworkXNoPath:
        return None
