"""Entropy order metric (docs/model.md section 9)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model import entropy as entropy_mod
from hexbridge.model.entropy import airspace_entropy, cell_entropy, weighted_entropy
from hexbridge.model.patternmap import PatternMap


def test_by_hand():
    T = np.zeros((4, 6, 6))
    T[0, 1, 4] = 1
    T[0, 3, 0] = 1  # two pairs, one traversal each: 1 bit
    T[1, 2, 2] = 7  # one pair: 0 bits
    # cell 2 empty: 0
    T[3, 0, 1] = T[3, 0, 2] = T[3, 4, 4] = T[3, 5, 0] = 2  # four equal pairs: 2 bits
    H = cell_entropy(T)
    np.testing.assert_allclose(H, [1.0, 0.0, 0.0, 2.0], atol=1e-15)
    assert airspace_entropy(T) == pytest.approx(3.0)
    assert weighted_entropy(T) == pytest.approx(2 * 1.0 + 7 * 0.0 + 8 * 2.0)
    assert cell_entropy(T, base=math.e)[0] == pytest.approx(math.log(2))
    assert cell_entropy(T[0]).shape == (1,)
    assert airspace_entropy(np.zeros((91, 6, 6))) == 0.0
    # uneven: p = (3/4, 1/4)
    U = np.zeros((6, 6))
    U[0, 1], U[2, 3] = 3, 1
    assert cell_entropy(U)[0] == pytest.approx(-(0.75 * math.log2(0.75) + 0.25 * math.log2(0.25)))


def test_windowed_variant():
    pm = PatternMap(2)
    pm.record(0, 1, 4, 0.0)
    pm.record(0, 3, 0, 600.0)
    pm.record(1, 2, 5, 700.0)
    assert airspace_entropy(pm.cumulative()) == pytest.approx(1.0)
    assert airspace_entropy(pm.windowed(700.0, 500.0)) == 0.0  # only one pair per cell left


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2), st.integers(0, 5), st.integers(0, 5)), max_size=80))
def test_weighted_never_decreases(adds):
    T = np.zeros((3, 6, 6))
    last = weighted_entropy(T)
    for c, i, j in adds:
        T[c, i, j] += 1
        w = weighted_entropy(T)
        assert w >= last - 1e-9
        last = w


def test_bad_input():
    T = np.zeros((2, 6, 6))
    for b in (1.0, 0.0, -2.0, math.nan):
        with pytest.raises(ValueError, match="base"):
            cell_entropy(T, base=b)
    with pytest.raises(ValueError, match="T must"):
        airspace_entropy(np.zeros((2, 5, 6)))
    with pytest.raises(ValueError, match="T must"):
        weighted_entropy(-np.ones((6, 6)))


# -- the streamlined _cell_entropy / checks against the frozen reference --------------


old_check = entropy_mod._check_reference


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def random_maps(rng, n):
    T = rng.poisson(rng.choice([0.05, 0.5, 3.0]), (n, 6, 6)).astype(float)
    kind = rng.integers(5)
    if kind == 1:  # decayed weights
        T = T * rng.exponential(1.0, (n, 6, 6))
    elif kind == 2:  # tiny, subnormal and huge weights
        T = T * 10.0 ** rng.uniform(-320, 300, (n, 6, 6))
    elif kind == 3:  # signed zeros
        T[T == 0] = -0.0
    elif kind == 4:  # one pair per cell
        T = np.zeros((n, 6, 6))
        T[np.arange(n), rng.integers(6, size=n), rng.integers(6, size=n)] = 1.0
    T[rng.random(n) < 0.2] = 0.0
    return T


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([1, 7, 91]),
       base=st.sampled_from([2.0, math.e, 10.0, 0.5, 3]))
def test_cell_entropy_bit_identical_to_reference(seed, n, base):
    rng = np.random.default_rng(seed)
    with np.errstate(over="ignore"):
        for _ in range(5):
            T = random_maps(rng, n)
            b = float(base)
            h, tot = entropy_mod._cell_entropy(T, b)
            h0, tot0 = entropy_mod._cell_entropy_reference(T, b)
            assert same_bits(h, h0) and same_bits(tot, tot0)
            ref_air = float(h0.sum())
            ref_w = float((tot0 * h0).sum())
            assert airspace_entropy(T, base).hex() == ref_air.hex()
            assert weighted_entropy(T, base).hex() == ref_w.hex()
            assert same_bits(cell_entropy(T, base), h0)


def test_check_errors_as_before():
    good = np.zeros((3, 6, 6))
    cases = [good, np.zeros((0, 6, 6)), np.zeros((6, 6)), np.full((2, 6, 6), -0.0)]
    for v in (np.nan, np.inf, -np.inf, -1.0, -1e-320):
        bad = good.copy()
        bad[1, 2, 3] = v
        cases.append(bad)
    cases += [np.zeros((3, 6, 5)), np.zeros(36), [[0] * 6] * 6]
    for T in cases:
        try:
            want = old_check(T, 2.0)
        except ValueError as e:
            with pytest.raises(ValueError) as got:
                entropy_mod._check(T, 2.0)
            assert ("finite" in str(e)) == ("finite" in str(got.value))
        else:
            arr, b = entropy_mod._check(T, 2.0)
            assert same_bits(arr, want[0]) and b == want[1]
    # no cells: an error, as before (the reshape of an empty stack fails)
    for f in (airspace_entropy, weighted_entropy, cell_entropy):
        with pytest.raises(ValueError):
            f(np.zeros((0, 6, 6)))
    with pytest.raises(ValueError):
        entropy_mod._cell_entropy_reference(np.zeros((0, 6, 6)), 2.0)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([2.0, math.e]))
def test_tracker_equals_the_full_computation_bit_for_bit(seed, base):
    from hexbridge.model.entropy import EntropyTracker

    rng = np.random.default_rng(seed)
    n = 91
    tr = EntropyTracker(n, base)
    T = np.zeros((n, 6, 6))
    for _ in range(25):
        # a few records added (or, for a windowed view, expired) in a few cells
        for _k in range(int(rng.integers(0, 6))):
            c, i, j = rng.integers(n), rng.integers(6), rng.integers(6)
            if rng.random() < 0.3 and T[c, i, j] > 0:
                T[c, i, j] -= min(1.0, T[c, i, j])
            else:
                T[c, i, j] += 1.0 if rng.random() < 0.8 else rng.random()
        got = tr.update(T.copy(), check=bool(rng.integers(2)))
        assert got == (airspace_entropy(T, base), weighted_entropy(T, base))


def test_tracker_rejects_bad_maps_and_keeps_its_state():
    from hexbridge.model.entropy import EntropyTracker

    tr = EntropyTracker(3)
    T = np.zeros((3, 6, 6))
    T[0, 1, 2] = 2.0
    T[0, 2, 1] = 1.0
    good = tr.update(T)
    with pytest.raises(ValueError, match="shape"):
        tr.update(np.zeros((2, 6, 6)))
    bad = T.copy()
    bad[1, 0, 0] = -1.0
    with pytest.raises(ValueError, match="finite counts"):
        tr.update(bad)
    assert tr.update(T) == good == (airspace_entropy(T), weighted_entropy(T))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_tracker_told_the_changed_cells_equals_the_full_computation(seed):
    """The recorder tells the tracker which cells gained records (the pattern map
    knows): the same floats as comparing the maps, and as the full computation, also
    when the same counts come back (kept by their counts)."""
    from hexbridge.model.entropy import EntropyTracker
    from hexbridge.model.patternmap import PatternMap

    rng = np.random.default_rng(seed)
    n = 19
    pm = PatternMap(n)
    told, found = EntropyTracker(n), EntropyTracker(n)
    start = 0
    for step in range(30):
        for _k in range(int(rng.integers(0, 5))):
            pm.record(int(rng.integers(n)), int(rng.integers(6)), int(rng.integers(6)),
                      float(step))
        cells = pm.cells_recorded_since(start)
        T = pm.cumulative()
        assert sorted(set(pm.records[0][start:].tolist())) == cells.tolist()
        start = len(pm)
        got = told.update(T, check=False, cells=cells)
        assert got == found.update(T) == (airspace_entropy(T), weighted_entropy(T))
    # a windowed view: counts go up and down, so rows come back from the memo
    win = EntropyTracker(n)
    for now in np.linspace(0.0, 35.0, 40):
        W = pm.windowed(float(now), 5.0)
        assert win.update(W) == (airspace_entropy(W), weighted_entropy(W))
