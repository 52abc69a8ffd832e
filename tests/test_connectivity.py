"""grid.closed validation: the breadth-first search over open cells accepts exactly the
closed sets for which the router finds a plan from every origin to every destination."""

from __future__ import annotations

import numpy as np
import pytest

from hexbridge.model.config import ConfigError, scenario_from_dict
from hexbridge.model.geometry import N_EDGES, HexGrid
from hexbridge.model.router import Router


def _router_connected(grid: HexGrid, closed: set[tuple[int, int]]) -> bool:
    """The rule as the router sees it (what config checked before the search)."""
    closed_idx = {grid.index[c] for c in closed}
    costs = np.ones((grid.n_cells, N_EDGES, N_EDGES))
    for c in closed_idx:
        costs[c] = np.inf
    router = Router(grid)
    open_b = [b for b in range(grid.n_boundary) if int(grid.boundary[b, 0]) not in closed_idx]
    if not open_b:
        return False
    allowed = ~grid.boundary_adjacency
    for o in open_b:
        oc, oe = (int(x) for x in grid.boundary[o])
        for d in open_b:
            if allowed[o, d] and router.plan(costs, oc, oe, d) is None:
                return False
    return True


@pytest.mark.parametrize("seed", range(12))
def test_the_search_agrees_with_the_router(seed):
    grid = HexGrid(2, 2.5)
    rng = np.random.default_rng(seed)
    cells = [grid.coord(c) for c in range(grid.n_cells)]
    closed = {tuple(int(v) for v in cells[k])
              for k in rng.choice(len(cells), size=int(rng.integers(1, 8)), replace=False)}
    data = {"grid": {"rings": 2, "closed": [list(c) for c in sorted(closed)]}}
    try:
        scenario_from_dict(data)
        accepted = True
    except ConfigError as exc:
        assert str(exc).startswith("grid.closed"), exc
        accepted = False
    assert accepted == _router_connected(grid, closed), sorted(closed)
