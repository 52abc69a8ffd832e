"""Tests of the hex airspace geometry (docs/model.md section 1, and U of section 3).

Expected values are recomputed here from the SPEC formulas (axial
coordinates, flat-top centres, normals at 30 + 60 e degrees, DIRS), not read
back from hexbridge.model.geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model.geometry import DIRS, HexGrid, cell_count, unimpeded_cost_matrix

SQRT3 = math.sqrt(3.0)
SPEC_DIRS = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]


def spec_cells(R: int) -> set[tuple[int, int]]:
    return {
        (q, r)
        for q in range(-R, R + 1)
        for r in range(-R, R + 1)
        if max(abs(q), abs(r), abs(q + r)) <= R
    }


def spec_centre(q: int, r: int, s: float) -> np.ndarray:
    return np.array([1.5 * s * q, SQRT3 * s * (r + q / 2.0)])


def spec_midpoint(q: int, r: int, e: int, s: float) -> np.ndarray:
    a = math.radians(30.0 + 60.0 * e)
    return spec_centre(q, r, s) + SQRT3 / 2.0 * s * np.array([math.cos(a), math.sin(a)])


@pytest.fixture(scope="module")
def grid5() -> HexGrid:
    return HexGrid(5, 2.5)


# -- cells ------------------------------------------------------------------


@pytest.mark.parametrize("R", range(1, 7))
def test_cell_count(R):
    g = HexGrid(R, 2.5)
    assert g.n_cells == 3 * R * R + 3 * R + 1 == cell_count(R)
    assert {tuple(map(int, c)) for c in g.cells} == spec_cells(R)
    assert len({tuple(map(int, c)) for c in g.cells}) == g.n_cells  # no duplicates
    for k, c in enumerate(g.cells):
        assert g.cell_index(*c) == k
        assert g.coord(k) == (int(c[0]), int(c[1]))


def test_default_grid_is_91_cells_with_66_boundary_edges(grid5):
    assert grid5.n_cells == 91
    assert grid5.n_boundary == 66
    assert HexGrid().n_cells == 91  # defaults R = 5, s = 2.5


@pytest.mark.parametrize("R", range(1, 7))
def test_boundary_edges_are_the_outward_faces(R):
    g = HexGrid(R, 1.0)
    cells = spec_cells(R)
    expected = {
        (q, r, e)
        for (q, r) in cells
        for e, (dq, dr) in enumerate(SPEC_DIRS)
        if (q + dq, r + dr) not in cells
    }
    got = [(*g.coord(int(c)), int(e)) for c, e in g.boundary]
    assert len(got) == len(set(got)) == len(expected) == 12 * R + 6
    assert set(got) == expected


def test_centres_follow_flat_top_formula(grid5):
    for k, (q, r) in enumerate(grid5.cells):
        np.testing.assert_allclose(grid5.centres[k], spec_centre(int(q), int(r), 2.5), atol=1e-12)
    assert grid5.centres[grid5.cell_index(0, 0)].tolist() == [0.0, 0.0]


def test_cell_index_rejects_cells_outside(grid5):
    with pytest.raises(ValueError, match="not in the grid"):
        grid5.cell_index(6, 0)
    with pytest.raises(ValueError, match="not in the grid"):
        grid5.cell_index(3, 3)  # |q + r| = 6


# -- neighbours and edges ---------------------------------------------------


def test_dirs_constant_matches_spec():
    assert [tuple(d) for d in DIRS] == SPEC_DIRS


@pytest.mark.parametrize("R", [1, 2, 5])
def test_neighbours_match_dirs_and_are_symmetric(R):
    g = HexGrid(R, 2.5)
    cells = spec_cells(R)
    for c in range(g.n_cells):
        q, r = g.coord(c)
        for e, (dq, dr) in enumerate(SPEC_DIRS):
            n = g.neighbour(c, e)
            if (q + dq, r + dr) in cells:
                assert n >= 0 and g.coord(n) == (q + dq, r + dr)
                assert g.neighbour(n, (e + 3) % 6) == c  # seen from the other side
                assert not g.is_boundary(c, e)
            else:
                assert n == -1
                assert g.is_boundary(c, e)


def test_neighbour_is_across_the_outward_normal(grid5):
    # DIRS[e] must point the same way as the normal of edge e (30 + 60 e deg)
    for e in range(6):
        c = grid5.cell_index(0, 0)
        n = grid5.neighbour(c, e)
        d = grid5.centres[n] - grid5.centres[c]
        ang = math.degrees(math.atan2(d[1], d[0])) % 360
        assert ang == pytest.approx(30 + 60 * e)
        assert np.linalg.norm(d) == pytest.approx(SQRT3 * 2.5)


@pytest.mark.parametrize("s", [2.5, 1.0])
def test_midpoints_follow_spec_and_coincide_across_shared_edges(s):
    g = HexGrid(5, s)
    for c in range(g.n_cells):
        q, r = g.coord(c)
        for e in range(6):
            m = np.array(g.edge_midpoint(c, e))
            np.testing.assert_allclose(m, spec_midpoint(q, r, e, s), atol=1e-12)
            n = g.neighbour(c, e)
            if n >= 0:
                np.testing.assert_allclose(m, g.edge_midpoint(n, (e + 3) % 6), atol=1e-9)
                # the two end vertices coincide too (in reverse order)
                va, vb = g.edge_vertices(c, e), g.edge_vertices(n, (e + 3) % 6)
                np.testing.assert_allclose(va, vb[::-1], atol=1e-9)


def test_vertices_are_at_edge_length_from_centre_and_bound_the_edge(grid5):
    s = 2.5
    for c in range(grid5.n_cells):
        for e in range(6):
            v = grid5.edge_vertices(c, e)
            assert np.linalg.norm(v - grid5.centres[c], axis=1) == pytest.approx([s, s])
            assert np.linalg.norm(v[1] - v[0]) == pytest.approx(s)
            np.testing.assert_allclose(v.mean(axis=0), grid5.edge_midpoint(c, e), atol=1e-12)


def test_distinct_midpoints_count(grid5):
    mids = {tuple(np.round(grid5.midpoints[c, e], 9)) for c in range(91) for e in range(6)}
    assert len(mids) == (91 * 6 + 66) // 2 == 306


@pytest.mark.parametrize("R", range(1, 7))
def test_boundary_edges_go_around_the_rim_in_order(R):
    g = HexGrid(R, 2.5)
    nb = g.n_boundary
    angles = []
    for k in range(nb):
        c, e = map(int, g.boundary[k])
        assert g.is_boundary(c, e)
        assert g.boundary_index(c, e) == k
        x, y = g.edge_midpoint(c, e)
        angles.append(math.atan2(y, x) % (2 * math.pi))
    assert (np.diff(angles) > 0).all(), "angles must increase strictly"
    assert 0 <= angles[0] and angles[-1] < 2 * math.pi
    for k in range(nb):
        nxt = (k + 1) % nb  # the rim closes: the last edge touches the first
        va = g.edge_vertices(*map(int, g.boundary[k]))
        vb = g.edge_vertices(*map(int, g.boundary[nxt]))
        dist = np.linalg.norm(va[:, None, :] - vb[None, :, :], axis=2)
        assert (dist < 1e-9).sum() == 1, f"boundary edges {k} and {nxt} must share one vertex"
        assert g.boundary_share_vertex(k, nxt)
    adj = g.boundary_adjacency
    assert adj.shape == (nb, nb)
    assert (adj == adj.T).all()
    assert adj.diagonal().all()
    # on a rim every edge touches exactly its two neighbours in the order
    assert (adj.sum(axis=1) == 3).all()
    for k in range(nb):
        assert adj[k, (k + 1) % nb] and adj[k, (k - 1) % nb]


def test_boundary_index_rejects_interior_edge(grid5):
    with pytest.raises(ValueError, match="not a boundary edge"):
        grid5.boundary_index(grid5.cell_index(0, 0), 0)


# -- U matrix and reference figures ----------------------------------------


@pytest.mark.parametrize("s", [2.5, 1.0, 0.3])
def test_unimpeded_cost_matrix(s):
    u = unimpeded_cost_matrix(s)
    assert u.shape == (6, 6)
    for i in range(6):
        for j in range(6):
            d = min((i - j) % 6, (j - i) % 6)
            expected = {0: 4.0 * s, 1: SQRT3 / 2 * s, 2: 1.5 * s, 3: SQRT3 * s}[d]
            assert u[i, j] == pytest.approx(expected, rel=1e-12)
    assert u[0, 1] == pytest.approx(0.866 * s, rel=1e-3)
    np.testing.assert_allclose(u, u.T)
    np.testing.assert_allclose(HexGrid(2, s).U, u)


def test_unimpeded_costs_equal_midpoint_distances(grid5):
    c = grid5.cell_index(2, -1)
    m = grid5.midpoints[c]
    for i in range(6):
        for j in range(6):
            if i != j:
                assert grid5.U[i, j] == pytest.approx(np.linalg.norm(m[i] - m[j]), rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=1e-3, max_value=1e3))
def test_unimpeded_cost_matrix_scales_with_edge_length(s):
    np.testing.assert_allclose(unimpeded_cost_matrix(s), s * unimpeded_cost_matrix(1.0), rtol=1e-12)


def test_reference_figures_default_grid(grid5):
    assert grid5.reference_diameter == pytest.approx(47.697, abs=5e-4)
    assert grid5.reference_area == pytest.approx(1786.78, abs=5e-3)
    assert grid5.cells_area == pytest.approx(1477.66, abs=5e-3)
    # the cells fit inside the reference disc: every vertex within its radius
    radius = grid5.reference_diameter / 2
    assert np.linalg.norm(grid5.vertices.reshape(-1, 2), axis=1).max() <= radius
    # with a range covering everything the clipped disc is the whole disc
    assert grid5.clipped_disc_area(0.0, 0.0, 100.0) == pytest.approx(1786.78, abs=5e-3)


def test_cells_area_is_hexagon_area_times_count():
    for R, s in [(1, 1.0), (3, 2.0), (6, 0.5)]:
        g = HexGrid(R, s)
        assert g.cells_area == pytest.approx(cell_count(R) * 3 * SQRT3 / 2 * s * s)


# -- bad input --------------------------------------------------------------


@pytest.mark.parametrize("rings", [0, -1, 1.5, 5.0, "5", None, True])
def test_bad_rings_raise_value_error(rings):
    with pytest.raises(ValueError, match="rings"):
        HexGrid(rings, 2.5)


@pytest.mark.parametrize("edge", [0, 0.0, -1.0, -2.5, float("nan"), float("inf"), "2.5", None])
def test_bad_edge_miles_raise_value_error(edge):
    with pytest.raises(ValueError, match="edge_miles"):
        HexGrid(5, edge)


@pytest.mark.parametrize("edge", [0, -1.0, float("nan")])
def test_bad_edge_miles_for_cost_matrix(edge):
    with pytest.raises(ValueError, match="edge_miles"):
        unimpeded_cost_matrix(edge)


def test_numpy_integer_rings_accepted():
    assert HexGrid(np.int64(2), 1.0).n_cells == 19


def test_bad_edge_and_cell_indices(grid5):
    with pytest.raises(ValueError, match="edge"):
        grid5.neighbour(0, 6)
    with pytest.raises(ValueError, match="edge"):
        grid5.edge_midpoint(0, -1)
    with pytest.raises(ValueError, match="cell"):
        grid5.neighbour(91, 0)
    with pytest.raises(ValueError, match="cell"):
        grid5.coord(-1)
