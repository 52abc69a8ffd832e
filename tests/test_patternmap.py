"""Pattern map (docs/model.md section 2): record, cumulative / windowed / decayed views."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model import patternmap
from hexbridge.model.patternmap import PatternMap


def brute_windowed(pm: PatternMap, now: float, window: float) -> np.ndarray:
    out = np.zeros((pm.n_cells, 6, 6))
    for c, i, j, t in zip(*pm.records, strict=True):
        if t >= now - window:
            out[c, i, j] += 1
    return out


def brute_decayed(pm: PatternMap, now: float, tau: float) -> np.ndarray:
    out = np.zeros((pm.n_cells, 6, 6))
    for c, i, j, t in zip(*pm.records, strict=True):
        out[c, i, j] += math.exp(-(now - t) / tau)
    return out


def test_spec_example():
    # docs/model.md section 2: enters by 1 leaves by 4, enters by 3 leaves by 0
    pm = PatternMap(7)
    pm.record(2, 1, 4, 10.0)
    pm.record(2, 3, 0, 20.0)
    T = pm.cumulative()
    assert T.shape == (7, 6, 6) and T.dtype == np.float64
    assert T[2, 1, 4] == 1 and T[2, 3, 0] == 1
    assert T.sum() == 2
    assert len(pm) == 2
    c, i, j, t = pm.records
    assert c.tolist() == [2, 2] and i.tolist() == [1, 3] and j.tolist() == [4, 0]
    assert t.tolist() == [10.0, 20.0]


def test_cumulative_is_a_copy():
    pm = PatternMap(3)
    pm.record(0, 0, 1, 0.0)
    T = pm.cumulative()
    T[0, 0, 1] = 99
    assert pm.cumulative()[0, 0, 1] == 1


def test_windowed_edge_included():
    pm = PatternMap(2)
    for t in (0.0, 99.0, 100.0, 250.0, 600.0):
        pm.record(0, 1, 4, t)
    W = pm.windowed(600.0, 500.0)
    # t == now - W (100) is included, 99 and 0 are not
    assert W[0, 1, 4] == 3
    assert pm.windowed(601.0, 500.0)[0, 1, 4] == 2
    assert pm.windowed(601.0, math.inf)[0, 1, 4] == 5
    assert pm.windowed(600.0, 0.0)[0, 1, 4] == 1  # only t >= 600


def test_windowed_out_of_order_and_late_expired():
    pm = PatternMap(1)
    pm.record(0, 0, 3, 10.0)
    pm.record(0, 0, 3, 5.0)  # out of order
    assert pm.windowed(505.0, 500.0)[0, 0, 3] == 2
    assert pm.windowed(506.0, 500.0)[0, 0, 3] == 1
    pm.record(0, 2, 5, 3.0)  # arrives already outside the window
    pm.record(0, 2, 5, 508.0)
    W = pm.windowed(507.0, 500.0)  # stamp after now is included
    assert W[0, 0, 3] == 1 and W[0, 2, 5] == 1
    assert pm.windowed(511.0, 500.0)[0, 0, 3] == 0


def test_windowed_now_backwards():
    pm = PatternMap(1)
    for t in range(0, 1000, 100):
        pm.record(0, 1, 2, float(t))
    assert pm.windowed(1000.0, 500.0)[0, 1, 2] == 5  # 500..900
    assert pm.windowed(300.0, 500.0)[0, 1, 2] == 10  # all, incl. stamps after now
    assert pm.windowed(700.0, 100.0)[0, 1, 2] == 4  # 600..900
    assert pm.windowed(650.0, 100.0)[0, 1, 2] == 4  # 550 <= t: 600..900
    np.testing.assert_array_equal(pm.windowed(650.0, 100.0), brute_windowed(pm, 650.0, 100.0))


def test_decayed_by_hand():
    pm = PatternMap(2)
    pm.record(1, 0, 3, 0.0)
    pm.record(1, 0, 3, 10.0)
    pm.record(0, 5, 5, 10.0)
    D = pm.decayed(10.0, 10.0)
    assert D[1, 0, 3] == pytest.approx(1 + math.exp(-1))
    assert D[0, 5, 5] == pytest.approx(1.0)
    assert D.sum() == pytest.approx(2 + math.exp(-1))
    # now going backwards: stamps after now weigh more than 1
    D = pm.decayed(0.0, 10.0)
    assert D[1, 0, 3] == pytest.approx(1 + math.e)
    # far ahead and back again (exercise the reference-time rebasing)
    pm.record(1, 0, 3, 5000.0)
    assert pm.decayed(5000.0, 10.0)[1, 0, 3] == pytest.approx(1 + math.exp(-499) + math.exp(-500))
    assert pm.decayed(0.0, 10.0)[1, 0, 3] == pytest.approx(1 + math.e + math.exp(500), rel=1e-9)


def test_view_kinds():
    pm = PatternMap(2)
    pm.record(0, 1, 4, 0.0)
    pm.record(0, 3, 0, 600.0)
    np.testing.assert_array_equal(pm.view("none", 600.0, None), pm.cumulative())
    np.testing.assert_array_equal(pm.view("cumulative", 600.0, 123.0), pm.cumulative())
    assert pm.view("windowed", 600.0, 500.0).sum() == 1
    assert pm.view("decayed", 600.0, 600.0)[0, 1, 4] == pytest.approx(math.exp(-1))
    with pytest.raises(ValueError, match="kind"):
        pm.view("sliding", 600.0, 500.0)
    with pytest.raises(ValueError, match="param"):
        pm.view("windowed", 600.0, None)
    with pytest.raises(ValueError, match="param"):
        pm.view("decayed", 600.0, None)


def test_bad_input():
    pm = PatternMap(3)
    with pytest.raises(ValueError, match="n_cells"):
        PatternMap(0)
    with pytest.raises(ValueError, match="cell"):
        pm.record(3, 0, 1, 0.0)
    with pytest.raises(ValueError, match="cell"):
        pm.record(-1, 0, 1, 0.0)
    with pytest.raises(ValueError, match=r"entry.*0\.\.5"):
        pm.record(0, 6, 1, 0.0)
    with pytest.raises(ValueError, match=r"exit.*0\.\.5"):
        pm.record(0, 0, -1, 0.0)
    with pytest.raises(ValueError, match="t must"):
        pm.record(0, 0, 1, math.nan)
    with pytest.raises(ValueError, match="window"):
        pm.windowed(0.0, -1.0)
    with pytest.raises(ValueError, match="window"):
        pm.windowed(0.0, math.nan)
    with pytest.raises(ValueError, match="tau"):
        pm.decayed(0.0, 0.0)
    with pytest.raises(ValueError, match="tau"):
        pm.decayed(0.0, -5.0)
    with pytest.raises(ValueError, match="now"):
        pm.windowed(math.nan, 10.0)
    assert len(pm) == 0


ops = st.lists(
    st.one_of(
        st.tuples(
            st.just("rec"),
            st.integers(0, 3),
            st.integers(0, 5),
            st.integers(0, 5),
            st.floats(-50, 50),  # offset of the stamp from the clock
        ),
        st.tuples(
            st.just("query"),
            st.sampled_from([0.0, 30.0, 100.0, math.inf]),
            st.sampled_from([20.0, 40.0]),
            st.floats(-30, 60),  # clock step (negative: now goes backwards)
            st.just(0.0),
        ),
    ),
    max_size=60,
)


@settings(max_examples=60, deadline=None)
@given(ops)
def test_views_match_brute_force(seq):
    pm = PatternMap(4)
    clock = 0.0
    for op in seq:
        if op[0] == "rec":
            _, c, i, j, dt = op
            pm.record(c, i, j, clock + dt)
        else:
            _, window, tau, step, _ = op
            clock += step
            np.testing.assert_array_equal(
                pm.windowed(clock, window), brute_windowed(pm, clock, window)
            )
            np.testing.assert_allclose(
                pm.decayed(clock, tau), brute_decayed(pm, clock, tau), rtol=1e-9, atol=1e-300
            )


@settings(max_examples=40, deadline=None)
@given(ops, st.sampled_from([("windowed", 30.0), ("decayed", 40.0), ("cumulative", None)]))
def test_cell_versions_track_changes(seq, kp):
    kind, param = kp
    pm = PatternMap(4)
    clock = 0.0
    last_view = None
    last_ver = None
    for op in seq:
        if op[0] == "rec":
            _, c, i, j, dt = op
            pm.record(c, i, j, clock + dt)
            continue
        clock += op[3]
        ver = pm.cell_versions(kind, clock, param)
        view = pm.view(kind, clock, param)
        if last_view is not None:
            changed = (view != last_view).reshape(4, -1).any(axis=1)
            # a missed change is not allowed
            assert np.all(ver[changed] != last_ver[changed])
        last_view, last_ver = view, ver


def test_incremental_is_fast():
    rng = np.random.default_rng(1)
    pm = PatternMap(91)
    n = 4000
    cells = rng.integers(0, 91, n)
    edges = rng.integers(0, 6, (n, 2))
    t0 = time.perf_counter()
    for k in range(n):
        now = float(k)
        pm.record(int(cells[k]), int(edges[k, 0]), int(edges[k, 1]), now - rng.uniform(0, 1))
        pm.windowed(now, 500.0)
        pm.decayed(now, 300.0)
    elapsed = time.perf_counter() - t0
    np.testing.assert_array_equal(pm.windowed(n - 1.0, 500.0), brute_windowed(pm, n - 1.0, 500.0))
    assert elapsed < 10.0  # generous: about 0.5 s on a laptop


@pytest.mark.parametrize("restore_max", [0, 5, 512])
def test_windowed_random_walk_both_update_paths(monkeypatch, restore_max):
    # restore_max 0 forces the vectorised recompute on every backwards move
    monkeypatch.setattr(patternmap, "_RESTORE_MAX", restore_max)
    rng = np.random.default_rng(restore_max)
    pm = PatternMap(5)
    clock = 0.0
    for _ in range(400):
        for _ in range(int(rng.integers(0, 4))):
            pm.record(
                int(rng.integers(5)),
                int(rng.integers(6)),
                int(rng.integers(6)),
                clock - float(rng.uniform(-2, 40)),
            )
        clock += float(rng.choice([-200.0, -3.0, 0.0, 1.0, 7.0, 40.0]))
        for window in (0.0, 25.0, 300.0):
            np.testing.assert_array_equal(
                pm.windowed(clock, window), brute_windowed(pm, clock, window)
            )


# -- small-batch loops (windowed / decayed) against the vectorised ufunc.at update -----


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_small_batch_updates_bit_identical(monkeypatch, seed):
    """Two maps with the same records, one queried with _SMALL_BATCH = 0 (the
    vectorised update only): every view bit-identical, also with out-of-order,
    late, future-stamped records, batches on both sides of the threshold and
    ``now`` going backwards."""
    rng = np.random.default_rng(seed)
    n_cells = 5 if seed % 2 else 91
    maps = [PatternMap(n_cells), PatternMap(n_cells)]
    small = patternmap._SMALL_BATCH
    clock = 0.0
    for _ in range(400):
        for _ in range(int(rng.choice([0, 1, 1, 2, small, small + 1, 3 * small]))):
            c, i, j = (int(v) for v in rng.integers((n_cells, 6, 6)))
            t = clock - float(rng.uniform(-5, 60))
            for pm in maps:
                pm.record(c, i, j, t)
        clock += float(rng.choice([-300.0, -3.0, 0.0, 1.0, 7.0, 40.0, 5000.0]))
        for window, tau in ((0.0, 1.0), (30.0, 40.0), (500.0, 500.0)):
            out = []
            for k, pm in enumerate(maps):
                monkeypatch.setattr(patternmap, "_SMALL_BATCH", 0 if k == 0 else small)
                out.append((pm.windowed(clock, window), pm.decayed(clock, tau)))
            assert same_bits(out[0][0], out[1][0])
            assert same_bits(out[0][1], out[1][1])
    np.testing.assert_array_equal(
        maps[1].windowed(clock, 30.0), brute_windowed(maps[1], clock, 30.0)
    )


def test_views_without_copy_are_read_only_and_equal_to_copies():
    pm = PatternMap(3)
    for k, t in enumerate([0.0, 10.0, 20.0, 600.0]):
        pm.record(k % 3, 1, 4, t)
    for view, copy in ((pm.windowed(700.0, 500.0, copy=False), pm.windowed(700.0, 500.0)),
                       (pm.cumulative(copy=False), pm.cumulative())):
        assert not view.flags.writeable
        assert (view == copy).all()
        with pytest.raises(ValueError):
            view[0, 1, 4] = 5.0
    assert pm.windowed(700.0, 500.0)[0, 1, 4] == 1.0  # the map is untouched


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_windowed_version_changes_whenever_the_view_does(seed):
    rng = np.random.default_rng(seed)
    pm = PatternMap(4)
    seen: dict[int, np.ndarray] = {}
    now = 0.0
    for _ in range(60):
        r = rng.random()
        if r < 0.4:
            pm.record(int(rng.integers(4)), int(rng.integers(6)), int(rng.integers(6)),
                      float(now + rng.uniform(-50.0, 5.0)))
        now = max(0.0, now + float(rng.choice([0.0, 10.0, 100.0, -30.0])))
        v = pm.windowed_version(now, 200.0)
        view = pm.windowed(now, 200.0)
        assert pm.windowed_version(now, 200.0) == v  # a second look changes nothing
        if v in seen:
            assert (seen[v] == view).all()  # one number, one view
        seen[v] = view
    with pytest.raises(ValueError, match="finite window"):
        pm.windowed_version(now, math.inf)
