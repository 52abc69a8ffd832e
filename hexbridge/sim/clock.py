"""The event clock: when SUMO is advanced, which aircraft a step looks at, and when
the run stops.

:class:`EventClock` alone decides time: SUMO is advanced straight to the next step at
which an aircraft needs SUMO's state (its segment end within the step, a hold
timeout, a neighbour's change, an entry, a release, or the step at which a gridlock
or a stall would end the run); samples, and k_t updates that need no position, are
done in the steps in between ("virtual" steps) in the order stepping every second
would do them (``stepping = "every"`` does). It also decides that the run is done
(everyone arrived) or must stop (gridlock, stall; docs/model.md section 6).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence

from ..model.config import Scenario
from .aircraft import EPS_T, Aircraft
from .entry import EntryQueue
from .kt_schedule import KtSchedule
from .occupancy import Occupancy


class EventClock:
    """Steps, events and the end of the run (see the module docstring)."""

    def __init__(self, sc: Scenario, aircraft: Sequence[Aircraft], airborne: set[int],
                 holders: set[int], occ: Occupancy, entries: EntryQueue, kt: KtSchedule,
                 stepping: str, sample: Callable[[float], None]):
        self.end = sc.end
        self.dt = sc.flight.step_s
        self.aircraft = aircraft
        self.airborne = airborne
        self.holders = holders
        self.occ = occ
        self.entries = entries
        self.kt = kt
        self.every = stepping == "every"
        self.sample = sample
        self.sample_every = max(1, round(sc.output.sample_s / self.dt))
        self.max_step = math.floor(sc.end.max_time_s / self.dt + 1e-9)
        self.heap: list[tuple[int, int]] = []  # (step, aircraft) candidates, lazily invalid
        self.touched: set[int] = set()  # aircraft whose next event may have changed

    def schedule(self, a: Aircraft, k: int, rem_m: float) -> None:
        """Next step at which ``a`` must be looked at: when its segment end (``rem_m``
        metres from where it is at step ``k``) is within a step."""
        vdt = a.v * self.dt
        n = max(0, math.ceil((rem_m - vdt) / vdt - 1e-9))
        a.due_step = k + max(1, n) if n > 0 else k + 1

    def event_step(self, a: Aircraft) -> int:
        """The next step at which aircraft ``a`` needs the controller on its own account."""
        move = a.wake_step if a.phase == "hold" else a.due_step
        if self.kt.virtual:  # k_t updates have their own heap
            return move
        return min(move, self.kt.step_of(a))

    def due(self, k: int) -> list[int]:
        """The aircraft step ``k`` looks at, in creation order: those with an event in it
        and the holders whose outcome a change in the step before may have changed
        (:meth:`Occupancy.holders_to_wake`; every aircraft in the airspace with
        ``stepping = "every"``)."""
        if self.every:
            due = sorted(self.airborne)
        else:
            due_set = self.pop_due(k)
            if self.holders and self.occ.changed_prev:
                due_set |= self.occ.holders_to_wake(self.occ.changed_prev, self.aircraft)
            due_set.update(self.kt.pop_due(k))
            due = sorted(due_set)
        self.touched.update(due)
        return due

    def pop_due(self, k: int) -> set[int]:
        """Aircraft whose own next event falls in step ``k`` (heap entries popped)."""
        due: set[int] = set()
        heap = self.heap
        while heap and heap[0][0] <= k:
            step, idx = heapq.heappop(heap)
            if idx in self.airborne and step == self.event_step(self.aircraft[idx]):
                due.add(idx)
        return due

    def all_done(self) -> bool:
        return not self.airborne and not self.entries.n_waiting and not self.entries.unreleased()

    def stop_reason(self, T: float) -> tuple[str, str] | None:
        """docs/model.md section 6: (status, message) when the run must stop at ``T`` with aircraft
        in the airspace: ``gridlock`` when none changed cell for ``end.gridlock_s``,
        ``stalled`` when none entered or left the airspace for ``end.stall_s`` (a
        livelock; 0 = off). Gridlock is looked at first: it implies a stall."""
        if not self.airborne:
            return None
        end, occ = self.end, self.occ
        n = len(self.airborne)
        if T - occ.last_change_s >= end.gridlock_s - EPS_T:
            return "gridlock", (f"no aircraft changed cell for {end.gridlock_s:g} s (since "
                                f"t={occ.last_change_s:.1f} s) with {n} in the airspace")
        if end.stall_s and T - occ.last_progress_s >= end.stall_s - EPS_T:
            return "stalled", (f"no aircraft entered or left the airspace for "
                               f"{end.stall_s:g} s (since t={occ.last_progress_s:.1f} s) "
                               f"with {n} in the airspace")
        return None

    def next_step(self, k: int) -> int:
        """The step SUMO is advanced to after step ``k``."""
        if self.every or self.all_done():
            return k + 1
        cand = [self.max_step]  # samples (and k_t updates, if virtual) are virtual steps
        if (self.occ.changed_step == k and self.holders
                and self.occ.holders_to_wake(self.occ.changed_now, self.aircraft)):
            # a holder that a change may free looks again in the next step. Entrants
            # need no such step: the admission at the end of this one saw every change
            # of it, and the next one admits nobody unless something changes first
            cand.append(k + 1)
        if self.entries.density_wait:
            cand.append(k + 1)  # an entrant waits for the density at its origin to fall
        for idx in self.touched:
            if idx in self.airborne:
                heapq.heappush(self.heap, (self.event_step(self.aircraft[idx]), idx))
        self.touched.clear()
        heap = self.heap
        while heap:  # drop entries that no longer are the aircraft's next event
            step, idx = heap[0]
            if idx in self.airborne and step == self.event_step(self.aircraft[idx]):
                cand.append(max(k + 1, step))
                break
            heapq.heappop(heap)
        release = self.entries.next_release_step(k)
        if release is not None:
            cand.append(release)
        if self.airborne:  # the steps at which a gridlock or a stall would stop the run
            end, occ = self.end, self.occ
            cand.append(max(k + 1, math.ceil((occ.last_change_s + end.gridlock_s)
                                             / self.dt - 1e-9)))
            if end.stall_s:
                cand.append(max(k + 1, math.ceil((occ.last_progress_s + end.stall_s)
                                                 / self.dt - 1e-9)))
        return max(k + 1, min(cand))

    def virtual_steps(self, k: int, k_next: int) -> None:
        """Steps k+1 .. k_next-1 in which only samples and k_t updates fall: the same
        work in the same order as if SUMO had stopped at each (state at T first,
        then the step's k_t updates)."""
        kt, sample_every = self.kt, self.sample_every
        kt.in_virtual_step = True
        j = k + 1
        while j < k_next:
            cand = j + (-j) % sample_every
            if kt.virtual:
                kt_step = kt.next_step()
                if kt_step is not None:
                    cand = min(cand, max(j, kt_step))
            if cand >= k_next:
                break
            T = cand * self.dt
            if cand % sample_every == 0:
                self.sample(T)
            if kt.virtual:
                due = sorted(kt.pop_due(cand))
                if due:
                    kt.update_due([self.aircraft[i] for i in due], T)
            j = cand + 1
        kt.in_virtual_step = False
