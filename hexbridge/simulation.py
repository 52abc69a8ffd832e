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
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd
import scipy

from . import __version__
from . import costs as costs_mod
from . import router as router_mod
from .config import Scenario, dump_toml
from .netgen import NET_FILE, STUB_M, generate_network, network_matches
from .outputs import atomic_write_parquet, atomic_write_text, write_marker
from .runner import Controller, InvariantError, RunError, RunResult
from .sumo_adapter import VTYPE, SumoAdapter, SumoError, sumo_options, sumo_version

AIRCRAFT_COLUMNS = ["aircraft_id", "origin_q", "origin_r", "origin_edge", "dest_q", "dest_r",
                    "dest_edge", "release_s", "entry_s", "exit_s", "travel_s", "entry_delay_s",
                    "path_miles", "cells", "holds", "hold_s", "status"]
TRAVERSAL_COLUMNS = ["aircraft_id", "q", "r", "entry_edge", "exit_edge", "enter_s", "exit_s"]
DECISION_COLUMNS = ["aircraft_id", "t_s", "q", "r", "entry_edge", "exit_edge", "k_t",
                    "path_cost", "reason", "held_edge"]
TIMESERIES_COLUMNS = ["t_s", "in_airspace", "waiting", "mean_kt", "entropy", "entropy_weighted",
                      "entropy_windowed"]


COPY_NET_MAX_BYTES = 32 * 2**20  # the 5-ring network is 7 MB, the 20-ring one 119 MB


def cache_root() -> Path:
    """Where generated networks are cached (HEXBRIDGE_CACHE, else ~/.cache/hexbridge)."""
    env = os.environ.get("HEXBRIDGE_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hexbridge"


def network_for(sc: Scenario) -> Path:
    """The cached network folder for the scenario's grid, generated on first use."""
    d = cache_root() / "nets" / f"r{sc.grid.rings}_s{sc.grid.edge_miles:g}"
    if not network_matches(d, sc.grid.rings, sc.grid.edge_miles):
        generate_network(sc.grid.rings, sc.grid.edge_miles, d)
    return d


def default_run_dir(sc: Scenario) -> Path:
    return Path("runs") / f"{sc.name}-s{sc.seed}"


def _frame(rows: list[dict[str, Any]], columns: list[str]) -> pd.DataFrame:
    if not rows:
        return pd.DataFrame({c: pd.Series(dtype="float64") for c in columns})
    df = pd.DataFrame(rows)
    rest = [c for c in df.columns if c not in columns]
    return df[[*columns, *rest]]


def write_tables(res: RunResult, out: Path) -> dict[str, pd.DataFrame]:
    tables = {
        "aircraft": _frame(res.aircraft, AIRCRAFT_COLUMNS),
        "traversals": _frame(res.traversals, TRAVERSAL_COLUMNS),
        "decisions": _frame(res.decisions, DECISION_COLUMNS),
        "timeseries": _frame(res.timeseries, TIMESERIES_COLUMNS),
        "kt": _frame(res.kt_history, ["aircraft_id", "t_s", "k_t", "rho"]),
        "holds": _frame(res.holds, ["aircraft_id", "q", "r", "held_edge", "start_s", "end_s"]),
    }
    if "held_edge" in tables["decisions"]:
        tables["decisions"]["held_edge"] = tables["decisions"]["held_edge"].astype("Int64")
    for name, df in tables.items():
        atomic_write_parquet(out / f"{name}.parquet", df)
    return tables


def write_routes(vehroute: Path, out: Path, speed_ms: float, end_s: float) -> int:
    """``routes.rou.xml``: every vehicle's realised route and its executed holds as
    stops, read from SUMO's own vehroute output. It opens in sumo-gui and is what
    SUMO alone replays (the benchmark's bare replay). Returns the vehicle count."""
    vt = (f'length="1" minGap="0" accel="1000" decel="1000" emergencyDecel="1000" '
          f'apparentDecel="1000" sigma="0" tau="0.1" maxSpeed="{speed_ms:.4f}" '
          f'speedFactor="1" speedDev="0"')
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>",
             f'    <vType id="{VTYPE}" vClass="aircraft" {vt}/>',
             f'    <vType id="{VTYPE}_hold" vClass="custom1" {vt}/>']
    vehicles = []
    if vehroute.is_file():
        # ElementTree, one vehicle at a time: sumolib's parser builds classes per
        # element and took 2 s on a paper run's output
        for _ev, v in ET.iterparse(vehroute):
            if v.tag != "vehicle":
                continue
            routes = v.findall("route") or v.findall("routeDistribution/route")
            if not routes:
                v.clear()
                continue
            stops = []
            for st in v.findall("stop"):
                ended = float(st.get("ended") or -1)
                if ended >= 0:
                    stops.append((st.get("lane"), float(st.get("endPos")), ended))
                elif float(st.get("started") or -1) >= 0:
                    stops.append((st.get("lane"), float(st.get("endPos")), float(end_s)))
            vehicles.append((float(v.get("depart")), v.get("id"), routes[-1].get("edges"),
                             stops))
            v.clear()
    vehicles.sort()
    for depart, vid, edges, stops in vehicles:
        vtype = VTYPE + ("_hold" if any(e.startswith("h") for e in edges.split()) else "")
        lines.append(f'    <vehicle id={quoteattr(vid)} type="{vtype}" depart="{depart:.2f}" '
                     f'departPos="{STUB_M:.2f}" departSpeed="max" arrivalPos="0">')
        lines.append(f"        <route edges={quoteattr(edges)}/>")
        for lane, end_pos, ended in stops:
            lines.append(f'        <stop lane="{lane}" endPos="{end_pos:.2f}" '
                         f'until="{ended:.2f}"/>')
        lines.append("    </vehicle>")
    lines.append("</routes>")
    atomic_write_text(out / "routes.rou.xml", "\n".join(lines) + "\n")
    return len(vehicles)


def write_sumocfg(out: Path, net_rel: str, step_s: float) -> None:
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- Opens this hexbridge run in sumo-gui: sumo-gui -c run.sumocfg -->
<configuration>
    <input>
        <net-file value="{net_rel}"/>
        <route-files value="routes.rou.xml"/>
    </input>
    <time>
        <step-length value="{step_s:g}"/>
    </time>
    <processing>
        <time-to-teleport value="-1"/>
        <collision.action value="none"/>
    </processing>
</configuration>
"""
    atomic_write_text(out / "run.sumocfg", text)


def run_scenario(sc: Scenario, out_dir: str | os.PathLike[str] | None = None, *,
                 gui: bool = False, check_invariants: bool = False, stepping: str = "event",
                 progress: Callable[[float, int, int], None] | None = None,
                 net_dir: str | os.PathLike[str] | None = None,
                 copy_net: bool | None = None) -> tuple[RunResult, Path]:
    """Run one scenario in SUMO and write its run folder. Returns the result and folder.

    Raises :class:`SumoError` if SUMO fails, :class:`RunError` if the controller cannot
    go on; in both cases the folder is marked incomplete. A KeyboardInterrupt ends the
    run with status ``interrupted`` and everything recorded is written.
    """
    out = Path(out_dir) if out_dir is not None else default_run_dir(sc)
    # the test suite turns the checks on for every run through the environment
    check_invariants = check_invariants or os.environ.get("HEXBRIDGE_CHECK_INVARIANTS") == "1"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"--out {out}: cannot create the run folder ({exc.strerror})") from None
    marker = out / "run.json"
    if marker.exists():
        marker.unlink()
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
        net_rel = NET_FILE
    else:
        net_rel = os.path.relpath(net, out)
    resolved = sc.to_dict()
    resolved["versions"] = {
        "hexbridge": __version__, "sumo": sumo_version(), "numpy": np.__version__,
        "scipy": scipy.__version__,
        # the model core's kernels: C (hexbridge/_speedups.c) or numpy and scipy, the
        # same results either way (tests/test_router_compiled.py)
        "router_search": router_mod.DEFAULT_DIJKSTRA,
        "cost_kernels": costs_mod.cost_kernels(),
    }
    resolved["network"] = {"path": str(net.resolve())}
    atomic_write_text(out / "config.resolved.toml", dump_toml(resolved))
    outputs = {
        "tripinfo-output": str(out / "tripinfo.xml"),
        "statistic-output": str(out / "statistics.xml"),
        "vehroute-output": str(out / "vehroutes.xml"),
    }
    if sc.output.summary:
        outputs["summary-output"] = str(out / "summary.xml")
    if sc.output.fcd:
        outputs["fcd-output"] = str(out / "fcd.xml")
    adapter = SumoAdapter(gui=gui)
    started = _time.time()
    info: dict[str, Any] = {"complete": False, "scenario": sc.name, "seed": sc.seed,
                            "started": started}
    write_marker(out, info)
    try:
        adapter.start(sumo_options(str(net), sc.flight.step_s, outputs, sc.seed),
                      error_log=str(out / "sumo-errors.log"))
        ctl = Controller(sc, adapter, check_invariants=check_invariants, stepping=stepping,
                         progress=progress)
        ctl.setup_sumo()
        res = ctl.run()
        if res.status == "complete":
            _drain(adapter, sc.flight.step_s)
    except (SumoError, RunError) as exc:
        adapter.close()
        info.update({"status": "error", "error": str(exc)})
        write_marker(out, info)
        raise
    except Exception as exc:
        adapter.close()
        info.update({"status": "error", "error": f"{type(exc).__name__}: {exc}"})
        write_marker(out, info)
        raise
    adapter.close()
    tables = write_tables(res, out)
    write_routes(out / "vehroutes.xml", out, sc.speed_ms, res.end_s)
    write_sumocfg(out, net_rel, sc.flight.step_s)
    if check_invariants:
        from .invariants import check_tables

        try:
            _check_no_teleports(out / "statistics.xml")
            check_tables(tables, sc, ctl.grid, tol_s=1e-6)
        except InvariantError as exc:
            info.update({"status": "error", "error": str(exc), "tables_written": True})
            write_marker(out, info)
            raise
    ac = tables["aircraft"]
    info.update({
        # an interrupted run keeps its tables but is not finished: studies rerun it
        "complete": res.status != "interrupted", "tables_written": True,
        "status": res.status, "message": res.message, "end_s": res.end_s,
        "wall_s": res.wall_s, "timings": res.timings, "aircraft": int(len(ac)),
        "arrived": int((ac["status"] == "arrived").sum()) if len(ac) else 0,
    })
    write_marker(out, info)
    return res, out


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
        if adapter.simulation.getMinExpectedNumber() == 0:
            return
        adapter.step_to(adapter.time() + step_s)
