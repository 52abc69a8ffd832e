"""Adaptive traffic-following factor k_t (docs/model.md section 8). Engine-free: numpy only.

Density in range: ``rho = n / A`` (aircraft per square mile), ``n`` the
aircraft in the airspace within ``R_s`` miles of the ownship (ownship
included, distance <= R_s), ``A`` the area of the ownship's range disc
clipped to the airspace reference disc (decided, docs/model.md section 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import HexGrid

# exact float64 scalar types taken by the scalar fast path of KtCurve.__call__
_FLOAT_TYPES = (float, np.float64)


def _finite(name: str, v, cond: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite number {cond}, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number {cond}, got {v!r}")
    return x


@dataclass(frozen=True)
class KtCurve:
    """Fitted sigmoid ``k_t = k_max / (1 + exp(-(rho / slope - intercept)))``.

    ``rho`` in aircraft per square mile, ``slope`` in aircraft per square mile,
    ``k_max`` and ``intercept`` dimensionless.

    Note on the publication: it prints the exponent as
    ``-rho/0.0005 - 15.193``; with that sign ``exp`` is ~e^-15 for every
    density and k_t stays at 6.024, a typo. The intended form (its source
    comment: ``y_max / (1 + e^(-(x/slope - intercept)))``) is used here: near
    0 below 10 aircraft in the whole default airspace, near 6 above 18.
    """

    k_max: float = 6.024
    slope: float = 0.0005
    intercept: float = 15.193

    def __post_init__(self) -> None:
        if _finite("k_max", self.k_max, ">= 0") < 0:
            raise ValueError(f"k_max must be a finite number >= 0, got {self.k_max!r}")
        if not _finite("slope", self.slope, "> 0") > 0:
            raise ValueError(f"slope must be a finite number > 0, got {self.slope!r}")
        _finite("intercept", self.intercept, "")

    def __call__(self, rho: float | np.ndarray) -> float | np.ndarray:
        """k_t (dimensionless) for density ``rho`` (aircraft per sq mi, >= 0);
        a float for a scalar, an array for an array."""
        if type(rho) in _FLOAT_TYPES:
            k = self._scalar(rho)  # type: ignore[arg-type]
            if k is not None:
                return k
        return self._call_array(rho)

    def _scalar(self, rho: float) -> float | None:
        """Scalar fast path of :meth:`__call__` for a Python or numpy float ``rho``.

        Bit-identical to :meth:`_call_array`: the same IEEE operations in the
        same order on float64 values, and the same ``np.exp`` (numpy's exp may
        differ from ``math.exp`` in the last bit, so it is kept). Used only where
        no floating-point exception but "inexact" can occur (so the result and
        the warnings do not depend on ``np.seterr``); returns None otherwise
        (invalid ``rho`` included), and the caller takes the array path.
        """
        km, s, b = self.k_max, self.slope, self.intercept
        if not (
            type(km) in _FLOAT_TYPES
            and type(s) in _FLOAT_TYPES
            and type(b) in _FLOAT_TYPES
            and (km == 0.0 or 1.0 <= km <= 1e300)
            and 1e-15 <= s <= 1e15
        ):
            return None
        r = float(rho)
        if not (r == 0.0 or 1e-290 <= r <= 1e290):  # also rejects NaN, inf, < 0
            return None
        x = r / s - b
        if not -700.0 <= x <= 700.0:  # exp(-|x|) stays a normal number
            return None
        e = float(np.exp(-abs(x)))
        if x >= 0:
            return float(km / (1.0 + e))
        return float(km * e / (1.0 + e))

    def _call_array(self, rho: float | np.ndarray) -> float | np.ndarray:
        """The general (numpy) implementation of :meth:`__call__`, for any input."""
        arr = np.asarray(rho, dtype=np.float64)
        if not (arr >= 0).all() or not np.isfinite(arr).all():
            raise ValueError("rho must be a finite density >= 0 (aircraft per square mile)")
        # intended exponent -(rho/slope - intercept); NOT the printed -rho/slope - intercept
        x = arr / self.slope - self.intercept
        with np.errstate(under="ignore"):
            e = np.exp(-np.abs(x))  # stable logistic, never overflows
        k = np.where(x >= 0, self.k_max / (1.0 + e), self.k_max * e / (1.0 + e))
        if np.ndim(rho) == 0:
            return float(k)
        return k


def _check_range(range_miles) -> float:
    if isinstance(range_miles, bool) or not isinstance(
        range_miles, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"range_miles must be a number of miles > 0, got {range_miles!r}")
    r = float(range_miles)
    if math.isnan(r) or not r > 0:
        raise ValueError(f"range_miles must be a number of miles > 0, got {range_miles!r}")
    return r


def _check_positions(positions) -> np.ndarray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"positions must have shape (m, 2) (miles), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("positions must be finite coordinates in miles")
    return p


def _clipped_areas(grid: HexGrid, positions: np.ndarray, r: float) -> np.ndarray:
    """Vectorised :meth:`HexGrid.clipped_disc_area` (sq mi) for (m, 2) positions."""
    big = grid.reference_diameter / 2.0
    d = np.hypot(positions[:, 0], positions[:, 1])
    if (d <= abs(r - big)).all():  # the usual case: every disc inside or around the airspace
        return np.full(d.shape, math.pi * min(r, big) ** 2)
    return _clipped_areas_reference(grid, positions, r)


def _clipped_areas_reference(grid: HexGrid, positions: np.ndarray, r: float) -> np.ndarray:
    """:func:`_clipped_areas` without its all-inside shortcut (its test oracle)."""
    big = grid.reference_diameter / 2.0
    d = np.hypot(positions[:, 0], positions[:, 1])
    out = np.zeros(d.shape)
    inner = d <= abs(r - big)
    out[inner] = math.pi * min(r, big) ** 2
    part = ~inner & (d < r + big)
    if part.any():
        dp = d[part]
        c1 = np.clip((dp * dp + r * r - big * big) / (2 * dp * r), -1.0, 1.0)
        c2 = np.clip((dp * dp + big * big - r * r) / (2 * dp * big), -1.0, 1.0)
        k = 0.5 * np.sqrt(
            np.maximum(0.0, (-dp + r + big) * (dp + r - big) * (dp - r + big) * (dp + r + big))
        )
        out[part] = r * r * np.arccos(c1) + big * big * np.arccos(c2) - k
    return out


def density_in_range(grid: HexGrid, positions: np.ndarray, own: int, range_miles: float) -> float:
    """Density around the ownship in aircraft per square mile.

    ``positions`` (m, 2) miles of the aircraft in the airspace, ownship at row
    ``own``; ``range_miles`` > 0 (math.inf allowed: the whole airspace). The
    count includes the ownship and every aircraft at distance <= range; the
    area is the range disc clipped to the reference disc (sq mi).
    """
    p = _check_positions(positions)
    m = p.shape[0]
    if isinstance(own, bool) or not isinstance(own, (int, np.integer)) or not 0 <= int(own) < m:
        raise ValueError(f"own must be a row index of positions in 0..{m - 1}, got {own!r}")
    r = _check_range(range_miles)
    x, y = p[int(own)]
    area = grid.clipped_disc_area(float(x), float(y), r)
    if not area > 0:
        raise ValueError(
            f"positions[{int(own)}] = ({x}, {y}) is farther than range_miles from the airspace"
        )
    dist = np.hypot(p[:, 0] - x, p[:, 1] - y)
    return float(np.count_nonzero(dist <= r)) / area


def adaptive_kt(
    grid: HexGrid,
    positions: np.ndarray,
    own: int,
    range_miles: float,
    curve: KtCurve | None = None,
) -> float:
    """Adaptive k_t (dimensionless) of aircraft ``own``: ``curve(density_in_range(...))``.
    Arguments as :func:`density_in_range`; ``curve`` defaults to ``KtCurve()``."""
    c = KtCurve() if curve is None else curve
    return float(c(density_in_range(grid, positions, own, range_miles)))


def densities_in_range(grid: HexGrid, positions: np.ndarray, range_miles: float,
                       owners: np.ndarray | None = None, *, check: bool = True) -> np.ndarray:
    """Densities (aircraft per sq mi) of many aircraft at once, each as
    :func:`density_in_range` with that aircraft as ownship. ``positions`` (m, 2)
    miles, ``range_miles`` > 0; ``owners`` (rows of ``positions``) limits the
    ownships computed (default: all m), the count still runs over all m.

    ``check=False`` skips the checks of ``positions`` and ``range_miles`` (a
    finite float64 (m, 2) array and a float > 0); same result. An ownship
    farther than ``range_miles`` from the airspace is still an error."""
    n, area = counts_in_range(grid, positions, range_miles, owners, check=check)
    return n / area


def counts_in_range(grid: HexGrid, positions: np.ndarray, range_miles: float,
                    owners: np.ndarray | None = None, *,
                    check: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The count (aircraft, ownship included) and the clipped area (sq mi) of
    :func:`densities_in_range`, whose densities are ``count / area``; same arguments."""
    if check:
        p = _check_positions(positions)
        r = _check_range(range_miles)
    else:
        p, r = positions, float(range_miles)
    if p.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.ones(0)
    own = p if owners is None else p[np.asarray(owners, dtype=np.int64)]
    area = _clipped_areas(grid, own, r)
    if not (area > 0).all():
        bad = int(np.argmin(area > 0))
        raise ValueError(f"positions[{bad}] is farther than range_miles from the airspace")
    diff = own[:, None, :] - p[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    n = np.count_nonzero(dist <= r, axis=1)
    return n, area


def range_covers_airspace(grid: HexGrid, range_miles: float, margin_miles: float) -> bool:
    """True if, from any point within ``margin_miles`` of the cells, the range disc
    holds every other such point and the clipped area is the one at the centre: then
    the density of every ownship is (aircraft in the airspace) / :func:`centre_area`."""
    r = _check_range(range_miles)
    reach = float(np.hypot(grid.vertices[..., 0], grid.vertices[..., 1]).max()) + margin_miles
    return 2.0 * reach <= r and reach <= r - grid.reference_diameter / 2.0


def centre_area(grid: HexGrid, range_miles: float) -> float:
    """Clipped range-disc area (sq mi) at the airspace centre: the same float as
    :func:`densities_in_range` divides by for an ownship whose disc lies inside or
    around the reference disc."""
    return float(_clipped_areas(grid, np.zeros((1, 2)), _check_range(range_miles))[0])
