"""The replay files of a run folder: ``routes.rou.xml`` (every vehicle's realised
route, its holds as stops) and ``run.sumocfg``, with which ``sumo-gui -c run.sumocfg``
(or SUMO alone) replays the run."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from ..outputs import atomic_write_text
from .adapter import STOP_FOREVER_S
from .edges import (
    AIRCRAFT_VCLASS,
    HOLD,
    HOLD_VCLASS,
    VTYPE,
    VTYPE_ATTRIBUTES,
    VTYPE_HOLD,
    VTYPE_SPEED_DEV,
    VTYPE_SPEED_FACTOR,
    edge_kind,
)
from .netgen import STUB_M

ZERO_HOLD_S = 1e-9  # a hold this short began and ended at one instant (a step boundary)


Stop = tuple[str, float, float]  # lane, start_s, until (NaN: never ends)


def hold_stops(holds: Iterable[Mapping[str, Any]],
               open_holds: Iterable[Mapping[str, Any]] = ()) -> dict[str, list[Stop]]:
    """Per aircraft, its holds as replay stops in the order they began: (lane, start_s,
    until), ``until`` NaN for a hold still going on at the run's end."""
    per: dict[str, list[tuple[float, str, float]]] = {}
    for h in holds:
        per.setdefault(str(h["aircraft_id"]), []).append(
            (float(h["start_s"]), f"{h['edge_id']}_0", float(h["end_s"])))
    for h in open_holds:
        per.setdefault(str(h["aircraft_id"]), []).append(
            (float(h["start_s"]), f"{h['edge_id']}_0", math.nan))
    return {k: [(lane, start, until) for start, lane, until in sorted(v, key=lambda x: x[0])]
            for k, v in per.items()}


def _vtype_attrs(speed_ms: float) -> str:
    vt = " ".join(f'{k}="{v:g}"' for k, v in VTYPE_ATTRIBUTES)
    return vt + (f' maxSpeed="{speed_ms:.4f}" speedFactor="{VTYPE_SPEED_FACTOR:g}" '
                 f'speedDev="{VTYPE_SPEED_DEV:g}"')


def write_routes(vehroute: Path, out: Path, speed_ms: float,
                 holds: Iterable[Mapping[str, Any]] = (),
                 open_holds: Iterable[Mapping[str, Any]] = (),
                 speeds: dict[str, float] | None = None) -> int:
    """``routes.rou.xml``: every vehicle's realised route (from SUMO's own vehroute
    output: its departure and its last route) with every hold of the run as a stop at the
    end of the held edge: each row of ``holds`` (holds.parquet) a stop ``until`` its
    ``end_s``, also the ones shorter than a step, which SUMO's vehroute output leaves out
    because the vehicle was let go before SUMO counted it as stopped; each of
    ``open_holds`` (the holds going on at the run's end) a stop that never ends. It opens
    in sumo-gui and is what SUMO alone replays (the benchmark's bare replay). Returns the
    vehicle count.

    ``speeds`` (vehicle id -> m/s, a fleet of classes, docs/model.md, Extensions): each distinct
    speed gets its own pair of types (``VTYPE_<m/s>``, ``..._hold``); otherwise every
    vehicle flies at ``speed_ms``."""
    vehicles = []
    if vehroute.is_file():
        # ElementTree, one vehicle at a time: sumolib's parser builds classes per
        # element and took 2 s on a paper run's output
        for _ev, v in ET.iterparse(vehroute):
            if v.tag != "vehicle":
                continue
            routes = v.findall("route") or v.findall("routeDistribution/route")
            if routes:
                vehicles.append((float(v.get("depart")), v.get("id"), routes[-1].get("edges")))
            v.clear()
    return write_route_file(vehicles, out, speed_ms, hold_stops(holds, open_holds), speeds)


def write_route_file(vehicles: list[tuple[float, str, str]], out: Path, speed_ms: float,
                     stops: Mapping[str, list[Stop]],
                     speeds: dict[str, float] | None = None) -> int:
    """``out/routes.rou.xml`` of ``vehicles`` (depart, id, space-separated edges), in
    departure order, each with its ``stops`` (:func:`hold_stops`); ``speeds`` as for
    :func:`write_routes`. Returns the vehicle count."""
    vt = _vtype_attrs(speed_ms)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    type_of: dict[float, str] = {}
    if speeds:
        for v in sorted(set(speeds.values())):
            tid = type_of[v] = f"{VTYPE}_{v:.6f}"
            lines += [f'    <vType id="{tid}" vClass="{AIRCRAFT_VCLASS}" {_vtype_attrs(v)}/>',
                      f'    <vType id="{tid}_hold" vClass="{HOLD_VCLASS}" {_vtype_attrs(v)}/>']
    else:
        lines += [f'    <vType id="{VTYPE}" vClass="{AIRCRAFT_VCLASS}" {vt}/>',
                  f'    <vType id="{VTYPE_HOLD}" vClass="{HOLD_VCLASS}" {vt}/>']
    vehicles = sorted(vehicles)
    for depart, vid, edges in vehicles:
        held = any(edge_kind(e) == HOLD for e in edges.split())
        if speeds:
            vtype = type_of[speeds[vid]] + ("_hold" if held else "")
        else:
            vtype = VTYPE_HOLD if held else VTYPE
        lines.append(f'    <vehicle id={quoteattr(vid)} type="{vtype}" depart="{depart:.2f}" '
                     f'departPos="{STUB_M:.2f}" departSpeed="max" arrivalPos="0">')
        lines.append(f"        <route edges={quoteattr(edges)}/>")
        # no endPos: SUMO's default is the lane's end, where the run's stop stood
        for lane, start, until in stops.get(vid, ()):
            if until - start <= ZERO_HOLD_S:  # begun and ended at one instant
                lines.append(f"        <!-- a hold of 0 s at the end of {lane} (no stop: it "
                             f"did not stop the vehicle in the run either) -->")
            elif math.isnan(until):
                lines.append(f'        <stop lane="{lane}" duration="{STOP_FOREVER_S:g}"/>')
            else:
                lines.append(f'        <stop lane="{lane}" until="{until:.2f}"/>')
        lines.append("    </vehicle>")
    lines.append("</routes>")
    atomic_write_text(out / "routes.rou.xml", "\n".join(lines) + "\n")
    return len(vehicles)


def write_sumocfg(out: Path, net_rel: str, step_s: float, end_s: float | None) -> None:
    """``run.sumocfg``: the network, ``routes.rou.xml`` and the run's end, so that the
    replay ends in the run's state. ``end_s``: the time SUMO had reached when the run
    closed it (``run.json``'s ``sumo_end_s``); None for a complete run, whose replay ends,
    as the run did after its drain, when the last vehicle has arrived (a hold shorter than
    a step can make a vehicle arrive a step later in the replay than in the run)."""
    end = "" if end_s is None else f'\n        <end value="{end_s:.2f}"/>'
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- Opens this hexbridge run in sumo-gui: sumo-gui -c run.sumocfg; it ends as the run did -->
<configuration>
    <input>
        <net-file value="{net_rel}"/>
        <route-files value="routes.rou.xml"/>
    </input>
    <time>
        <step-length value="{step_s:g}"/>{end}
    </time>
    <processing>
        <time-to-teleport value="-1"/>
        <collision.action value="none"/>
    </processing>
</configuration>
"""
    atomic_write_text(out / "run.sumocfg", text)
