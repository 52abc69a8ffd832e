"""One scenario run end to end: network, SUMO, controller, run folder.

``run_scenario`` is what the CLI, the studies and the tests call. The run
folder holds ``config.resolved.toml``, SUMO's own outputs (tripinfo, statistics,
vehroute; the per-step summary only with ``output.summary = true``: it costs
about a third of SUMO's stepping), ``run.sumocfg`` + ``routes.rou.xml`` that open
the run in sumo-gui, the Parquet tables, and ``run.json`` written last (its
``complete`` flag says the folder is whole).
"""

from __future__ import annotations

import os
import shutil
import time as _time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import InvariantError, RunError, SumoError
from ..model import costs as costs_mod
from ..model import router as router_mod
from ..model.config import Scenario, dump_toml
from ..outputs import RESOLVED_CONFIG, RUN_MARKER, TABLES, atomic_write_text, write_marker
from ..sumo.adapter import SumoAdapter, sumo_options, sumo_version
from ..sumo.netgen import NET_FILE, generate_network, network_matches
from ..sumo.replay import write_routes, write_sumocfg
from .controller import Controller, RunResult
from .tables import write_tables


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)

COPY_NET_MAX_BYTES = 32 * 2**20  # the 5-ring network is 7 MB, the 20-ring one 119 MB


def cache_root() -> Path:
    """Where generated networks are cached (HEXBRIDGE_CACHE, else ~/.cache/hexbridge)."""
    env = os.environ.get("HEXBRIDGE_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hexbridge"


def network_in(folder: str | os.PathLike[str], rings: int, edge_miles: float) -> Path:
    """``folder`` holding the network of the grid (rings, edge_miles): generated there
    unless the one it holds was made for that grid. Raises NetgenError."""
    d = Path(folder)
    if not network_matches(d, rings, edge_miles):
        generate_network(rings, edge_miles, d)
    return d


def network_for(sc: Scenario) -> Path:
    """The cached network folder for the scenario's grid, generated on first use."""
    d = cache_root() / "nets" / f"r{sc.grid.rings}_s{sc.grid.edge_miles:g}"
    return network_in(d, sc.grid.rings, sc.grid.edge_miles)


def default_run_dir(sc: Scenario) -> Path:
    return Path("runs") / f"{sc.name}-s{sc.seed}"


# every file a run writes in its folder (SUMO's optional outputs included)
RUN_OUTPUTS = frozenset({RUN_MARKER, RESOLVED_CONFIG, *(f"{t}.parquet" for t in TABLES),
                         "tripinfo.xml", "statistics.xml", "vehroutes.xml", "summary.xml",
                         "fcd.xml", "routes.rou.xml", "run.sumocfg", NET_FILE,
                         "sumo-errors.log"})


def _is_run_output(name: str) -> bool:
    """A run's output, or an atomic-write temporary of one (".NAME.xxxx")."""
    return name in RUN_OUTPUTS or (name.startswith(".") and
                                   name[1:].rsplit(".", 1)[0] in RUN_OUTPUTS)


def _prepare_run_folder(out: Path, force: bool) -> None:
    """Create ``out``, or clear the outputs of the run it holds; refuse a non-empty folder
    that holds no run unless ``force``."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        names = [p.name for p in out.iterdir()]
    except OSError as exc:
        raise RunError(f"--out {out}: cannot create the run folder ({exc.strerror})") from None
    if names and not force and not any(_is_run_output(n) for n in names):
        raise RunError(f"--out {out}: the folder is not empty and holds no hexbridge run "
                       f"(no {RUN_MARKER}); give an empty or new folder, or --force")
    for n in names:
        if _is_run_output(n) and (out / n).is_file():
            (out / n).unlink()


def run_scenario(sc: Scenario, out_dir: str | os.PathLike[str] | None = None, *,
                 gui: bool = False, check_invariants: bool = False, stepping: str = "event",
                 progress: Callable[[float, int, int], None] | None = None,
                 net_dir: str | os.PathLike[str] | None = None,
                 copy_net: bool | None = None, force: bool = False) -> tuple[RunResult, Path]:
    """Run one scenario in SUMO and write its run folder. Returns the result and folder.

    A folder that holds an earlier run is cleared of that run's outputs first (no stale
    file is left beside the new ones); any other non-empty folder is refused unless
    ``force``, and then only the run's own outputs are written (other files stay).

    Raises :class:`SumoError` if SUMO fails, :class:`RunError` if the controller cannot
    go on; in both cases the folder is marked incomplete. A KeyboardInterrupt ends the
    run with status ``interrupted`` and everything recorded is written.
    """
    t_start, cpu_start = _time.perf_counter(), _time.process_time()
    phases: dict[str, float] = {}  # wall seconds of the parts around the loop (run.json)
    out = Path(out_dir) if out_dir is not None else default_run_dir(sc)
    # the test suite turns the checks on for every run through the environment
    check_invariants = check_invariants or os.environ.get("HEXBRIDGE_CHECK_INVARIANTS") == "1"
    _prepare_run_folder(out, force)
    net, net_rel = _run_network(sc, out, net_dir, copy_net)
    _write_resolved(sc, out, net)
    t0 = _time.perf_counter()
    adapter = SumoAdapter(gui=gui)  # imports libsumo
    phases.update(prepare_s=t0 - t_start, sumo_import_s=_time.perf_counter() - t0)
    info: dict[str, Any] = {"complete": False, "scenario": sc.name, "seed": sc.seed,
                            "started": _time.time()}
    write_marker(out, info)
    res, grid = _simulate(sc, out, net, info, adapter, check_invariants, stepping, progress,
                          phases)
    t0 = _time.perf_counter()
    tables = write_tables(res, out)
    t1 = _time.perf_counter()
    write_routes(out / "vehroutes.xml", out, sc.speed_ms, res.end_s)
    write_sumocfg(out, net_rel, sc.flight.step_s)
    phases.update(tables_s=t1 - t0, replay_files_s=_time.perf_counter() - t1)
    if check_invariants:
        from ..verify.invariants import check_tables

        try:
            _check_no_teleports(out / "statistics.xml")
            check_tables(tables, sc, grid, tol_s=1e-6)
        except InvariantError as exc:
            info.update({"status": "error", "error": str(exc), "tables_written": True})
            write_marker(out, info)
            raise
    ac = tables["aircraft"]
    info.update({
        # an interrupted run keeps its tables but is not finished: studies rerun it
        "complete": res.status != "interrupted", "tables_written": True,
        "status": res.status, "message": res.message, "end_s": res.end_s,
        "wall_s": res.wall_s, "aircraft": int(len(ac)),
        "arrived": int((ac["status"] == "arrived").sum()) if len(ac) else 0,
    })
    res.timings.update(phases, run_scenario_s=_time.perf_counter() - t_start,
                       run_scenario_cpu_s=_time.process_time() - cpu_start)
    info["timings"] = res.timings
    write_marker(out, info)
    return res, out


def _run_network(sc: Scenario, out: Path, net_dir: str | os.PathLike[str] | None,
                 copy_net: bool | None) -> tuple[Path, str]:
    """The network file of the run and its path as the run folder's sumocfg names it
    (a copy in the folder, unless the network is large or ``copy_net`` is False)."""
    netd = Path(net_dir) if net_dir is not None else network_for(sc)
    net = netd / NET_FILE
    if not net.is_file():
        raise RunError(f"network file {net} is missing: run hexbridge netgen")
    if not network_matches(netd, sc.grid.rings, sc.grid.edge_miles):
        raise RunError(f"network in {netd} was not generated for this grid (rings "
                       f"{sc.grid.rings}, edge_miles {sc.grid.edge_miles:g}; see its "
                       f"netgen.json): run hexbridge netgen --rings {sc.grid.rings} "
                       f"--edge-miles {sc.grid.edge_miles:g}")
    if copy_net is None:  # self-contained run folders, unless the network is large
        copy_net = net.stat().st_size <= COPY_NET_MAX_BYTES
    if copy_net:
        shutil.copyfile(net, out / NET_FILE)
        return net, NET_FILE
    return net, os.path.relpath(net, out)


def _write_resolved(sc: Scenario, out: Path, net: Path) -> None:
    """``config.resolved.toml``: every parameter, the versions and the network."""
    resolved = sc.to_dict()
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
              phases: dict[str, float]) -> tuple[RunResult, Any]:
    """SUMO and the controller, start to finish; a failure marks the folder as failed."""
    outputs = {
        "tripinfo-output": str(out / "tripinfo.xml"),
        "statistic-output": str(out / "statistics.xml"),
        "vehroute-output": str(out / "vehroutes.xml"),
    }
    if sc.output.summary:
        outputs["summary-output"] = str(out / "summary.xml")
    if sc.output.fcd:
        outputs["fcd-output"] = str(out / "fcd.xml")
    try:
        t0 = _time.perf_counter()
        adapter.start(sumo_options(str(net), sc.flight.step_s, outputs, sc.seed),
                      error_log=str(out / "sumo-errors.log"))
        t1 = _time.perf_counter()
        ctl = Controller(sc, adapter, check_invariants=check_invariants, stepping=stepping,
                         progress=progress)
        ctl.setup_sumo()
        t2 = _time.perf_counter()
        res = ctl.run()
        t3 = _time.perf_counter()
        if res.status == "complete":
            _drain(adapter, sc.flight.step_s)
        phases.update(sumo_start_s=t1 - t0, setup_s=t2 - t1, drain_s=_time.perf_counter() - t3)
    except Exception as exc:
        adapter.close()
        known = isinstance(exc, (SumoError, RunError))
        info.update({"status": "error",
                     "error": str(exc) if known else f"{type(exc).__name__}: {exc}"})
        write_marker(out, info)
        raise
    t0 = _time.perf_counter()
    adapter.close()  # SUMO writes the unfinished vehicles and statistics.xml here
    phases["close_s"] = _time.perf_counter() - t0
    return res, ctl.grid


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
    for _ in range(100):
        if adapter.expected_vehicles() == 0:
            return
        adapter.step_to(adapter.time() + step_s)
