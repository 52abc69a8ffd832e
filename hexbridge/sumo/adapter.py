"""The vehicle-kernel facade: the one class that talks to SUMO (libsumo for batch
runs, traci for sumo-gui).

Everything above :mod:`hexbridge.sumo` calls SUMO through :class:`SumoAdapter`
only, never ``libsumo`` or ``traci`` (``sumo.vehicle.*``) directly; a test double of
this class is enough to drive the controller without SUMO
(tests/test_controller_rules.py). libsumo is imported lazily, so
``import hexbridge`` works without SUMO, and a missing SUMO gives one clear
sentence. libsumo allows one simulation per process; this adapter is used for
one run at a time and closes it on exit, or keeps it for the process's next run
(:mod:`hexbridge.sumo.kept`).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import SumoError
from . import kept
from .edges import (
    AIRCRAFT_VCLASS,
    VTYPE,
    VTYPE_ATTRIBUTES,
    VTYPE_SPEED_DEV,
    VTYPE_SPEED_FACTOR,
)
from .gui import VIEW, ScreenshotPlan

STOP_FOREVER_S = 1.0e7  # a pre-emptive stop lasts until the controller releases it



def _ensure_sumo_home() -> None:
    # The eclipse-sumo wheel knows its data folder; setting SUMO_HOME from it keeps
    # SUMO's XML validation on and silences the "SUMO_HOME is not set" warning.
    if not os.environ.get("SUMO_HOME"):
        try:
            import sumo  # the eclipse-sumo wheel

            os.environ["SUMO_HOME"] = sumo.SUMO_HOME
        except (ImportError, AttributeError):  # pragma: no cover - wheel missing
            pass


def sumo_version() -> str:
    """Version string of the installed SUMO (from the libsumo package metadata)."""
    try:
        from importlib.metadata import version

        return version("libsumo")
    except Exception:  # pragma: no cover - metadata missing
        return "unknown"


def sumo_binary(name: str) -> str:
    _ensure_sumo_home()
    import sumolib

    return sumolib.checkBinary(name)


def no_display() -> str | None:
    """Why sumo-gui cannot open a window here (one sentence), or None: with neither
    DISPLAY nor WAYLAND_DISPLAY set, sumo-gui retries to open a display for about a
    minute and then fails with "Could not connect"."""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return ("--gui needs a display, and none is set (DISPLAY and WAYLAND_DISPLAY are "
            "empty): run without --gui, or under a virtual display with xvfb-run -a "
            "hexbridge run ... --gui")


class SumoAdapter:
    """A narrow facade over libsumo/traci for the hexbridge controller.

    Lengths in metres, times in seconds, speeds in m/s.
    """

    def __init__(self, gui: bool = False):
        _ensure_sumo_home()
        self.gui = gui
        try:
            if gui:
                import traci as api
            else:
                import libsumo as api
        except ImportError as exc:
            which = "traci" if gui else "libsumo"
            raise SumoError(f"{which} is not installed ({exc}); pip install hexbridge "
                            f"installs it") from None
        self.api: Any = api
        self.exc = api.TraCIException
        self.started = False
        self.network_changed = False  # global efforts or closed lanes set in this run
        self.state_loaded = False  # this run's SUMO is a kept one's state loaded again
        self._kept_folder: Path | None = None
        self._log_from = 0
        self._lane_len: dict[str, float] = {}
        self.shots: ScreenshotPlan | None = None  # sumo-gui screenshots (--screenshot)

    # -- lifecycle --------------------------------------------------------------
    def start(self, args: Sequence[str], error_log: str | None = None,
              gui_args: Sequence[str] = (), keep: bool = False) -> None:
        """Start SUMO with command line ``args`` (without the binary), and ``gui_args``
        too if it is sumo-gui (:func:`hexbridge.sumo.gui.gui_options`). With ``error_log``
        SUMO writes its errors there, and a failure carries SUMO's own message.

        ``keep``: the process's SUMO may outlive this run and serve the next one
        (:mod:`hexbridge.sumo.kept`, which says when): a SUMO kept by an earlier run
        with the same command line but the seed loads its t = 0 state instead of
        starting again (:attr:`state_loaded`), and :meth:`close` with ``keep`` leaves it
        open. sumo-gui is never kept."""
        self.error_log = error_log
        self._log_from = 0
        self.state_loaded = False
        self._kept_folder = None
        keep = keep and not self.gui
        if keep and (k := kept.matching(args)) is not None:
            self._kept_folder, self._log_from = k.folder, k.log_size()
            try:
                self.api.simulation.loadState(k.state)
            except Exception as exc:  # noqa: BLE001 - SUMO's own failure, said in one line
                said = self._sumo_says(exc)
                self._close_sumo()
                raise SumoError(f"SUMO failed to load its saved state: {said}") from None
            self.state_loaded = True
            self._bind()
            return
        kept.forget()  # one simulation per process: a kept SUMO goes first
        folder = kept.new_folder() if keep else None
        self._start_process(args, gui_args, str(folder / kept.LOG_FILE) if folder else None)
        if folder is not None:
            self._kept_folder = folder  # closed and removed with SUMO if saving fails
            kept.keep(self.api, args, folder)

    def _start_process(self, args: Sequence[str], gui_args: Sequence[str],
                       kept_log: str | None) -> None:
        binary = sumo_binary("sumo-gui" if self.gui else "sumo")
        if "sumo-gui" in os.path.basename(binary):
            if (why := no_display()) is not None:
                raise SumoError(why)
            args = [*args, *gui_args]
        log = kept_log or self.error_log
        if log:
            args = [*args, "--error-log", log]
        try:
            if self.gui:  # traci prints " Retrying in 1 seconds" while sumo-gui opens
                with contextlib.redirect_stdout(io.StringIO()):
                    self.api.start([binary, *args])
            else:
                self.api.start([binary, *args])
        except Exception as exc:  # libsumo raises TraCIException or FatalTraCIError
            try:
                self.api.close()  # flushes SUMO's message log
            except Exception:  # noqa: BLE001 - nothing was started
                pass
            said = self._sumo_says(exc, kept_log)
            if said in ("Process Error", type(exc).__name__, ""):
                said = _ask_sumo_binary(binary, args) or said
            if kept_log:
                kept.copy_log(Path(kept_log).parent, 0, self.error_log)
                kept.drop_folder(Path(kept_log).parent)
            raise SumoError(f"SUMO failed to start: {said}") from None
        self._bind()

    def _bind(self) -> None:
        self.started = True
        self.network_changed = False
        self.simulation = self.api.simulation
        self.vehicle = self.api.vehicle
        # the reads of every step, bound straight to SUMO's functions (the methods below
        # say what they return; this saves a call frame per read on the hot path)
        self.road = self.vehicle.getRoadID
        self.lane_position = self.vehicle.getLanePosition
        self.position = self.vehicle.getPosition

    def close(self, keep: bool = False) -> None:
        """Close SUMO (it writes its outputs now). With ``keep``, a SUMO started with
        ``keep`` stays open for the process's next run, unless this run changed the
        network's state (global efforts, closed lanes)."""
        if not self.started:
            return
        self.started = False
        if keep and self._kept_folder is not None and not self.network_changed:
            kept.copy_log(self._kept_folder, self._log_from, self.error_log)
            return
        self._close_sumo()

    def _close_sumo(self) -> None:
        self.started = False
        try:
            self.api.close()  # SUMO writes its outputs and flushes its error log
        except Exception:  # noqa: BLE001 - closing a dead connection
            pass
        if self._kept_folder is not None:
            kept.copy_log(self._kept_folder, self._log_from, self.error_log)
            kept.forget(close=False)
            kept.drop_folder(self._kept_folder)
            self._kept_folder = None

    # -- network and types --------------------------------------------------------
    def define_vehicle_type(self, speed_ms: float, type_id: str = VTYPE) -> None:
        """The kinematic aircraft type (:data:`hexbridge.sumo.edges.VTYPE_ATTRIBUTES`)
        ``type_id`` with maximum speed ``speed_ms``."""
        vt = self.api.vehicletype
        vt.copy("DEFAULT_VEHTYPE", type_id)
        vt.setVehicleClass(type_id, AIRCRAFT_VCLASS)
        setters = {"length": vt.setLength, "minGap": vt.setMinGap, "accel": vt.setAccel,
                   "decel": vt.setDecel, "emergencyDecel": vt.setEmergencyDecel,
                   "apparentDecel": vt.setApparentDecel, "sigma": vt.setImperfection,
                   "tau": vt.setTau}
        for name, value in VTYPE_ATTRIBUTES:
            setters[name](type_id, value)
        vt.setMaxSpeed(type_id, speed_ms)
        vt.setSpeedFactor(type_id, VTYPE_SPEED_FACTOR)
        vt.setSpeedDeviation(type_id, VTYPE_SPEED_DEV)

    def lane_length(self, edge: str) -> float:
        n = self._lane_len.get(edge)
        if n is None:
            n = self._lane_len[edge] = float(self.api.lane.getLength(edge + "_0"))
        return n

    def set_global_effort(self, edge: str, effort: float) -> None:
        self.network_changed = True  # outlives loadState: this SUMO is not kept
        self.api.edge.setEffort(edge, effort)

    def disallow(self, edge: str, classes: Sequence[str]) -> None:
        self.network_changed = True  # outlives loadState: this SUMO is not kept
        self.api.lane.setDisallowed(edge + "_0", list(classes))

    # -- time -------------------------------------------------------------------
    def time(self) -> float:
        return float(self.simulation.getTime())

    def take_screenshots(self, plan: ScreenshotPlan) -> None:
        """Screenshots of sumo-gui's view while the run goes (see :mod:`.gui`)."""
        if not self.gui:
            raise SumoError("screenshots need sumo-gui (--gui)")
        self.shots = plan

    def step_to(self, t: float) -> None:
        """Advance to time ``t`` (one or several steps in one call). With a screenshot
        plan, the advance stops at the step before each screenshot time to request it
        (sumo-gui takes it at the end of the next step): the same steps either way."""
        plan = self.shots
        if plan is not None:
            dt = plan.step_s
            k_to = round(t / dt)
            while plan.next_step <= k_to:
                k = plan.next_step
                if k - 1 > round(self.time() / dt):
                    self._step((k - 1) * dt)
                self.api.gui.screenshot(VIEW, str(plan.path(k)))
                plan.written.append(plan.path(k))
                plan.next_step += plan.every_steps
        self._step(t)

    def _step(self, t: float) -> None:
        try:
            self.simulation.step(t)
        except self.exc as exc:
            raise SumoError(f"SUMO failed at t={self.time():g}: {self._sumo_says(exc)}") from None

    def _sumo_says(self, exc: BaseException, log: str | None = None) -> str:
        """SUMO's own error lines of this run (from its error log, or the kept SUMO's
        from where this run began) or the exception's text."""
        offset = 0
        if log is None and getattr(self, "_kept_folder", None) is not None:
            log, offset = str(self._kept_folder / kept.LOG_FILE), self._log_from
        elif log is None:
            log = getattr(self, "error_log", None)
        if log:
            text = kept.read_from(log, offset).decode("utf-8", errors="replace")
            lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
            if lines:
                return " ".join(lines)[:600]
        return _one_line(exc)

    # -- vehicles -----------------------------------------------------------------
    def add_vehicle(self, veh: str, edges: Sequence[str], depart_pos: float,
                    type_id: str = VTYPE, speed_ms: float | None = None) -> None:
        """Insert ``veh`` of type ``type_id`` now on ``edges[0]`` at ``depart_pos``, full
        speed, arriving at the start of the last edge (the exit stub); ``speed_ms``: its
        own maximum speed instead of its type's."""
        rid = "r_" + veh
        self.api.route.add(rid, list(edges))
        self.vehicle.add(veh, rid, typeID=type_id, depart="now",
                         departPos=f"{depart_pos:.4f}", departSpeed="max", arrivalPos="0")
        if speed_ms is not None:
            self.vehicle.setMaxSpeed(veh, speed_ms)

    def set_route(self, veh: str, edges: Sequence[str]) -> None:
        self.vehicle.setRoute(veh, list(edges))

    def route(self, veh: str) -> tuple[str, ...]:
        return tuple(self.vehicle.getRoute(veh))

    def route_index(self, veh: str) -> int:
        return int(self.vehicle.getRouteIndex(veh))

    def set_effort(self, veh: str, edge: str, effort: float,
                   begin_s: float | None = None, end_s: float | None = None) -> None:
        """The vehicle's own effort of ``edge``: for the whole run, or for the times
        (seconds) in [begin_s, end_s) at which its route would enter the edge."""
        if begin_s is None:
            self.vehicle.setEffort(veh, edge, effort)
        else:
            self.vehicle.setEffort(veh, edge, effort, begin_s, end_s)

    def reroute_effort(self, veh: str) -> tuple[str, ...]:
        self.vehicle.rerouteEffort(veh)
        return tuple(self.vehicle.getRoute(veh))

    def road(self, veh: str) -> str:
        """The edge ``veh`` is on; raises :attr:`exc` if SUMO does not know it."""
        return self.vehicle.getRoadID(veh)

    def lane_position(self, veh: str) -> float:
        """Distance (m) of ``veh`` from the start of its current lane."""
        return self.vehicle.getLanePosition(veh)

    def position(self, veh: str) -> tuple[float, float]:
        """Network coordinates (m) of ``veh``."""
        x, y = self.vehicle.getPosition(veh)
        return x, y

    def is_stopped(self, veh: str) -> bool:
        """Whether ``veh`` stands at a stop now."""
        return bool(self.vehicle.getStopState(veh) & 1)

    def expected_vehicles(self) -> int:
        """Vehicles in the simulation or still to be inserted."""
        return int(self.simulation.getMinExpectedNumber())

    def routes_now(self) -> dict[str, tuple[str, ...]]:
        """The whole route (driven part included) of every vehicle SUMO holds now, those
        still to be inserted included."""
        ids = [*self.vehicle.getIDList(), *self.simulation.getPendingVehicles()]
        return {v: tuple(self.vehicle.getRoute(v)) for v in ids}

    def set_vclass(self, veh: str, vclass: str) -> None:
        self.vehicle.setVehicleClass(veh, vclass)

    def set_stop_at_end(self, veh: str, edge: str) -> None:
        """A stop at the end of ``edge`` (on the vehicle's route) lasting until released."""
        self.vehicle.setStop(veh, edge, pos=self.lane_length(edge), laneIndex=0,
                             duration=STOP_FOREVER_S)

    def release_stop(self, veh: str, edge: str, stopped: bool) -> None:
        """Let ``veh`` go on past the end of ``edge``: resume if it is stopped there,
        else cancel the pending stop (SUMO: duration 0 cancels a stop)."""
        if stopped:
            self.vehicle.resume(veh)
        else:
            self.vehicle.setStop(veh, edge, pos=self.lane_length(edge), laneIndex=0,
                                 duration=0)


def _ask_sumo_binary(binary: str, args: Sequence[str]) -> str:
    """libsumo reports a failed start as 'Process Error' and prints SUMO's reason to the
    terminal; run the sumo binary on the same options to read that reason."""
    import subprocess

    keep: list[str] = []
    skip = False
    for a in args:  # drop outputs: this is only a look at why loading failed
        if skip:
            skip = False
            continue
        if a.startswith(("--tripinfo-output", "--vehroute-output", "--summary-output",
                         "--statistic-output", "--fcd-output", "--error-log")):
            skip = True
            continue
        keep.append(a)
    try:
        proc = subprocess.run([binary, *keep, "--end", "0"], capture_output=True, text=True,
                              timeout=120)
    except (OSError, subprocess.SubprocessError):
        return ""
    lines = [ln.strip() for ln in (proc.stderr + proc.stdout).splitlines()
             if ln.strip() and not ln.startswith("Warning")]
    first = next((k for k, ln in enumerate(lines) if ln.startswith("Error")), 0)
    return " ".join(lines[first:first + 4])[:600]


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if text else type(exc).__name__


def sumo_options(net: str, step_s: float, outputs: dict[str, str], seed: int,
                 end_s: float | None = None) -> list[str]:
    """SUMO command line options of a hexbridge run: never teleport, no collision checks
    (the controller keeps one aircraft per cell)."""
    args = [
        "-n", net,
        "--step-length", f"{step_s:g}",
        "--time-to-teleport", "-1",
        "--collision.action", "none",
        "--no-step-log", "true",
        "--seed", str(int(seed)),
        "--duration-log.disable", "true",
    ]
    if "tripinfo-output" in outputs:
        args += ["--tripinfo-output.write-unfinished", "true"]
    if "vehroute-output" in outputs:  # SUMO refuses these without the output
        args += ["--vehroute-output.exit-times", "true",
                 "--vehroute-output.write-unfinished", "true",
                 # the final route only: every replanning is in decisions.parquet already
                 "--vehroute-output.last-route", "true"]
    for opt, path in outputs.items():
        args += [f"--{opt}", path]
    if end_s is not None and math.isfinite(end_s):
        args += ["--end", f"{end_s:g}"]
    return args
