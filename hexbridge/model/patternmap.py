"""Traffic pattern map (docs/model.md section 2). Engine-free: numpy only.

For every cell a 6x6 matrix ``T`` counts traversals: ``T[i][j]`` is the number
of aircraft that entered the cell through edge ``i`` and left it through edge
``j`` (the diagonal counts U-turns). A traversal is recorded when the aircraft
leaves the cell and is stamped with that time (seconds).

Three views of the same record list exist:

* cumulative: every traversal since the start;
* windowed: only traversals stamped ``t >= now - W`` (``W = inf`` is the
  cumulative view). Records stamped after ``now`` are included. The test is
  done exactly as written, ``t >= now - W`` in floating point;
* decayed (extension): each traversal weighted ``exp(-(now - t) / tau)``.
  Records stamped after ``now`` get a weight above 1, as the formula says.

Efficiency: cumulative counts are updated in :meth:`PatternMap.record`. For
every window ``W`` queried, incremental counts plus an expiry heap (and a
sorted list of the expired records) are kept, so a query costs only the
records added, expired or (when ``now`` goes backwards) restored since the
previous query; a new window, or a jump backwards over many records, is
recomputed once, vectorised. For every ``tau`` queried, the log of the
per-pair sums ``sum exp((t - t_ref) / tau)`` is kept relative to a reference
time, which makes any order of ``now`` exact and overflow-free (weights below
about 1e-308 underflow to 0, as they would with the direct formula).
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import math

import numpy as np

from .geometry import N_EDGES, check_edge

VIEW_KINDS = ("cumulative", "windowed", "decayed", "none")

# rebase the decayed reference time when ``|now - t_ref| / tau`` exceeds this
_REBASE_TAUS = 64.0
# when ``now`` moves backwards by more than this many records, recompute vectorised
_RESTORE_MAX = 512
# at most this many new records are added to a view by a plain loop instead of ufunc.at
_SMALL_BATCH = 8


def _read_only(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


def _check_time(name: str, t: float) -> float:
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite number of seconds, got {t!r}")
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"{name} must be a finite number of seconds, got {t!r}")
    return t


def _check_window(window: float) -> float:
    if isinstance(window, bool) or not isinstance(window, (int, float, np.integer, np.floating)):
        raise ValueError(f"window must be a number of seconds >= 0 (or math.inf), got {window!r}")
    w = float(window)
    if math.isnan(w) or w < 0:
        raise ValueError(f"window must be a number of seconds >= 0 (or math.inf), got {window!r}")
    return w


def _check_tau(tau: float) -> float:
    if isinstance(tau, bool) or not isinstance(tau, (int, float, np.integer, np.floating)):
        raise ValueError(f"tau must be a finite number of seconds > 0, got {tau!r}")
    t = float(tau)
    if not (math.isfinite(t) and t > 0):
        raise ValueError(f"tau must be a finite number of seconds > 0, got {tau!r}")
    return t


class _WindowState:
    """Incremental windowed counts for one window length."""

    __slots__ = ("counts", "done", "heap", "expired", "thr", "version", "read_only")

    def __init__(self, n_cells: int):
        self.counts = np.zeros((n_cells, N_EDGES, N_EDGES), dtype=np.float64)
        self.done = 0  # records [0, done) have been taken into account
        self.heap: list[tuple[float, int]] = []  # (t, record index) of counted records
        self.expired: list[tuple[float, int]] = []  # (t, index) of the others, sorted
        self.thr = -math.inf  # threshold of the last query
        self.version = 0  # changes whenever ``counts`` changes
        self.read_only: np.ndarray | None = None  # a read-only view of ``counts``


class _DecayState:
    """Log-domain running sums for one decay constant."""

    __slots__ = ("logs", "done", "t_ref")

    def __init__(self, n_cells: int):
        self.logs = np.full((n_cells, N_EDGES, N_EDGES), -np.inf, dtype=np.float64)
        self.done = 0
        self.t_ref: float | None = None


class PatternMap:
    """Traversal records of every cell and their cumulative, windowed and decayed views.

    Times are in seconds; counts in traversals (aircraft).
    """

    def __init__(self, n_cells: int):
        if isinstance(n_cells, bool) or not isinstance(n_cells, (int, np.integer)) or n_cells < 1:
            raise ValueError(f"n_cells must be an integer >= 1, got {n_cells!r}")
        self.n_cells = int(n_cells)
        cap = 256
        self._cell = np.empty(cap, dtype=np.int64)
        self._entry = np.empty(cap, dtype=np.int64)
        self._exit = np.empty(cap, dtype=np.int64)
        self._t = np.empty(cap, dtype=np.float64)
        self._n = 0
        self._cum = np.zeros((self.n_cells, N_EDGES, N_EDGES), dtype=np.float64)
        self._cell_records = np.zeros(self.n_cells, dtype=np.int64)
        self._windows: dict[float, _WindowState] = {}
        self._window_versions = itertools.count(1)  # versions of the windowed states
        self._decays: dict[float, _DecayState] = {}
        # cell_versions state per (kind, param): (last view, versions)
        self._versions: dict[tuple[str, float | None], tuple[np.ndarray, np.ndarray]] = {}

    # -- recording -----------------------------------------------------------
    def record(self, cell: int, entry: int, exit: int, t: float) -> None:
        """Record one traversal of ``cell`` from edge ``entry`` to edge ``exit``,
        stamped ``t`` seconds (the time the aircraft left the cell).

        Stamps need not arrive in time order.
        """
        if (
            isinstance(cell, bool)
            or not isinstance(cell, (int, np.integer))
            or not (0 <= int(cell) < self.n_cells)
        ):
            raise ValueError(f"cell must be a cell index in 0..{self.n_cells - 1}, got {cell!r}")
        c = int(cell)
        i = check_edge("entry", entry)
        j = check_edge("exit", exit)
        ts = _check_time("t", t)
        if self._n == self._t.shape[0]:
            cap = 2 * self._n
            for name in ("_cell", "_entry", "_exit", "_t"):
                old = getattr(self, name)
                new = np.empty(cap, dtype=old.dtype)
                new[: self._n] = old[: self._n]
                setattr(self, name, new)
        k = self._n
        self._cell[k] = c
        self._entry[k] = i
        self._exit[k] = j
        self._t[k] = ts
        self._n = k + 1
        self._cum[c, i, j] += 1.0
        self._cell_records[c] += 1

    def __len__(self) -> int:
        """Number of traversals recorded."""
        return self._n

    @property
    def records(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Copies of ``(cell, entry, exit, t)`` arrays in record order (``t`` in seconds)."""
        n = self._n
        return (
            self._cell[:n].copy(),
            self._entry[:n].copy(),
            self._exit[:n].copy(),
            self._t[:n].copy(),
        )

    def cells_recorded_since(self, start: int) -> np.ndarray:
        """The cells (sorted, each once) of the records ``start`` .. ``len(self) - 1``:
        those whose cumulative counts changed since the map held ``start`` records."""
        # a set of the few new records' cells: np.unique costs more on short slices
        cells = set(self._cell[max(0, int(start)):self._n].tolist())
        return np.array(sorted(cells), dtype=np.int64)

    # -- views ---------------------------------------------------------------
    def cumulative(self, *, copy: bool = True) -> np.ndarray:
        """(n_cells, 6, 6) float64 traversal counts of all records (a copy; with
        ``copy=False`` a read-only view, valid until the next record)."""
        return self._cum.copy() if copy else _read_only(self._cum)

    def _counts_of(self, mask: np.ndarray | None = None, weights=None) -> np.ndarray:
        out = np.zeros((self.n_cells, N_EDGES, N_EDGES), dtype=np.float64)
        n = self._n
        c, i, j = self._cell[:n], self._entry[:n], self._exit[:n]
        if mask is not None:
            c, i, j = c[mask], i[mask], j[mask]
            if weights is not None:
                weights = weights[mask]
        np.add.at(out, (c, i, j), 1.0 if weights is None else weights)
        return out

    def windowed(self, now: float, window: float, *, copy: bool = True) -> np.ndarray:
        """(n_cells, 6, 6) counts of the traversals stamped ``t >= now - window``.

        ``now`` and ``window`` in seconds; ``window`` must be >= 0, ``math.inf``
        gives the cumulative view. Records stamped after ``now`` are included.
        Returns a copy; with ``copy=False`` a read-only view, valid until the next
        record or the next call for this window.
        """
        now = _check_time("now", now)
        w = _check_window(window)
        if math.isinf(w):
            return self.cumulative(copy=copy)
        counts = self._windowed_state(now, w).counts
        return counts.copy() if copy else _read_only(counts)

    def _windowed_state(self, now: float, w: float) -> _WindowState:
        thr = now - w
        st = self._windows.get(w)
        n = self._n
        tarr = self._t
        if st is None or (
            thr < st.thr
            and len(st.expired) - bisect.bisect_left(st.expired, (thr, -1)) > _RESTORE_MAX
        ):
            # new window, or ``now`` went far backwards: vectorised recompute
            st = _WindowState(self.n_cells)
            mask = tarr[:n] >= thr
            st.counts = self._counts_of(mask)
            idx = np.nonzero(mask)[0]
            st.heap = list(zip(tarr[idx].tolist(), idx.tolist(), strict=True))
            heapq.heapify(st.heap)
            old = np.nonzero(~mask)[0]
            old = old[np.argsort(tarr[old], kind="stable")]  # by (t, index)
            st.expired = list(zip(tarr[old].tolist(), old.tolist(), strict=True))
            st.done = n
            st.thr = thr
            st.version = next(self._window_versions)
            self._windows[w] = st
            return st
        heap, expired, counts = st.heap, st.expired, st.counts
        cell, entry, exit_ = self._cell, self._entry, self._exit
        changed = st.done < n
        if st.done < n:
            if n - st.done <= _SMALL_BATCH:
                # a few new records: plain loop (counts are whole numbers, so the
                # result is the same as np.add.at's)
                for k in range(st.done, n):
                    counts[cell[k], entry[k], exit_[k]] += 1.0
                    heapq.heappush(heap, (float(tarr[k]), k))
            else:
                new = np.arange(st.done, n)
                np.add.at(counts, (cell[new], entry[new], exit_[new]), 1.0)
                items = zip(tarr[new].tolist(), new.tolist(), strict=True)
                if len(new) > len(heap):
                    heap.extend(items)
                    heapq.heapify(heap)
                else:
                    for item in items:
                        heapq.heappush(heap, item)
            st.done = n
        # ``now`` went (a little) backwards: restore records back inside the window
        while expired and expired[-1][0] >= thr:
            changed = True
            item = expired.pop()
            k = item[1]
            counts[cell[k], entry[k], exit_[k]] += 1.0
            heapq.heappush(heap, item)
        # expire records now outside the window (also late records stamped before it)
        while heap and heap[0][0] < thr:
            changed = True
            item = heapq.heappop(heap)
            k = item[1]
            counts[cell[k], entry[k], exit_[k]] -= 1.0
            bisect.insort(expired, item)
        st.thr = thr
        if changed:
            st.version = next(self._window_versions)
        return st

    def windowed_now(self, now: float, window: float) -> tuple[np.ndarray, int]:
        """``(windowed(now, window, copy=False), windowed_version(now, window))`` in one
        call and without the argument checks, for callers that pass a number of seconds
        ``now`` and a finite ``window >= 0`` (the controller's planner and recorder, at
        every decision and sample)."""
        st = self._windowed_state(now, window)
        view = st.read_only
        if view is None:  # the counts are updated in place: one view serves every call
            view = st.read_only = _read_only(st.counts)
        return view, st.version

    def windowed_version(self, now: float, window: float) -> int:
        """A number that changes whenever :meth:`windowed` for ``window`` changes: two
        calls (any ``now``) that give the same number give equal views. ``window``
        must be finite (the cumulative view changes exactly with ``len(self)``)."""
        now = _check_time("now", now)
        w = _check_window(window)
        if math.isinf(w):
            raise ValueError("windowed_version needs a finite window; use len() for the "
                             "cumulative view")
        return self._windowed_state(now, w).version

    def decayed(self, now: float, tau: float) -> np.ndarray:
        """(n_cells, 6, 6) sums of ``exp(-(now - t) / tau)`` over the traversals of each pair.

        ``now`` and ``tau`` in seconds, ``tau > 0``. Any order of ``now`` is
        allowed. Returns a new array.
        """
        now = _check_time("now", now)
        tau = _check_tau(tau)
        st = self._decays.get(tau)
        if st is None:
            st = _DecayState(self.n_cells)
            self._decays[tau] = st
        n = self._n
        if st.t_ref is None:
            st.t_ref = now
        if abs(now - st.t_ref) > _REBASE_TAUS * tau:
            # exact shift of the log sums (-inf stays -inf)
            st.logs += (st.t_ref - now) / tau
            st.t_ref = now
        if st.done < n:
            new = slice(st.done, n)
            vals = (self._t[new] - st.t_ref) / tau
            if n - st.done <= _SMALL_BATCH:
                # in record order, as logaddexp.at does (same ufunc loop, same bits)
                logs, lae = st.logs, np.logaddexp
                for k, v in zip(range(st.done, n), vals, strict=True):
                    key = (self._cell[k], self._entry[k], self._exit[k])
                    logs[key] = lae(logs[key], v)
            else:
                np.logaddexp.at(
                    st.logs, (self._cell[new], self._entry[new], self._exit[new]), vals
                )
            st.done = n
        with np.errstate(over="ignore", under="ignore"):
            return np.exp(st.logs + (st.t_ref - now) / tau)

    def view(self, kind: str, now: float, param: float | None) -> np.ndarray:
        """The routing view of the map as (n_cells, 6, 6) float64.

        ``kind`` is ``"cumulative"``, ``"none"`` (no discounting: same as
        cumulative; ``param`` is ignored), ``"windowed"`` (``param`` = window W
        in seconds, >= 0) or ``"decayed"`` (``param`` = tau in seconds, > 0).
        ``now`` in seconds.
        """
        if kind in ("cumulative", "none"):
            _check_time("now", now)
            return self.cumulative()
        if kind == "windowed":
            if param is None:
                raise ValueError("param must be the window W in seconds (>= 0) for kind 'windowed'")
            return self.windowed(now, param)
        if kind == "decayed":
            if param is None:
                raise ValueError("param must be tau in seconds (> 0) for kind 'decayed'")
            return self.decayed(now, param)
        raise ValueError(f"kind must be one of {VIEW_KINDS}, got {kind!r}")

    def cell_versions(self, kind: str, now: float, param: float | None) -> np.ndarray:
        """(n_cells,) int64 counters, one per cell, that change whenever that cell's
        view (same ``kind`` and ``param`` as :meth:`view`, at ``now`` seconds) differs
        from the view at the previous call with the same ``kind`` and ``param``.

        Exact: a counter changes if and only if the cell's 6x6 view changed. For
        the cumulative view the counter is the number of records of the cell.
        """
        if kind in ("cumulative", "none"):
            _check_time("now", now)
            return self._cell_records.copy()
        v = self.view(kind, now, param)
        key = (kind, float(param))  # type: ignore[arg-type]  # validated by view()
        prev = self._versions.get(key)
        if prev is None:
            versions = np.zeros(self.n_cells, dtype=np.int64)
        else:
            last, versions = prev
            changed = (v != last).reshape(self.n_cells, -1).any(axis=1)
            versions = versions + changed
        self._versions[key] = (v, versions)
        return versions.copy()
