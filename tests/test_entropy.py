"""Entropy order metric (SPEC section 8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.entropy import airspace_entropy, cell_entropy, weighted_entropy
from hexbridge.patternmap import PatternMap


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
