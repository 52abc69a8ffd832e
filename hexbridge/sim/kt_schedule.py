"""The k_t schedule: when each aircraft's traffic-following factor is updated, and to
what (docs/model.md section 8, docs/policies.md).

:class:`KtSchedule` alone decides k_t: the run's policy (the built-in ``fixed`` or
``curve``, or a researcher's own) is asked ``kt(obs)`` at entry and every
``kt.update_s`` after, with the count, area and density within the ownship's range
(unless the policy declares ``uses_density = False``). When every range disc covers the
whole airspace from anywhere in it, the density is (aircraft in the airspace) / (the
same clipped area) for every ownship and needs no position (the same floats as with
positions); with a policy that needs no density or such a disc the updates are
"virtual": done without SUMO's state, kept in a heap of their own so that SUMO need
not stop at them.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import InvariantError
from ..model.config import Scenario
from ..model.geometry import HexGrid
from ..model.kt import centre_area, counts_in_range, range_covers_airspace
from ..model.policies import LoadedPolicy, Observation, aircraft_rng, call_kt, load_policy
from .aircraft import EPS_T, Aircraft
from .recorder import Recorder

# positions lie on lanes inside the cells; lanes sit up to half a lane width (1.6 m)
# off the cell chords, so the cells' vertex radius plus this bounds every position
POS_MARGIN_MI = 0.01

NEVER_STEP = 2**62  # the update step of an aircraft that is never updated

Positions = Callable[[], dict[int, tuple[float, float]]]


class KtSchedule:
    """k_t values and update times of the fleet (see the module docstring)."""

    def __init__(self, sc: Scenario, grid: HexGrid, aircraft: Sequence[Aircraft],
                 airborne: set[int], positions: Positions, recorder: Recorder,
                 check: bool, stepping: str, policy: LoadedPolicy | None = None):
        self.cfg = sc.kt
        self.grid = grid
        self.dt = sc.flight.step_s
        self.aircraft = aircraft
        self.airborne = airborne
        self.positions = positions
        self.rec = recorder
        self.check = check
        self.policy = policy if policy is not None else load_policy(sc.kt)
        self._kt = self.policy.instance.kt
        self.uses_density = self.policy.uses_density
        self.seed = sc.seed
        self.rngs: dict[int, np.random.Generator] = {}  # each aircraft's policy generator
        self.coords = [grid.coord(c) for c in range(grid.n_cells)]
        self.whole_airspace = (self.uses_density and range_covers_airspace(
            grid, sc.kt.range_miles, POS_MARGIN_MI))
        self.area = centre_area(grid, sc.kt.range_miles) if self.whole_airspace else 0.0
        # updates that need no position need no SUMO state: done in "virtual" steps
        self.virtual = stepping == "event" and (not self.uses_density or self.whole_airspace)
        self.heap: list[tuple[int, int]] = []  # (step, aircraft), lazily invalid
        self.in_virtual_step = False  # set by the clock while it does virtual steps

    def step_of(self, a: Aircraft) -> int:
        """The step in which ``a``'s next update falls."""
        if a.next_kt_s == math.inf:  # a direct aircraft: never
            return NEVER_STEP
        return math.ceil(a.next_kt_s / self.dt - 1e-9)

    def start(self, a: Aircraft, t_enter: float) -> None:
        """k_t of an aircraft entering at ``t_enter``, and its next update time. A direct
        aircraft (docs/model.md, Extensions) has k_t = 0 for good: no update, no k_t row."""
        if a.direct:
            a.kt = 0.0
            a.next_kt_s = math.inf
            return
        self.update([a], t_enter, entering=True)
        a.next_kt_s = t_enter + self.cfg.update_s
        self._push(a)

    def _push(self, a: Aircraft) -> None:
        if self.virtual:
            heapq.heappush(self.heap, (self.step_of(a), a.idx))

    def _entry_valid(self, step: int, idx: int) -> bool:
        """A heap entry is the aircraft's next update (entries go stale lazily)."""
        return idx in self.airborne and step == self.step_of(self.aircraft[idx])

    def pop_due(self, k: int) -> list[int]:
        """Aircraft whose update falls in step ``k`` (their heap entries popped)."""
        heap, out = self.heap, []
        while heap and heap[0][0] <= k:
            step, idx = heapq.heappop(heap)
            if self._entry_valid(step, idx):
                out.append(idx)
        return out

    def next_step(self) -> int | None:
        """The step of the next virtual update, if any."""
        heap = self.heap
        while heap and not self._entry_valid(*heap[0]):
            heapq.heappop(heap)
        return heap[0][0] if heap else None

    def update_due(self, due: list[Aircraft], T: float) -> None:
        """Update ``due`` at ``T`` and move each one's next update past ``T``."""
        self.update(due, T)
        for a in due:
            while a.next_kt_s <= T + EPS_T:
                a.next_kt_s += self.cfg.update_s
            self._push(a)

    def update(self, due: list[Aircraft], t: float, entering: bool = False) -> None:
        """Set the k_t of ``due`` at ``t`` from the policy (and record it)."""
        m = len(due)
        if not self.uses_density:
            n_due: list[int | None] = [None] * m
            area_due: list[float | None] = [None] * m
            rho_due: list[float | None] = [None] * m
        elif self.whole_airspace:
            # every aircraft counts and the clipped area is the one at the centre
            n_all = len(self.airborne)
            rho = n_all / self.area
            n_due, area_due, rho_due = [n_all] * m, [self.area] * m, [rho] * m
            if self.check and not self.in_virtual_step:  # SUMO's positions are at t
                self._check_whole_airspace(due, np.array(rho_due), t)
        else:
            n_arr, area_arr = self._counts(due, self.positions())
            n_due, area_due = n_arr.tolist(), area_arr.tolist()
            rho_due = (n_arr / area_arr).tolist()
        coords, kt_of, name = self.coords, self._kt, self.policy.name
        in_air, rmi = len(self.airborne), self.cfg.range_miles
        for a, n, area, rho in zip(due, n_due, area_due, rho_due, strict=True):
            dq, dr = coords[a.dest_cell]
            cell = coords[a.cell] if a.cell >= 0 else None  # None: not in a cell (a test's)
            obs = Observation(t, a.id, a.cls_name, cell, (dq, dr, a.dest_edge),
                              in_air, n, area, rho, rmi, None if entering else a.kt,
                              self._rng_of(a.idx))
            a.kt = call_kt(name, kt_of, obs)
            self.rec.kt(a, t, math.nan if rho is None else rho)

    def _rng_of(self, idx: int) -> Callable[[], np.random.Generator]:
        def get() -> np.random.Generator:
            r = self.rngs.get(idx)
            if r is None:
                r = self.rngs[idx] = aircraft_rng(self.seed, idx)
            return r
        return get

    def _counts(self, due: list[Aircraft], positions: dict[int, tuple[float, float]]
                ) -> tuple[np.ndarray, np.ndarray]:
        ids = sorted(positions)
        P = np.array([positions[i] for i in ids])
        where = {i: n for n, i in enumerate(ids)}
        return counts_in_range(self.grid, P, self.cfg.range_miles,
                               owners=np.array([where[a.idx] for a in due]), check=False)

    def _densities(self, due: list[Aircraft],
                   positions: dict[int, tuple[float, float]]) -> np.ndarray:
        n, area = self._counts(due, positions)
        return n / area

    def _check_whole_airspace(self, due: list[Aircraft], rho: np.ndarray, t: float) -> None:
        ref = self._densities(due, self.positions())
        if not np.array_equal(ref, rho):
            raise InvariantError(f"k_t at t={t:.2f}: the whole-airspace density {rho.tolist()} "
                                 f"differs from the one from positions {ref.tolist()}")
