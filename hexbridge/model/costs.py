"""Cost of crossing a cell (docs/model.md section 3). Engine-free: numpy only.

For one cell with routing view ``T`` and the ownship's factor ``k_t``::

    C = U + (1 - k_t * T / max(sum(T), 1))

``U`` is the unimpeded transit cost in miles; the traffic term is
dimensionless and added to it as the publication does, so costs are in
"miles" (cost units). Decided points (docs/model.md section 3): the share is
``T / max(sum(T), 1)``, which is ``T / sum(T)`` for the count views (a non-empty
count totals at least 1) and a traffic term of 1 for every pair of an empty
cell; under the exponentially decayed view a cell whose decayed total has
fallen below one traversal pulls proportionally less, so it returns to the
traffic term 1 as its records fade (with a plain ratio every record of a cell
fades alike and the decay would discount nothing). Every arc cost is floored at
``min_arc_cost`` (default 0.01) so that Dijkstra sees non-negative arcs.
``np.inf`` marks an unusable pair (closed cell).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from .geometry import N_EDGES, HexGrid, check_edge

try:  # the same floats in C, for views of whole-number counts (see hexbridge/model/_speedups.c)
    from ._speedups import cell_costs_counts as _cell_costs_counts
    from ._speedups import hold_costs_counts as _hold_costs_counts
except ImportError:  # built without a C compiler
    _cell_costs_counts = _hold_costs_counts = None

DEFAULT_MIN_ARC_COST = 0.01


def cost_kernels() -> str:
    """Which cost kernels :func:`cell_costs` and :func:`hold_first_arc_costs` use on
    count views: ``"compiled"`` (hexbridge.model._speedups) or ``"numpy"``; same floats."""
    return "compiled" if _cell_costs_counts is not None else "numpy"


def _check_kt(k_t: float) -> float:
    # any finite k_t (docs/policies.md): a negative one makes used pairs dearer (avoids
    # traffic)
    if isinstance(k_t, bool) or not isinstance(k_t, (int, float, np.integer, np.floating)):
        raise ValueError(f"k_t must be a finite number, got {k_t!r}")
    k = float(k_t)
    if not math.isfinite(k):
        raise ValueError(f"k_t must be a finite number, got {k_t!r}")
    return k


def _check_min_arc_cost(min_arc_cost: float) -> float:
    if isinstance(min_arc_cost, bool) or not isinstance(
        min_arc_cost, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"min_arc_cost must be a finite number > 0, got {min_arc_cost!r}")
    m = float(min_arc_cost)
    if not (math.isfinite(m) and m > 0):
        raise ValueError(f"min_arc_cost must be a finite number > 0, got {min_arc_cost!r}")
    return m


def _check_pattern(name: str, T, ndims: tuple[int, ...] = (2, 3)) -> np.ndarray:
    arr = np.asarray(T, dtype=np.float64)
    if arr.ndim not in ndims or arr.shape[-2:] != (N_EDGES, N_EDGES):
        shapes = " or ".join("(6, 6)" if d == 2 else "(n, 6, 6)" for d in ndims)
        raise ValueError(f"{name} must have shape {shapes}, got {arr.shape}")
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ValueError(f"{name} must hold finite counts >= 0")
    return arr


def _check_u(name: str, U, ndim: int) -> np.ndarray:
    arr = np.asarray(U, dtype=np.float64)
    if arr.ndim != ndim or arr.shape[-2:] != (N_EDGES, N_EDGES):
        want = "(6, 6)" if ndim == 2 else "(n, 6, 6)"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if np.isnan(arr).any() or (arr < 0).any():
        raise ValueError(f"{name} must hold costs >= 0 in miles (np.inf allowed), no NaN")
    return arr


def traffic_term(T: np.ndarray, k_t: float) -> np.ndarray:
    """Dimensionless traffic term ``1 - k_t * T / max(sum(T), 1)`` (docs/model.md section 3).

    ``T`` is one cell's (6, 6) view or a stack (n, 6, 6) (traversal counts,
    any non-negative weights); the sum is taken per cell. A cell with
    ``sum(T) = 0`` gets 1 for every pair; a decayed view whose total is below 1
    pulls proportionally less. ``k_t`` any finite number (dimensionless; negative avoids
    traffic).
    Returns an array of the shape of ``T``.
    """
    k = _check_kt(k_t)
    arr = _check_pattern("T", T)
    total = arr.sum(axis=(-2, -1), keepdims=True)
    safe = np.maximum(total, 1.0)
    return 1.0 - k * arr / safe


def scaled_u(grid: HexGrid, u_scale: np.ndarray | None = None) -> np.ndarray:
    """(n, 6, 6) per-cell unimpeded cost in miles: ``grid.U`` times ``u_scale[cell]``.

    ``u_scale`` is an (n,) array of finite factors > 0 (weather, restricted
    areas); ``None`` means 1 for every cell.
    """
    n = grid.n_cells
    if u_scale is None:
        return np.broadcast_to(grid.U, (n, N_EDGES, N_EDGES)).copy()
    sc = np.asarray(u_scale, dtype=np.float64)
    if sc.shape != (n,):
        raise ValueError(f"u_scale must have shape ({n},) (one factor per cell), got {sc.shape}")
    if not (np.isfinite(sc).all() and (sc > 0).all()):
        raise ValueError("u_scale must hold finite factors > 0")
    return grid.U[None, :, :] * sc[:, None, None]


def cost_model(grid: HexGrid, u_scale: Iterable[tuple[int, int, float]] = (),
               closed: Iterable[tuple[int, int]] = ()) -> tuple[np.ndarray, np.ndarray]:
    """The fixed part of a scenario's costs: the (n, 6, 6) unimpeded costs scaled per
    cell by ``u_scale`` (``(q, r, factor)`` triples, the scenario's ``grid.u_scale``) and
    the (n,) mask of the ``closed`` cells (``(q, r)``, ``grid.closed``)."""
    scale = np.ones(grid.n_cells)
    for q, r, f in u_scale:
        scale[grid.index[(q, r)]] = f
    mask = np.zeros(grid.n_cells, dtype=bool)
    for q, r in closed:
        mask[grid.index[(q, r)]] = True
    return scaled_u(grid, scale), mask


def _traffic_into(arr: np.ndarray, k: float) -> np.ndarray:
    """``1 - k * arr / max(sum, 1)`` as :func:`traffic_term` (same operations, same
    order, so the same floats), in one new array. No validation."""
    total = arr.sum(axis=(-2, -1), keepdims=True)
    safe = np.maximum(total, 1.0)
    out = np.multiply(k, arr)
    np.divide(out, safe, out=out)
    np.subtract(1.0, out, out=out)
    return out


def cell_costs(
    U_cells: np.ndarray,
    T: np.ndarray,
    k_t: float,
    min_arc_cost: float = DEFAULT_MIN_ARC_COST,
    closed: np.ndarray | None = None,
    *,
    check: bool = True,
) -> np.ndarray:
    """(n, 6, 6) arc costs ``max(U + traffic_term(T, k_t), min_arc_cost)`` (cost units, miles).

    ``U_cells`` (n, 6, 6) miles (from :func:`scaled_u`; np.inf allowed for an
    unusable pair), ``T`` (n, 6, 6) routing view, ``k_t`` finite,
    ``min_arc_cost > 0`` (miles), ``closed`` optional (n,) bool: every pair of
    a closed cell costs np.inf.

    ``check=False`` skips every input check (for callers that build valid
    inputs themselves: float64 arrays of the right shapes, ``k_t`` and
    ``min_arc_cost`` Python or numpy numbers, ``closed`` a bool array); the
    result is bit-identical to the checked call on valid inputs. For a view of
    whole-number counts (the windowed and cumulative views) in C-ordered arrays,
    and no closed cell, it is computed in C when :mod:`hexbridge.model._speedups` was
    built: the same operations in the same order, so the same floats.
    """
    if not check:
        if (_cell_costs_counts is not None and closed is None
                and U_cells.flags.c_contiguous and T.flags.c_contiguous):
            out = np.empty(U_cells.shape)
            if _cell_costs_counts(U_cells, T, float(k_t), float(min_arc_cost), out):
                return out
        c = _traffic_into(T, float(k_t))
        np.add(U_cells, c, out=c)
        np.maximum(c, float(min_arc_cost), out=c)
        if closed is not None:
            c[closed] = np.inf
        return c
    u = _check_u("U_cells", U_cells, 3)
    arr = _check_pattern("T", T, (3,))
    if arr.shape != u.shape:
        raise ValueError(f"T must have the shape of U_cells {u.shape}, got {arr.shape}")
    floor = _check_min_arc_cost(min_arc_cost)
    c = np.maximum(u + traffic_term(arr, k_t), floor)
    if closed is not None:
        cl = np.asarray(closed)
        if cl.shape != (u.shape[0],) or cl.dtype != np.bool_:
            raise ValueError(
                f"closed must be a bool array of shape ({u.shape[0]},), got {cl.dtype} {cl.shape}"
            )
        c[cl] = np.inf
    return c


def hold_first_arc_costs(
    U_cell: np.ndarray,
    T_cell: np.ndarray,
    k_t: float,
    entry: int,
    held: int,
    min_arc_cost: float = DEFAULT_MIN_ARC_COST,
    *,
    check: bool = True,
) -> np.ndarray:
    """(6,) cost (miles) of the first arc after a hold timeout (docs/model.md section 5).

    The aircraft entered its cell through ``entry`` and is at the midpoint of
    edge ``held``. Flying on to exit ``k`` costs the midpoint distance
    ``U_cell[held, k]`` plus the traffic term of pair ``(entry, k)``, floored
    at ``min_arc_cost``. ``k == held`` costs np.inf (``U_cell[held, held]``
    is the U-turn cost, not a distance from the held point); ``k == entry`` is
    allowed. ``U_cell`` (6, 6) miles, ``T_cell`` (6, 6) routing view.

    ``check=False`` skips the input checks (valid float64 arrays, edge indices
    as ints); bit-identical to the checked call on valid inputs (in C for a view
    of whole-number counts, as :func:`cell_costs`).
    """
    if not check:
        if (_hold_costs_counts is not None and U_cell.flags.c_contiguous
                and T_cell.flags.c_contiguous):
            out = np.empty(N_EDGES)
            if _hold_costs_counts(U_cell[held], T_cell, entry, held, float(k_t),
                                  float(min_arc_cost), out):
                return out
        t = T_cell.sum(axis=(-2, -1), keepdims=True)
        tot = t.reshape(-1)[0]
        out = np.multiply(float(k_t), T_cell[entry, :])
        np.divide(out, max(tot, 1.0), out=out)
        np.subtract(1.0, out, out=out)
        np.add(U_cell[held, :], out, out=out)
        np.maximum(out, float(min_arc_cost), out=out)
        out[held] = np.inf
        return out
    u = _check_u("U_cell", U_cell, 2)
    arr = _check_pattern("T_cell", T_cell, (2,))
    i = check_edge("entry", entry)
    j = check_edge("held", held)
    floor = _check_min_arc_cost(min_arc_cost)
    out = np.maximum(u[j, :] + traffic_term(arr, k_t)[i, :], floor)
    out[j] = np.inf
    return out
