"""Hexagonal airspace geometry (docs/model.md section 1). Engine-free: numpy only.

Conventions (docs/model.md section 1):

* cells are a hexagon of hexagons: the centre cell plus ``rings`` rings,
  ``3R^2 + 3R + 1`` cells in axial coordinates ``(q, r)``;
* flat-top orientation, centre of ``(q, r)`` at ``x = 1.5 s q``,
  ``y = sqrt(3) s (r + q/2)`` (miles);
* edge ``e`` (0..5) has its outward normal at ``30 + 60 e`` degrees; the
  neighbour across it is ``(q, r) + DIRS[e]``, which sees the edge as
  ``(e + 3) % 6``; edge ``e`` runs between the cell's vertices ``e`` and
  ``e + 1`` (vertex ``v`` at ``60 v`` degrees from the centre).

Units: miles (lengths), square miles (areas).
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

MILE_M = 1609.344  # metres per statute mile
DIRS: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1))
N_EDGES = 6
SQRT3 = math.sqrt(3.0)


def check_edge(name: str, e: int) -> int:
    """Validate an edge index (0..5) and return it as int."""
    if isinstance(e, bool) or not isinstance(e, (int, np.integer)) or not 0 <= int(e) < N_EDGES:
        raise ValueError(f"{name} must be an edge index in 0..5, got {e!r}")
    return int(e)


def opposite(e: int) -> int:
    """The edge index under which the neighbour across ``e`` sees the shared edge."""
    return (e + 3) % N_EDGES


def cell_count(rings: int) -> int:
    """Number of cells of a hexagon of hexagons with ``rings`` rings: 3R^2 + 3R + 1."""
    return 3 * rings * rings + 3 * rings + 1


def unimpeded_cost_matrix(edge_miles: float) -> np.ndarray:
    """The 6x6 unimpeded transit cost ``U`` in miles (docs/model.md section 3).

    ``U[i][j]`` is the distance between the midpoints of edges ``i`` and ``j``
    (0.866 s for neighbouring edges, 1.5 s two apart, sqrt(3) s opposite);
    the U-turn ``U[i][i]`` costs 4 s.
    """
    if not edge_miles > 0:
        raise ValueError(f"edge_miles must be > 0, got {edge_miles!r}")
    apothem = SQRT3 / 2.0 * edge_miles
    ang = np.radians(30.0 + 60.0 * np.arange(N_EDGES))
    mid = apothem * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    u = np.linalg.norm(mid[:, None, :] - mid[None, :, :], axis=2)
    np.fill_diagonal(u, 4.0 * edge_miles)
    return u


def disc_intersection_area(r1: float, r2: float, d: float) -> float:
    """Area of the intersection of two discs with radii ``r1``, ``r2`` (miles)
    whose centres are ``d`` miles apart, in square miles."""
    if r1 <= 0 or r2 <= 0:
        raise ValueError(f"disc radii must be > 0, got {r1!r} and {r2!r}")
    if d < 0:
        raise ValueError(f"centre distance must be >= 0, got {d!r}")
    if d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return math.pi * min(r1, r2) ** 2
    a1 = r1 * r1 * math.acos(max(-1.0, min(1.0, (d * d + r1 * r1 - r2 * r2) / (2 * d * r1))))
    a2 = r2 * r2 * math.acos(max(-1.0, min(1.0, (d * d + r2 * r2 - r1 * r1) / (2 * d * r2))))
    k = 0.5 * math.sqrt(max(0.0, (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)))
    return a1 + a2 - k


class HexGrid:
    """The radius-``rings`` hexagon of flat-top hexagons with edge ``edge_miles``.

    Cells are indexed 0..n-1 in sorted ``(q, r)`` order. Arrays:

    * ``cells``: (n, 2) axial coordinates;
    * ``neighbours``: (n, 6) index of the neighbour across each edge, -1 outside;
    * ``boundary``: (nb, 2) ``(cell, edge)`` of the boundary edges in order
      counter-clockwise around the rim starting at the smallest angle from east;
    * ``centres`` (n, 2) and ``midpoints`` (n, 6, 2) in miles;
    * ``U``: the 6x6 unimpeded cost matrix in miles.
    """

    def __init__(self, rings: int = 5, edge_miles: float = 2.5):
        if isinstance(rings, bool) or not isinstance(rings, (int, np.integer)) or rings < 1:
            raise ValueError(f"rings must be an integer >= 1, got {rings!r}")
        if isinstance(edge_miles, bool) or not isinstance(edge_miles, (int, float)) or not (
            math.isfinite(edge_miles) and edge_miles > 0
        ):
            raise ValueError(f"edge_miles must be a finite number > 0, got {edge_miles!r}")
        self.rings = int(rings)
        self.edge_miles = float(edge_miles)
        R = self.rings
        coords = [
            (q, r)
            for q in range(-R, R + 1)
            for r in range(-R, R + 1)
            if max(abs(q), abs(r), abs(q + r)) <= R
        ]
        self.cells = np.array(coords, dtype=np.int64)
        self.index: dict[tuple[int, int], int] = {c: k for k, c in enumerate(coords)}
        n = len(coords)
        nb = np.full((n, N_EDGES), -1, dtype=np.int64)
        for k, (q, r) in enumerate(coords):
            for e, (dq, dr) in enumerate(DIRS):
                nb[k, e] = self.index.get((q + dq, r + dr), -1)
        self.neighbours = nb
        s = self.edge_miles
        qs = self.cells[:, 0].astype(float)
        rs = self.cells[:, 1].astype(float)
        self.centres = np.stack([1.5 * s * qs, SQRT3 * s * (rs + qs / 2.0)], axis=1)
        ang = np.radians(30.0 + 60.0 * np.arange(N_EDGES))
        normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        self.midpoints = self.centres[:, None, :] + (SQRT3 / 2.0 * s) * normals[None, :, :]
        vang = np.radians(60.0 * np.arange(N_EDGES))
        vdir = np.stack([np.cos(vang), np.sin(vang)], axis=1)
        self.vertices = self.centres[:, None, :] + s * vdir[None, :, :]
        self.U = unimpeded_cost_matrix(s)
        bcells, bedges = np.nonzero(nb < 0)
        mids = self.midpoints[bcells, bedges]
        theta = np.mod(np.arctan2(mids[:, 1], mids[:, 0]), 2 * math.pi)
        order = np.lexsort((bedges, bcells, np.round(theta, 12)))
        self.boundary = np.stack([bcells[order], bedges[order]], axis=1)
        self._boundary_lookup = {
            (int(c), int(e)): k for k, (c, e) in enumerate(self.boundary)
        }

    # -- sizes and lookups -------------------------------------------------
    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    @property
    def n_boundary(self) -> int:
        return int(self.boundary.shape[0])

    def cell_index(self, q: int, r: int) -> int:
        """Index of cell ``(q, r)``; ValueError if it is not in the grid."""
        try:
            return self.index[(int(q), int(r))]
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"cell ({q!r}, {r!r}) is not in the grid: need max(|q|, |r|, |q+r|) <= {self.rings}"
            ) from None

    def check_cell(self, cell: int) -> int:
        """Validate a cell index (0..n-1)."""
        if isinstance(cell, bool) or not isinstance(cell, (int, np.integer)) or not (
            0 <= int(cell) < self.n_cells
        ):
            raise ValueError(f"cell must be a cell index in 0..{self.n_cells - 1}, got {cell!r}")
        return int(cell)

    def coord(self, cell: int) -> tuple[int, int]:
        """Axial ``(q, r)`` of a cell index."""
        c = self.check_cell(cell)
        return int(self.cells[c, 0]), int(self.cells[c, 1])

    def neighbour(self, cell: int, e: int) -> int:
        """Index of the neighbour across edge ``e`` of ``cell``, or -1 outside the grid."""
        return int(self.neighbours[self.check_cell(cell), check_edge("edge", e)])

    def is_boundary(self, cell: int, e: int) -> bool:
        """True if edge ``e`` of ``cell`` faces outside the airspace."""
        return self.neighbour(cell, e) < 0

    def boundary_index(self, cell: int, e: int) -> int:
        """Position of boundary edge ``(cell, e)`` in rim order; ValueError if it is not one."""
        k = self._boundary_lookup.get((self.check_cell(cell), check_edge("edge", e)))
        if k is None:
            raise ValueError(f"edge {e} of cell {self.coord(cell)} is not a boundary edge")
        return k

    def edge_midpoint(self, cell: int, e: int) -> tuple[float, float]:
        """Midpoint of edge ``e`` of ``cell`` in miles."""
        p = self.midpoints[self.check_cell(cell), check_edge("edge", e)]
        return float(p[0]), float(p[1])

    def edge_vertices(self, cell: int, e: int) -> np.ndarray:
        """(2, 2) end points of edge ``e`` of ``cell`` in miles."""
        c, e = self.check_cell(cell), check_edge("edge", e)
        return self.vertices[c, [e, (e + 1) % N_EDGES]]

    def boundary_share_vertex(self, a: int, b: int) -> bool:
        """True if boundary edges ``a`` and ``b`` (rim positions) share a vertex (or are equal)."""
        va = self.edge_vertices(*map(int, self.boundary[a]))
        vb = self.edge_vertices(*map(int, self.boundary[b]))
        tol = 1e-9 * self.edge_miles
        return bool((np.linalg.norm(va[:, None, :] - vb[None, :, :], axis=2) < tol).any())

    @cached_property
    def boundary_adjacency(self) -> np.ndarray:
        """(nb, nb) bool: boundary edges that are equal or share a vertex."""
        v = self.vertices[self.boundary[:, 0, None], (self.boundary[:, 1, None] + np.arange(2)) % 6]
        flat = v.reshape(-1, 2)
        d = np.linalg.norm(flat[:, None, :] - flat[None, :, :], axis=2) < 1e-9 * self.edge_miles
        nb = self.n_boundary
        return d.reshape(nb, 2, nb, 2).any(axis=(1, 3))

    # -- reference figures -----------------------------------------------
    @property
    def reference_diameter(self) -> float:
        """Diameter of the airspace reference disc in miles: ``s * 2 * sqrt(3R^2+3R+1)``
        (47.697 mi for R = 5, s = 2.5)."""
        return self.edge_miles * 2.0 * math.sqrt(cell_count(self.rings))

    @property
    def reference_area(self) -> float:
        """Area of the reference disc in square miles (1786.78 for the default grid)."""
        return math.pi * (self.reference_diameter / 2.0) ** 2

    @property
    def cells_area(self) -> float:
        """Area covered by the cells in square miles (1477.66 for the default grid)."""
        return self.n_cells * 1.5 * SQRT3 * self.edge_miles**2

    def clipped_disc_area(self, x: float, y: float, range_miles: float) -> float:
        """Area (sq mi) of the disc of radius ``range_miles`` around ``(x, y)`` (miles)
        clipped to the reference disc centred on the grid (docs/model.md section 8)."""
        if not range_miles > 0:
            raise ValueError(f"range_miles must be > 0, got {range_miles!r}")
        return disc_intersection_area(
            float(range_miles), self.reference_diameter / 2.0, math.hypot(x, y)
        )
