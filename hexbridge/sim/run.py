"""One scenario run end to end: network, SUMO, controller, run folder.

``run_scenario`` is what the CLI, the studies and the tests call. The run
folder holds ``config.resolved.toml``, SUMO's own outputs (tripinfo, statistics,
vehroute; the per-step summary only with ``output.summary = true``: it costs
about a third of SUMO's stepping), ``run.sumocfg`` + ``routes.rou.xml`` that open
the run in sumo-gui, the Parquet tables, and ``run.json`` written last (its
``complete`` flag says the folder is whole). A lean run (``outputs="lean"``, a study's
default) writes neither SUMO's outputs nor the replay files: ``hexbridge replay``
(:mod:`hexbridge.sumo.rebuild`) writes the replay files from the tables afterwards.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import time as _time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..errors import InvariantError, OutputWriteError, RunError, SumoError
from ..model import costs as costs_mod
from ..model import router as router_mod
from ..model.config import Scenario, dump_toml
from ..model.geometry import MILE_M
from ..model.policies import LoadedPolicy
from ..outputs import (
    FILES_KEY,
    LOCK_FILE,
    OUTPUTS,
    RESOLVED_CONFIG,
    RUN_DERIVED,
    RUN_MARKER,
    SUMO_STARTS,
    TABLES,
    FolderLock,
    atomic_write_text,
    errno_text,
    lock_writable_folder,
    record_files,
    write_marker,
)
from ..sumo import gui as gui_mod
from ..sumo.adapter import SumoAdapter, no_display, sumo_options, sumo_version
from ..sumo.netgen import NET_FILE, generate_network, network_matches
from ..sumo.rebuild import REPLAY_KEY, REPLAY_TRIPINFO, replay_record
from ..sumo.replay import write_routes, write_sumocfg
from .controller import Controller, RunResult
from .policy_run import ERROR_LOG, failed, run_policy
from .tables import result_tables, write_tables


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)

# a complete run lets SUMO go on for at most this many steps after its end, until the last
# aircraft has flown its exit stub (_drain)
DRAIN_STEPS = 100
COPY_NET_MAX_BYTES = 32 * 2**20  # the 5-ring network is 7 MB, the 20-ring one 119 MB


def cache_root() -> Path:
    """Where generated networks are cached (HEXBRIDGE_CACHE, else ~/.cache/hexbridge)."""
    env = os.environ.get("HEXBRIDGE_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hexbridge"


def network_in(folder: str | os.PathLike[str], rings: int, edge_miles: float,
               origin_lonlat: tuple[float, ...] = ()) -> Path:
    """``folder`` holding the network of the grid (rings, edge_miles, origin): generated
    there unless the one it holds was made for that grid. Raises NetgenError."""
    d = Path(folder)
    if not network_matches(d, rings, edge_miles, origin_lonlat):
        generate_network(rings, edge_miles, d, origin_lonlat=origin_lonlat)
    return d


def net_key(sc: Scenario) -> str:
    """The cache folder name of the scenario's network: the grid and its origin."""
    key = f"r{sc.grid.rings}_s{sc.grid.edge_miles:g}"
    if sc.grid.origin_lonlat:
        lon, lat = sc.grid.origin_lonlat
        key += f"_lon{lon:.9g}_lat{lat:.9g}"
    return key


def network_for(sc: Scenario) -> Path:
    """The cached network folder for the scenario's grid, generated on first use."""
    d = cache_root() / "nets" / net_key(sc)
    return network_in(d, sc.grid.rings, sc.grid.edge_miles, sc.grid.origin_lonlat)


def default_run_dir(sc: Scenario) -> Path:
    return Path("runs") / f"{sc.name}-s{sc.seed}"


# SUMO's outputs of a "full" run (OUTPUTS), by option
SUMO_XML_OUTPUTS = {"tripinfo-output": "tripinfo.xml", "statistic-output": "statistics.xml",
                    "vehroute-output": "vehroutes.xml"}

# every file a run writes in its folder (SUMO's optional outputs included)
RUN_OUTPUTS = frozenset({RUN_MARKER, RESOLVED_CONFIG, *(f"{t}.parquet" for t in TABLES),
                         "tripinfo.xml", "statistics.xml", "vehroutes.xml", "summary.xml",
                         "fcd.xml", "routes.rou.xml", "run.sumocfg", NET_FILE,
                         "sumo-errors.log", ERROR_LOG, gui_mod.SETTINGS_FILE,
                         REPLAY_TRIPINFO})


def _is_run_output(name: str) -> bool:
    """A run's output, or an atomic-write temporary of one (".NAME.xxxx")."""
    return name in RUN_OUTPUTS or (name.startswith(".") and
                                   name[1:].rsplit(".", 1)[0] in RUN_OUTPUTS)


# what run.json's "files" records: the tables and every file SUMO or the run wrote
# (run.json itself, the lock and SUMO's error log excepted; `hexbridge replay --sumo`'s
# tripinfo is written after it)
CHECKED_OUTPUTS = RUN_OUTPUTS - {RUN_MARKER, "sumo-errors.log", ERROR_LOG, REPLAY_TRIPINFO}


# the invariants the controller checks while running with check_invariants (the
# InvariantErrors of hexbridge/sim/: a cell entered while occupied, the aircraft counts
# each step, a holding aircraft that SUMO moved, the whole-airspace density of k_t
# against SUMO's positions); run.json's "invariants" lists them with the tables' checks
RUNTIME_CHECKS = ("capacity", "conservation", "holds stand still", "k_t density")


def _refuse_foreign_folder(out: Path, force: bool) -> None:
    """Refuse a non-empty folder that holds no run unless ``force`` (before anything is
    written in it, the lock file included)."""
    try:
        names = [p.name for p in out.iterdir() if p.name != LOCK_FILE] if out.is_dir() else []
    except OSError as exc:
        raise RunError(f"--out {out}: cannot read the run folder ({exc.strerror})") from None
    if names and not force and not any(_is_run_output(n) for n in names):
        raise RunError(f"--out {out}: the folder is not empty and holds no hexbridge run "
                       f"(no {RUN_MARKER}); give an empty or new folder, or --force")


def _lock_run_folder(out: Path, force: bool) -> FolderLock:
    """Create ``out`` and take its lock (one writer per folder); a folder that cannot be
    written is a one-line RunError here, before anything else is done."""
    _refuse_foreign_folder(out, force)
    return lock_writable_folder(out, "hexbridge run", "run folder", RunError)


def _prepare_run_folder(out: Path, force: bool) -> None:
    """Clear the outputs of the run ``out`` holds (its lock held), and what other
    commands derived from it (:data:`hexbridge.outputs.RUN_DERIVED`: its report, its
    exports, its sumo-gui pictures); refuse a non-empty folder that holds no run unless
    ``force``."""
    _refuse_foreign_folder(out, force)
    names = [p.name for p in out.iterdir()]
    for n in names:
        if _is_run_output(n) and (out / n).is_file():
            (out / n).unlink()
    if any(_is_run_output(n) for n in names):
        clear_derived(out)


def clear_derived(out: Path) -> None:
    """Remove from the run folder ``out`` every file :data:`RUN_DERIVED` names (and the
    folders that leaves empty), nothing else."""
    for sub, patterns in RUN_DERIVED:
        folder = out / sub
        if not folder.is_dir() or folder.is_symlink():
            continue
        for pattern in patterns:
            for p in folder.glob(pattern):
                if p.is_file() or p.is_symlink():
                    p.unlink()
                elif p.is_dir() and sub != ".":
                    shutil.rmtree(p)
        if sub != ".":
            for d in sorted((d for d in folder.rglob("*") if d.is_dir()), reverse=True):
                with contextlib.suppress(OSError):
                    d.rmdir()  # if empty
            with contextlib.suppress(OSError):
                folder.rmdir()


def run_scenario(sc: Scenario, out_dir: str | os.PathLike[str] | None = None, *,
                 gui: bool = False, check_invariants: bool = False, stepping: str = "event",
                 progress: Callable[[float, int, int], None] | None = None,
                 net_dir: str | os.PathLike[str] | None = None,
                 copy_net: bool | None = None, force: bool = False,
                 gui_delay_ms: float = 0.0,
                 screenshots: str | os.PathLike[str] | bool | None = None,
                 screenshot_every_s: float = gui_mod.DEFAULT_EVERY_S,
                 outputs: str = "full", sumo_start: str = "fresh") -> tuple[RunResult, Path]:
    """Run one scenario in SUMO and write its run folder. Returns the result and folder.

    ``gui`` runs it in sumo-gui (through traci; it needs a display), started at once and
    closed at the end, ``gui_delay_ms`` between simulation steps. ``screenshots`` (a
    folder, or True for ``RUN_DIR/screenshots``; only with ``gui``) saves PNG pictures
    of the view every ``screenshot_every_s`` seconds of simulated time; they change
    nothing in the run.

    A folder that holds an earlier run is cleared of that run's outputs first (no stale
    file is left beside the new ones); any other non-empty folder is refused unless
    ``force``, and then only the run's own outputs are written (other files stay).
    ``gui`` without a display raises SumoError before anything is written.

    ``outputs``: ``"full"`` (SUMO's tripinfo, vehroute and statistics outputs and the
    replay files ``run.sumocfg``, ``routes.rou.xml``) or ``"lean"`` (the tables,
    ``config.resolved.toml`` and ``run.json`` only, plus ``statistics.xml`` when the
    invariants are checked: it holds SUMO's teleport count); ``hexbridge replay RUN_DIR``
    (:func:`hexbridge.sumo.rebuild.rebuild_replay`) writes the replay files of either
    afterwards.

    ``sumo_start``: ``"fresh"`` (SUMO started for this run, closed at its end) or
    ``"reuse"`` (a SUMO the process kept from its previous run loads its t = 0 state,
    and this run's is kept for the next; :mod:`hexbridge.sumo.kept` says when). The same
    tables either way; ``run.json``'s ``sumo_start`` says ``start`` or ``state``.

    Raises :class:`SumoError` if SUMO fails, :class:`RunError` if the controller cannot
    go on; in both cases the folder is marked incomplete. A KeyboardInterrupt ends the
    run with status ``interrupted`` and everything recorded is written.
    """
    t_start, cpu_start = _time.perf_counter(), _time.process_time()
    phases: dict[str, float] = {}  # wall seconds of the parts around the loop (run.json)
    out = Path(out_dir) if out_dir is not None else default_run_dir(sc)
    _check_choice("outputs", outputs, OUTPUTS)
    _check_choice("sumo_start", sumo_start, SUMO_STARTS)
    if not gui and (screenshots or gui_delay_ms):
        opt = "--screenshot" if screenshots else "--gui-delay"
        raise RunError(f"{opt}: needs --gui (it is a sumo-gui option)")
    try:
        gui_delay_ms = gui_mod.check_delay(gui_delay_ms)
        if screenshots:
            gui_mod.check_every(screenshot_every_s)
    except ValueError as exc:
        raise RunError(str(exc)) from None
    if gui and (why := no_display()) is not None:  # before anything is written
        raise SumoError(why)
    if screenshots is True:
        screenshots = out / gui_mod.SCREENSHOT_DIR
    # the test suite turns the checks on for every run through the environment
    check_invariants = check_invariants or os.environ.get("HEXBRIDGE_CHECK_INVARIANTS") == "1"
    with _lock_run_folder(out, force):
        _prepare_run_folder(out, force)
        info: dict[str, Any] = {"complete": False, "scenario": sc.name, "seed": sc.seed,
                                "started": _time.time()}
        try:
            return _run_locked(sc, out, info, gui, check_invariants, stepping, progress,
                               net_dir, copy_net, gui_delay_ms, screenshots,
                               screenshot_every_s, (t_start, cpu_start, phases), outputs,
                               sumo_start)
        except OSError as exc:
            # a file of the run could not be written (disk full, file too large, ...):
            # one line naming it; run.json stays "complete = false" (if even that cannot
            # be rewritten, the one written at the start says so)
            err = OutputWriteError(_write_error_text(out, exc))
            info.update({"complete": False, "status": "error", "error": str(err)})
            try:
                write_marker(out, info)
            except OSError:
                pass
            raise err from None


def _check_choice(name: str, value: str, allowed: Sequence[str]) -> None:
    if value not in allowed:
        raise RunError(f"{name}: must be one of {', '.join(allowed)}, got {value!r}")


class _Writing:
    """Names the file being written in an OSError that does not name one (a failed
    write() of an open file carries only the errno)."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> None:
        return None

    def __exit__(self, typ, exc, tb) -> None:
        if isinstance(exc, OSError) and not exc.filename:
            exc.filename = str(self.path)


def _write_error_text(out: Path, exc: OSError) -> str:
    """``cannot write aircraft.parquet in runs/demo-s1: [Errno 27] File too large (EFBIG)``"""
    p = Path(exc.filename) if exc.filename else None
    if p is None:
        return f"cannot write in {out}: {errno_text(exc)}"
    where = p.name if p.parent.resolve() == out.resolve() else str(p)
    return f"cannot write {where} in {out}: {errno_text(exc)}"


def _run_locked(sc: Scenario, out: Path, info: dict[str, Any], gui: bool,
                check_invariants: bool, stepping: str,
                progress: Callable[[float, int, int], None] | None,
                net_dir: str | os.PathLike[str] | None,
                copy_net: bool | None, gui_delay_ms: float,
                screenshots: Path | str | os.PathLike[str] | bool | None,
                screenshot_every_s: float,
                clocks: tuple[float, float, dict[str, float]],
                outputs: str, sumo_start: str = "fresh") -> tuple[RunResult, Path]:
    """The run, its run folder locked and cleared (``clocks``: the wall and CPU clocks at
    the start of run_scenario and the phases' wall seconds, for run.json's timings)."""
    t_start, cpu_start, phases = clocks
    net, net_rel = _run_network(sc, out, net_dir, copy_net)
    policy = run_policy(sc, out, info)  # the traffic-following law, before SUMO starts
    with _Writing(out / RESOLVED_CONFIG):
        _write_resolved(sc, out, net, policy.record())
    t0 = _time.perf_counter()
    adapter = SumoAdapter(gui=gui)  # imports libsumo
    phases.update(prepare_s=t0 - t_start, sumo_import_s=_time.perf_counter() - t0)
    gui_args: list[str] = []
    if gui:
        gui_args = gui_mod.gui_options(gui_mod.write_settings(out), gui_delay_ms,
                                       screenshots=bool(screenshots))
        if screenshots:
            try:
                adapter.take_screenshots(gui_mod.ScreenshotPlan(
                    screenshots, screenshot_every_s, sc.flight.step_s))
            except OSError as exc:
                raise RunError(f"--screenshot {screenshots}: cannot create the folder "
                               f"({exc.strerror})") from None
    with _Writing(out / RUN_MARKER):
        write_marker(out, info)
    xml = (SUMO_XML_OUTPUTS if outputs == "full" else
           {"statistic-output": "statistics.xml"} if check_invariants else {})
    res, grid, routes_end = _simulate(sc, out, net, info, adapter, check_invariants, stepping,
                                      progress, gui_args, phases, xml, sumo_start == "reuse",
                                      policy)
    t0 = _time.perf_counter()
    write_tables(res, out)
    t1 = _time.perf_counter()
    info.update(outputs=outputs, **{REPLAY_KEY: replay_record(net_rel, routes_end,
                                                                res.open_holds)})
    if outputs == "full":
        _write_replay_files(sc, out, res, net_rel, info)
    phases.update(tables_s=t1 - t0, replay_files_s=_time.perf_counter() - t1)
    if check_invariants:
        from ..verify.invariants import CHECKS, check_tables

        try:
            _check_no_teleports(out / "statistics.xml")  # written when checking
            check_tables(result_tables(res), sc, grid, tol_s=1e-6)
        except InvariantError as exc:
            info.update({"status": "error", "error": str(exc), "tables_written": True})
            write_marker(out, info)
            raise
        # what was checked, and that it passed (a broken check raised above)
        info["invariants"] = {"passed": True, "while_running": list(RUNTIME_CHECKS),
                              "sumo": ["no teleports"],
                              "tables": [c.__name__.removeprefix("check_") for c in CHECKS]}
    info.update({
        # an interrupted run keeps its tables but is not finished: studies rerun it
        "complete": res.status != "interrupted", "tables_written": True,
        "status": res.status, "message": res.message, "end_s": res.end_s,
        "wall_s": res.wall_s, "aircraft": len(res.aircraft),
        "arrived": sum(1 for a in res.aircraft if a["status"] == "arrived"),
        # size and checksum of every table and output: damage is found later
        FILES_KEY: record_files(out, [n for n in CHECKED_OUTPUTS]),
    })
    if adapter.shots is not None:  # sumo-gui's pictures of the run (--screenshot)
        plan = adapter.shots
        info["screenshots"] = {"folder": str(plan.folder),
                               "every_s": plan.every_steps * plan.step_s,
                               "files": [p.name for p in plan.written if p.is_file()]}
    res.timings.update(phases, run_scenario_s=_time.perf_counter() - t_start,
                       run_scenario_cpu_s=_time.process_time() - cpu_start)
    info["timings"] = res.timings
    with _Writing(out / RUN_MARKER):
        write_marker(out, info)
    return res, out


def _write_replay_files(sc: Scenario, out: Path, res: RunResult, net_rel: str,
                        info: dict[str, Any]) -> None:
    """``routes.rou.xml`` (from SUMO's vehroute output) and ``run.sumocfg``."""
    speeds = ({r["aircraft_id"]: r["speed_mph"] * MILE_M / 3600.0 for r in res.aircraft}
              if sc.fleet_on else None)
    with _Writing(out / "routes.rou.xml"):
        write_routes(out / "vehroutes.xml", out, sc.speed_ms, res.holds, res.open_holds,
                     speeds)
    with _Writing(out / "run.sumocfg"):
        write_sumocfg(out, net_rel, sc.flight.step_s, None if res.status == "complete"
                      else float(info.get("sumo_end_s", res.end_s)))


def _run_network(sc: Scenario, out: Path, net_dir: str | os.PathLike[str] | None,
                 copy_net: bool | None) -> tuple[Path, str]:
    """The network file of the run and its path as the run folder's sumocfg names it
    (a copy in the folder, unless the network is large or ``copy_net`` is False)."""
    netd = Path(net_dir) if net_dir is not None else network_for(sc)
    net = netd / NET_FILE
    geo = (f" --origin-lonlat {sc.grid.origin_lonlat[0]:.9g},"
           f"{sc.grid.origin_lonlat[1]:.9g}" if sc.grid.origin_lonlat else "")
    netgen = f"hexbridge netgen --rings {sc.grid.rings} --edge-miles {sc.grid.edge_miles:g}{geo}"
    if not net.is_file():
        raise RunError(f"network file {net} is missing: run {netgen} --out {netd}")
    if not network_matches(netd, sc.grid.rings, sc.grid.edge_miles, sc.grid.origin_lonlat):
        origin = (f", origin_lonlat {list(sc.grid.origin_lonlat)}"
                  if sc.grid.origin_lonlat else "")
        # a folder of its own: the network in netd may serve other scenarios
        mine = netd.parent / f"r{sc.grid.rings}-s{sc.grid.edge_miles:g}{'-geo' if geo else ''}"
        raise RunError(f"network in {netd} was not generated for this grid (rings "
                       f"{sc.grid.rings}, edge_miles {sc.grid.edge_miles:g}{origin}; see "
                       f"its netgen.json): run {netgen} --out {mine}, then give --net {mine}")
    if copy_net is None:  # self-contained run folders, unless the network is large
        copy_net = net.stat().st_size <= COPY_NET_MAX_BYTES
    if copy_net:
        with _Writing(out / NET_FILE):
            shutil.copyfile(net, out / NET_FILE)
        return net, NET_FILE
    return net, os.path.relpath(net, out)


def _write_resolved(sc: Scenario, out: Path, net: Path, policy: dict[str, Any]) -> None:
    """``config.resolved.toml``: every parameter, the policy, the versions and the
    network."""
    resolved = sc.to_dict()
    resolved["policy"] = policy
    resolved["versions"] = {
        "hexbridge": __version__, "sumo": sumo_version(), "numpy": np.__version__,
        "scipy": _version("scipy"),  # not imported: the compiled search needs no scipy
        # the model core's kernels: C (hexbridge/model/_speedups.c) or numpy and scipy, the
        # same results either way (tests/test_router_compiled.py)
        "router_search": router_mod.DEFAULT_DIJKSTRA,
        "cost_kernels": costs_mod.cost_kernels(),
    }
    resolved["network"] = {"path": str(net.resolve())}
    atomic_write_text(out / RESOLVED_CONFIG, dump_toml(resolved))


def _simulate(sc: Scenario, out: Path, net: Path, info: dict[str, Any], adapter: SumoAdapter,
              check_invariants: bool, stepping: str,
              progress: Callable[[float, int, int], None] | None,
              gui_args: list[str], phases: dict[str, float], xml: dict[str, str],
              reuse: bool = False, policy: LoadedPolicy | None = None
              ) -> tuple[RunResult, Any, dict[str, tuple[str, ...]]]:
    """SUMO and the controller, start to finish; a failure marks the folder as failed.
    ``xml``: SUMO's outputs (option -> file name in ``out``); ``reuse``: the process's
    SUMO may be a kept one and is kept for the next run when this one writes no SUMO
    output. Returns the result, the grid and the routes of the vehicles still in SUMO at
    the end."""
    outputs = {opt: str(out / name) for opt, name in xml.items()}
    if sc.output.summary:
        outputs["summary-output"] = str(out / "summary.xml")
    if sc.output.fcd:
        outputs["fcd-output"] = str(out / "fcd.xml")
        if sc.grid.origin_lonlat:  # docs/model.md, Extensions: longitude/latitude in fcd.xml
            outputs["fcd-output.geo"] = "true"
    try:
        t0 = _time.perf_counter()
        keep = reuse and not outputs  # SUMO writes its outputs when it closes
        adapter.start(sumo_options(str(net), sc.flight.step_s, outputs, sc.seed),
                      error_log=str(out / "sumo-errors.log"), gui_args=gui_args, keep=keep)
        info["sumo_start"] = "state" if adapter.state_loaded else "start"
        t1 = _time.perf_counter()
        ctl = Controller(sc, adapter, check_invariants=check_invariants, stepping=stepping,
                         progress=progress, policy=policy)
        ctl.setup_sumo()
        t2 = _time.perf_counter()
        res = ctl.run()
        t3 = _time.perf_counter()
        if res.status == "complete":
            _drain(adapter, sc.flight.step_s)
        info["sumo_end_s"] = adapter.time()  # the replay (run.sumocfg) ends here too
        routes_end = adapter.routes_now()  # not in the tables: for hexbridge replay
        phases.update(sumo_start_s=t1 - t0, setup_s=t2 - t1, drain_s=_time.perf_counter() - t3)
    except Exception as exc:
        adapter.close()
        if isinstance(exc, OSError):
            raise
        failed(out, exc)  # a policy's traceback to the run's error log
        known = isinstance(exc, (SumoError, RunError))
        info.update({"status": "error",
                     "error": str(exc) if known else f"{type(exc).__name__}: {exc}"})
        try:
            write_marker(out, info)
        except OSError:  # a full disk: the run.json of the start says incomplete
            pass
        raise
    t0 = _time.perf_counter()
    adapter.close(keep=keep)  # SUMO writes the unfinished vehicles and statistics.xml here
    phases["close_s"] = _time.perf_counter() - t0
    for opt, path in outputs.items():
        if opt.endswith("-output"):  # the files, not settings such as fcd-output.geo
            _check_sumo_output(Path(path))
    return res, ctl.grid, routes_end


_CLOSING_TAG = re.compile(rb"</[A-Za-z_][\w.:-]*>\s*$")


def _check_sumo_output(path: Path) -> None:
    """SUMO stops writing an output without a word when a write fails (a full disk, the
    file size limit): the file then ends before its closing tag. Raise OSError naming the
    file, with the errno a write at that size gets now (ENOSPC, EFBIG, ...)."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            fh.seek(max(0, size - 256))
            tail = fh.read()
    except FileNotFoundError:
        raise OSError(errno.ENOENT, "SUMO did not write it", str(path)) from None
    if _CLOSING_TAG.search(tail):
        return
    probe = path.parent / f".{path.name}.probe-{os.getpid()}"
    code = None
    try:  # the same write again, at the size where SUMO's output stopped
        with open(probe, "wb") as fh:
            fh.seek(max(0, size))
            fh.write(b"\n")
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        code = exc.errno
    finally:
        try:
            probe.unlink()
        except OSError:
            pass
    if code is None:
        raise RunError(f"SUMO's {path.name} in {path.parent} is cut short ({size:,} bytes, "
                       f"no closing tag) though a write there succeeds now")
    raise OSError(code, os.strerror(code), str(path))


def _check_no_teleports(statistics: Path) -> None:
    """SUMO's own statistics must show no teleport (aircraft are never teleported)."""
    if not statistics.is_file():
        raise InvariantError(f"teleport: SUMO wrote no {statistics.name} to check")
    tele = ET.parse(statistics).getroot().find("teleports")
    total = int(tele.get("total", "0")) if tele is not None else 0
    if total != 0:
        raise InvariantError(f"teleport: SUMO teleported {total} vehicles "
                             f"({statistics.name})")


def _drain(adapter: SumoAdapter, step_s: float) -> None:
    """Let the last aircraft finish their exit stubs so SUMO records their arrival."""
    for _ in range(DRAIN_STEPS):
        if adapter.expected_vehicles() == 0:
            return
        adapter.step_to(adapter.time() + step_s)
