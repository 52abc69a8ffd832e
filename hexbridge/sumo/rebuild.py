"""The replay files of a run folder rebuilt afterwards from its tables
(``hexbridge replay RUN_DIR``): what a lean study run does not write.

Every aircraft's realised SUMO route follows from its rows of the tables: the entry
stub of its origin, for each traversal (in order) the pair edge, or the three U-turn
edges, from its entry edge to the exit it first planned in that cell, then one hold
edge per hold timeout in the cell (``decisions`` rows with reason ``hold_timeout``:
from the held edge to the new exit), and the exit stub of its last exit. Its
departure is ``entry_s`` - step (SUMO inserted it during the step before it stood at
its origin midpoint). The routes of the vehicles still in SUMO at the run's end (a run
that did not complete) are not in the tables: the run records them in ``run.json``
(``replay.routes``, with ``replay.open_holds``, the holds going on at the end), as
SUMO had them then. The file is the one the run writes from SUMO's vehroute output
(tests/test_replay.py compares them byte for byte).
"""

from __future__ import annotations

import math
import os
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import RunError
from ..model.config import load_toml, scenario_from_dict
from ..model.geometry import MILE_M
from ..outputs import RESOLVED_CONFIG, load_tables, read_marker
from .edges import entry_stub_id, exit_stub_id, hold_edge_id, pair_edge_id, uturn_edge_ids
from .netgen import NET_FILE
from .replay import hold_stops, write_route_file, write_sumocfg

REPLAY_KEY = "replay"  # run.json's record of what the tables do not hold


def replay_record(net_rel: str, routes: Mapping[str, Sequence[str]],
                  open_holds: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """run.json's ``replay``: the network as the sumocfg names it, the SUMO routes of the
    vehicles still in SUMO at the end, and the holds going on at the end."""
    return {"net": net_rel, "routes": {k: " ".join(v) for k, v in sorted(routes.items())},
            "open_holds": [{"aircraft_id": str(h["aircraft_id"]), "edge_id": str(h["edge_id"]),
                            "start_s": float(h["start_s"])} for h in open_holds]}


def _crossing_edges(q: int, r: int, i: int, j: int) -> list[str]:
    return list(uturn_edge_ids(q, r, i)) if i == j else [pair_edge_id(q, r, i, j)]


def realised_routes(tables: Mapping[str, Any], step_s: float,
                    routes_at_end: Mapping[str, str]) -> list[tuple[float, str, str]]:
    """(depart, vehicle id, space-separated edges) of every aircraft that entered, from
    the tables (module docstring); ``routes_at_end`` (id -> edges) for the vehicles
    still in SUMO at the end. Raises RunError if the tables do not make a route."""
    ac = tables["aircraft"]
    trav = {k: g for k, g in tables["traversals"].groupby("aircraft_id", sort=False)}
    dec = tables["decisions"]
    if "reason" in dec and len(dec):
        dec = dec[dec["reason"] == "hold_timeout"]
    timeouts = {k: g for k, g in dec.groupby("aircraft_id", sort=False)} if len(dec) else {}
    out = []
    for row in ac.itertuples(index=False):
        entry = float(row.entry_s)
        if math.isnan(entry):  # never entered: SUMO never saw it
            continue
        vid = str(row.aircraft_id)
        depart = entry - step_s
        if vid in routes_at_end:
            out.append((depart, vid, routes_at_end[vid]))
            continue
        if row.status != "arrived":
            raise RunError(f"{vid}: not arrived and no route recorded at the run's end "
                           f"(run.json {REPLAY_KEY}.routes): the replay cannot be rebuilt")
        edges = [entry_stub_id(int(row.origin_q), int(row.origin_r), int(row.origin_edge))]
        edges += _cells_edges(vid, trav.get(vid), timeouts.get(vid))
        out.append((depart, vid, " ".join(edges)))
    return out


def _cells_edges(vid: str, trav: Any, timeouts: Any) -> list[str]:
    """The SUMO edges of an arrived aircraft's traversals, its exit stub last."""
    if trav is None or not len(trav):
        raise RunError(f"{vid}: arrived without a traversal in traversals.parquet")
    tos = [] if timeouts is None else list(zip(
        timeouts["t_s"].tolist(), timeouts["q"].tolist(), timeouts["r"].tolist(),
        timeouts["held_edge"].tolist(), timeouts["exit_edge"].tolist(), strict=True))
    k = 0
    edges: list[str] = []
    for q, r, i, j, t_out in zip(trav["q"].tolist(), trav["r"].tolist(),
                                 trav["entry_edge"].tolist(), trav["exit_edge"].tolist(),
                                 trav["exit_s"].tolist(), strict=True):
        moves = []  # (held edge, new exit) of the hold timeouts in this cell
        while k < len(tos) and tos[k][0] <= t_out:
            t, tq, tr, held, new = tos[k]
            if (tq, tr) != (q, r):
                raise RunError(f"{vid}: a hold timeout at t={t:g} in cell ({tq}, {tr}) "
                               f"while its traversal is of cell ({q}, {r})")
            moves.append((int(held), int(new)))
            k += 1
        first = moves[0][0] if moves else j
        edges += _crossing_edges(q, r, int(i), int(first))
        edges += [hold_edge_id(q, r, held, new) for held, new in moves]
    edges.append(exit_stub_id(q, r, int(j)))
    return edges


def _net_rel(run_dir: Path, marker: Mapping[str, Any], resolved: Mapping[str, Any]) -> str:
    """The network as the run's sumocfg names it: the folder's copy, else the record's
    path, else the resolved config's (absolute) path."""
    if (run_dir / NET_FILE).is_file():
        return NET_FILE
    rel = (marker.get(REPLAY_KEY) or {}).get("net")
    if rel and (run_dir / rel).is_file():
        return str(rel)
    path = (resolved.get("network") or {}).get("path")
    if path and Path(path).is_file():
        return os.path.relpath(path, run_dir)
    raise RunError(f"{run_dir}: the run's network is not found ({NET_FILE} in the folder, "
                   f"{rel or path or 'none recorded'})")


def rebuild_replay(run_dir: str | os.PathLike[str]) -> tuple[Path, int]:
    """Write ``routes.rou.xml`` and ``run.sumocfg`` of a finished run folder from its
    tables and ``run.json``; returns the sumocfg's path and the vehicle count. Raises
    RunError (one line) if the folder holds no run these files can be rebuilt for."""
    d = Path(run_dir)
    marker = read_marker(d)
    if marker is None or not (d / RESOLVED_CONFIG).is_file():
        raise RunError(f"{d}: not a run folder (no run.json or {RESOLVED_CONFIG})")
    if not marker.get("tables_written"):
        raise RunError(f"{d}: the run wrote no tables (status {marker.get('status')!r}): "
                       f"nothing to replay")
    if REPLAY_KEY not in marker:
        raise RunError(f"{d}: run.json has no {REPLAY_KEY!r} record (a run folder from an "
                       f"older hexbridge): its replay files are the ones it wrote")
    resolved = load_toml(d / RESOLVED_CONFIG)
    data = {k: v for k, v in resolved.items() if k not in ("versions", "network", "policy")}
    sc = scenario_from_dict(data)
    try:
        tables = load_tables(d)
    except FileNotFoundError as exc:
        raise RunError(str(exc)) from None
    rec = marker[REPLAY_KEY]
    vehicles = realised_routes(tables, sc.flight.step_s, rec.get("routes", {}))
    stops = hold_stops(tables["holds"].to_dict("records"), rec.get("open_holds", []))
    speeds = None
    if sc.fleet_on:
        ac = tables["aircraft"]
        speeds = {str(a): float(s) * MILE_M / 3600.0
                  for a, s in zip(ac["aircraft_id"], ac["speed_mph"], strict=True)}
    n = write_route_file(vehicles, d, sc.speed_ms, stops, speeds)
    end = None if marker.get("status") == "complete" else float(
        marker.get("sumo_end_s", marker.get("end_s")))
    write_sumocfg(d, _net_rel(d, marker, resolved), sc.flight.step_s, end)
    return d / "run.sumocfg", n


def run_replay(sumocfg: Path, outputs: Mapping[str, str] = ()) -> float:
    """``sumo -c sumocfg`` (SUMO alone) with the given outputs (option -> path); returns
    the CPU seconds it took. Raises RunError with SUMO's message if it fails."""
    from .adapter import sumo_binary

    extra = [a for opt, path in dict(outputs).items() for a in (f"--{opt}", str(path))]
    t0 = os.times()
    proc = subprocess.run([sumo_binary("sumo"), "-c", str(sumocfg), "--no-step-log", "true",
                           "--no-warnings", "true", *extra], capture_output=True, text=True)
    t1 = os.times()
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        raise RunError(f"sumo -c {sumocfg}: " + (" ".join(lines[-2:]) or
                                                  f"exit status {proc.returncode}"))
    return (t1.children_user - t0.children_user) + (t1.children_system - t0.children_system)


REPLAY_TRIPINFO = "replay-tripinfo.xml"  # `hexbridge replay --sumo`'s tripinfo output


def _arrivals(tripinfo: Path) -> dict[str, float]:
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(tripinfo).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RunError(f"{tripinfo}: cannot read SUMO's tripinfo ({exc})") from None
    return {t.get("id"): float(t.get("arrival")) for t in root.iter("tripinfo")}


def arrival_drift(run_dir: Path, replay_tripinfo: Path) -> str:
    """One line comparing the replay's arrivals (its tripinfo) with the run's: the
    aircraft table's ``exit_s`` and, when the folder has it, the run's own tripinfo."""
    import pandas as pd

    ac = pd.read_parquet(run_dir / "aircraft.parquet").set_index("aircraft_id")
    rep = _arrivals(replay_tripinfo)
    arrived = ac.index[ac["status"] == "arrived"]
    rep_arrived = {k for k, v in rep.items() if v >= 0}
    same = "the same as in the run" if rep_arrived == set(arrived) else \
        f"the run's differ: {len(set(arrived) ^ rep_arrived)} aircraft"
    text = f"{len(rep)} vehicles, {len(rep_arrived)} arrived ({same})"
    common = sorted(rep_arrived & set(arrived))
    if common:
        d = [rep[k] - float(ac.at[k, "exit_s"]) for k in common]
        text += f"; arrival - exit_s from {min(d):+.2f} to {max(d):+.2f} s"
    if (run_dir / "tripinfo.xml").is_file() and common:
        run = _arrivals(run_dir / "tripinfo.xml")
        late = [rep[k] - run[k] for k in common if rep[k] != run[k]]
        text += (f"; {len(common) - len(late)} arrive at the run's SUMO arrival"
                 + (f", {len(late)} from {min(late):+.2f} to {max(late):+.2f} s off it"
                    if late else ""))
    return text
