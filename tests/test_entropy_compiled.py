"""The entropy tracker's C bookkeeping (hexbridge/model/_entropy.c) against its numpy
code, bit for bit: whole and fractional counts, maps that gain and lose counts, grids
below and above numpy's pairwise block (128 cells), cells named twice; and the
kernel's refusals. Without the compiled module these tests fail, to say the fast
path is missing (the numpy code gives the same floats)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model import entropy as entropy_mod
from hexbridge.model.entropy import EntropyTracker, airspace_entropy, weighted_entropy
from hexbridge.model.patternmap import PatternMap


def test_the_kernel_is_built():
    assert entropy_mod._kernel is not None, "hexbridge.model._entropy was not built"
    assert EntropyTracker(7)._compiled and not EntropyTracker(7, compiled=False)._compiled


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([7, 19, 91, 129, 300]),
       st.sampled_from([2.0, np.e, 10.0]), st.booleans())
def test_compiled_updates_equal_the_numpy_ones_bit_for_bit(seed, n, base, whole):
    rng = np.random.default_rng(seed)
    fast, slow = EntropyTracker(n, base), EntropyTracker(n, base, compiled=False)
    T = np.zeros((n, 6, 6))
    for _ in range(20):
        touched = []
        for _k in range(int(rng.integers(0, 8))):
            c, i, j = int(rng.integers(n)), int(rng.integers(6)), int(rng.integers(6))
            touched.append(c)
            step = 1.0 if whole else float(rng.random() * 10.0 ** rng.integers(-3, 4))
            if rng.random() < 0.3 and T[c, i, j] > 0:  # counts also go down
                T[c, i, j] = max(0.0, T[c, i, j] - step)
            else:
                T[c, i, j] += step
        # told the cells (some twice, in any order) or left to compare the maps
        cells = touched + touched[:1] if rng.random() < 0.5 else None
        got = fast.update(T.copy(), check=False, cells=cells)
        want = slow.update(T.copy(), check=False, cells=cells)
        assert got == want == (airspace_entropy(T, base), weighted_entropy(T, base))
        assert np.array_equal(fast._h, slow._h) and np.array_equal(fast._total, slow._total)


def test_a_windowed_map_followed_through_the_compiled_path():
    """A windowed view gains and loses traversals: the compiled tracker follows it as
    the full computation does, told nothing (it compares the maps)."""
    rng = np.random.default_rng(5)
    pm = PatternMap(19)
    for t in range(400):
        pm.record(int(rng.integers(19)), int(rng.integers(6)), int(rng.integers(6)), float(t))
    tr = EntropyTracker(19)
    for now in np.linspace(0.0, 420.0, 60):
        W = pm.windowed(float(now), 50.0, copy=False)
        assert tr.update(W, check=False) == (airspace_entropy(W), weighted_entropy(W))


def test_the_kernel_refuses_bad_arguments():
    k = entropy_mod._kernel
    n = 3
    T, state = np.zeros((n, 6, 6)), np.zeros((n, 6, 6))
    P, L, tot = np.empty((n, 36)), np.empty((n, 36)), np.empty(n)
    with pytest.raises(IndexError, match="cell 3"):
        k.stage(T, state, [3], P, L, tot)
    with pytest.raises(IndexError, match="cell -1"):
        k.stage(T, state, [-1], P, L, tot)
    with pytest.raises(TypeError):
        k.stage(T, state, ["a"], P, L, tot)
    with pytest.raises(ValueError, match="n \\* 36"):
        k.stage(T, state, None, P[:2], L, tot)
    with pytest.raises(ValueError, match="float64"):
        k.stage(T.astype(np.float32), state, None, P, L, tot)
    with pytest.raises(ValueError, match="read-only"):  # a read-only state
        ro = state.view()
        ro.flags.writeable = False
        k.stage(T, ro, None, P, L, tot)
    h, total = np.zeros(n), np.zeros(n)
    with pytest.raises(IndexError, match="cell 7"):
        k.commit(P, L, tot, [7], 1.0, h, total)
    with pytest.raises(ValueError, match="at most n cells"):
        k.commit(P, L, tot, [0, 1, 2, 0], 1.0, h, total)
    with pytest.raises(TypeError):
        k.commit(P, L, tot, (0,), 1.0, h, total)
