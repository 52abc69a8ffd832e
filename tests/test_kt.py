"""Adaptive k_t (SPEC section 7): fitted curve, density in range, clipped disc area."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexbridge.geometry import HexGrid
from hexbridge.kt import KtCurve, adaptive_kt, densities_in_range, density_in_range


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
