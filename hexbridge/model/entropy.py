"""Entropy of the traffic pattern map, the order metric (docs/model.md section 9).

Per cell, with ``p_ij = T_ij / sum(T)``: ``H_cell = -sum p_ij log p_ij``
(0 for an empty cell), in bits for the default base 2. Airspace entropy is the
sum over cells; the count-weighted variant sums ``sum(T_cell) * H_cell``
(bits times traversals) and never decreases as traversals are added.

The three reported variants (docs/model.md section 9) map to these functions as follows:

* airspace entropy: ``airspace_entropy(pm.cumulative())``;
* count-weighted: ``weighted_entropy(pm.cumulative())``;
* windowed: ``airspace_entropy(pm.windowed(now, W))``, the same formula on
  the windowed view.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import N_EDGES

try:  # the tracker's bookkeeping in C, the same floats (see hexbridge/model/_entropy.c)
    from . import _entropy as _kernel
except ImportError:  # built without a C compiler
    _kernel = None


def _check(T, base) -> tuple[np.ndarray, float]:
    arr = np.asarray(T, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[-2:] != (N_EDGES, N_EDGES):
        raise ValueError(f"T must have shape (n, 6, 6) or (6, 6), got {np.shape(T)}")
    # one min and one max instead of isfinite/any: NaN, inf, -inf and < 0 all fail
    if arr.size and not (arr.min() >= 0 and arr.max() < math.inf):
        raise ValueError("T must hold finite counts >= 0")
    if isinstance(base, bool) or not isinstance(base, (int, float, np.integer, np.floating)):
        raise ValueError(f"base must be a finite number > 0 and != 1, got {base!r}")
    b = float(base)
    if not (math.isfinite(b) and b > 0 and b != 1):
        raise ValueError(f"base must be a finite number > 0 and != 1, got {base!r}")
    return arr, b


def _check_reference(T, base=2.0) -> tuple[np.ndarray, float]:
    """The counts check of :func:`_check` before it used one min and one max, kept as
    the oracle of its errors (the shape and base checks are :func:`_check`'s)."""
    arr = np.asarray(T, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[-2:] != (N_EDGES, N_EDGES):
        raise ValueError("shape")
    if not np.isfinite(arr).all() or (arr < 0).any():
        raise ValueError("T must hold finite counts >= 0")
    return arr, float(base)


def _cell_entropy(arr: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """(n,) entropies and (n,) totals of a checked (n, 6, 6) array.

    The same float operations in the same order as :func:`_cell_entropy_reference`
    (so the same bits), with fewer temporaries: ``p > 0`` once, in-place
    products, and no ``np.errstate`` (``log`` only ever sees ``p > 0`` or 1).
    """
    flat = arr.reshape(arr.shape[0], -1)
    total = flat.sum(axis=1)
    p = flat / np.where(total > 0, total, 1.0)[:, None]
    pos = p > 0
    terms = np.log(np.where(pos, p, 1.0))
    np.multiply(p, terms, out=terms)
    terms = np.where(pos, terms, 0.0)
    h = terms.sum(axis=1)
    np.negative(h, out=h)
    h /= math.log(b)
    return np.maximum(h, 0.0, out=h), total


def _cell_entropy_reference(arr: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """The implementation of :func:`_cell_entropy` before it was streamlined, kept
    unchanged as its test oracle and benchmark baseline."""
    flat = arr.reshape(arr.shape[0], -1)
    total = flat.sum(axis=1)
    p = flat / np.where(total > 0, total, 1.0)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0)
    h = -terms.sum(axis=1) / math.log(b)
    return np.maximum(h, 0.0), total


def cell_entropy(T: np.ndarray, base: float = 2.0) -> np.ndarray:
    """(n,) entropy of each cell's 6x6 distribution (bits for base 2; 0 for an
    empty cell). ``T`` (n, 6, 6) counts; a single (6, 6) gives shape (1,)."""
    arr, b = _check(T, base)
    return _cell_entropy(arr, b)[0]


def airspace_entropy(T: np.ndarray, base: float = 2.0) -> float:
    """Airspace entropy: sum of :func:`cell_entropy` over cells (bits for base 2).
    Pass the windowed view for the windowed variant."""
    arr, b = _check(T, base)
    return float(_cell_entropy(arr, b)[0].sum())


def weighted_entropy(T: np.ndarray, base: float = 2.0) -> float:
    """Count-weighted entropy ``sum over cells of sum(T_cell) * H_cell``
    (bits times traversals for base 2)."""
    arr, b = _check(T, base)
    h, total = _cell_entropy(arr, b)
    return float((total * h).sum())


class EntropyTracker:
    """Airspace and count-weighted entropy of one map followed over time.

    ``update(T)`` gives ``(airspace_entropy(T), weighted_entropy(T))`` (the same
    floats) while recomputing only the cells whose counts changed since the last
    call: a pattern map gains a few records between two samples. A cell's entropy
    depends on its 36 counts only, and the same counts come back often (a windowed
    view gains and loses the same few traversals), so each cell's (entropy, total)
    is kept by its counts and computed once (:data:`MEMO_MAX` counts at most).

    With ``check=False`` and :mod:`hexbridge.model._entropy` built, the changed cells
    are found, copied and summed in C and their logarithms taken by one numpy call:
    the same floats as the numpy code (``compiled=False`` keeps that code).
    """

    MEMO_MAX = 50_000  # cells' counts kept with their entropies (about 25 MB at most)

    def __init__(self, n_cells: int, base: float = 2.0, *, compiled: bool = True):
        n = int(n_cells)
        self._T = np.zeros((n, N_EDGES, N_EDGES))
        _arr, self._b = _check(self._T, base)
        self._h = np.zeros(n)
        self._total = np.zeros(n)
        self._memo: dict[bytes, tuple[float, float]] = {}
        self._sums = (0.0, 0.0)  # the last update's result (an empty map: 0, 0)
        self._compiled = compiled and _kernel is not None
        if self._compiled:  # the C path's scratch rows: p, log input, log, totals
            self._log_b = math.log(self._b)
            self._P = np.empty((n, N_EDGES * N_EDGES))
            self._L = np.empty((n, N_EDGES * N_EDGES))
            self._G = np.empty((n, N_EDGES * N_EDGES))
            self._row_totals = np.empty(n)

    def update(self, T: np.ndarray, *, check: bool = True,
               cells: np.ndarray | None = None) -> tuple[float, float]:
        """``(airspace_entropy(T), weighted_entropy(T))``; ``check=False`` skips the
        checks of the changed cells' counts (for a map from :class:`PatternMap`).
        ``cells``: the cells that may have changed since the last call, when the
        caller knows them (the others must be unchanged); else they are found by
        comparing ``T`` with the last map."""
        arr = np.asarray(T, dtype=np.float64)
        if arr.shape != self._T.shape:
            raise ValueError(f"T must have shape {self._T.shape}, got {arr.shape}")
        if self._compiled and not check:
            return self._update_compiled(arr, cells)
        if cells is None:
            changed = np.flatnonzero((arr != self._T).reshape(arr.shape[0], -1).any(axis=1))
        else:
            changed = np.asarray(cells, dtype=np.int64)
        if changed.size:
            rows, b = (_check(arr[changed], self._b) if check
                       else (arr[changed], self._b))
            self._set_rows(changed, rows, b)
        self._sums = float(self._h.sum()), float((self._total * self._h).sum())
        return self._sums

    def _update_compiled(self, arr: np.ndarray, cells: np.ndarray | None) -> tuple[float, float]:
        """:meth:`update` without checks, in C (hexbridge/model/_entropy.c): the rows
        that changed staged, numpy's log of their probabilities, then their entropies
        and the two sums."""
        changed = _kernel.stage(np.ascontiguousarray(arr), self._T, cells, self._P, self._L,
                                self._row_totals)
        if changed:
            m = len(changed)
            np.log(self._L[:m], out=self._G[:m])
            self._sums = _kernel.commit(self._P, self._G, self._row_totals, changed,
                                        self._log_b, self._h, self._total)
        return self._sums

    def _set_rows(self, changed: np.ndarray, rows: np.ndarray, b: float) -> None:
        """Entropies and totals of the ``rows`` of cells ``changed``: those of counts
        seen before from the memo, the others computed together (each cell's floats
        are the same whether computed alone or with others)."""
        memo = self._memo
        keys = [row.tobytes() for row in rows]
        new = [k for k, key in enumerate(keys) if key not in memo]
        if new:
            h, total = _cell_entropy(rows[new], b)
            if len(memo) + len(new) > self.MEMO_MAX:
                memo.clear()
            for k, hk, tk in zip(new, h.tolist(), total.tolist(), strict=True):
                memo[keys[k]] = (hk, tk)
        hs = self._h
        totals = self._total
        for c, key in zip(changed.tolist(), keys, strict=True):
            hs[c], totals[c] = memo[key]
        self._T[changed] = rows
