"""Cell crossing costs (docs/model.md section 3) and the hold-timeout first arc (section 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model.costs import cell_costs, hold_first_arc_costs, scaled_u, traffic_term
from hexbridge.model.geometry import HexGrid

S = 2.5
SQ3 = math.sqrt(3.0)


@pytest.fixture(scope="module")
def grid7():
    return HexGrid(rings=1, edge_miles=S)


def test_traffic_term_by_hand():
    T = np.zeros((6, 6))
    T[1, 4] = 3
    T[3, 0] = 1
    tt = traffic_term(T, 2.0)
    assert tt.shape == (6, 6)
    assert tt[1, 4] == pytest.approx(1 - 2 * 3 / 4)  # -0.5
    assert tt[3, 0] == pytest.approx(1 - 2 * 1 / 4)
    mask = np.ones((6, 6), bool)
    mask[1, 4] = mask[3, 0] = False
    assert np.all(tt[mask] == 1.0)


def test_traffic_term_empty_cell_is_one():
    T = np.zeros((3, 6, 6))
    T[1, 2, 2] = 5  # only cell 1 carries traffic
    tt = traffic_term(T, 6.0)
    assert np.all(tt[0] == 1.0) and np.all(tt[2] == 1.0)
    assert tt[1, 2, 2] == pytest.approx(1 - 6.0)
    assert traffic_term(T, 0.0).tolist() == np.ones((3, 6, 6)).tolist()


def test_scaled_u(grid7):
    U = scaled_u(grid7)
    assert U.shape == (7, 6, 6)
    assert np.allclose(U, grid7.U[None])
    assert U[0, 0, 1] == pytest.approx(SQ3 / 2 * S)  # neighbouring edges
    assert U[0, 0, 2] == pytest.approx(1.5 * S)
    assert U[0, 0, 3] == pytest.approx(SQ3 * S)
    assert U[0, 4, 4] == pytest.approx(4 * S)  # U-turn
    sc = np.ones(7)
    sc[3] = 2.5
    U2 = scaled_u(grid7, sc)
    assert np.allclose(U2[3], 2.5 * grid7.U) and np.allclose(U2[2], grid7.U)
    for bad in (np.zeros(7), -np.ones(7), np.full(7, np.nan), np.full(7, np.inf), np.ones(6)):
        with pytest.raises(ValueError, match="u_scale"):
            scaled_u(grid7, bad)


def test_cell_costs_floor_and_closed(grid7):
    U = scaled_u(grid7)
    T = np.zeros((7, 6, 6))
    T[4, 0, 1] = 10  # all of cell 4's traffic on pair (0, 1)
    T[5, 0, 3] = 1
    T[5, 2, 5] = 1
    C = cell_costs(U, T, 6.0)
    # cell 4, pair (0,1): 0.866 s + 1 - 6 < 0 -> floored
    assert C[4, 0, 1] == pytest.approx(0.01)
    assert C[4, 0, 2] == pytest.approx(1.5 * S + 1)
    # cell 5, pair (0,3): sqrt(3) s + 1 - 6 * 0.5 = 4.330 - 2
    assert C[5, 0, 3] == pytest.approx(SQ3 * S + 1 - 3)
    # empty cells: U + 1
    assert np.allclose(C[0], grid7.U + 1)
    C2 = cell_costs(U, T, 6.0, min_arc_cost=0.5)
    assert C2[4, 0, 1] == pytest.approx(0.5)
    closed = np.zeros(7, bool)
    closed[2] = True
    C3 = cell_costs(U, T, 6.0, closed=closed)
    assert np.all(np.isinf(C3[2]))
    assert np.array_equal(np.delete(C3, 2, axis=0), np.delete(C, 2, axis=0))
    assert C.min() >= 0.01


def test_hold_first_arc_costs_by_hand(grid7):
    U = grid7.U
    T = np.zeros((6, 6))
    T[1, 2] = 3
    T[1, 1] = 1
    out = hold_first_arc_costs(U, T, 2.0, entry=1, held=4)
    assert out.shape == (6,)
    assert out[4] == math.inf  # k == held
    # k == entry allowed: distance from midpoint 4 to midpoint 1 (opposite), not the U-turn 4 s
    assert out[1] == pytest.approx(SQ3 * S + (1 - 2 * 1 / 4))
    assert out[2] == pytest.approx(1.5 * S + (1 - 2 * 3 / 4))  # edges 4 and 2: two apart
    assert out[3] == pytest.approx(SQ3 / 2 * S + 1)
    assert out[5] == pytest.approx(SQ3 / 2 * S + 1)
    assert out[0] == pytest.approx(1.5 * S + 1)
    # floor
    out = hold_first_arc_costs(U, T, 6.0, entry=1, held=3, min_arc_cost=0.2)
    assert out[2] == pytest.approx(0.2)  # 0.866*2.5 + 1 - 4.5 < 0
    assert out[3] == math.inf


def test_bad_input(grid7):
    U = scaled_u(grid7)
    T = np.zeros((7, 6, 6))
    with pytest.raises(ValueError, match="k_t"):
        traffic_term(T, math.inf)
    with pytest.raises(ValueError, match="k_t"):
        cell_costs(U, T, math.nan)
    with pytest.raises(ValueError, match="T must"):
        traffic_term(np.zeros((5, 6)), 1.0)
    with pytest.raises(ValueError, match="T must"):
        traffic_term(-np.ones((6, 6)), 1.0)
    with pytest.raises(ValueError, match="min_arc_cost"):
        cell_costs(U, T, 1.0, min_arc_cost=0.0)
    with pytest.raises(ValueError, match="min_arc_cost"):
        cell_costs(U, T, 1.0, min_arc_cost=-1.0)
    with pytest.raises(ValueError, match="closed"):
        cell_costs(U, T, 1.0, closed=np.zeros(6, bool))
    with pytest.raises(ValueError, match="closed"):
        cell_costs(U, T, 1.0, closed=np.zeros(7))
    with pytest.raises(ValueError, match="T must have the shape"):
        cell_costs(U, T[:6], 1.0)
    with pytest.raises(ValueError, match="U_cells"):
        cell_costs(U[0], T, 1.0)
    with pytest.raises(ValueError, match=r"entry.*0\.\.5"):
        hold_first_arc_costs(U[0], T[0], 1.0, entry=6, held=0)
    with pytest.raises(ValueError, match=r"held.*0\.\.5"):
        hold_first_arc_costs(U[0], T[0], 1.0, entry=0, held=-1)
    with pytest.raises(ValueError, match="k_t"):
        hold_first_arc_costs(U[0], T[0], math.nan, entry=0, held=1)


# -- check=False fast paths: bit-identical to the checked calls ------------------------


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def random_view(rng, n, kind):
    if kind == "counts":
        T = rng.poisson(0.4, (n, 6, 6)).astype(float)
    elif kind == "decayed":
        T = rng.exponential(1.0, (n, 6, 6)) * (rng.random((n, 6, 6)) < 0.3)
    else:  # extreme magnitudes
        T = 10.0 ** rng.uniform(-310, 300, (n, 6, 6)) * (rng.random((n, 6, 6)) < 0.5)
    T[rng.random(n) < 0.3] = 0.0  # empty cells: sum(T) = 0
    return T


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["counts", "decayed", "extreme"]),
    kt=st.one_of(st.sampled_from([0.0, 1.0, 6.024, 3]), st.floats(0.0, 6.0)),
    floor=st.sampled_from([0.01, 0.5, 1e-300, 7]),
    use_closed=st.booleans(),
    use_scale=st.booleans(),
)
def test_cell_costs_fast_path_bit_identical(seed, kind, kt, floor, use_closed, use_scale):
    grid = HexGrid(rings=5, edge_miles=S)
    rng = np.random.default_rng(seed)
    n = grid.n_cells
    U = scaled_u(grid, rng.uniform(0.5, 3.0, n) if use_scale else None)
    U[rng.random((n, 6, 6)) < 0.02] = np.inf
    T = random_view(rng, n, kind)
    closed = (rng.random(n) < 0.1) if use_closed else None
    ref = cell_costs(U, T, kt, floor, closed)
    fast = cell_costs(U, T, kt, floor, closed, check=False)
    assert same_bits(ref, fast)
    assert same_bits(ref, cell_costs(U, T, np.float64(kt), np.float64(floor), closed, check=False))
    # a fresh array every call
    assert cell_costs(U, T, kt, floor, closed, check=False) is not fast


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    kind=st.sampled_from(["counts", "decayed", "extreme"]),
    kt=st.one_of(st.sampled_from([0.0, 6.024, 2]), st.floats(0.0, 6.0)),
    floor=st.sampled_from([0.01, 0.5]),
)
def test_hold_first_arc_fast_path_bit_identical(seed, kind, kt, floor):
    grid = HexGrid(rings=2, edge_miles=S)
    rng = np.random.default_rng(seed)
    n = grid.n_cells
    U = scaled_u(grid, rng.uniform(0.5, 3.0, n))
    T = random_view(rng, n, kind)
    T[0] = 0.0  # an empty cell
    for _ in range(10):
        c, i, j = int(rng.integers(n)), int(rng.integers(6)), int(rng.integers(6))
        for held in (j, i):  # held == entry included
            ref = hold_first_arc_costs(U[c], T[c], kt, i, held, floor)
            fast = hold_first_arc_costs(U[c], T[c], kt, i, held, floor, check=False)
            assert same_bits(ref, fast)
            assert fast[held] == np.inf


def test_fast_paths_leave_inputs_alone_and_checked_path_still_validates():
    grid = HexGrid(rings=1, edge_miles=S)
    U = scaled_u(grid)
    T = np.zeros((7, 6, 6))
    T[2, 1, 4] = 3.0
    U0, T0 = U.copy(), T.copy()
    cell_costs(U, T, 6.0, 0.01, np.zeros(7, bool), check=False)
    hold_first_arc_costs(U[2], T[2], 6.0, 1, 0, check=False)
    assert same_bits(U, U0) and same_bits(T, T0)
    bad = T.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="T must hold"):
        cell_costs(U, bad, 1.0)
    with pytest.raises(ValueError, match="k_t"):
        cell_costs(U, T, -math.inf)
    with pytest.raises(ValueError, match="closed"):
        cell_costs(U, T, 1.0, closed=np.zeros(7))
    with pytest.raises(ValueError, match="held"):
        hold_first_arc_costs(U[0], T[0], 1.0, 0, 6)


# -- the share T / max(sum(T), 1) (docs/model.md section 3, "The share") ---


def test_decayed_cell_with_one_old_record_returns_to_traffic_term_one(grid7):
    """One traversal (entry 1, exit 4) at t = 0 in cell 0, decayed view tau = 500 s: its
    weight w = exp(-age / tau) is the cell's whole total, so the share is w / max(w, 1)
    = w and the pair costs U + 1 - k w: the full pull at age 0, then fading to the
    traffic term 1 (before the change the share stayed w / w = 1 forever)."""
    from hexbridge.model.patternmap import PatternMap

    tau, k, floor = 500.0, 3.0, 0.01
    pm = PatternMap(grid7.n_cells)
    pm.record(0, 1, 4, 0.0)
    U = scaled_u(grid7)
    seen = []
    for age in (0.0, 250.0, 1000.0, 5000.0):
        view = pm.decayed(age, tau)
        w = math.exp(-age / tau)
        assert view[0, 1, 4] == pytest.approx(w, rel=1e-12) and view[0].sum() == view[0, 1, 4]
        C = cell_costs(U, view, k, floor)
        assert C[0, 1, 4] == pytest.approx(max(U[0, 1, 4] + 1.0 - k * w, floor), rel=1e-12)
        other = np.ones((6, 6), bool)
        other[1, 4] = False
        assert np.array_equal(C[0][other], U[0][other] + 1.0)  # the other pairs: term 1
        assert np.array_equal(C[1:], U[1:] + 1.0)  # empty cells: term 1
        # the hold-timeout first arc uses the same share
        first = hold_first_arc_costs(U[0], view[0], k, 1, 3, floor)
        assert first[4] == pytest.approx(max(U[0, 3, 4] + 1.0 - k * w, floor), rel=1e-12)
        seen.append(C[0, 1, 4] - U[0, 1, 4])
    assert seen[0] == pytest.approx(1.0 - k)  # full pull while the record is fresh
    assert seen == sorted(seen)  # the pull fades ...
    assert seen[-1] == pytest.approx(1.0, abs=1e-3)  # ... back to the traffic term 1


def test_decayed_total_above_one_is_the_plain_ratio():
    """A decayed total of at least one traversal keeps T / sum(T)."""
    T = np.zeros((6, 6))
    T[0, 3], T[2, 5] = 1.5, 0.5  # total 2.0
    assert traffic_term(T, 2.0)[0, 3] == pytest.approx(1.0 - 2.0 * 1.5 / 2.0)
    T2 = T * 0.25  # total 0.5: the share is T / 1
    assert traffic_term(T2, 2.0)[0, 3] == pytest.approx(1.0 - 2.0 * 0.375)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kt=st.floats(0.0, 6.5))
def test_count_views_keep_the_old_share_bit_for_bit(seed, kt):
    """For whole-number counts max(sum, 1) is the sum (or 1 for an empty cell): the cost
    arrays equal the old formula T / (sum if sum > 0 else 1) to the bit."""
    grid = HexGrid(rings=3, edge_miles=S)
    rng = np.random.default_rng(seed)
    T = random_view(rng, grid.n_cells, "counts")
    U = scaled_u(grid)
    total = T.sum(axis=(-2, -1), keepdims=True)
    old = np.maximum(U + (1.0 - kt * T / np.where(total > 0, total, 1.0)), 0.01)
    assert same_bits(cell_costs(U, T, kt, 0.01), old)
    assert same_bits(cell_costs(U, T, kt, 0.01, check=False), old)


def test_negative_kt_avoids_traffic(grid7):
    """Any finite k_t is allowed (docs/policies.md): a negative one makes the pairs that
    carry a cell's traffic dearer than the unused ones, the fast path the same floats."""
    U = scaled_u(grid7)
    T = np.zeros((7, 6, 6))
    T[0, 1, 4] = 3.0
    T[0, 2, 5] = 1.0
    tt = traffic_term(T[0], -2.0)
    assert tt[1, 4] == pytest.approx(1 + 2 * 3 / 4) and tt[0, 3] == 1.0
    checked = cell_costs(U, T, -2.0)
    assert checked[0, 1, 4] > U[0, 1, 4] + 1.0
    assert np.array_equal(checked, cell_costs(U, T, -2.0, check=False))
