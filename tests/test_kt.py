"""Adaptive k_t (docs/model.md section 8): fitted curve, density in range, clipped disc area."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexbridge.model import kt as kt_mod
from hexbridge.model.geometry import HexGrid
from hexbridge.model.kt import KtCurve, adaptive_kt, densities_in_range, density_in_range


@pytest.fixture(scope="module")
def grid():
    return HexGrid()  # R = 5, s = 2.5


def sig3(x: float) -> float:
    return float(f"{x:.3g}")


@pytest.mark.parametrize("n, expected", [(10, 0.108), (15, 5.01), (20, 6.02)])
@pytest.mark.parametrize("range_miles", [50.0, 100.0, math.inf])
def test_kt_full_range(grid, n, expected, range_miles):
    rng = np.random.default_rng(n)
    cells = rng.choice(grid.n_cells, n, replace=False)
    positions = grid.centres[cells]
    for own in (0, n - 1):
        rho = density_in_range(grid, positions, own, range_miles)
        assert rho == pytest.approx(n / 1786.78, rel=1e-5)
        assert sig3(adaptive_kt(grid, positions, own, range_miles)) == expected


def test_curve_values_and_typo():
    c = KtCurve()
    assert c(0.0) == pytest.approx(6.024 / (1 + math.exp(15.193)))
    assert c(0.0) < 1e-5  # the printed form -rho/0.0005 - 15.193 would give 6.024 here
    assert c(15.193 * 0.0005) == pytest.approx(6.024 / 2)
    assert isinstance(c(0.001), float)
    arr = c(np.array([0.0, 0.0075965, 1.0]))
    assert isinstance(arr, np.ndarray) and arr.shape == (3,)
    with np.errstate(all="raise"):  # no overflow for huge or tiny exponents
        assert c(1e6) == pytest.approx(6.024)
        assert KtCurve(slope=1e-9)(1.0) == pytest.approx(6.024)
    assert KtCurve(k_max=3.0, slope=0.001, intercept=1.0)(0.001) == pytest.approx(1.5)


def test_clipped_disc_area(grid):
    assert grid.clipped_disc_area(0.0, 0.0, 100.0) == pytest.approx(1786.78, abs=0.005)
    assert grid.clipped_disc_area(3.0, -4.0, 50.0) == pytest.approx(1786.78, abs=0.005)
    assert grid.clipped_disc_area(0.0, 0.0, 3.0) == pytest.approx(math.pi * 9.0)
    # random case against Monte Carlo: range disc around (x, y), fraction inside the
    # reference disc (radius 23.85 mi, centred on the grid)
    rng = np.random.default_rng(42)
    x, y, r = 14.0, -9.0, 17.0
    m = 400_000
    rad = r * np.sqrt(rng.random(m))
    ang = rng.uniform(0, 2 * math.pi, m)
    px, py = x + rad * np.cos(ang), y + rad * np.sin(ang)
    big = grid.reference_diameter / 2
    mc = math.pi * r * r * np.mean(px * px + py * py <= big * big)
    exact = grid.clipped_disc_area(x, y, r)
    assert math.pi * r * r > exact > 0.3 * math.pi * r * r  # genuinely clipped
    assert exact == pytest.approx(mc, rel=0.01)


def test_density_counts_inclusive_range(grid):
    positions = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0], [0.0, 5.0000001]])
    rho = density_in_range(grid, positions, 0, 5.0)  # (3, 4) is exactly 5 mi away
    assert rho == pytest.approx(2 / (math.pi * 25.0))
    assert density_in_range(grid, positions[:1], 0, 5.0) == pytest.approx(1 / (math.pi * 25.0))


@pytest.mark.parametrize("range_miles", [2.0, 15.0, 25.0, 35.0, 50.0])
def test_densities_vectorised_matches(grid, range_miles):
    rng = np.random.default_rng(int(range_miles))
    cells = rng.choice(grid.n_cells, 30, replace=False)
    positions = grid.centres[cells] + rng.uniform(-1, 1, (30, 2))
    vec = densities_in_range(grid, positions, range_miles)
    one = [density_in_range(grid, positions, k, range_miles) for k in range(30)]
    np.testing.assert_allclose(vec, one, rtol=1e-12)
    assert densities_in_range(grid, np.zeros((0, 2)), range_miles).shape == (0,)


def test_bad_input(grid):
    pos = np.zeros((3, 2))
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="range_miles"):
            density_in_range(grid, pos, 0, bad)
        with pytest.raises(ValueError, match="range_miles"):
            densities_in_range(grid, pos, bad)
    with pytest.raises(ValueError, match="own"):
        density_in_range(grid, pos, 3, 10.0)
    with pytest.raises(ValueError, match="positions"):
        density_in_range(grid, np.zeros((3, 3)), 0, 10.0)
    with pytest.raises(ValueError, match="slope"):
        KtCurve(slope=0.0)
    with pytest.raises(ValueError, match="slope"):
        KtCurve(slope=-1.0)
    with pytest.raises(ValueError, match="k_max"):
        KtCurve(k_max=-1.0)
    with pytest.raises(ValueError, match="intercept"):
        KtCurve(intercept=math.nan)
    with pytest.raises(ValueError, match="rho"):
        KtCurve()(-0.1)


# -- scalar fast path of KtCurve.__call__ and densities_in_range(check=False) ----------


def test_kt_scalar_fast_path_bit_identical_many_values():
    rng = np.random.default_rng(0)
    curves = [KtCurve(), KtCurve(6.0, 0.001, 10.0), KtCurve(0.0), KtCurve(1.0, 1e-15, -5.0),
              KtCurve(np.float64(6.024), np.float64(0.0005), np.float64(15.193))]
    c0 = curves[0]
    centre = c0.intercept * c0.slope  # x = 0
    rhos = np.concatenate([
        rng.uniform(0.0, 0.02, 30_000),  # the controller's range
        centre + rng.uniform(-1e-6, 1e-6, 10_000),  # around x = 0
        10.0 ** rng.uniform(-323, 307, 10_000),  # every magnitude
        [0.0, -0.0, 5e-324, 1e-300, 1e-290, 1e290, 1e300, 1.7e308, centre,
         np.nextafter(centre, 0), np.nextafter(centre, 1)],
    ])
    used = 0
    with np.errstate(over="ignore"):
        for c in curves:
            refs = c._call_array(rhos).tolist()  # the array path, one call
            for k, rho in enumerate(rhos.tolist()):
                if k % 10 == 0:  # the scalar array path, as before for a scalar
                    assert c._call_array(rho).hex() == refs[k].hex()
                fast = c._scalar(rho)
                if fast is not None:
                    used += 1
                    assert fast.hex() == refs[k].hex(), (c, rho)
                for v in (rho, np.float64(rho)):
                    got = c(v)
                    assert type(got) is float and got.hex() == refs[k].hex()
    assert used > 0.6 * len(curves) * rhos.size  # the fast path is really taken


@settings(max_examples=500, deadline=None)
@given(rho=st.floats(0.0, 1e308, allow_nan=False, allow_infinity=False),
       k_max=st.one_of(st.just(6.024), st.floats(0.0, 1e6)),
       slope=st.one_of(st.just(0.0005), st.floats(1e-12, 1e3)),
       intercept=st.one_of(st.just(15.193), st.floats(-1e3, 1e3)))
def test_kt_scalar_matches_array_path(rho, k_max, slope, intercept):
    c = KtCurve(k_max, slope, intercept)
    with np.errstate(over="ignore"):
        ref = c._call_array(rho)
        assert c(rho).hex() == ref.hex()
        assert float(c(np.array([rho]))[0]).hex() == ref.hex()


def test_kt_scalar_bad_input_and_fallbacks():
    c = KtCurve()
    for bad in (-0.1, -1e-300, math.nan, math.inf, -math.inf, np.float64(-1.0), np.nan):
        with pytest.raises(ValueError, match="rho"):
            c(bad)
        assert c._scalar(bad) is None
    # other scalar types take the array path, as before
    assert c(0) == c._call_array(0.0) and type(c(0)) is float
    assert c(np.float32(0.004)) == c._call_array(np.float32(0.004))
    assert c(np.array(0.004)) == c._call_array(0.004)
    assert KtCurve(6, 1, 3)(0.5) == KtCurve(6, 1, 3)._call_array(0.5)  # int parameters
    arr = np.array([0.0, 0.004, 0.01])
    assert np.array_equal(c(arr), c._call_array(arr))
    # errors for seterr(under="raise") are as before: the fast path never underflows
    with np.errstate(all="raise"):
        assert c(0.0) == c._call_array(0.0)
        assert c(0.02).hex() == c._call_array(0.02).hex()


old_clipped_areas = kt_mod._clipped_areas_reference


@pytest.mark.parametrize("range_miles", [2.0, 15.0, 25.0, 26.0, 50.0, math.inf])
def test_densities_fast_paths_bit_identical(grid, range_miles):
    rng = np.random.default_rng(int(min(range_miles, 99)))
    for _ in range(200):
        m = int(rng.integers(1, 40))
        positions = rng.uniform(-30.0, 30.0, (m, 2))
        owners = np.sort(rng.choice(m, int(rng.integers(0, m + 1)), replace=False))
        for own in (None, owners):
            o = positions if own is None else positions[own]
            area = old_clipped_areas(grid, o, range_miles)
            assert kt_mod._clipped_areas(grid, o, range_miles).tobytes() == area.tobytes()
            if not (area > 0).all():
                for check in (True, False):
                    with pytest.raises(ValueError, match="farther"):
                        densities_in_range(grid, positions, range_miles, own, check=check)
                continue
            ref = densities_in_range(grid, positions, range_miles, owners=own)
            fast = densities_in_range(grid, positions, range_miles, owners=own, check=False)
            assert ref.tobytes() == fast.tobytes()
            diff = o[:, None, :] - positions[None, :, :]
            n = np.count_nonzero(np.hypot(diff[..., 0], diff[..., 1]) <= range_miles, axis=1)
            assert ref.tobytes() == (n / area).tobytes()


@pytest.mark.parametrize(("rings", "r"), [(5, 50.0), (5, 47.8), (2, 22.0), (1, 14.0)])
def test_whole_airspace_density_is_count_over_centre_area(rings, r):
    from hexbridge.model.kt import centre_area, range_covers_airspace

    g = HexGrid(rings, 2.5)
    assert range_covers_airspace(g, r, 0.01)
    rng = np.random.default_rng(rings)
    area = centre_area(g, r)
    for m in (1, 7, 60):
        # random points in random cells (inside the hexagon's incircle), vertices too
        cells = rng.integers(g.n_cells, size=m)
        ang = rng.uniform(0, 2 * np.pi, m)
        rad = rng.uniform(0, np.sqrt(3) / 2 * 2.5, m)
        P = g.centres[cells] + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
        P[0] = g.vertices.reshape(-1, 2)[np.argmax(np.hypot(*g.vertices.reshape(-1, 2).T))]
        rho = densities_in_range(g, P, r)
        assert (rho == m / area).all()


@pytest.mark.parametrize(("rings", "r"), [(5, 47.7), (5, 35.0), (2, 21.8), (3, 30.0)])
def test_ranges_that_miss_part_of_the_airspace_are_not_whole(rings, r):
    from hexbridge.model.kt import range_covers_airspace

    assert not range_covers_airspace(HexGrid(rings, 2.5), r, 0.01)
