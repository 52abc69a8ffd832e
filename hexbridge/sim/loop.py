"""The run loop of a controller (:class:`hexbridge.sim.controller.Controller`, which
starts it): when the run ends, one step done by the controller, SUMO advanced to the
next step that needs it, the loop's timings, and SIGINT as a request to stop at the
next step boundary. The loop sees the controller only through :class:`Stepped`, what it
needs of it, so the controller imports the loop and not the other way round."""

from __future__ import annotations

import gc
import time as _time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from ..model.config import Scenario
    from .aircraft import Aircraft
    from .clock import EventClock
    from .fleet import RunResult
    from .vehicles import Vehicles


class Stepped(Protocol):
    """What the loop needs of the controller it runs."""

    sc: Scenario
    dt: float
    clock: EventClock
    veh: Vehicles
    sumo: Any  # the vehicle kernel: step_to(t)
    check: bool  # check the invariants every step
    progress: Callable[[float, int, int], None] | None
    aircraft: list[Aircraft]
    n_arrived: int
    timings: dict[str, Any]

    def sample(self, T: float) -> None: ...

    def step(self, k: int) -> None: ...

    def check_conservation(self, T: float) -> None: ...

    def result(self, status: str, end_s: float, wall_s: float, message: str) -> RunResult: ...


class RunLoop:
    """Runs one controller to the end of its run (see :meth:`run`)."""

    def __init__(self, ctl: Stepped):
        self.ctl = ctl
        self.stop_requested = False

    def run(self) -> RunResult:
        """Run to the end: complete, gridlock, stalled, max_time or interrupted (SIGINT)."""
        ctl = self.ctl
        wall0 = _time.perf_counter()
        k = 0
        status, message = "complete", ""
        self.stop_requested = False
        restore = _install_sigint(self)
        # The loop makes no reference cycles (none in the paper run, limited or not), and
        # the cyclic collector's passes over the rows it keeps cost about 1% of the run:
        # the collector is off during the loop, and as it was before once the loop ends.
        gc_was_on = gc.isenabled()
        gc.disable()
        try:
            while True:
                t0 = _time.perf_counter()
                end = self.end_of_run(k)
                if end is not None:
                    status, message = end
                    ctl.sample(k * ctl.dt)
                    break
                k = self.advance(k, t0)
        except KeyboardInterrupt:  # a second SIGINT, or one outside the main thread
            status = "interrupted"
            message = "interrupted by the user (SIGINT) in the middle of a step"
        finally:
            if gc_was_on:
                gc.enable()
            restore()
        return ctl.result(status, k * ctl.dt, _time.perf_counter() - wall0, message)

    def end_of_run(self, k: int) -> tuple[str, str] | None:
        """(status, message) when the run ends at step ``k``. End conditions (and
        samples) describe the state at its start, before the events of (T, T + dt]."""
        ctl = self.ctl
        if self.stop_requested:  # SIGINT: stop cleanly at this step boundary
            return "interrupted", "interrupted by the user (SIGINT)"
        if ctl.clock.all_done():
            return "complete", ""
        stop = ctl.clock.stop_reason(k * ctl.dt)
        if stop is not None:
            return stop
        if k >= ctl.clock.max_step:
            return "max_time", f"reached end.max_time_s = {ctl.sc.end.max_time_s:g}"
        return None

    def advance(self, k: int, t0: float) -> int:
        """Do step ``k`` and advance SUMO to the next step that needs it; returns it."""
        ctl = self.ctl
        T = k * ctl.dt
        if k % ctl.clock.sample_every == 0:
            ctl.sample(T)
        ctl.veh.new_step(T)
        ctl.step(k)
        if ctl.check:
            ctl.check_conservation(T)
        if ctl.progress is not None:
            ctl.progress(T, ctl.n_arrived, len(ctl.aircraft))
        k_next = ctl.clock.next_step(k)
        if k_next > k + 1:
            ctl.clock.virtual_steps(k, k_next)
        t1 = _time.perf_counter()
        ctl.timings["controller_s"] += t1 - t0
        ctl.timings["sumo_steps"] += 1
        ctl.sumo.step_to(k_next * ctl.dt)
        ctl.timings["sumo_s"] += _time.perf_counter() - t1
        return k_next


def _install_sigint(loop: RunLoop) -> Callable[[], None]:
    """SIGINT asks the loop to stop at the next step boundary, so what was recorded is
    consistent; a second SIGINT interrupts at once. Only possible in the main thread."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):  # noqa: ARG001
        if loop.stop_requested:
            raise KeyboardInterrupt
        loop.stop_requested = True

    signal.signal(signal.SIGINT, handler)
    return lambda: signal.signal(signal.SIGINT, previous)
