"""SUMO ids of the hex network's edges, the two vehicle classes and the aircraft type.

The one place that knows how an edge id is spelt (``hexbridge.sumo.netgen`` writes
the network with these names, see its docstring) and how to read its kind back
from the id; and the one definition of the kinematic aircraft vehicle type, used
both for the live run (:meth:`SumoAdapter.define_vehicle_type`) and in the replay
file (``routes.rou.xml``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

AIRCRAFT_VCLASS = "aircraft"
HOLD_VCLASS = "custom1"

VTYPE = "hexbridge_aircraft"
VTYPE_HOLD = VTYPE + "_hold"  # the replay's type of vehicles that flew a hold edge


def class_vtype(name: str | None) -> str:
    """The SUMO vehicle type of a fleet class (docs/model.md, Extensions); None: the one type of a
    scenario without ``[fleet]``."""
    return VTYPE if name is None else f"{VTYPE}_{name}"

# the kinematic aircraft type (constant speed, instant accel, tau 0.1 s), as
# (SUMO XML attribute, value) in the order the replay file writes them; maxSpeed is
# the scenario's speed
VTYPE_ATTRIBUTES = (("length", 1.0), ("minGap", 0.0), ("accel", 1000.0), ("decel", 1000.0),
                    ("emergencyDecel", 1000.0), ("apparentDecel", 1000.0), ("sigma", 0.0),
                    ("tau", 0.1))
VTYPE_SPEED_FACTOR = 1.0
VTYPE_SPEED_DEV = 0.0


def pair_edge_id(q: int, r: int, i: int, j: int) -> str:
    """SUMO id of the pair edge (i -> j) of cell (q, r); for i == j the first U-turn half."""
    return f"c{q}_{r}_{i}{j}" + ("a" if i == j else "")


def uturn_edge_ids(q: int, r: int, i: int) -> tuple[str, str, str]:
    """The three SUMO edges of the U-turn pair (i, i) of cell (q, r), in driving order."""
    base = f"c{q}_{r}_{i}{i}"
    return base + "a", base + "m", base + "b"


def hold_edge_id(q: int, r: int, j: int, k: int) -> str:
    return f"h{q}_{r}_{j}{k}"


def entry_stub_id(q: int, r: int, e: int) -> str:
    return f"in{q}_{r}_{e}"


def exit_stub_id(q: int, r: int, e: int) -> str:
    return f"out{q}_{r}_{e}"


# edge kinds by id prefix (the ids above): cell pairs and U-turn parts start with "c"
PAIR, HOLD, ENTRY_STUB, EXIT_STUB = "pair", "hold", "in", "out"


def edge_kind(edge: str) -> str:
    """``pair`` (a cell pair or a U-turn part), ``hold``, ``in`` or ``out`` of an edge id."""
    if edge.startswith("h"):
        return HOLD
    if edge.startswith("in"):
        return ENTRY_STUB
    if edge.startswith("out"):
        return EXIT_STUB
    return PAIR


def hold_edge_exit(edge: str) -> int:
    """The new exit ``k`` of the hold edge ``h{q}_{r}_{j}{k}``."""
    return int(edge[-1])


class EdgeIndex:
    """The SUMO edges of every cell pair of a grid, both ways: ``pair_ids[c][i][j]``
    (one pair edge, the three parts of a U-turn, or none for a U-turn at a boundary
    edge) and ``edge_pair[edge] = (c, i, j)``; and the edges of a model plan."""

    def __init__(self, grid: Any):
        self.grid = grid
        n_edges = 6
        self.pair_ids = [[[self._pair_edges(c, i, j) for j in range(n_edges)]
                          for i in range(n_edges)] for c in range(grid.n_cells)]
        self.exit_stubs = [[exit_stub_id(int(q), int(r), j) for j in range(n_edges)]
                           for q, r in grid.cells.tolist()]  # exit_stubs[c][j]
        self.edge_pair: dict[str, tuple[int, int, int]] = {}
        for c in range(grid.n_cells):
            for i in range(n_edges):
                for j in range(n_edges):
                    for e in self.pair_ids[c][i][j]:
                        self.edge_pair[e] = (c, i, j)

    def _pair_edges(self, c: int, i: int, j: int) -> list[str]:
        q, r = self.grid.coord(c)
        if i == j:
            if self.grid.neighbours[c, i] < 0:
                return []
            return list(uturn_edge_ids(q, r, i))
        return [pair_edge_id(q, r, i, j)]

    def n_edges(self, crossing: tuple[int, int, int]) -> int:
        """How many SUMO edges the crossing (cell, i, j) is flown on."""
        c, i, j = crossing
        return len(self.pair_ids[c][i][j])

    def cell_edges(self, cells: Sequence[int]) -> list[str]:
        """Every pair and U-turn edge of ``cells``."""
        n_edges = 6
        return [e for c in cells for i in range(n_edges) for j in range(n_edges)
                for e in self.pair_ids[c][i][j]]

    def plan_edges(self, crossings: Sequence[tuple[int, int, int]]) -> list[str]:
        """The SUMO edges of a plan's crossings, then the exit stub of the last one."""
        edges: list[str] = []
        for c, i, j in crossings:
            edges += self.pair_ids[c][i][j]
        c, _i, j = crossings[-1]
        edges.append(self.exit_stubs[c][j])
        return edges
